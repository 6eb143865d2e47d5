//! Probe: where a bridge's fitted reconstruction loses to the nearest
//! mask — the candidate swap (another of the 4 nearest fits 0.01 better)
//! or the fit of the nearest itself. Per picture: the nearest mask's CD²
//! unfitted and fitted (no ranking), the chosen candidate's unfitted and
//! fitted (shipped), whether it was swapped.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin swap_probe -- CATEGORY FIRST_SEED SEEDS`
use anyhow::{anyhow, Context, Result};
use procgen3d::reconstruct::{chosen_neighbour, OwnedSearch};
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::ProcGraph;
use procgen3d_lab::{seed_args, shipped_bank, Picture, Tally};

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("swap_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let single = FitConfig {
        candidates: 1,
        ..shipped
    };
    let mut tally = Tally::new(4, 3);
    let mut search = OwnedSearch::new(2);
    let mut swaps = 0;
    for seed in first..first + seeds {
        let pic = Picture::of(category, seed)?;
        let input = pic.input.clone();
        let cd = |g: &ProcGraph| pic.cd(g);
        let (m0, nearest) = chosen_neighbour(&bank, &input, &FitConfig::OFF)?.context("empty bank")?;
        let (m1, chosen) = chosen_neighbour(&bank, &input, &shipped)?.context("empty bank")?;
        let mut a = nearest.clone();
        let sa = fit(&input, &mut a, &single, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
        let mut b = chosen.clone();
        let sb = fit(&input, &mut b, &shipped, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
        let swapped = m0.index != m1.index;
        swaps += usize::from(swapped);
        let cds = [cd(&nearest), cd(&a), cd(&chosen), cd(&b)];
        println!(
            "{seed}: nearest {:.3} fitted {:.3} (IoU {:.3} → {:.3}); chosen {:.3} fitted {:.3} (IoU {:.3} → {:.3}){}",
            cds[0] * 1e3,
            cds[1] * 1e3,
            sa.iou_before,
            sa.iou_after,
            cds[2] * 1e3,
            cds[3] * 1e3,
            sb.iou_before,
            sb.iou_after,
            if swapped { " SWAPPED" } else { "" }
        );
        tally.add(seed, &cds);
    }
    println!("swapped {swaps} of {seeds}");
    tally.print(
        &["nearest", "nearest + fit", "chosen", "chosen + fit (shipped)"],
        "the shipped fit",
    );
    Ok(())
}
