//! `procgen3d bench`: throughput of the parts a reconstruction is made of —
//! the int8 decoder per model shape, its lanes, the silhouette rasterizer,
//! the generators — printed as a Markdown table (BENCHMARKS.md holds the
//! figures with the machine they were measured on).

use std::time::Instant;

use anyhow::Result;
use procgen3d_core::graph::Category;
use procgen3d_core::rng::Rng;

use crate::{dataset, generators};

/// `procgen3d bench`: prints throughput figures as a Markdown table.
pub fn bench(samples: u64) -> Result<()> {
    println!("| figure | category | value |");
    println!("|---|---|---|");
    model_bench()?;
    lanes_bench()?;
    raster_bench()?;
    for category in crate::commands::GALLERY {
        let start = Instant::now();
        for seed in 0..samples {
            let s = dataset::sample(category, seed, 128)?;
            std::hint::black_box(&s);
        }
        let secs = start.elapsed().as_secs_f64();
        println!(
            "| generate (graph + decode + render 128², 1 thread) | {} | {:.1} samples/s |",
            category.name(),
            samples as f64 / secs
        );
        let start = Instant::now();
        for seed in 0..samples {
            std::hint::black_box(generators::sample(category, seed)?);
        }
        let secs = start.elapsed().as_secs_f64();
        println!(
            "| graph only (grow + normalise + snap) | {} | {:.1} graphs/s |",
            category.name(),
            samples as f64 / secs
        );
    }
    Ok(())
}

/// Silhouette figures: edges per second at 128² per category, and one full
/// reward (copy base, 10 edges, popcounts) on a 400-edge pine.
fn raster_bench() -> Result<()> {
    use procgen3d_core::graph::MAX_NODES;
    use procgen3d_core::raster::{Bitmask, Overlap, Silhouette};
    let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
    let mut words = vec![0u64; Bitmask::words_for(128)];
    for category in crate::commands::GALLERY {
        let g = generators::sample(category, 9600)?;
        drawer.prepare(&g);
        let reps = 2000;
        let start = Instant::now();
        for _ in 0..reps {
            let mut mask = Bitmask::new(&mut words, 128).map_err(|e| anyhow::anyhow!("{e}"))?;
            for i in 0..g.edges().len() {
                drawer.draw_edge(&g, i, &mut mask);
            }
            std::hint::black_box(mask.count());
        }
        let rate = (reps * g.edges().len()) as f64 / start.elapsed().as_secs_f64();
        println!(
            "| silhouette edges at 128² (1 thread) | {} | {:.2} M edges/s |",
            category.name(),
            rate / 1e6
        );
    }
    let g = (0..200)
        .map(|seed| generators::sample(Category::Pine, seed))
        .find(|g| g.as_ref().map_or(true, |g| g.edges().len() >= 410))
        .ok_or_else(|| anyhow::anyhow!("no pine with 410 edges"))??;
    drawer.prepare(&g);
    let target_sample = dataset::sample(Category::Pine, 9600, 128)?;
    let mut tw = vec![0u64; Bitmask::words_for(128)];
    let target = crate::silhouette::to_bitmask(&target_sample.image.mask(), 128, &mut tw)?;
    let count = target.count();
    let (mut bw, mut sw) = (vec![0u64; Bitmask::words_for(128)], vec![0u64; Bitmask::words_for(128)]);
    let mut base = Bitmask::new(&mut bw, 128).map_err(|e| anyhow::anyhow!("{e}"))?;
    for i in 0..400 {
        drawer.draw_edge(&g, i, &mut base);
    }
    let reps = 100_000;
    let start = Instant::now();
    for _ in 0..reps {
        let mut sim = Bitmask::new(&mut sw, 128).map_err(|e| anyhow::anyhow!("{e}"))?;
        sim.copy_from(&base).map_err(|e| anyhow::anyhow!("{e}"))?;
        for i in 400..410 {
            drawer.draw_edge(&g, i, &mut sim);
        }
        std::hint::black_box(Overlap::with_target_count(&target, count, &sim).reward(0.5));
    }
    let us = start.elapsed().as_secs_f64() / reps as f64 * 1e6;
    println!("| reward: copy base + 10 edges + popcounts, 400-edge pine, 128² | pine | {us:.2} µs |");
    Ok(())
}

/// What the bench's random models say of themselves.
const BENCH_PROVENANCE: procgen3d_core::model::file::Provenance<'static> = procgen3d_core::model::file::Provenance {
    seed_lo: 0,
    seed_hi: 0,
    steps: 0,
    commit: "bench",
};

/// The buffers for timing decoder positions one at a time or as K sibling
/// lanes after the decoder's mark: what the bench's lane figures and the
/// lab's `step_probe` both push.
pub struct SiblingPushes {
    lanes: (Vec<f32>, Vec<i8>),
    states: (Vec<i8>, Vec<f32>, Vec<f32>),
}

impl SiblingPushes {
    /// Room for up to [`procgen3d_core::model::MAX_LANES`] lanes of a
    /// model of `config`.
    pub fn new(config: &procgen3d_core::model::config::Config) -> SiblingPushes {
        use procgen3d_core::model::{LaneSizes, StateSizes, MAX_LANES};
        let (ss, ls) = (StateSizes::of(config), LaneSizes::of(config));
        SiblingPushes {
            lanes: (vec![0f32; MAX_LANES * ls.f32s], vec![0i8; MAX_LANES * ls.i8s]),
            states: (
                vec![0i8; MAX_LANES * ss.kv],
                vec![0f32; MAX_LANES * ss.scales],
                vec![0f32; MAX_LANES * ss.hidden],
            ),
        }
    }

    /// `k` positions of `edge` after the decoder's sequence: one push,
    /// saved and rolled back (k = 1), or k siblings in lanes.
    pub fn push(
        &mut self,
        dec: &mut procgen3d_core::model::Decoder<'_, '_>,
        edge: &[procgen3d_core::tokens::Token],
        k: usize,
    ) -> Result<(), procgen3d_core::model::ModelError> {
        let (kv, sc, hd) = (&mut self.states.0, &mut self.states.1, &mut self.states.2);
        if k == 1 {
            dec.push_edge(edge)?;
            dec.save_last(kv, sc, hd)?;
            dec.rollback();
            return Ok(());
        }
        use procgen3d_core::model::MAX_LANES;
        use procgen3d_core::tokens::{Token, MAX_TOKENS_PER_EDGE};
        let mut edges = [0 as Token; MAX_LANES * MAX_TOKENS_PER_EDGE];
        let n = k.min(MAX_LANES) * edge.len();
        if n > edges.len() {
            return Err(procgen3d_core::model::ModelError::BadToken);
        }
        for (slot, &t) in edges[..n].iter_mut().zip(edge.iter().cycle()) {
            *slot = t;
        }
        let mut lanes = procgen3d_core::model::Lanes {
            f32s: &mut self.lanes.0,
            i8s: &mut self.lanes.1,
        };
        dec.push_lanes(&edges[..n], &mut lanes, kv, sc, hd).map(|_| ())
    }
}

/// Decoder positions per second computed one at a time and in K lanes
/// (`Decoder::push_lanes`, K siblings after the same prefix) at the shipped
/// cactus, tree and pine shapes, 200 edges into the sequence, one thread;
/// the ratio to K = 1 is what lanes buy.
fn lanes_bench() -> Result<()> {
    use procgen3d_core::model::config::Config;
    use procgen3d_core::model::{Decoder, Model};
    use procgen3d_core::quant::Kernel;

    let err = |e: procgen3d_core::model::ModelError| anyhow::anyhow!("{e}");
    let provenance = BENCH_PROVENANCE;
    let shipped = crate::train::run::default_config;
    let shapes = [
        (
            "cactus (d128 L4, 128 neighbour edges)",
            Category::Cactus,
            Config {
                neighbours: 128,
                ..shipped(Category::Cactus)
            },
        ),
        ("tree (d192 L6)", Category::Tree, shipped(Category::Tree)),
        ("pine (d192 L6)", Category::Pine, shipped(Category::Pine)),
    ];
    for (name, category, config) in shapes {
        let fm = crate::nn::FloatModel::random(category, config, 3);
        let bytes = crate::nn::export::export(&fm, provenance)?;
        let model = Model::load(&bytes, Some(category)).map_err(err)?;
        let mut ws = crate::nn::OwnedWorkspace::new(&config, category);
        let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(err)?;
        let p = category.schema().tokens_per_edge();
        let edge: Vec<procgen3d_core::tokens::Token> = (0..p)
            .map(|j| procgen3d_core::tokens::grammar::slot_range(category.schema(), j).map_or(0, |r| r.start))
            .collect();
        dec.encode(&vec![90u8; 128 * 128 * 4], &[]).map_err(err)?;
        let context = 200.min(config.max_edges as usize - 1);
        for _ in 0..context {
            dec.push_edge(&edge).map_err(err)?;
        }
        dec.mark();
        let mut pushes = SiblingPushes::new(&config);
        let positions = 960;
        let mut single = 0.0;
        for k in [1usize, 2, 4, 8, 16] {
            let start = Instant::now();
            for _ in 0..positions / k {
                pushes.push(&mut dec, &edge, k).map_err(err)?;
            }
            let per_s = (positions / k * k) as f64 / start.elapsed().as_secs_f64();
            if k == 1 {
                single = per_s;
            }
            println!(
                "| decoder positions in K lanes ({context} edges in, 1 thread, {}) | {name} | K {k}: {per_s:.0} positions/s ({:.2}x K 1) |",
                dec.kernel().name(),
                per_s / single
            );
        }
    }
    Ok(())
}

/// int8 figures: GEMV throughput per kernel, decoder steps per second for
/// the PyTorch anchor's shape, and edges per second with weight and
/// workspace bytes for the cactus and pine configurations.
fn model_bench() -> Result<()> {
    use procgen3d_core::model::config::Config;
    use procgen3d_core::model::{Decoder, Model, WorkspaceSizes};
    use procgen3d_core::quant::{gemv, quantize, row_sum, Kernel, Le32, QMatrix};
    use procgen3d_core::sample::{sample_edge, Drawn, SamplerConfig};
    use procgen3d_core::tokens::builder::append_edge;

    let err = |e: procgen3d_core::model::ModelError| anyhow::anyhow!("{e}");
    // GEMV: 256 × 1024 int8 (256 KiB, in L2).
    let (rows, cols) = (256usize, 1024usize);
    let mut rng = Rng::new(1);
    let data: Vec<u8> = (0..rows * cols).map(|_| rng.next_u32() as u8).collect();
    let scales: Vec<u8> = (0..rows).flat_map(|_| 0.01f32.to_le_bytes()).collect();
    let rowsum: Vec<u8> = (0..rows).flat_map(|r| row_sum(&data, cols, r).to_le_bytes()).collect();
    let w = QMatrix::new(rows, cols, &data, Le32(&scales), Le32(&rowsum)).map_err(|e| anyhow::anyhow!("{e}"))?;
    let x: Vec<f32> = (0..cols).map(|_| rng.f32() - 0.5).collect();
    let mut qx = vec![0i8; cols];
    let mut y = vec![0f32; rows];
    for kernel in Kernel::ALL {
        if !kernel.available() {
            println!("| int8 GEMV 256×1024 | {} | not available on this CPU |", kernel.name());
            continue;
        }
        let q = quantize(&x, &mut qx);
        let reps = 20_000;
        let start = Instant::now();
        for _ in 0..reps {
            gemv(kernel, &w, &q, None, &mut y);
            std::hint::black_box(&y);
        }
        let gmacs = (reps * rows * cols) as f64 / start.elapsed().as_secs_f64() / 1e9;
        println!(
            "| int8 GEMV 256×1024, weights in L2 (1 thread) | {} | {gmacs:.1} GMAC/s |",
            kernel.name()
        );
    }
    let provenance = BENCH_PROVENANCE;
    // The PyTorch anchor's shape: hidden 256, 4 layers, 4 heads, FFN 1024; 512 steps after a 64-position prefix.
    let anchor = Config {
        d: 256,
        layers: 4,
        heads: 4,
        ffn: 1024,
        slot_dim: 32,
        head_hidden: 256,
        max_edges: 512,
        patch: 16,
        neighbours: 0,
        canvas: false,
        aligned: false,
    };
    let configs = [
        ("anchor (d256 L4 H4 FFN1024)", Category::Tree, anchor),
        (
            "cactus (d128 L4)",
            Category::Cactus,
            crate::train::run::default_config(Category::Cactus),
        ),
        (
            "pine (d192 L6, as shipped)",
            Category::Pine,
            crate::train::run::default_config(Category::Pine),
        ),
    ];
    for (name, category, config) in configs {
        let fm = crate::nn::FloatModel::random(category, config, 2);
        let bytes = crate::nn::export::export(&fm, provenance)?;
        let model = Model::load(&bytes, Some(category)).map_err(err)?;
        let mut ws = crate::nn::OwnedWorkspace::new(&config, category);
        let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(err)?;
        let image = vec![90u8; 128 * 128 * 4];
        let start = Instant::now();
        dec.encode_image(&image).map_err(err)?;
        let prefix_ms = start.elapsed().as_secs_f64() * 1e3;
        let p = category.schema().tokens_per_edge();
        let edge: Vec<procgen3d_core::tokens::Token> = (0..p)
            .map(|j| procgen3d_core::tokens::grammar::slot_range(category.schema(), j).map_or(0, |r| r.start))
            .collect();
        let steps = config.max_edges as usize;
        let start = Instant::now();
        for _ in 0..steps {
            dec.push_edge(&edge).map_err(err)?;
        }
        let steps_per_s = steps as f64 / start.elapsed().as_secs_f64();
        println!("| decoder steps after the prefix ({steps} positions, 1 thread, {}) | {name} | {steps_per_s:.0} steps/s (prefix {prefix_ms:.1} ms) |", dec.kernel().name());
        // Whole edges: backbone step plus the p slot heads and sampling.
        dec.rollback();
        let mut graph = Box::new(procgen3d_core::graph::ProcGraph::new(category));
        let mut rng = Rng::new(5);
        let start = Instant::now();
        let mut edges = 0usize;
        while edges < steps.min(300) {
            match sample_edge(&mut dec, &graph, &SamplerConfig::SEARCH, &mut rng).map_err(err)? {
                Drawn::Edge(t) => {
                    if append_edge(&mut graph, &t[..p]).is_err() {
                        break;
                    }
                    dec.push_edge(&t[..p]).map_err(err)?;
                    edges += 1;
                }
                Drawn::End(_) => break,
            }
        }
        let eps = edges as f64 / start.elapsed().as_secs_f64();
        let wsb = WorkspaceSizes::of(&config, category).bytes();
        println!(
            "| sampled edges (heads + grammar + step) | {name} | {eps:.0} edges/s over {edges}; weights {} KiB, workspace {} KiB, params {} |",
            model.weight_bytes() / 1024,
            wsb / 1024,
            fm.parameter_count()
        );
    }
    Ok(())
}
