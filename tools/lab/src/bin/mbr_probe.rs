//! Probe: the neighbour by minimum Bayes risk, then the shipped fit. Among
//! the K bank samples with the nearest reduced masks (cacti: of the family
//! the prior decodes, as shipped), the one whose vertices lie nearest (a
//! squared vertex Chamfer distance) to the others', each weighted by its
//! mask IoU^P — the medoid of the shapes the mask admits, which errs least
//! on average when the picture cannot tell them apart. Against the shipped
//! neighbour (the nearest mask of the family), both fitted as shipped;
//! validation seeds, CD² ×10³ over 4,000 / 2,000 surface samples.
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin mbr_probe -- CATEGORY SEEDS K P`
use anyhow::{anyhow, bail, Context, Result};
use procgen3d::bank;
use procgen3d::dataset::{self, Split};
use procgen3d::eval::chamfer;
use procgen3d::reconstruct::{run_model, OwnedSearch};
use procgen3d_core::family::Family;
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::model::Model;
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_core::sample::SamplerConfig;
use procgen3d_lab::{mask_ious, shipped_bank, shipped_model, surface};

/// Symmetric mean squared nearest-vertex distance.
fn vertex_cd(a: &ProcGraph, b: &ProcGraph) -> f64 {
    let one = |p: &ProcGraph, q: &ProcGraph| {
        let n = p.nodes().len().max(1) as f64;
        p.nodes()
            .iter()
            .map(|u| {
                q.nodes()
                    .iter()
                    .map(|v| (0..3).map(|k| ((u.pos[k] - v.pos[k]) as f64).powi(2)).sum::<f64>())
                    .fold(f64::INFINITY, f64::min)
            })
            .sum::<f64>()
            / n
    };
    one(a, b) + one(b, a)
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 5 {
        bail!("usage: mbr_probe CATEGORY SEEDS K P");
    }
    let category = Category::from_name(&args[1]).context("category")?;
    let seeds: usize = args[2].parse().context("SEEDS")?;
    let k: usize = args[3].parse().context("K")?;
    let power: i32 = args[4].parse().context("P")?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let model_bytes = shipped_model(category)?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let cfg = FitConfig::for_category(category);
    let graphs: Vec<ProcGraph> = (0..bank.len())
        .map(|i| bank::graph(&bank, i).map(|g| *g))
        .collect::<Result<_>>()?;
    let mut buffers = OwnedSearch::new(2);
    let (mut sum_near, mut sum_mbr, mut better, mut worse) = (0.0f64, 0.0f64, 0, 0);
    for seed in Split::Val.seeds().take(seeds) {
        let s = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let scores = mask_ious(&bank, &input)?;
        let family = if cfg.family {
            let greedy = Method::Prior(SamplerConfig::GREEDY);
            let (g, _) = run_model(&model, &input, &[], category, &greedy, 0, Kernel::detect())?;
            Some(Family::of(&g))
        } else {
            None
        };
        let mut order: Vec<usize> = (0..bank.len())
            .filter(|&i| family.is_none_or(|f| Family::of(&graphs[i]) == f))
            .collect();
        if order.is_empty() {
            order = (0..bank.len()).collect();
        }
        order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
        let top = &order[..k.min(order.len())];
        let risk = |i: usize| -> f64 {
            top.iter()
                .filter(|&&j| j != i)
                .map(|&j| scores[j].powi(power) * vertex_cd(&graphs[i], &graphs[j]))
                .sum()
        };
        let mbr = *top
            .iter()
            .min_by(|&&a, &&b| risk(a).total_cmp(&risk(b)))
            .context("no candidates")?;
        let truth = surface(&s.graph, 4000, seed);
        let mut fitted_cd = |i: usize| -> Result<f64> {
            let mut g = graphs[i].clone();
            fit(&input, &mut g, &cfg, &mut buffers.view()).map_err(|e| anyhow!("{e}"))?;
            Ok(chamfer::chamfer(&surface(&g, 2000, 1), &truth).map_or(f64::NAN, |c| c.0))
        };
        let near = fitted_cd(top[0])?;
        let picked = if mbr == top[0] { near } else { fitted_cd(mbr)? };
        sum_near += near;
        sum_mbr += picked;
        better += (picked < near) as usize;
        worse += (picked > near) as usize;
        println!("{seed}: nearest {:.3}  mbr {:.3}", near * 1e3, picked * 1e3);
    }
    let f = |v: f64| v / seeds as f64 * 1e3;
    println!(
        "K {k} P {power}: nearest + fit {:.3} | mbr + fit {:.3} ({better} better, {worse} worse)",
        f(sum_near),
        f(sum_mbr)
    );
    Ok(())
}
