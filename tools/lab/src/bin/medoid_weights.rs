//! Probe: whether the pine medoid's weights should come from each
//! candidate's full silhouette instead of its reduced mask. The medoid of
//! the 16 nearest reduced masks (`Bank::medoid`, weights mask IoU⁸ on 32²)
//! chooses the typical pine where the picture's is atypical (a crown
//! starting high on a bare trunk, docs/results.md session 22), which a 32²
//! mask barely shows; the candidate's own graph drawn by the core
//! rasterizer at the search's resolution shows it. Variants, each unfitted
//! and then with the shipped fit:
//!
//! - `nearest`: the nearest reduced mask (the retrieval baseline);
//! - `shipped medoid`: weights reduced-mask IoU⁸;
//! - `silhouette medoid k`: weights silhouette IoU^k (k 8, 16, 32);
//! - `best silhouette`: the candidate whose silhouette IoU is highest.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin medoid_weights -- CATEGORY FIRST_SEED SEEDS`
//! (CD² ×10³ over 4,000 surface samples each side; seeds outside the bank).
use anyhow::{Context, Result};
use procgen3d::dataset;
use procgen3d::eval::chamfer;
use procgen3d::reconstruct::OwnedSearch;
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::retrieval::{reduce_input, words_for, Match};
use procgen3d_lab::{seed_args, shipped_bank, surface, unfitted_then_fitted, unfitted_then_fitted_names, Tally};

const CANDIDATES: usize = 16;

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("medoid_weights CATEGORY FIRST_SEED SEEDS", 0)?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let shipped = FitConfig::for_category(category);
    let names = [
        "nearest",
        "shipped medoid",
        "silhouette medoid 8",
        "silhouette medoid 16",
        "silhouette medoid 32",
        "best silhouette",
    ];
    let mut tally = Tally::new(2 * names.len(), names.len() + 1);
    let mut search = OwnedSearch::new(2);
    for seed in first..first + seeds {
        let s = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let truth = surface(&s.graph, 4000, seed);
        let cd = |g: &ProcGraph| chamfer::chamfer(&surface(g, 4000, 1), &truth).map_or(f64::NAN, |c| c.0);
        let mut query = vec![0u64; words_for(bank.side())];
        reduce_input(&input, bank.side(), &mut query).context("the input does not reduce")?;
        let mut near = [Match { index: 0, iou: 0.0 }; CANDIDATES];
        let found = bank.nearest_k(&query, None, &mut near);
        let near = &near[..found];
        // Each candidate's silhouette IoU, unfitted.
        let mut sil = Vec::with_capacity(found);
        for m in near {
            let mut g = ProcGraph::new(category);
            bank.graph_into(m.index, &mut g).map_err(|e| anyhow::anyhow!("{e}"))?;
            let stats = fit(&input, &mut g, &FitConfig::OFF, &mut search.view()).map_err(|e| anyhow::anyhow!("{e}"))?;
            sil.push(stats.iou_before);
        }
        // Weights IoU^k through `Bank::medoid`'s IoU⁸: the IoU raised to k/8.
        let weighted = |k: i32| -> Vec<Match> {
            near.iter()
                .zip(&sil)
                .map(|(m, &s)| Match {
                    index: m.index,
                    iou: s.powf(k as f32 / 8.0),
                })
                .collect()
        };
        let best = near
            .iter()
            .zip(&sil)
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(m, _)| *m)
            .context("no candidates")?;
        let picks = [
            near[0],
            bank.medoid(near).context("no candidates")?,
            bank.medoid(&weighted(8)).context("no candidates")?,
            bank.medoid(&weighted(16)).context("no candidates")?,
            bank.medoid(&weighted(32)).context("no candidates")?,
            best,
        ];
        let cds = unfitted_then_fitted(&bank, &picks, &input, &shipped, &mut search, cd)?;
        tally.add(seed, &cds);
    }
    let labels = unfitted_then_fitted_names(&names);
    let labels: Vec<&str> = labels.iter().map(String::as_str).collect();
    tally.print(&labels, "the shipped medoid + fit");
    Ok(())
}
