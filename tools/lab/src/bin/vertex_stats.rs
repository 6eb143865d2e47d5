//! Vertex counts of the generators: min / median / max over N seeds per
//! category, and the most draws any seed needed.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin vertex_stats -- 1000`

use procgen3d::generators::{sample_with_attempts, vertex_range};
use procgen3d_core::graph::Category;

fn main() -> anyhow::Result<()> {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(1000);
    println!("| category | seeds | min | median | max | range | most draws |");
    println!("|---|---|---|---|---|---|---|");
    for category in [Category::Cactus, Category::Tree, Category::Pine] {
        let mut counts = Vec::new();
        let mut most = 0;
        for seed in 0..n {
            let s = sample_with_attempts(category, seed)?;
            counts.push(s.graph.nodes().len());
            most = most.max(s.attempts);
        }
        counts.sort_unstable();
        let (lo, hi) = vertex_range(category);
        println!(
            "| {} | {n} | {} | {} | {} | {lo}–{hi} | {most} |",
            category.name(),
            counts[0],
            counts[counts.len() / 2],
            counts[counts.len() - 1]
        );
    }
    Ok(())
}
