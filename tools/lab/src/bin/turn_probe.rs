//! Probe: a plant fit that turns branches rigidly instead of sliding them,
//! and other ways to a tidier fit. The shipped fit translates a branch (a
//! vertex whose parent has another child, with what hangs off it) across
//! and up and stretches a tip's last segment, by 16, 8 and 4 bins for
//! trees: the edge into a moved branch and a moved tip's segment change
//! length and direction freely, and a tree's fitted crown becomes a tangle
//! of long straight spikes (`reports/tree/*/grid.png`, the fitted
//! columns). Here a branch turns about the vertex it grows from, in the
//! picture's plane (as does a tip's segment), so every segment keeps its
//! shape; or the fit moves in steps of 4, 2, 1; or branches only in the
//! shipped steps, then tips in 4, 2, 1.
//!
//! Columns: retrieval (the neighbour as chosen); the shipped fit; turns;
//! steps 4, 2, 1; branches only; branches then tips. Writes `OUT.png`:
//! input, truth and the six, one row per picture (the first eight).
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin turn_probe -- CATEGORY FIRST_SEED SEEDS OUT.png`
//! (CD² ×10³ over 4,000 surface samples each side; seeds outside the bank).
use anyhow::{anyhow, Context, Result};
use procgen3d::imageio::write_rgb;
use procgen3d::mesh::{decode, DecodeOptions};
use procgen3d::reconstruct::{chosen_neighbour, OwnedSearch};
use procgen3d::render::{render, RenderOptions};
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::ProcGraph;
use procgen3d_lab::{rigid_descent, seed_args, shipped_bank, Picture, PlantTree, RigidMove, Tally};

/// Turns in the picture's plane about the pivot by ±`theta`.
fn turns(theta: f32) -> Vec<RigidMove> {
    [theta, -theta]
        .into_iter()
        .map(|t| {
            let (s, c) = t.sin_cos();
            Box::new(move |p: [f32; 3], o: [f32; 3]| {
                let (dx, dy) = (p[0] - o[0], p[1] - o[1]);
                let (x, y) = (o[0] + c * dx - s * dy, o[1] + s * dx + c * dy);
                (x.abs() <= 1.0 && y.abs() <= 1.0).then_some([x, y, p[2]])
            }) as RigidMove
        })
        .collect()
}

/// The turning fit: each branch start turns what hangs off it about its
/// parent, each tip its segment, at θ 0.32, 0.16, 0.08, 6,000 trials.
fn turn(input: &[u8], g: &mut ProcGraph, search: &mut OwnedSearch) -> Result<u32> {
    let movers = PlantTree::of(g).movers(true);
    rigid_descent(input, g, search, &movers, &[0.32, 0.16, 0.08], &turns, 6000)
}

fn main() -> Result<()> {
    let (category, first, seeds, rest) = seed_args("turn_probe CATEGORY FIRST_SEED SEEDS OUT.png", 1)?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let mut tally = Tally::new(6, 1);
    let mut search = OwnedSearch::new(2);
    let side = 128usize;
    let (cols, rows) = (8usize, seeds.min(8) as usize);
    let mut grid = vec![[255u8; 3]; cols * side * rows * side];
    for (row, seed) in (first..first + seeds).enumerate() {
        let pic = Picture::of(category, seed)?;
        let (input, s) = (&pic.input, &pic.sample);
        let (_, chosen) = chosen_neighbour(&bank, input, &shipped)?.context("empty bank")?;
        let mut a = chosen.clone();
        fit(input, &mut a, &shipped, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
        let mut b = chosen.clone();
        let kept = turn(input, &mut b, &mut search)?;
        let fine = FitConfig {
            steps: [4, 2, 1],
            ..shipped
        };
        let mut d = chosen.clone();
        fit(input, &mut d, &fine, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
        // Branches in the shipped coarse steps, then tips in fine ones.
        let mut e = chosen.clone();
        let branches = FitConfig {
            moves: FitConfig::SUBTREE,
            ..shipped
        };
        let tips = FitConfig {
            moves: FitConfig::VERTEX,
            ..fine
        };
        fit(input, &mut e, &branches, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
        let mut f = e.clone();
        fit(input, &mut f, &tips, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
        let graphs = [&*chosen, &*a, &*b, &*d, &*e, &*f];
        let cds: Vec<f64> = graphs.iter().map(|g| pic.cd(g)).collect();
        println!("{seed}: turns kept {kept}");
        tally.add(seed, &cds);
        if row < rows {
            let mut panels = vec![
                s.image.rgb.clone(),
                render(
                    &decode(&s.graph, &DecodeOptions::auto()),
                    &RenderOptions::studio(side as u32),
                )
                .rgb,
            ];
            for g in graphs {
                panels.push(render(&decode(g, &DecodeOptions::auto()), &RenderOptions::studio(side as u32)).rgb);
            }
            for (col, p) in panels.iter().enumerate() {
                for y in 0..side {
                    for x in 0..side {
                        grid[(row * side + y) * cols * side + col * side + x] = p[y * side + x];
                    }
                }
            }
        }
    }
    write_rgb(
        std::path::Path::new(&rest[0]),
        (cols * side) as u32,
        (rows * side) as u32,
        &grid,
    )?;
    tally.print(
        &[
            "retrieval",
            "shipped fit",
            "turns",
            "fit in steps 4, 2, 1",
            "branches only (16, 8, 4)",
            "branches (16, 8, 4), then tips (4, 2, 1)",
        ],
        "the shipped fit",
    );
    Ok(())
}
