//! Trainer throughput against the PyTorch anchor: d = 128, 4 layers, 128
//! positions (64 prefix + BOS + 63 edges), batch 16, both cores; reports ms
//! per sequence for forward + backward + AdamW.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin train_bench`

use std::time::Instant;

use procgen3d::nn::FloatModel;
use procgen3d::train::model::Sequence;
use procgen3d::train::optim::AdamW;
use procgen3d::train::run::batch_grads;
use procgen3d_core::graph::Category;
use procgen3d_core::model::config::Config;

fn main() {
    // The cactus shape (d 128, 4 layers) with the anchor's 63 edges.
    let config = Config {
        max_edges: 63,
        ..Config::for_category(Category::Cactus)
    };
    let mut model = FloatModel::random(Category::Tree, config, 1);
    let mut opt = AdamW::new(&model, 1e-3, 10, 100);
    let seq = Sequence::new(
        vec![120; 128 * 128 * 4],
        (0..63)
            .map(|i| vec![(i * 2) as u16 % 128, 10, 20, 30, 40, 50])
            .collect(),
    );
    let batch: Vec<Sequence> = (0..16).map(|_| seq.clone()).collect();
    let steps = 5;
    let start = Instant::now();
    for _ in 0..steps {
        let (_, grads) = batch_grads(&model, &batch);
        opt.update(&mut model, &grads);
    }
    let per_step = start.elapsed().as_secs_f64() / steps as f64;
    println!(
        "d128 L4 T128 batch16, {} threads: {:.1} ms per step, {:.2} ms per sequence ({} params)",
        rayon::current_num_threads(),
        per_step * 1e3,
        per_step * 1e3 / 16.0,
        model.parameter_count()
    );
}
