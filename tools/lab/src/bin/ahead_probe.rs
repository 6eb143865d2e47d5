//! Probe: the search on one thread against two (`reconstruct --threads`,
//! host `reconstruct::ahead`), on test pictures, the search alone timed
//! (the neighbour chosen first, as shipped; no fit): seconds per picture
//! each way, measured alternately, whether every graph and the search's
//! figures are the same, and how the two-thread runs went (guesses right,
//! wrong; edges committed with no run beside).
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin ahead_probe -- CATEGORY FIRST_SEED SEEDS`
use std::time::Instant;

use anyhow::{anyhow, Result};
use procgen3d::dataset;
use procgen3d::reconstruct::ahead::{search_two_threads, Runs};
use procgen3d::reconstruct::{mcts_config, neighbour_of, run_model_on};
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::model::Model;
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_lab::{seed_args, shipped_bank, shipped_model};

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("ahead_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bank_bytes = shipped_bank(category)?;
    let bank = bank_bytes.parse(category)?;
    let model_bytes = shipped_model(category)?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let method = Method::Mcts(mcts_config(category));
    let fit = FitConfig::for_category(category);
    let (mut one, mut two, mut same) = (0.0f64, 0.0f64, 0);
    let mut runs = Runs::default();
    let add = |a: &mut Runs, b: &Runs| {
        a.hits += b.hits;
        a.misses += b.misses;
        a.alone += b.alone;
        a.redirects += b.redirects;
    };
    for seed in first..first + seeds {
        let sample = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = sample.image.model_input().into_iter().flatten().collect();
        let neighbour = neighbour_of(&model, Some(&bank), &input, &method, Some(&fit))?;
        let cfg = mcts_config(category);
        let one_thread = || -> Result<_> {
            let t = Instant::now();
            let (g, o) = run_model_on(
                &model,
                &input,
                &neighbour,
                category,
                &method,
                0,
                Kernel::detect(),
                None,
                1,
                &mut |_| {},
            )?;
            Ok((t.elapsed().as_secs_f64(), g, o.search.unwrap_or_default()))
        };
        let two_threads = || -> Result<_> {
            let t = Instant::now();
            let mut g = Box::new(ProcGraph::new(category));
            let (s, r) = search_two_threads(&model, &input, &neighbour, &mut g, &cfg, Kernel::detect(), &mut |_| {})?;
            Ok((t.elapsed().as_secs_f64(), g, s, r))
        };
        // Alternating which goes first, so neither gains a warm cache.
        let ((t1, g1, s1), (t2, g2, s2, r)) = if seed % 2 == 0 {
            let a = one_thread()?;
            (a, two_threads()?)
        } else {
            let b = two_threads()?;
            (one_thread()?, b)
        };
        let equal = g1 == g2 && s1 == s2;
        same += usize::from(equal);
        one += t1;
        two += t2;
        add(&mut runs, &r);
        println!(
            "{seed}: one {t1:.3} s, two {t2:.3} s ({:.2}x), {} commits, {} copies, runs {r:?}, {}",
            t1 / t2,
            s1.commits,
            s1.copies,
            if equal { "same" } else { "DIFFERENT" }
        );
    }
    let n = seeds as f64;
    println!(
        "{}: one thread {:.3} s, two {:.3} s a picture: {:.2}x; {same}/{seeds} the same; runs {runs:?}",
        category.name(),
        one / n,
        two / n,
        one / two
    );
    Ok(())
}
