//! Probe: how well a runner could guess the edge the leader will commit
//! (`reconstruct --threads 2`, host `reconstruct::ahead`) — the shipped
//! guess ([`Searcher::guess`]: the neighbour's next edge, or past its end
//! the decision's first draw) against the leader's favourite half way
//! through its decision (what it would commit after its first `n`
//! simulations of `n · ratio`, `n` its root's children: the same search
//! with ratio 1, whose simulations are the shipped one's first `n`, each
//! decision drawing from its prefix's own generator). One thread, the
//! shipped setting, the neighbour chosen as shipped; per picture and in
//! all, split at the neighbour's end: decisions, each guess's hits, and
//! the seconds of the decisions.
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin guess_probe -- CATEGORY FIRST_SEED SEEDS`
use std::time::Instant;

use anyhow::{anyhow, Result};
use procgen3d::dataset;
use procgen3d::nn::OwnedWorkspace;
use procgen3d::reconstruct::{mcts_config, neighbour_of, OwnedSearch};
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::mcts::{Choice, Decided, MctsConfig, Searcher};
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_lab::{seed_args, shipped_bank, shipped_model};

/// One phase's counts: decisions, shipped-guess hits, half-way hits, hits
/// of either, and seconds.
#[derive(Default, Clone, Copy, Debug)]
struct Counts {
    decisions: u32,
    guess: u32,
    half: u32,
    either: u32,
    seconds: f64,
}

fn same(a: &Option<Choice>, b: &Option<Choice>) -> bool {
    match (a, b) {
        (Some(x), Some(y)) => x.edge == y.edge && x.cursor == y.cursor,
        (None, None) => true,
        _ => false,
    }
}

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("guess_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bank_bytes = shipped_bank(category)?;
    let bank = bank_bytes.parse(category)?;
    let model_bytes = shipped_model(category)?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let cfg = mcts_config(category).with_seed(0);
    let half_cfg = MctsConfig { ratio: 1, ..cfg };
    let method = Method::Mcts(cfg);
    let fit = FitConfig::for_category(category);
    let p = category.schema().tokens_per_edge();
    let mut all = [Counts::default(); 2];
    for seed in first..first + seeds {
        let sample = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = sample.image.model_input().into_iter().flatten().collect();
        let neighbour = neighbour_of(&model, Some(&bank), &input, &method, Some(&fit))?;
        let offered = neighbour.len() / (p + 1);
        let (mut ws_a, mut ws_b) = (
            OwnedWorkspace::new(model.config(), category),
            OwnedWorkspace::new(model.config(), category),
        );
        let mut da = Decoder::new(&model, ws_a.view(), Kernel::detect())?;
        let mut db = Decoder::new(&model, ws_b.view(), Kernel::detect())?;
        let (mut ba, mut bb) = (
            OwnedSearch::for_method(&method, model.config()),
            OwnedSearch::for_method(&method, model.config()),
        );
        let (mut va, mut vb) = (ba.view(), bb.view());
        let mut ga = Box::new(ProcGraph::new(category));
        let mut gb = Box::new(ProcGraph::new(category));
        let mut a = Searcher::start(&mut da, &input, &neighbour, &mut *ga, &cfg, &mut va)?;
        let mut b = Searcher::start(&mut db, &input, &neighbour, &mut *gb, &half_cfg, &mut vb)?;
        let mut counts = [Counts::default(); 2];
        let mut cursor = 0usize;
        loop {
            let guess = a.guess(&mut da, &*ga)?;
            let half = match b.decide(&mut db, &mut *gb, &mut || false)? {
                Decided::Edge(c) => Some(c),
                _ => None,
            };
            let t = Instant::now();
            let decided = a.decide(&mut da, &mut *ga, &mut || false)?;
            let seconds = t.elapsed().as_secs_f64();
            let committed = match decided {
                Decided::Edge(choice) => a.commit(&choice, &mut da, &mut *ga)?.then_some(choice),
                _ => None,
            };
            let c = &mut counts[usize::from(cursor >= offered)];
            c.decisions += 1;
            c.seconds += seconds;
            let (g, h) = (same(&guess, &committed), same(&half, &committed));
            c.guess += u32::from(g);
            c.half += u32::from(h);
            c.either += u32::from(g || h);
            let Some(choice) = committed else { break };
            if !b.commit(&choice, &mut db, &mut *gb)? {
                return Err(anyhow!("seed {seed}: the half-way searcher refused a committed edge"));
            }
            cursor = choice.cursor as usize;
        }
        println!("{seed}: copying {:?}; past the end {:?}", counts[0], counts[1]);
        for (x, y) in all.iter_mut().zip(&counts) {
            x.decisions += y.decisions;
            x.guess += y.guess;
            x.half += y.half;
            x.either += y.either;
            x.seconds += y.seconds;
        }
    }
    println!("{}: copying {:?}", category.name(), all[0]);
    println!("{}: past the end {:?}", category.name(), all[1]);
    Ok(())
}
