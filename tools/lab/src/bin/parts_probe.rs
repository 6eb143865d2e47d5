//! Probe: a search whose decisions are dealt into parts (`PARTS` a
//! number), or that gathers `K` simulations a round (`PARTS` written
//! `bK`), against the shipped one, on test pictures, the search alone timed
//! (the neighbour chosen first, as shipped; no fit): seconds per picture
//! for the shipped setting on one thread and on two (running ahead), and
//! for the other on one thread and on two (the parts, or each round's
//! first leaf, on the second core), in turns; whether its graph is the
//! same on one and two threads; edges and simulations of each setting.
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin parts_probe -- CATEGORY FIRST_SEED SEEDS PARTS|bK`
use std::time::Instant;

use anyhow::{anyhow, Context, Result};
use procgen3d::dataset;
use procgen3d::reconstruct::{mcts_config, neighbour_of, run_model_on};
use procgen3d_core::fit::FitConfig;
use procgen3d_core::mcts::MctsConfig;
use procgen3d_core::model::Model;
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_lab::{seed_args, shipped_bank, shipped_model};

fn main() -> Result<()> {
    let (category, first, seeds, args) = seed_args("parts_probe CATEGORY FIRST_SEED SEEDS PARTS|bK", 1)?;
    let (parts, batch): (u8, u8) = match args[0].strip_prefix('b') {
        Some(k) => (1, k.parse().context("bK")?),
        None => (args[0].parse().context("PARTS")?, 1),
    };
    let bank_bytes = shipped_bank(category)?;
    let bank = bank_bytes.parse(category)?;
    let model_bytes = shipped_model(category)?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let shipped = mcts_config(category);
    let split = MctsConfig {
        parts,
        batch,
        ..shipped
    };
    let fit = FitConfig::for_category(category);
    // Seconds: shipped one thread, shipped two, parts one, parts two.
    let mut secs = [0.0f64; 4];
    let (mut same, mut edges, mut sims) = (0, [0usize; 2], [0u64; 2]);
    for seed in first..first + seeds {
        let sample = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = sample.image.model_input().into_iter().flatten().collect();
        let neighbour = neighbour_of(&model, Some(&bank), &input, &Method::Mcts(shipped), Some(&fit))?;
        let run = |cfg: MctsConfig, threads: usize| -> Result<_> {
            let t = Instant::now();
            let (g, o) = run_model_on(
                &model,
                &input,
                &neighbour,
                category,
                &Method::Mcts(cfg),
                0,
                Kernel::detect(),
                None,
                threads,
                &mut |_| {},
            )?;
            Ok((t.elapsed().as_secs_f64(), g, o.search.unwrap_or_default()))
        };
        // The order turns with the seed, so that no setting always runs
        // first (or last) on a warm cache.
        let settings = [(shipped, 1), (shipped, 2), (split, 1), (split, 2)];
        let mut got: Vec<Option<(f64, _, _)>> = vec![None, None, None, None];
        for k in 0..4 {
            let i = (k + seed as usize) % 4;
            let (cfg, threads) = settings[i];
            got[i] = Some(run(cfg, threads)?);
        }
        let got: Vec<_> = got.into_iter().map(|g| g.expect("every setting ran")).collect();
        for (s, g) in secs.iter_mut().zip(&got) {
            *s += g.0;
        }
        let equal = got[2].1 == got[3].1 && got[2].2.simulations == got[3].2.simulations;
        same += usize::from(equal);
        edges[0] += got[0].1.edges().len();
        edges[1] += got[2].1.edges().len();
        sims[0] += u64::from(got[0].2.simulations);
        sims[1] += u64::from(got[2].2.simulations);
        println!(
            "{seed}: shipped {:.3} / {:.3} s ({} edges, {} simulations), {} {:.3} / {:.3} s ({} edges, {} simulations), one / two threads; {}",
            got[0].0,
            got[1].0,
            got[0].1.edges().len(),
            got[0].2.simulations,
            args[0],
            got[2].0,
            got[3].0,
            got[2].1.edges().len(),
            got[2].2.simulations,
            if equal { "same" } else { "DIFFERENT" }
        );
    }
    let n = seeds as f64;
    println!(
        "{}: s a picture, shipped one thread {:.3}, two {:.3} ({:.2}x); {} one {:.3}, two {:.3} ({:.2}x; {:.2}x the shipped one thread); edges {:.1} / {:.1}, simulations {:.0} / {:.0}; {same}/{seeds} the same on one and two threads",
        category.name(),
        secs[0] / n,
        secs[1] / n,
        secs[0] / secs[1],
        args[0],
        secs[2] / n,
        secs[3] / n,
        secs[2] / secs[3],
        secs[0] / secs[3],
        edges[0] as f64 / n,
        edges[1] as f64 / n,
        sims[0] as f64 / n,
        sims[1] as f64 / n,
    );
    Ok(())
}
