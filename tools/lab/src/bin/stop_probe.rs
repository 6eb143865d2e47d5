//! The stop targets of `train::rollout` on validation pictures: for each
//! seed, the greedy decode's length, the true edge count, the prefix IoUs
//! at a few points and the chosen stop.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin stop_probe -- models/bridge 10`

use std::path::Path;

use procgen3d::train::data::sequence;
use procgen3d::train::rollout::{best_stop, greedy_decode, prefix_ious, runaway_cap};
use procgen3d_core::model::Model;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = Path::new(args.first().map_or("models/bridge", String::as_str));
    let n: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let bytes = std::fs::read(dir.join("model.pg3d"))?;
    let model = Model::load(&bytes, None).map_err(|e| anyhow::anyhow!("{e}"))?;
    let category = model.category();
    for seed in 9500..9500 + n {
        let truth = sequence(category, seed, 0)?;
        let m = truth.edges.len();
        let d = greedy_decode(&model, &truth.image, &truth.neighbour, category, runaway_cap(&model, m))?;
        let (edges, ended) = (&d.edges, d.ended);
        let ious = prefix_ious(&d.graph, &truth.image)?;
        let stop = best_stop(&ious);
        let at = |k: usize| ious.get(k).copied().unwrap_or(f32::NAN);
        println!(
            "seed {seed}: truth {m}, decode {} (ended {ended}), stop {stop} (IoU {:.3}); IoU at 1 {:.3}, m/2 {:.3}, m {:.3}, end {:.3}",
            edges.len(),
            at(stop),
            at(1),
            at(m / 2),
            at(m),
            at(edges.len())
        );
    }
    Ok(())
}
