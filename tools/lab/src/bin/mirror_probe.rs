//! Probe: how much IoU a bridge's mirror in depth must gain before it is
//! kept. The shipped fit mirrors the chosen neighbour whenever the mirrored
//! silhouette's IoU is above the unmirrored one's by the fit's gain
//! threshold (10⁻⁴); a mirror moves every member through the picture plane,
//! so a wrong one costs far more 3D distance than the IoU it bought. Each
//! picture's chosen neighbour is fitted both ways (without the mirror move);
//! each margin keeps the mirrored fit when its unfitted IoU is at least that
//! much higher.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin mirror_probe -- CATEGORY FIRST_SEED SEEDS`
//! (CD² ×10³ over 4,000 surface samples each side; seeds outside the bank).
use anyhow::{anyhow, Context, Result};
use procgen3d::reconstruct::{chosen_neighbour, OwnedSearch};
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::ProcGraph;
use procgen3d_lab::{seed_args, shipped_bank, Picture, Tally};

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("mirror_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let plain = FitConfig {
        moves: shipped.moves & !FitConfig::MIRROR,
        ..shipped
    };
    let margins = [1e-4f32, 2e-3, 5e-3, 1e-2, 2e-2, 1.0];
    let mut tally = Tally::new(margins.len() + 4, 1);
    let mut search = OwnedSearch::new(2);
    for seed in first..first + seeds {
        let pic = Picture::of(category, seed)?;
        let input = pic.input.clone();
        let cd = |g: &ProcGraph| pic.cd(g);
        let (_, nearest) = chosen_neighbour(&bank, &input, &FitConfig::OFF)?.context("empty bank")?;
        let (_, chosen) = chosen_neighbour(&bank, &input, &shipped)?.context("empty bank")?;
        let iou = |g: &ProcGraph, search: &mut OwnedSearch| -> Result<f32> {
            let mut g = g.clone();
            Ok(fit(&input, &mut g, &FitConfig::OFF, &mut search.view())
                .map_err(|e| anyhow!("{e}"))?
                .iou_before)
        };
        let mut mirrored = chosen.clone();
        for n in mirrored.nodes_mut() {
            n.pos[2] = -n.pos[2];
        }
        let (a, b) = (iou(&chosen, &mut search)?, iou(&mirrored, &mut search)?);
        let fitted = |g: &ProcGraph, search: &mut OwnedSearch| -> Result<f64> {
            let mut g = g.clone();
            fit(&input, &mut g, &plain, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
            Ok(cd(&g))
        };
        let (keep, flip) = (fitted(&chosen, &mut search)?, fitted(&mirrored, &mut search)?);
        let mut shipped_graph = chosen.clone();
        fit(&input, &mut shipped_graph, &shipped, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
        let mut cds = vec![cd(&nearest), cd(&shipped_graph), keep, flip, keep.min(flip)];
        cds.extend(margins.iter().map(|&m| if b > a + m { flip } else { keep }));
        println!(
            "{seed}: IoU {a:.4} / mirrored {b:.4}; fitted {:.3} / mirrored {:.3}; shipped {:.3}",
            keep * 1e3,
            flip * 1e3,
            cds[1] * 1e3
        );
        tally.add(seed, &cds);
    }
    let names: Vec<String> = [
        "retrieval (nearest mask)",
        "shipped fit",
        "never mirrored",
        "always mirrored",
        "oracle",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(margins.iter().map(|m| format!("mirror margin {m}")))
    .collect();
    let names: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    tally.print(&names, "the shipped fit");
    Ok(())
}
