//! Probe: a whole reconstruction on one thread against two, as
//! `reconstruct --mcts --threads N` does it after loading — the neighbour
//! chosen (the prior's family, the candidates' fits), the search, the fit
//! after it — on test pictures, the two alternating which goes first:
//! seconds per picture each way, for the neighbour and for the search and
//! fit, and whether every graph and figure is the same.
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin whole_probe -- CATEGORY FIRST_SEED SEEDS`
use std::time::Instant;

use anyhow::{anyhow, Result};
use procgen3d::dataset;
use procgen3d::reconstruct::drawer::with_helper;
use procgen3d::reconstruct::{mcts_config, neighbour_on, run_model_on, OwnedSearch};
use procgen3d_core::fit::FitConfig;
use procgen3d_core::model::Model;
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::{refine_helped, Method};
use procgen3d_lab::{seed_args, shipped_bank, shipped_model};

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("whole_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bank_bytes = shipped_bank(category)?;
    let bank = bank_bytes.parse(category)?;
    let model_bytes = shipped_model(category)?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let method = Method::Mcts(mcts_config(category));
    let fit = FitConfig::for_category(category);
    // Seconds summed: [threads 1, 2] × [neighbour, search, fit].
    let mut secs = [[0.0f64; 3]; 2];
    let mut same = 0;
    for seed in first..first + seeds {
        let sample = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = sample.image.model_input().into_iter().flatten().collect();
        let run = |threads: usize| -> Result<_> {
            let t = Instant::now();
            let neighbour = neighbour_on(&model, Some(&bank), &input, &method, Some(&fit), threads)?;
            let chosen = t.elapsed().as_secs_f64();
            let (mut g, mut o) = run_model_on(
                &model,
                &input,
                &neighbour,
                category,
                &method,
                0,
                Kernel::detect(),
                None,
                threads,
                &mut |_| {},
            )?;
            let searched = t.elapsed().as_secs_f64();
            // The fit as `run_model_on` does it after the search.
            let (graph, outcome) = (&mut *g, &mut o);
            let mut owned = OwnedSearch::new(2);
            let buffers = &mut owned.view();
            with_helper(&input, threads >= 2, |helper| {
                Ok(refine_helped(&input, graph, &method, &fit, buffers, outcome, helper)?)
            })?;
            let whole = t.elapsed().as_secs_f64();
            Ok((
                [chosen, searched - chosen, whole - searched],
                neighbour,
                g,
                o.search,
                o.fit,
                o.iou,
            ))
        };
        // Alternating which goes first, so neither gains a warm cache.
        let (a, b) = if seed % 2 == 0 {
            let a = run(1)?;
            (a, run(2)?)
        } else {
            let b = run(2)?;
            (run(1)?, b)
        };
        let equal = a.1 == b.1 && a.2 == b.2 && a.3 == b.3 && a.4 == b.4 && a.5 == b.5;
        same += usize::from(equal);
        for (sum, run) in secs.iter_mut().zip([a.0, b.0]) {
            for (s, t) in sum.iter_mut().zip(run) {
                *s += t;
            }
        }
        let (t1, t2) = (a.0.iter().sum::<f64>(), b.0.iter().sum::<f64>());
        println!(
            "{seed}: one {t1:.3} s {:.3?}, two {t2:.3} s {:.3?}: {:.2}x, {}",
            a.0,
            b.0,
            t1 / t2,
            if equal { "same" } else { "DIFFERENT" }
        );
    }
    let n = seeds as f64;
    let per = |s: [f64; 3]| s.map(|v| v / n);
    let total = |s: [f64; 3]| s.iter().sum::<f64>() / n;
    let (one, two) = (per(secs[0]), per(secs[1]));
    println!(
        "{}: one thread {:.3} s a picture (neighbour, search, fit {:.3?}), two {:.3} ({:.3?}): {:.2}x (neighbour {:.2}x, search {:.2}x, fit {:.2}x); {same}/{seeds} the same",
        category.name(),
        total(secs[0]),
        one,
        total(secs[1]),
        two,
        total(secs[0]) / total(secs[1]),
        one[0] / two[0],
        one[1] / two[1],
        one[2] / two[2],
    );
    Ok(())
}
