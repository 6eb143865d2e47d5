//! Criterion benchmarks of the silhouette rasterizer at 128×128: edges per
//! second, and one full MCTS reward for a 400-edge pine (copy the committed
//! base mask, draw 10 new edges, popcounts).
//!
//! `cargo bench -p procgen3d --bench raster`

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use procgen3d::dataset;
use procgen3d_core::graph::{Category, MAX_NODES};
use procgen3d_core::raster::{Bitmask, Overlap, Silhouette};

fn pine_with_400_edges() -> Box<procgen3d_core::graph::ProcGraph> {
    (0..200)
        .map(|seed| procgen3d::generators::sample(Category::Pine, seed).unwrap())
        .find(|g| g.edges().len() >= 410)
        .expect("a pine with 410+ edges")
}

fn edges_per_second(c: &mut Criterion) {
    let mut group = c.benchmark_group("raster");
    for category in [Category::Cactus, Category::Tree, Category::Pine, Category::Bridge] {
        let g = procgen3d::generators::sample(category, 9600).unwrap();
        let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
        drawer.prepare(&g);
        let mut words = vec![0u64; Bitmask::words_for(128)];
        group.throughput(Throughput::Elements(g.edges().len() as u64));
        group.bench_function(format!("edges_{}", category.name()), |b| {
            b.iter(|| {
                let mut mask = Bitmask::new(&mut words, 128).unwrap();
                for i in 0..g.edges().len() {
                    drawer.draw_edge(&g, i, &mut mask);
                }
                black_box(mask.count())
            })
        });
    }
    group.finish();
}

fn pine_reward(c: &mut Criterion) {
    let g = pine_with_400_edges();
    let target_sample = dataset::sample(Category::Pine, 9600, 128).unwrap();
    let mut tw = vec![0u64; Bitmask::words_for(128)];
    let target = procgen3d::silhouette::to_bitmask(&target_sample.image.mask(), 128, &mut tw).unwrap();
    let target_count = target.count();
    let committed = 400;
    let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
    drawer.prepare(&g);
    let mut bw = vec![0u64; Bitmask::words_for(128)];
    let mut base = Bitmask::new(&mut bw, 128).unwrap();
    for i in 0..committed {
        drawer.draw_edge(&g, i, &mut base);
    }
    let mut sw = vec![0u64; Bitmask::words_for(128)];
    c.bench_function("reward_pine_400_plus_10", |b| {
        b.iter(|| {
            let mut sim = Bitmask::new(&mut sw, 128).unwrap();
            sim.copy_from(&base).unwrap();
            for i in committed..committed + 10 {
                drawer.draw_edge(&g, i, &mut sim);
            }
            black_box(Overlap::with_target_count(&target, target_count, &sim).reward(0.5))
        })
    });
}

criterion_group!(benches, edges_per_second, pine_reward);
criterion_main!(benches);
