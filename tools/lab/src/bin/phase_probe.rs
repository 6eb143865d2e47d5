//! Probe: where a copying search spends its time — the decisions while
//! the neighbour still has edges to offer (copy and edit) against those
//! past its end (the plain search, rolling the prior out) — on test
//! pictures, one thread, the shipped setting, the neighbour chosen first
//! as shipped, no fit. Per picture and in all: seconds and edges in each
//! phase, and the simulations and decoder pushes of each.
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin phase_probe -- CATEGORY FIRST_SEED SEEDS`
use std::time::Instant;

use anyhow::{anyhow, Result};
use procgen3d::dataset;
use procgen3d::nn::OwnedWorkspace;
use procgen3d::reconstruct::{mcts_config, neighbour_of, OwnedSearch};
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::mcts::{Decided, MctsStats, Searcher};
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_lab::{seed_args, shipped_bank, shipped_model};

/// One phase's totals.
#[derive(Default, Clone, Copy)]
struct Phase {
    seconds: f64,
    edges: u32,
    simulations: u64,
    pushes: u64,
}

impl Phase {
    fn add(&mut self, seconds: f64, work: &MctsStats) {
        self.seconds += seconds;
        self.edges += 1;
        self.simulations += u64::from(work.simulations);
        self.pushes += u64::from(work.pushes);
    }
}

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("phase_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bank_bytes = shipped_bank(category)?;
    let bank = bank_bytes.parse(category)?;
    let model_bytes = shipped_model(category)?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let cfg = mcts_config(category).with_seed(0);
    let method = Method::Mcts(cfg);
    let fit = FitConfig::for_category(category);
    let p = category.schema().tokens_per_edge();
    let mut all = [Phase::default(); 2];
    for seed in first..first + seeds {
        let sample = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = sample.image.model_input().into_iter().flatten().collect();
        let neighbour = neighbour_of(&model, Some(&bank), &input, &method, Some(&fit))?;
        let offered = neighbour.len() / (p + 1);
        let mut ws = OwnedWorkspace::new(model.config(), category);
        let mut decoder = Decoder::new(&model, ws.view(), Kernel::detect())?;
        let mut buffers = OwnedSearch::for_method(&method, model.config());
        let mut view = buffers.view();
        let mut graph = Box::new(ProcGraph::new(category));
        let mut s = Searcher::start(&mut decoder, &input, &neighbour, &mut *graph, &cfg, &mut view)?;
        let mut phases = [Phase::default(); 2];
        // Copying while the committed prefix has passed fewer neighbour
        // edges than the neighbour has.
        let mut cursor = 0usize;
        loop {
            let (t, before) = (Instant::now(), s.stats());
            let decided = s.decide(&mut decoder, &mut *graph, &mut || false)?;
            let committed = match decided {
                Decided::Edge(choice) => s.commit(&choice, &mut decoder, &mut *graph)?.then_some(choice),
                _ => None,
            };
            let phase = usize::from(cursor >= offered);
            phases[phase].add(t.elapsed().as_secs_f64(), &s.stats().since(&before));
            match committed {
                Some(choice) => cursor = choice.cursor as usize,
                None => break,
            }
        }
        let line = |ph: &Phase| {
            format!(
                "{:.3} s, {} edges, {} simulations, {} pushes",
                ph.seconds, ph.edges, ph.simulations, ph.pushes
            )
        };
        println!(
            "{seed}: copying {}; past the neighbour's end {}",
            line(&phases[0]),
            line(&phases[1])
        );
        for (a, b) in all.iter_mut().zip(&phases) {
            a.seconds += b.seconds;
            a.edges += b.edges;
            a.simulations += b.simulations;
            a.pushes += b.pushes;
        }
    }
    let share = all[1].seconds / (all[0].seconds + all[1].seconds).max(1e-9);
    println!(
        "{}: copying {:.3} s a picture ({} edges), past the neighbour's end {:.3} s ({} edges): {:.0}% of the search's time past the end",
        category.name(),
        all[0].seconds / seeds as f64,
        all[0].edges,
        all[1].seconds / seeds as f64,
        all[1].edges,
        share * 100.0
    );
    Ok(())
}
