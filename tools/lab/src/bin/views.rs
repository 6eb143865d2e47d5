//! Diagnostic: three orthographic views (front x–y, side z–y, top x–z) of
//! the surface samples of a picture's truth, its nearest-mask retrieval,
//! the shipped neighbour and that neighbour fitted, side by side in one
//! PNG, with each one's CD² — to see where a reconstruction's Chamfer
//! distance comes from (depth, spread, height).
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin views -- CATEGORY SEED OUT.png`
use anyhow::{bail, Context, Result};
use glam::Vec3;
use procgen3d::dataset;
use procgen3d::eval::chamfer;
use procgen3d::imageio::write_rgb;
use procgen3d::reconstruct::{chosen_neighbour, OwnedSearch};
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::Category;
use procgen3d_lab::{shipped_bank, surface};

const CELL: usize = 160;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        bail!("usage: views CATEGORY SEED OUT.png");
    }
    let category = Category::from_name(&args[1]).context("unknown category")?;
    let seed: u64 = args[2].parse().context("SEED")?;
    let bank = shipped_bank(category)?;
    let bank = bank.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let s = dataset::sample(category, seed, 128)?;
    let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
    let (_, nearest) = chosen_neighbour(&bank, &input, &FitConfig::OFF)?.context("empty bank")?;
    let (_, chosen) = chosen_neighbour(&bank, &input, &shipped)?.context("empty bank")?;
    let mut fitted = chosen.clone();
    let mut search = OwnedSearch::new(2);
    fit(&input, &mut fitted, &shipped, &mut search.view()).map_err(|e| anyhow::anyhow!("fit: {e}"))?;
    let truth = surface(&s.graph, 4000, seed);
    let clouds = [
        truth.clone(),
        surface(&nearest, 4000, 1),
        surface(&chosen, 4000, 1),
        surface(&fitted, 4000, 1),
    ];
    let (w, h) = (3 * CELL, clouds.len() * CELL);
    let mut px = vec![[255u8; 3]; w * h];
    for (row, cloud) in clouds.iter().enumerate() {
        let cd = chamfer::chamfer(cloud, &truth).map_or(f64::NAN, |c| c.0);
        println!("row {row}: CD² ×10³ {:.3}", cd * 1e3);
        for (col, (a, b)) in [(0usize, 1usize), (2, 1), (0, 2)].into_iter().enumerate() {
            let plot = |p: Vec3, colour: [u8; 3], px: &mut Vec<[u8; 3]>| {
                let (u, v) = (p[a], p[b]);
                let x = (u * (CELL - 8) as f32) as usize + 4;
                let y = ((1.0 - v) * (CELL - 8) as f32) as usize + 4;
                if x < CELL && y < CELL {
                    px[(row * CELL + y) * w + col * CELL + x] = colour;
                }
            };
            for &p in &truth {
                plot(p, [200, 200, 200], &mut px);
            }
            for &p in cloud {
                plot(p, if row == 0 { [0, 0, 0] } else { [200, 30, 30] }, &mut px);
            }
        }
    }
    write_rgb(std::path::Path::new(&args[3]), w as u32, h as u32, &px)
}
