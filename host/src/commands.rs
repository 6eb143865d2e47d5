//! The work behind the CLI's dataset, render, mesh, gallery and bench
//! commands (argument parsing stays in [`crate::cli`]).

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use procgen3d_core::graph::Category;
use procgen3d_core::rng::Rng;

use crate::dataset::{self, Split};
use crate::graph_io::read_graph;
use crate::mesh::{decode, export::write_mesh, DecodeOptions};
use crate::render::{render as render_mesh, RenderOptions};
use crate::{generators, imageio};

fn progress(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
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

/// `procgen3d bench`: prints throughput figures as a Markdown table.
pub fn bench(samples: u64) -> Result<()> {
    println!("| figure | category | value |");
    println!("|---|---|---|");
    for category in GALLERY {
        let start = Instant::now();
        for seed in 0..samples {
            let s = dataset::sample(category, seed, 128)?;
            std::hint::black_box(&s);
        }
        let secs = start.elapsed().as_secs_f64();
        println!(
            "| generate (graph + decode + render 128², 1 thread) | {} | {:.1} samples/s |",
            category.name(),
            samples as f64 / secs
        );
        let start = Instant::now();
        for seed in 0..samples {
            std::hint::black_box(generators::sample(category, seed)?);
        }
        let secs = start.elapsed().as_secs_f64();
        println!(
            "| graph only (grow + normalise + snap) | {} | {:.1} graphs/s |",
            category.name(),
            samples as f64 / secs
        );
    }
    Ok(())
}

/// `procgen3d cem`.
pub fn cem(topology: &Path, out: &Path) -> Result<()> {
    let text = std::fs::read_to_string(topology).with_context(|| format!("cannot read {}", topology.display()))?;
    let form = crate::cem::json::solve_json(&text).map_err(|e| anyhow::anyhow!("{}: {e:#}", topology.display()))?;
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
