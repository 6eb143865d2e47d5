//! Probe: which silhouette fit lowers the Chamfer distance of the fitted
//! retrieval ("retrieval + fit") on pictures outside the bank — the
//! shipped fit against variants of it, each from the neighbour it chooses
//! (the same but where a bridge ranks its candidates by their fits), so
//! that a fit's gain in silhouette IoU that costs 3D shape (a heavy tail of
//! seeds whose CD² doubles while the IoU rises) shows.
//!
//! - plants: the shipped fit; a move kept only for an IoU gain above
//!   10⁻³ / 3·10⁻³ (shipped 10⁻⁴). (Session 20 also tried the trunk
//!   kept in place — subtree moves only for branches off it — on pines:
//!   no gain, docs/results.md; the flag was removed.)
//! - bridges: the shipped fit; without the mirror in depth; gain
//!   thresholds of 10⁻³ to 3·10⁻²; no mirror with 3·10⁻³.
//! - every category: the fit's moves, all kept (`FitConfig::share` 1),
//!   then taken only part of the way here,
//!   each vertex across and up (and its radius) at the unfitted value plus
//!   a share 0.75 / 0.5 / 0.25 of its move (the depths the fit's, with its
//!   mirror):
//!   shrinking an estimate towards the prior guess lowers its squared
//!   error where the moves are partly noise.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin fit_probe -- CATEGORY FIRST_SEED SEEDS`
//! (CD² ×10³ over 4,000 surface samples each side; run from the checkout;
//! seeds outside the bank: validation 9500–9599, or training seeds past
//! the bank's samples).
use anyhow::{Context, Result};
use procgen3d::dataset;
use procgen3d::eval::chamfer;
use procgen3d::reconstruct::{chosen_neighbour, OwnedSearch};
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::ProcGraph;
use procgen3d_lab::{seed_args, shipped_bank, surface, Tally};

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("fit_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let gain = |g: f32| FitConfig { min_gain: g, ..shipped };
    let mut variants: Vec<(&str, FitConfig)> = vec![("unfitted", FitConfig::OFF), ("shipped fit", shipped)];
    if category.is_plant() {
        variants.push(("gain 1e-3", gain(1e-3)));
        variants.push(("gain 3e-3", gain(3e-3)));
    } else {
        let no_mirror = FitConfig {
            moves: shipped.moves & !FitConfig::MIRROR,
            ..shipped
        };
        variants.push(("no mirror", no_mirror));
        variants.push(("gain 1e-3", gain(1e-3)));
        variants.push(("gain 3e-3", gain(3e-3)));
        for (name, m) in [
            ("swap margin 0.01", 0.01),
            ("swap margin 0.02", 0.02),
            ("swap margin 0.05", 0.05),
        ] {
            variants.push((
                name,
                FitConfig {
                    swap_margin: m,
                    ..shipped
                },
            ));
        }
        variants.push(("gain 1e-2", gain(1e-2)));
        variants.push(("gain 3e-2", gain(3e-2)));
        variants.push((
            "no mirror, gain 3e-3",
            FitConfig {
                min_gain: 3e-3,
                ..no_mirror
            },
        ));
    }
    let shares = [0.75f32, 0.5, 0.25];
    let mut tally = Tally::new(variants.len() + 1 + shares.len(), 2);
    let mut search = OwnedSearch::new(2);
    for seed in first..first + seeds {
        let s = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let truth = surface(&s.graph, 4000, seed);
        let cd = |g: &ProcGraph| chamfer::chamfer(&surface(g, 4000, 1), &truth).map_or(f64::NAN, |c| c.0);
        let (_, nearest) = chosen_neighbour(&bank, &input, &FitConfig::OFF)?.context("empty bank")?;
        let mut cds = vec![cd(&nearest)];
        for (_, cfg) in &variants {
            // The neighbour as the variant chooses it (a bridge's candidates
            // are ranked by their quick fits), the shipped one when unfitted.
            let choosing = if cfg.is_off() { &shipped } else { cfg };
            let (_, mut g) = chosen_neighbour(&bank, &input, choosing)?.context("empty bank")?;
            fit(&input, &mut g, cfg, &mut search.view()).map_err(|e| anyhow::anyhow!("fit: {e}"))?;
            cds.push(cd(&g));
        }
        // The fit's whole moves (across and up, and radii) taken part of the
        // way; the depths are the fit's (its mirror and depth share). Since
        // session 25 bridges and pines ship a share (`FitConfig::share`):
        // their "shipped fit" column is that.
        let whole = FitConfig { share: 1.0, ..shipped };
        let (_, start) = chosen_neighbour(&bank, &input, &whole)?.context("empty bank")?;
        let mut fitted = start.clone();
        fit(&input, &mut fitted, &whole, &mut search.view()).map_err(|e| anyhow::anyhow!("fit: {e}"))?;
        for &share in &shares {
            let mut g = fitted.clone();
            for (v, u) in g.nodes_mut().iter_mut().zip(start.nodes()) {
                for k in 0..2 {
                    v.pos[k] = u.pos[k] + share * (v.pos[k] - u.pos[k]);
                }
                v.radius = u.radius + share * (v.radius - u.radius);
            }
            cds.push(cd(&g));
        }
        tally.add(seed, &cds);
    }
    let names: Vec<&str> = std::iter::once("retrieval (nearest mask)")
        .chain(variants.iter().map(|v| v.0))
        .chain(["moves × 0.75", "moves × 0.5", "moves × 0.25"])
        .collect();
    tally.print(&names, "the shipped fit");
    Ok(())
}
