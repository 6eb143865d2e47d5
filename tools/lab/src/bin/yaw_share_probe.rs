//! Probe: a bridge's yaw, shrunk towards the poses a picture cannot
//! confuse. A bridge seen at yaw θ and its mirror in depth at −θ cast
//! nearly the same silhouette (they differ by perspective and the camera's
//! elevation), so a copied bridge's yaw is the truth's only up to that
//! sign; the two meet at broadside (0°) and end-on (90°). Under a squared
//! distance the best guess between ±θ lies between them, so this turns the
//! fitted retrieval's deck (its principal direction in plan) a share of the
//! way towards the nearer of the two poses, about its centre — with the
//! plan rescaled along the deck to keep its projected width, or not — and
//! scores each share against the truth.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin yaw_share_probe -- bridge FIRST_SEED SEEDS`
//! (CD² ×10³ over 4,000 surface samples each side; run from the checkout).
use anyhow::{Context, Result};
use procgen3d::dataset;
use procgen3d::eval::chamfer;
use procgen3d::reconstruct::nearest_fitted;
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::ProcGraph;
use procgen3d_lab::{seed_args, shipped_bank, surface, Tally};

/// The deck's direction in plan (radians, in (−90°, 90°]) and the plan's
/// centre: the principal axis of the vertices' (x, z).
fn deck(g: &ProcGraph) -> (f32, [f32; 2]) {
    let n = g.nodes().len().max(1) as f32;
    let (mut cx, mut cz) = (0.0, 0.0);
    for v in g.nodes() {
        cx += v.pos[0] / n;
        cz += v.pos[2] / n;
    }
    let (mut sxx, mut szz, mut sxz) = (0.0f32, 0.0f32, 0.0f32);
    for v in g.nodes() {
        let (x, z) = (v.pos[0] - cx, v.pos[2] - cz);
        sxx += x * x;
        szz += z * z;
        sxz += x * z;
    }
    (0.5 * (2.0 * sxz).atan2(sxx - szz), [cx, cz])
}

/// `g` turned about its plan centre so that its deck's yaw θ becomes the
/// nearer unconfusable pose plus `share` of the rest; `keep_width`: the
/// plan also scaled along the new deck so that its width across the
/// picture stays.
fn shrunk(g: &ProcGraph, share: f32, keep_width: bool) -> Box<ProcGraph> {
    let (theta, c) = deck(g);
    let half = core::f32::consts::FRAC_PI_2;
    // Yaw measured from +x towards +z; broadside is 0, end-on ±90°.
    let pose = if theta.abs() <= half / 2.0 {
        0.0
    } else {
        half * theta.signum()
    };
    let target = pose + share * (theta - pose);
    let turn = target - theta;
    let (s, co) = turn.sin_cos();
    // Width across the picture of a deck of length L at yaw a: L |cos a|.
    let stretch = if keep_width {
        (theta.cos().abs() / target.cos().abs().max(0.05)).min(3.0)
    } else {
        1.0
    };
    let (ds, dc) = target.sin_cos();
    let mut h = Box::new(g.clone());
    for v in h.nodes_mut() {
        let (x, z) = (v.pos[0] - c[0], v.pos[2] - c[1]);
        let (mut x, mut z) = (co * x - s * z, s * x + co * z);
        if keep_width {
            // Along the deck (dc, ds): scale that component.
            let along = x * dc + z * ds;
            x += (stretch - 1.0) * along * dc;
            z += (stretch - 1.0) * along * ds;
        }
        v.pos[0] = (x + c[0]).clamp(-1.0, 1.0);
        v.pos[2] = (z + c[1]).clamp(-1.0, 1.0);
    }
    h
}

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("yaw_share_probe bridge FIRST_SEED SEEDS", 0)?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let shares = [0.75f32, 0.5, 0.25, 0.0];
    let mut tally = Tally::new(1 + 2 * shares.len(), 0);
    let mut names = vec!["retrieval + fit".to_string()];
    for keep in [false, true] {
        for s in shares {
            names.push(format!("yaw × {s}{}", if keep { ", width kept" } else { "" }));
        }
    }
    for seed in first..first + seeds {
        let s = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let truth = surface(&s.graph, 4000, seed);
        let cd = |g: &ProcGraph| chamfer::chamfer(&surface(g, 4000, 1), &truth).map_or(f64::NAN, |c| c.0);
        let (_, g) = nearest_fitted(&bank, &input, &shipped)?.context("empty bank")?;
        let (theta, _) = deck(&g);
        let (truth_theta, _) = deck(&s.graph);
        println!(
            "  yaw {:.0}°, truth {:.0}°",
            theta.to_degrees(),
            truth_theta.to_degrees()
        );
        let mut cds = vec![cd(&g)];
        for keep in [false, true] {
            for &sh in &shares {
                cds.push(cd(&shrunk(&g, sh, keep)));
            }
        }
        tally.add(seed, &cds);
    }
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    tally.print(&names, "retrieval + fit");
    Ok(())
}
