//! `procgen3d reconstruct`: the options into [`super::Options`] and
//! [`super::Outputs`], the reconstruction with the search's progress on
//! standard error, and its summary (human, or one line of JSON).

use anyhow::Result;
use procgen3d_core::graph::Category;
use procgen3d_core::mcts::MctsStats;
use procgen3d_core::sample::Stop;

use crate::cli::ReconstructArgs;

/// Runs `procgen3d reconstruct` with its parsed options.
pub fn command(args: ReconstructArgs, quiet: bool) -> Result<()> {
    let ReconstructArgs {
        image,
        mask,
        category,
        model,
        bank,
        mcts,
        search,
        seed,
        out_mesh,
        out_graph,
        preview,
        json,
        no_fit,
        threads,
    } = args;
    let threads = match threads {
        Some(0) => anyhow::bail!("--threads 0: give at least one thread"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let category = Category::from(category);
    let model = crate::reconstruct::find_model(category, model)?;
    let outputs = crate::reconstruct::Outputs {
        graph: out_graph.as_deref(),
        mesh: out_mesh.as_deref(),
        preview: preview.as_deref(),
    };
    let options = crate::reconstruct::Options {
        mcts: mcts.then(|| search.apply(crate::reconstruct::mcts_config(category))),
        seed,
        fit: (!no_fit).then(|| procgen3d_core::fit::FitConfig::for_category(category)),
        threads,
    };
    let start = std::time::Instant::now();
    let spinner = crate::progress::spinner(if mcts { "searching" } else { "decoding" });
    let mut watch = |s: &MctsStats| {
        spinner.set_message(format!(
            "searching: {} edges committed, {} simulations",
            s.commits, s.simulations
        ));
    };
    let result = crate::reconstruct::reconstruct(
        &image,
        mask.as_deref(),
        category,
        &model,
        bank.as_deref(),
        &options,
        &outputs,
        &mut watch,
    );
    spinner.finish_and_clear();
    let (g, outcome) = result?;
    let seconds = start.elapsed().as_secs_f64();
    if json {
        let summary = crate::reconstruct::summary_json(&image, category, &model, &g, &outcome, seconds, &outputs);
        println!("{summary}");
        return Ok(());
    }
    if quiet {
        return Ok(());
    }
    println!(
        "{}: {} vertices, {} edges, silhouette IoU {:.3}, {:.2} s",
        image.display(),
        g.nodes().len(),
        g.edges().len(),
        outcome.iou,
        seconds
    );
    match outcome.stop {
        Some(Stop::Full) => {
            println!("the prior filled the model's edge limit or the graph's capacity without <EOS>")
        }
        Some(Stop::Stuck) => println!("the prior stopped where the grammar left no edge, without <EOS>"),
        Some(Stop::Eos) | None => {}
    }
    if let Some(s) = outcome.search {
        println!(
            "search: {} commits ({} direct, {} early, {} of the neighbour's edges), {} simulations, {} edge pushes, {} kept positions restored",
            s.commits, s.direct, s.early, s.copies, s.simulations, s.pushes, s.restores
        );
    }
    Ok(())
}
