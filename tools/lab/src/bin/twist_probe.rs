//! Probe: a plant's branches turned about the vertical axis through the
//! vertex they grow from ("twist"), kept where the silhouette IoU rises —
//! the rigid move that sets where a copied branch points in depth from how
//! far it reaches across the picture, where the shipped fit's moves slide
//! a branch across and up and leave its depth as copied.
//!
//! Columns: retrieval (nearest mask); the shipped neighbour fitted as
//! shipped; the twist pass after the shipped fit; the twist pass before
//! it; the twist pass alone. Twists of ±0.4, 0.2, 0.1 rad.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin twist_probe -- CATEGORY FIRST_SEED SEEDS`
//! (CD² ×10³ over 4,000 surface samples each side; seeds outside the bank).
use anyhow::{anyhow, Context, Result};
use procgen3d::reconstruct::{chosen_neighbour, OwnedSearch};
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::ProcGraph;
use procgen3d_lab::{rigid_descent, seed_args, shipped_bank, Picture, PlantTree, RigidMove, Tally};

/// Turns about the vertical through the pivot by ±`theta`.
fn twists(theta: f32) -> Vec<RigidMove> {
    [theta, -theta]
        .into_iter()
        .map(|t| {
            let (s, c) = t.sin_cos();
            Box::new(move |p: [f32; 3], o: [f32; 3]| {
                let (dx, dz) = (p[0] - o[0], p[2] - o[2]);
                let (x, z) = (o[0] + c * dx - s * dz, o[2] + s * dx + c * dz);
                (x.abs() <= 1.0 && z.abs() <= 1.0).then_some([x, p[1], z])
            }) as RigidMove
        })
        .collect()
}

/// The twist pass over the branches of `g`.
fn twist(input: &[u8], g: &mut ProcGraph, search: &mut OwnedSearch) -> Result<u32> {
    let movers = PlantTree::of(g).movers(false);
    rigid_descent(input, g, search, &movers, &[0.4, 0.2, 0.1], &twists, u32::MAX)
}

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("twist_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let mut tally = Tally::new(5, 1);
    let mut search = OwnedSearch::new(2);
    for seed in first..first + seeds {
        let pic = Picture::of(category, seed)?;
        let input = &pic.input;
        let (_, nearest) = chosen_neighbour(&bank, input, &FitConfig::OFF)?.context("empty bank")?;
        let (_, chosen) = chosen_neighbour(&bank, input, &shipped)?.context("empty bank")?;
        let fitted = |g: &mut ProcGraph, search: &mut OwnedSearch| -> Result<()> {
            fit(input, g, &shipped, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
            Ok(())
        };
        let mut a = chosen.clone();
        fitted(&mut a, &mut search)?;
        let mut b = a.clone();
        let kb = twist(input, &mut b, &mut search)?;
        let mut alone = chosen.clone();
        let kc = twist(input, &mut alone, &mut search)?;
        let mut c = alone.clone();
        fitted(&mut c, &mut search)?;
        let cds = [pic.cd(&nearest), pic.cd(&a), pic.cd(&b), pic.cd(&c), pic.cd(&alone)];
        println!("{seed}: twists kept {kb} / {kc}");
        tally.add(seed, &cds);
    }
    tally.print(
        &[
            "retrieval",
            "shipped fit",
            "fit then twist",
            "twist then fit",
            "twist alone",
        ],
        "the shipped fit",
    );
    Ok(())
}
