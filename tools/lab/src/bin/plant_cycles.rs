//! How often plant streams close a cycle (an edge whose second endpoint is
//! a vertex already drawn): the true streams of the generators, where only
//! quantisation merging two vertices into one key does it, and the greedy
//! int8 decodes of a model on the same seeds' pictures, where the grammar's
//! plant rule (`core::tokens::builder`) now forbids it. A connected graph
//! has edges + 1 − vertices independent cycles.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin plant_cycles -- models/pine 20 [train]`
//! (`train`: true streams only, of the first training seeds).

use std::path::Path;

use procgen3d::nn::OwnedWorkspace;
use procgen3d::train::data::sequence;
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::decode_graph;
use procgen3d_core::sample::SamplerConfig;
use procgen3d_core::tokens::builder::append_edge;

/// Independent cycles of a connected graph.
fn cycles(g: &ProcGraph) -> usize {
    (g.edges().len() + 1).saturating_sub(g.nodes().len())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = Path::new(args.first().map_or("models/pine", String::as_str));
    let n: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let train_only = args.get(2).is_some_and(|a| a == "train");
    let bytes = std::fs::read(dir.join("model.pg3d"))?;
    let model = Model::load(&bytes, None).map_err(|e| anyhow::anyhow!("{e}"))?;
    let category = model.category();
    let mut ws = OwnedWorkspace::new(model.config(), category);
    let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut g = Box::new(ProcGraph::new(category));
    let (mut true_edges, mut true_cycles, mut greedy_edges, mut greedy_cycles) = (0, 0, 0, 0);
    let seeds = if train_only { 0..n } else { 9500..9500 + n };
    for seed in seeds {
        let seq = sequence(category, seed, 0)?;
        g.reset(category);
        for e in &seq.edges {
            append_edge(&mut *g, e).map_err(|e| anyhow::anyhow!("seed {seed}: {e}"))?;
        }
        true_edges += g.edges().len();
        true_cycles += cycles(&g);
        if train_only {
            continue;
        }
        decode_graph(&mut dec, &seq.image, &[], &mut *g, &SamplerConfig::GREEDY, seed)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        greedy_edges += g.edges().len();
        greedy_cycles += cycles(&g);
    }
    println!(
        "{} true streams: {true_cycles} cycles in {true_edges} edges",
        category.name()
    );
    if !train_only {
        println!("greedy decodes: {greedy_cycles} cycles in {greedy_edges} edges");
    }
    Ok(())
}
