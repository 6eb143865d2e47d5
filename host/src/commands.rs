//! The work behind the CLI's smaller commands — tokens, dataset, render,
//! mesh, gallery, silhouette, bank, CEM, export and the firmware's output
//! (argument parsing stays in [`crate::cli`]; `reconstruct`, `train` and
//! `eval` have their own modules' `command`, `bench` is [`crate::bench`]).

use std::path::Path;

use anyhow::{anyhow, Context, Result};
use indicatif::ProgressBar;
use procgen3d_core::graph::Category;
use procgen3d_core::rng::Rng;
use procgen3d_core::tokens::{Order, Vocab};

use crate::dataset::{self, Split};
use crate::graph_io::{read_graph, write_graph, GraphFile};
use crate::imageio;
use crate::mesh::{decode, export::write_mesh, DecodeOptions};
use crate::render::{render as render_mesh, RenderOptions};
use crate::token_io;

fn progress(len: u64, what: &str) -> ProgressBar {
    crate::progress::bar(len, what)
}

fn decode_options(leafy: bool) -> DecodeOptions {
    if leafy {
        DecodeOptions { leaves: Some(true) }
    } else {
        DecodeOptions::auto()
    }
}

/// `procgen3d generate`.
pub fn generate(category: Category, count: u64, first: u64, split: Split, size: u32, out: &Path) -> Result<()> {
    let seeds = dataset::seeds(split, first, count)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let bar = progress(count, category.name());
    for seed in seeds {
        let s = dataset::sample(category, seed, size)?;
        dataset::write_sample(out, &s)?;
        bar.inc(1);
    }
    bar.finish();
    Ok(())
}

/// `procgen3d render`.
pub fn render(graph: &Path, out: &Path, mask: Option<&Path>, leafy: bool, size: u32, seed: Option<u64>) -> Result<()> {
    let file = read_graph(graph)?;
    let mesh = decode(&file.graph, &decode_options(leafy));
    let opts = match seed {
        Some(s) => RenderOptions::random(&mut Rng::new(s), size),
        None => RenderOptions::studio(size),
    };
    let r = render_mesh(&mesh, &opts);
    imageio::write_rgb(out, size, size, &r.rgb)?;
    if let Some(m) = mask {
        imageio::write_mask(m, size, &r.mask())?;
    }
    Ok(())
}

/// `procgen3d mesh`.
pub fn mesh(graph: &Path, out: &Path, leafy: bool) -> Result<()> {
    let file = read_graph(graph)?;
    if file.graph.edges().is_empty() {
        anyhow::bail!(
            "{}: the graph has no edge, so there is no asset to build",
            graph.display()
        );
    }
    write_mesh(out, &decode(&file.graph, &decode_options(leafy)))
}

/// Categories in the gallery, one row each.
pub const GALLERY: [Category; 5] = [
    Category::Cactus,
    Category::Tree,
    Category::LeafyTree,
    Category::Pine,
    Category::Bridge,
];

/// `procgen3d gallery`: one row per category; each sample as its input
/// image, its mask and its asset from a second view (yaw +90°, studio light).
pub fn gallery(out: &Path, per_category: u64) -> Result<()> {
    let tile = 128u32;
    let width = tile * 3 * per_category as u32;
    let height = tile * GALLERY.len() as u32;
    let mut canvas = vec![[255u8; 3]; (width * height) as usize];
    let bar = progress(per_category * GALLERY.len() as u64, "gallery");
    for (row, &category) in GALLERY.iter().enumerate() {
        for i in 0..per_category {
            let seed = Split::Test.seeds().start + i;
            let s = dataset::sample(category, seed, tile)?;
            let mut mesh = decode(&s.graph, &DecodeOptions::auto());
            mesh.rotate_y(std::f32::consts::FRAC_PI_2);
            let side = render_mesh(&mesh, &RenderOptions::studio(tile));
            let mask: Vec<[u8; 3]> = s
                .image
                .mask()
                .iter()
                .map(|&m| if m { [255; 3] } else { [0; 3] })
                .collect();
            for (k, img) in [&s.image.rgb, &mask, &side.rgb].into_iter().enumerate() {
                let x0 = (i as u32 * 3 + k as u32) * tile;
                let y0 = row as u32 * tile;
                for y in 0..tile {
                    for x in 0..tile {
                        canvas[((y0 + y) * width + x0 + x) as usize] = img[(y * tile + x) as usize];
                    }
                }
            }
            bar.inc(1);
        }
    }
    bar.finish();
    imageio::write_rgb(out, width, height, &canvas)
}

/// `procgen3d cem`.
pub fn cem(topology: &Path, out: &Path, tmax: Option<usize>, eta: Option<f64>) -> Result<()> {
    use crate::cem::json::{output_json, parse_problem};
    let text = std::fs::read_to_string(topology).with_context(|| format!("cannot read {}", topology.display()))?;
    let named = |e: anyhow::Error| anyhow::anyhow!("{}: {e:#}", topology.display());
    let mut problem = parse_problem(&text).map_err(named)?;
    problem.options.tmax = tmax.unwrap_or(problem.options.tmax);
    problem.options.eta = eta.unwrap_or(problem.options.eta);
    let solved = crate::cem::solve(&problem.topology, &problem.options).map_err(|e| named(e.into()))?;
    let form = output_json(&problem, &solved);
    if let Some(zero) = form["zero_residual_nodes"].as_array().filter(|z| !z.is_empty()) {
        eprintln!(
            "warning: {}: zero residual at nodes {zero:?}: the form is degenerate there",
            topology.display()
        );
    }
    let mut text = serde_json::to_string_pretty(&form)?;
    text.push('\n');
    crate::fsio::write_atomic(out, text.as_bytes())
}

/// `procgen3d silhouette`.
pub fn silhouette(graph: &Path, out: &Path, size: u32) -> Result<()> {
    if size == 0 || size > procgen3d_core::raster::MAX_SIZE {
        anyhow::bail!("--size {size}: must be 1 to {}", procgen3d_core::raster::MAX_SIZE);
    }
    let file = read_graph(graph)?;
    let mask = crate::silhouette::silhouette(&file.graph, size)?;
    imageio::write_mask(out, size, &mask)
}

/// Prints (or writes to `out`) the token stream of the graph in `graph`, in
/// `order` (default: the category's).
pub fn tokenize(graph: &Path, order: Option<Order>, out: Option<&Path>) -> Result<()> {
    let file = read_graph(graph)?;
    let order = order.unwrap_or(file.graph.category().default_order());
    let stream = token_io::tokenize(&file.graph, order).map_err(|e| anyhow!("{}: {e}", graph.display()))?;
    let text = token_io::stream_to_text(&Vocab::of(file.graph.schema()), &stream);
    match out {
        Some(path) => crate::fsio::write_atomic(path, text.as_bytes()),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}

/// Turns the token stream in `tokens` (text, as `tokenize` prints it) of
/// `category` back into a graph JSON at `out`.
pub fn detokenize(tokens: &Path, category: Category, out: &Path) -> Result<()> {
    let stream = token_io::read_stream(&Vocab::of_category(category), tokens)?;
    let graph = token_io::detokenize(category, &stream).map_err(|e| anyhow!("{}: {e}", tokens.display()))?;
    write_graph(out, &GraphFile::new(graph)).context("detokenize")
}

/// Builds the retrieval bank of `category`'s first `count` training
/// samples, masks reduced to `side`², and writes it to `out`.
pub fn bank(category: Category, count: usize, side: usize, order: Option<Order>, out: &Path) -> Result<()> {
    let bytes = crate::bank::build_in(category, count, side, order.unwrap_or(category.default_order()))?;
    crate::fsio::write_atomic(out, &bytes)?;
    println!(
        "{}: {count} samples, masks {side}², {} bytes",
        out.display(),
        bytes.len()
    );
    Ok(())
}

/// Exports the float `checkpoint` to the int8 model file `out`, and with
/// `weights_only` also writes the checkpoint there without its optimiser
/// moments.
pub fn export(checkpoint: &Path, out: &Path, weights_only: Option<&Path>) -> Result<()> {
    crate::train::run::export_checkpoint(checkpoint, out)?;
    if let Some(path) = weights_only {
        let (model, opt) = crate::train::checkpoint::load(checkpoint)?;
        crate::train::checkpoint::save_weights(path, &model, &opt)?;
    }
    Ok(())
}

/// Reads the firmware's output saved in `input`, writes its graph (JSON)
/// and framebuffer (PNG) where asked, and prints its figures.
pub fn firmware_out(input: &Path, graph: Option<&Path>, png: Option<&Path>) -> Result<()> {
    let parsed = crate::firmware::convert(input, graph, png)?;
    println!(
        "{}: {} streams, graph of {} edges",
        input.display(),
        parsed.streams.len(),
        parsed.graph.edges().len()
    );
    for (k, v) in &parsed.stats {
        println!("{k}: {v}");
    }
    Ok(())
}
