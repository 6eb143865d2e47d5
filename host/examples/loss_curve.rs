//! Draws a training log's loss curve.
//!
//! `cargo run --release -p procgen3d --example loss_curve -- models/cactus/train.csv models/cactus/loss.png`

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let csv = args.first().cloned().unwrap_or_else(|| "train.csv".into());
    let out = args.get(1).cloned().unwrap_or_else(|| "loss.png".into());
    procgen3d::train::plot::loss_curve(std::path::Path::new(&csv), std::path::Path::new(&out))
}
