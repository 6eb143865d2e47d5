//! Prints a sample's silhouette box, coordinate range and size (debugging aid).
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin debug_sample -- bridge 9606`
use procgen3d::generators::{normalize::silhouette_box, sample_with_attempts};
use procgen3d_core::camera::Camera;
use procgen3d_core::graph::Category;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let category = Category::from_name(&args.next().unwrap_or_default()).unwrap_or(Category::Cactus);
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let s = sample_with_attempts(category, seed)?;
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for n in s.graph.nodes() {
        for k in 0..3 {
            lo[k] = lo[k].min(n.pos[k]);
            hi[k] = hi[k].max(n.pos[k]);
        }
    }
    println!(
        "attempts {} nodes {} edges {}",
        s.attempts,
        s.graph.nodes().len(),
        s.graph.edges().len()
    );
    println!("coords {lo:?} .. {hi:?}");
    println!("silhouette {:?}", silhouette_box(&s.graph, &Camera::canonical()));
    Ok(())
}
