//! Probe: does a yaw turn (with the plan rescaled to keep the width), judged
//! by the fitted silhouette IoU, find the truth's yaw better than the
//! retrieved neighbour's own?
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin yaw_probe -- CATEGORY SEEDS`
use anyhow::{bail, Context, Result};
use procgen3d::bank;
use procgen3d::dataset::{self, Split};
use procgen3d::eval::chamfer;
use procgen3d::reconstruct::OwnedSearch;
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::{dequantize_coord, quantize_coord, Category, ProcGraph};
use procgen3d_core::retrieval::{reduce_input, words_for};
use procgen3d_lab::{shipped_bank, surface};

fn turned(g: &ProcGraph, deg: f32) -> Box<ProcGraph> {
    let mut h = Box::new(g.clone());
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for n in g.nodes() {
        for a in 0..3 {
            lo[a] = lo[a].min(n.pos[a]);
            hi[a] = hi[a].max(n.pos[a]);
        }
    }
    let (cx, cz) = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[2] + hi[2]));
    let (s, c) = deg.to_radians().sin_cos();
    let (mut nlo, mut nhi) = (f32::INFINITY, f32::NEG_INFINITY);
    for n in g.nodes() {
        let x = c * (n.pos[0] - cx) + s * (n.pos[2] - cz);
        nlo = nlo.min(x);
        nhi = nhi.max(x);
    }
    let k = (hi[0] - lo[0]) / (nhi - nlo).max(1e-3);
    for n in h.nodes_mut() {
        let (x, z) = (n.pos[0] - cx, n.pos[2] - cz);
        let nx = k * (c * x + s * z) + cx;
        let nz = k * (-s * x + c * z) + cz;
        n.pos[0] = dequantize_coord(quantize_coord(nx));
        n.pos[2] = dequantize_coord(quantize_coord(nz));
    }
    h
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 {
        bail!("usage: yaw_probe CATEGORY SEEDS");
    }
    let category = Category::from_name(&args[1]).context("unknown category")?;
    let seeds: usize = args[2].parse().context("SEEDS")?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let words = words_for(bank.side());
    let angles = [-12.0f32, -8.0, -4.0, 0.0, 4.0, 8.0, 12.0];
    let cfg = FitConfig::for_category(category);
    let quick = cfg.quick();
    let mut buffers = OwnedSearch::new(2);
    let mut sums = [0.0f64; 5];
    for seed in Split::Val.seeds().take(seeds) {
        let s = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let mut query = vec![0u64; words];
        reduce_input(&input, bank.side(), &mut query).context("reduce")?;
        let m = bank.nearest(&query, None).context("empty bank")?;
        let g = bank::graph(&bank, m.index)?;
        let truth = surface(&s.graph, 4000, seed);
        let mut rows = Vec::new();
        for &a in &angles {
            let mut h = turned(&g, a);
            let q = fit(&input, &mut h, &quick, &mut buffers.view()).map_err(|e| anyhow::anyhow!("{e}"))?;
            let mut full = turned(&g, a);
            let f = fit(&input, &mut full, &cfg, &mut buffers.view()).map_err(|e| anyhow::anyhow!("{e}"))?;
            let cd = chamfer::chamfer(&surface(&full, 2000, 1), &truth).map_or(f64::NAN, |c| c.0);
            rows.push((q.iou_after, f.iou_after, cd));
        }
        let base = rows[3];
        let pick_q = rows
            .iter()
            .copied()
            .fold(rows[3], |b, r| if r.0 > b.0 + 1e-4 { r } else { b });
        let pick_f = rows
            .iter()
            .copied()
            .fold(rows[3], |b, r| if r.1 > b.1 + 1e-4 { r } else { b });
        let orc = rows.iter().map(|r| r.2).fold(f64::INFINITY, f64::min);
        let ret = chamfer::chamfer(&surface(&g, 2000, 1), &truth).map_or(f64::NAN, |c| c.0);
        for (sum, v) in sums.iter_mut().zip([ret, base.2, pick_q.2, pick_f.2, orc]) {
            *sum += v;
        }
        println!(
            "{seed}: {}",
            rows.iter()
                .map(|r| format!("{:.3}/{:.3}/{:.2}", r.0, r.1, r.2 * 1e3))
                .collect::<Vec<_>>()
                .join("  ")
        );
    }
    let f = |v: f64| format!("{:.3}", v / seeds as f64 * 1e3);
    println!(
        "retrieval {} | +fit {} | yaw by quick fit {} | yaw by full fit {} | oracle {}",
        f(sums[0]),
        f(sums[1]),
        f(sums[2]),
        f(sums[3]),
        f(sums[4])
    );
    Ok(())
}
