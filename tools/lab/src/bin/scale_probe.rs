//! Probe: whether scaling the whole copied neighbour before the fit —
//! across (with depth, so it keeps its proportions in plan) and up, about
//! where it stands on the ground — lowers the CD² of retrieval + fit. The
//! nearest mask matches the picture's outline at 32², a near sample may
//! still be a size off that the per-branch moves can only patch.
//!
//! Variants from the shipped neighbour: unfitted; the shipped fit; scaled
//! only; scaled then the shipped fit (the scale a coordinate descent over
//! the two factors, ×1.12 / 0.89 then ×1.06 / 0.94 then ×1.03 / 0.97,
//! a factor kept on a silhouette IoU gain above 10⁻⁴); the same with the
//! scale taken half way (a shrunken estimate, as the fit's `share`).
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin scale_probe -- CATEGORY FIRST_SEED SEEDS`
//! (CD² ×10³ over 4,000 surface samples each side; run from the checkout).
use anyhow::{anyhow, Context, Result};
use procgen3d::dataset;
use procgen3d::eval::chamfer;
use procgen3d::reconstruct::{chosen_neighbour, OwnedSearch};
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::mcts::overlap;
use procgen3d_lab::{seed_args, shipped_bank, surface, Tally};

/// The anchor the scale keeps in place: the bottom of the graph, across
/// and in depth at the lowest vertex (plants) or the middle of the span
/// (bridges).
fn anchor(g: &ProcGraph, plant: bool) -> [f32; 3] {
    let nodes = g.nodes();
    let ymin = nodes.iter().map(|n| n.pos[1]).fold(f32::INFINITY, f32::min);
    if plant {
        let r = procgen3d_lab::lowest(g);
        [nodes[r].pos[0], ymin, nodes[r].pos[2]]
    } else {
        let (lo, hi) = nodes.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), n| {
            (a.min(n.pos[0]), b.max(n.pos[0]))
        });
        [(lo + hi) / 2.0, ymin, 0.0]
    }
}

fn scaled(g: &ProcGraph, a: [f32; 3], sx: f32, sy: f32, plant: bool) -> Box<ProcGraph> {
    let mut out = Box::new(g.clone());
    for n in out.nodes_mut() {
        n.pos[0] = a[0] + sx * (n.pos[0] - a[0]);
        n.pos[1] = a[1] + sy * (n.pos[1] - a[1]);
        if plant {
            n.pos[2] = a[2] + sx * (n.pos[2] - a[2]);
        }
    }
    out
}

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("scale_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let plant = category.is_plant();
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let mut tally = Tally::new(5, 1);
    let mut search = OwnedSearch::new(2);
    let (mut sum_sx, mut sum_sy) = (0.0f64, 0.0f64);
    for seed in first..first + seeds {
        let s = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let truth = surface(&s.graph, 4000, seed);
        let cd = |g: &ProcGraph| chamfer::chamfer(&surface(g, 4000, 1), &truth).map_or(f64::NAN, |c| c.0);
        let (_, start) = chosen_neighbour(&bank, &input, &shipped)?.context("empty bank")?;
        let mut iou = |g: &ProcGraph| -> Result<f32> {
            Ok(overlap(&input, g, &mut search.view())
                .map_err(|e| anyhow!("overlap: {e}"))?
                .iou())
        };
        let a = anchor(&start, plant);
        let (mut sx, mut sy) = (1.0f32, 1.0f32);
        let mut best = iou(&start)?;
        for step in [1.12f32, 1.06, 1.03] {
            let mut improved = true;
            let mut passes = 0;
            while improved && passes < 4 {
                improved = false;
                passes += 1;
                for (axis, f) in [(0, step), (0, 1.0 / step), (1, step), (1, 1.0 / step)] {
                    let (tx, ty) = if axis == 0 { (sx * f, sy) } else { (sx, sy * f) };
                    let v = iou(&scaled(&start, a, tx, ty, plant))?;
                    if v > best + 1e-4 {
                        best = v;
                        (sx, sy) = (tx, ty);
                        improved = true;
                    }
                }
            }
        }
        sum_sx += sx as f64;
        sum_sy += sy as f64;
        let fitted = |g: &ProcGraph, search: &mut OwnedSearch| -> Result<Box<ProcGraph>> {
            let mut g = Box::new(g.clone());
            fit(&input, &mut g, &shipped, &mut search.view()).map_err(|e| anyhow!("fit: {e}"))?;
            Ok(g)
        };
        let whole = scaled(&start, a, sx, sy, plant);
        let half = scaled(&start, a, 1.0 + (sx - 1.0) / 2.0, 1.0 + (sy - 1.0) / 2.0, plant);
        let cds = [
            cd(&start),
            cd(&*fitted(&start, &mut search)?),
            cd(&whole),
            cd(&*fitted(&whole, &mut search)?),
            cd(&*fitted(&half, &mut search)?),
        ];
        println!("  scale {sx:.3} × {sy:.3}");
        tally.add(seed, &cds);
    }
    println!(
        "mean scale {:.3} across, {:.3} up",
        sum_sx / seeds as f64,
        sum_sy / seeds as f64
    );
    tally.print(
        &["unfitted", "shipped fit", "scaled", "scaled + fit", "half scale + fit"],
        "the shipped fit",
    );
    Ok(())
}
