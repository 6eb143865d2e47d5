//! Writes the bundled example pictures: test seed 9600 of every category,
//! rendered at 256×256 with the object mask as the alpha channel.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin example_images`

use procgen3d::dataset;
use procgen3d_core::graph::Category;

fn main() -> anyhow::Result<()> {
    for category in Category::ALL {
        let s = dataset::sample(category, 9600, 256)?;
        let mask = s.image.mask();
        let px: Vec<[u8; 4]> = s
            .image
            .rgb
            .iter()
            .zip(&mask)
            .map(|(c, &m)| [c[0], c[1], c[2], if m { 255 } else { 0 }])
            .collect();
        let path = std::path::PathBuf::from("examples/images").join(format!("{}.png", category.name()));
        procgen3d::imageio::write_rgba(&path, 256, 256, &px)?;
        println!("{}", path.display());
    }
    Ok(())
}
