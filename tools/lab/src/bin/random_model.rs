//! Writes a randomly initialised int8 model file (for fuzz seeds, benches
//! and smoke tests before training).
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin random_model -- cactus OUT.pg3d [d] [layers] [neighbours]`
//! (neighbours > 0: a retrieval-augmented model reading up to that many of
//! a neighbour's edges, at most 16).

use procgen3d::nn::export::export;
use procgen3d::nn::FloatModel;
use procgen3d_core::graph::Category;
use procgen3d_core::model::config::Config;
use procgen3d_core::model::file::Provenance;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let category = Category::from_name(args.first().map_or("cactus", String::as_str))
        .ok_or_else(|| anyhow::anyhow!("unknown category"))?;
    let out = args.get(1).cloned().unwrap_or_else(|| "model.pg3d".into());
    let d: u16 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(32);
    let layers: u8 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let neighbours: u16 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(0);
    let config = Config {
        d,
        layers,
        heads: 2,
        ffn: 2 * d,
        slot_dim: 8,
        head_hidden: d,
        max_edges: 16,
        patch: 32,
        neighbours,
        canvas: false,
        aligned: false,
    };
    let bytes = export(
        &FloatModel::random(category, config, 1),
        Provenance {
            seed_lo: 0,
            seed_hi: 0,
            steps: 0,
            commit: "random",
        },
    )?;
    procgen3d::fsio::write_atomic(std::path::Path::new(&out), &bytes)?;
    println!("{out}: {} bytes", bytes.len());
    Ok(())
}
