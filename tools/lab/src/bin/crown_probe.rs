//! Probe: whether the pine medoid should keep to candidates whose crown
//! starts where the picture's does. The medoid of the 16 nearest reduced
//! masks chooses the typical pine where the picture's is atypical — a
//! crown starting high on a bare trunk (docs/results.md, session 22) —
//! and the 32² masks that weigh it hardly show where the crown starts.
//! The crown's base is read the same way from the picture's 128² mask and
//! from each candidate's silhouette drawn by the core rasterizer: the
//! lowest row at least a quarter as wide as the widest, as a fraction of
//! the object's height above its bottom (0: the crown reaches the
//! ground). Variants, each unfitted and then with the shipped fit:
//!
//! - `nearest`: the nearest reduced mask (the retrieval baseline);
//! - `shipped medoid`: weights reduced-mask IoU⁸;
//! - `crown within t`: the medoid of the candidates whose crown base is
//!   within t of the picture's (all of them where none is);
//! - `crown weight s`: weights IoU⁸ · exp(−(Δ/s)²).
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin crown_probe -- CATEGORY FIRST_SEED SEEDS`
//! (CD² ×10³ over 4,000 surface samples each side; seeds outside the bank).
use anyhow::{Context, Result};
use procgen3d::dataset;
use procgen3d::eval::chamfer;
use procgen3d::reconstruct::OwnedSearch;
use procgen3d::silhouette::silhouette;
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::retrieval::{reduce_input, words_for, Match};
use procgen3d_lab::{seed_args, shipped_bank, surface, unfitted_then_fitted, unfitted_then_fitted_names, Tally};

const CANDIDATES: usize = 16;
const SIDE: usize = 128;

/// Where the crown starts in a `SIDE`² row-major mask (see the module
/// docs); `None` for an empty mask.
fn crown_base(mask: &[bool]) -> Option<f32> {
    let widths: Vec<usize> = mask
        .chunks(SIDE)
        .map(|row| row.iter().filter(|&&on| on).count())
        .collect();
    let top = widths.iter().position(|&w| w > 0)?;
    let bottom = widths.iter().rposition(|&w| w > 0)?;
    let widest = *widths.iter().max()?;
    let base = (top..=bottom).rev().find(|&y| widths[y] * 4 >= widest)?;
    Some((bottom - base) as f32 / (bottom - top).max(1) as f32)
}

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("crown_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let within = [0.05f32, 0.1, 0.2];
    let weights = [0.05f32, 0.1, 0.2];
    let mut names = vec!["nearest".to_string(), "shipped medoid".to_string()];
    names.extend(within.iter().map(|t| format!("crown within {t}")));
    names.extend(weights.iter().map(|s| format!("crown weight {s}")));
    let mut tally = Tally::new(2 * names.len(), names.len() + 1);
    let mut search = OwnedSearch::new(2);
    for seed in first..first + seeds {
        let s = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let picture: Vec<bool> = input.chunks_exact(4).map(|px| px[3] >= 128).collect();
        let want = crown_base(&picture).context("an empty mask")?;
        let truth = surface(&s.graph, 4000, seed);
        let cd = |g: &ProcGraph| chamfer::chamfer(&surface(g, 4000, 1), &truth).map_or(f64::NAN, |c| c.0);
        let mut query = vec![0u64; words_for(bank.side())];
        reduce_input(&input, bank.side(), &mut query).context("the input does not reduce")?;
        let mut near = [Match { index: 0, iou: 0.0 }; CANDIDATES];
        let found = bank.nearest_k(&query, None, &mut near);
        let near = &near[..found];
        let mut gaps = Vec::with_capacity(found);
        for m in near {
            let mut g = ProcGraph::new(category);
            bank.graph_into(m.index, &mut g).map_err(|e| anyhow::anyhow!("{e}"))?;
            let base = crown_base(&silhouette(&g, SIDE as u32)?).unwrap_or(0.0);
            gaps.push((base - want).abs());
        }
        let medoid = |ms: &[Match]| bank.medoid(ms).context("no candidates");
        let mut picks = vec![near[0], medoid(near)?];
        for &t in &within {
            let kept: Vec<Match> = near
                .iter()
                .zip(&gaps)
                .filter(|(_, &g)| g <= t)
                .map(|(m, _)| *m)
                .collect();
            picks.push(if kept.is_empty() { medoid(near)? } else { medoid(&kept)? });
        }
        for &w in &weights {
            // `Bank::medoid` raises its weights to the 8th power, so each
            // IoU is scaled by the 8th root of the crown factor.
            let scaled: Vec<Match> = near
                .iter()
                .zip(&gaps)
                .map(|(m, &g)| Match {
                    index: m.index,
                    iou: m.iou * (-(g / w).powi(2) / 8.0).exp(),
                })
                .collect();
            picks.push(medoid(&scaled)?);
        }
        let cds = unfitted_then_fitted(&bank, &picks, &input, &shipped, &mut search, cd)?;
        let shipped_gap = near
            .iter()
            .zip(&gaps)
            .find(|(m, _)| m.index == picks[1].index)
            .map_or(f32::NAN, |(_, g)| *g);
        print!("crown {want:.2}, the shipped medoid's off by {shipped_gap:.2}; ");
        tally.add(seed, &cds);
    }
    let labels = unfitted_then_fitted_names(&names);
    let labels: Vec<&str> = labels.iter().map(String::as_str).collect();
    tally.print(&labels, "the shipped medoid + fit");
    Ok(())
}
