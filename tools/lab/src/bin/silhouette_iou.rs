//! IoU between the core silhouette of a graph and the renderer's mask of its
//! decoded asset, per category: mean and worst over test seeds.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin silhouette_iou -- 100`

use procgen3d::dataset::{self, Split};
use procgen3d::silhouette::{iou, silhouette};
use procgen3d_core::graph::Category;

fn main() -> anyhow::Result<()> {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(100);
    println!("| category | seeds | mean IoU | worst IoU (seed) |");
    println!("|---|---|---|---|");
    for category in Category::ALL {
        let (mut sum, mut worst) = (0.0f32, (1.0f32, 0u64));
        for seed in Split::Test.seeds().take(n as usize) {
            let s = dataset::sample(category, seed, 128)?;
            let v = iou(&silhouette(&s.graph, 128)?, &s.image.mask());
            sum += v;
            if v < worst.0 {
                worst = (v, seed);
            }
        }
        println!(
            "| {} | {n} | {:.3} | {:.3} ({}) |",
            category.name(),
            sum / n as f32,
            worst.0,
            worst.1
        );
    }
    Ok(())
}
