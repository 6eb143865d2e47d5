//! Probe: where `reconstruct --threads 2` gains on one thread — the search
//! alone (neighbour chosen first, no fit) on test pictures, one thread and
//! two alternating, the time between commits summed apart for the edges
//! that copy the neighbour and for the rest (edits and growth past the
//! neighbour's end), from the search's per-commit watcher.
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin commit_times -- CATEGORY FIRST_SEED SEEDS`
use std::time::Instant;

use anyhow::{anyhow, Result};
use procgen3d::dataset;
use procgen3d::reconstruct::ahead::search_two_threads;
use procgen3d::reconstruct::{mcts_config, neighbour_of, run_model_on};
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::mcts::MctsStats;
use procgen3d_core::model::Model;
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_lab::{seed_args, shipped_bank, shipped_model};

/// Seconds to copying commits and to the others, from a run's watcher.
struct Split {
    last: Instant,
    copies: u32,
    secs: [f64; 2],
}

impl Split {
    fn new() -> Split {
        Split {
            last: Instant::now(),
            copies: 0,
            secs: [0.0; 2],
        }
    }

    fn commit(&mut self, s: &MctsStats) {
        let now = Instant::now();
        let copied = s.copies > self.copies;
        self.copies = s.copies;
        self.secs[usize::from(!copied)] += now.duration_since(self.last).as_secs_f64();
        self.last = now;
    }
}

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("commit_times CATEGORY FIRST_SEED SEEDS", 0)?;
    let bank_bytes = shipped_bank(category)?;
    let bank = bank_bytes.parse(category)?;
    let model_bytes = shipped_model(category)?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let method = Method::Mcts(mcts_config(category));
    let fit = FitConfig::for_category(category);
    let cfg = mcts_config(category);
    let mut all = [[0.0f64; 2]; 2];
    for seed in first..first + seeds {
        let sample = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = sample.image.model_input().into_iter().flatten().collect();
        let neighbour = neighbour_of(&model, Some(&bank), &input, &method, Some(&fit))?;
        let one = || -> Result<[f64; 2]> {
            let mut split = Split::new();
            run_model_on(
                &model,
                &input,
                &neighbour,
                category,
                &method,
                0,
                Kernel::detect(),
                None,
                1,
                &mut |s| split.commit(s),
            )?;
            Ok(split.secs)
        };
        let two = || -> Result<[f64; 2]> {
            let mut split = Split::new();
            let mut g = Box::new(ProcGraph::new(category));
            search_two_threads(&model, &input, &neighbour, &mut g, &cfg, Kernel::detect(), &mut |s| {
                split.commit(s)
            })?;
            Ok(split.secs)
        };
        let (a, b) = if seed % 2 == 0 {
            let a = one()?;
            (a, two()?)
        } else {
            let b = two()?;
            (one()?, b)
        };
        println!(
            "{seed}: copying {:.3} → {:.3} s ({:.2}x), the rest {:.3} → {:.3} s ({:.2}x)",
            a[0],
            b[0],
            a[0] / b[0],
            a[1],
            b[1],
            a[1] / b[1]
        );
        for k in 0..2 {
            all[0][k] += a[k];
            all[1][k] += b[k];
        }
    }
    println!(
        "{}: copying {:.3} → {:.3} s ({:.2}x), the rest {:.3} → {:.3} s ({:.2}x), one thread against two",
        category.name(),
        all[0][0],
        all[1][0],
        all[0][0] / all[1][0],
        all[0][1],
        all[1][1],
        all[0][1] / all[1][1]
    );
    Ok(())
}
