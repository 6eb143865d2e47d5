//! `procgen3d eval`: the options into [`super::EvalOptions`], the run, and
//! the table (or one line of JSON).

use anyhow::Result;
use procgen3d_core::graph::Category;

use crate::cli::{BaselineArg, EvalArgs};

/// Runs `procgen3d eval` with its parsed options.
pub fn command(args: EvalArgs, quiet: bool) -> Result<()> {
    let EvalArgs {
        category,
        split,
        limit,
        seeds,
        mcts,
        search,
        baseline,
        model,
        bank,
        bank_side,
        bank_file,
        no_neighbour,
        threads,
        report,
        page,
        json,
        fit,
    } = args;
    use crate::eval::Method;
    if let Some(n) = threads {
        if n == 0 {
            anyhow::bail!("--threads 0: give at least one thread");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| anyhow::anyhow!("--threads {n}: {e}"))?;
    }
    let category = Category::from(category);
    let mut methods = Vec::new();
    if baseline.contains(&BaselineArg::Retrieval) {
        methods.push(Method::Retrieval);
    }
    if baseline.contains(&BaselineArg::Prior) {
        methods.push(Method::Prior);
    }
    methods.push(Method::WithoutMcts);
    if mcts {
        methods.push(Method::WithMcts);
    }
    if fit {
        let fitted: Vec<Method> = methods.iter().filter_map(|m| m.fitted()).collect();
        methods.extend(fitted);
    }
    let split: crate::dataset::Split = split.into();
    let (first, limit) = match seeds {
        Some(text) => seed_range(&text, split)?,
        None => (0, limit),
    };
    let options = crate::eval::EvalOptions {
        category,
        split,
        limit,
        first,
        methods,
        model: crate::reconstruct::find_model(category, model)?,
        report: report.clone(),
        bank,
        bank_side,
        bank_file,
        no_neighbour,
        grid_rows: 8,
        page,
        mcts: search.apply(crate::reconstruct::mcts_config(category)),
    };
    let means = crate::eval::run(&options)?;
    if json {
        println!("{}", crate::eval::summary_json(&options, &means));
    } else if !quiet {
        print!("{}", crate::eval::table(&means));
        println!("report: {}", report.join("report.md").display());
    }
    Ok(())
}

/// `--seeds A..B` as (seeds of `split` skipped, count): A to B−1, which
/// must lie within the split.
fn seed_range(text: &str, split: crate::dataset::Split) -> Result<(u64, usize)> {
    let all = split.seeds();
    let parsed = text
        .split_once("..")
        .and_then(|(a, b)| Some((a.trim().parse::<u64>().ok()?, b.trim().parse::<u64>().ok()?)));
    let Some((a, b)) = parsed else {
        anyhow::bail!("--seeds {text}: expected A..B, two seeds (B not included)");
    };
    if a >= b || a < all.start || b > all.end {
        anyhow::bail!(
            "--seeds {text}: the {:?} split has seeds {}..{}; give A < B within it",
            split,
            all.start,
            all.end
        );
    }
    Ok((a - all.start, (b - a) as usize))
}
