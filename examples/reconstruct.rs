//! A reconstruction in a page of Rust, through the library rather than the
//! CLI: load a picture and the shipped model, retrieve the bank's nearest
//! sample, decode with MCTS over the core's buffers, fit the graph to the
//! mask, decode it into a mesh and export it.
//!
//! ```sh
//! cargo run --release -p procgen3d --example reconstruct -- examples/images/cactus.png cactus.glb
//! ```

use std::path::PathBuf;

use anyhow::{anyhow, Context, Result};
use procgen3d::bank::BankBytes;
use procgen3d::mesh::{decode, export::write_mesh, DecodeOptions};
use procgen3d::nn::OwnedWorkspace;
use procgen3d::reconstruct::{default_bank, find_model, mcts_config, neighbour_of, prepare, OwnedSearch};
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::{reconstruct, refine, Method};

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let picture = PathBuf::from(args.next().unwrap_or_else(|| "examples/images/cactus.png".into()));
    let out = PathBuf::from(args.next().unwrap_or_else(|| "cactus.glb".into()));
    let category = Category::Cactus;

    // The picture, framed to the model's 128×128 input; its alpha is the mask.
    let input = prepare(&picture, None)?;

    // The shipped model (found as the CLI finds it) and its retrieval bank.
    let model_path = find_model(category, None)?;
    let bytes = std::fs::read(&model_path).with_context(|| format!("{}", model_path.display()))?;
    let model = Model::load(&bytes, Some(category)).map_err(|e| anyhow!("{}: {e}", model_path.display()))?;
    let bank_bytes = BankBytes::read(&default_bank(&model_path, category))?;
    let bank = bank_bytes.parse(category)?;

    // The search the CLI's `--mcts` runs, copying and editing the bank
    // sample the silhouette fit chooses among the nearest masks.
    let method = Method::Mcts(mcts_config(category));
    let fit = FitConfig::for_category(category);
    let neighbour = neighbour_of(&model, Some(&bank), &input.rgba, &method, Some(&fit))?;

    // The core allocates nothing: the decoder's workspace and the search's
    // arena and masks are buffers we own and lend it.
    let mut workspace = OwnedWorkspace::new(model.config(), category);
    let mut decoder = Decoder::new(&model, workspace.view(), Kernel::detect())?;
    let mut search = OwnedSearch::for_method(&method, model.config());
    let mut graph = Box::new(ProcGraph::new(category));
    let seed = 0;
    let mut outcome = reconstruct(
        &mut decoder,
        &input.rgba,
        &neighbour,
        &mut graph,
        &method,
        seed,
        &mut search.view(),
    )?;
    // Then the silhouette fit the CLI runs: branches and tips nudged in the
    // picture's plane to match the mask, structure and depth kept.
    refine(&input.rgba, &mut graph, &method, &fit, &mut search.view(), &mut outcome)?;

    // The graph decoded into a mesh, written as GLB (or OBJ / PLY, by the
    // extension).
    let mesh = decode(&graph, &DecodeOptions::auto());
    write_mesh(&out, &mesh)?;
    println!(
        "{}: {} edges, {} vertices, silhouette IoU {:.3} with the mask -> {}",
        picture.display(),
        outcome.edges,
        graph.nodes().len(),
        outcome.iou,
        out.display()
    );
    Ok(())
}
