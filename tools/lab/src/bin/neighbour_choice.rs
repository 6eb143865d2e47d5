//! Which of the bank's near matches should a reconstruction start from?
//! For validation pictures, the K bank samples whose reduced masks best
//! match the input are scored against the truth (CD², ×10³) and chosen
//! among by rules that see only the picture (issue 20's probe of a
//! depth-aware signal):
//!
//! - `best mask`: the retrieval baseline, the highest mask IoU;
//! - `oracle`: the lowest CD² among the K (what a perfect chooser gets);
//! - `mean`: a random pick among the K;
//! - `MBR`: minimum Bayes risk — the candidate nearest in CD² to the other
//!   K−1, each weighted by its mask IoU⁸ (a medoid of the plausible shapes);
//! - `shading fit`: the candidate whose albedo and normal renders explain
//!   the input's luminance best by a linear Lambert fit (unknown light,
//!   ambient and tint), over 4×4 blocks both masks cover;
//! - `true light`: the candidate whose render under the input's own light,
//!   tint and texture is nearest to the picture (RGB, 4×4 blocks) — the
//!   most any appearance match could tell.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin neighbour_choice -- CATEGORY SEEDS K`
//! (the bank is `models/<dir>/<category>.pgbk`, run from the checkout).

use glam::Vec3;
use procgen3d::mesh::{decode, DecodeOptions};
use procgen3d_lab::{mask_ious, shipped_bank, surface};

use anyhow::{bail, Context, Result};
use procgen3d::bank;
use procgen3d::dataset::{self, Split};
use procgen3d::eval::chamfer;
use procgen3d::render::{render, Background, Render, RenderOptions};
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::rng::Rng;

/// Side of the averaging blocks of the appearance scores (texture noise
/// averages out over a block).
const BLOCK: usize = 4;
/// Image side.
const SIDE: usize = 128;
/// The dataset's picture sub-stream (`dataset::sample`'s render options).
const RENDER_STREAM: u64 = 0x5245_4E44;

/// Linear luminance of sRGB pixels.
fn luminance(rgb: &[[u8; 3]]) -> Vec<f64> {
    let lin = |v: u8| (v as f64 / 255.0).powf(2.2);
    rgb.iter()
        .map(|c| 0.2126 * lin(c[0]) + 0.7152 * lin(c[1]) + 0.0722 * lin(c[2]))
        .collect()
}

/// The pixel indices of each `BLOCK × BLOCK` block.
fn blocks() -> impl Iterator<Item = Vec<usize>> {
    let n = SIDE / BLOCK;
    (0..n * n).map(move |b| {
        let (by, bx) = (b / n, b % n);
        (0..BLOCK * BLOCK)
            .map(|d| (BLOCK * by + d / BLOCK) * SIDE + BLOCK * bx + d % BLOCK)
            .collect()
    })
}

fn mean_of(values: &[f64], idx: &[usize]) -> f64 {
    idx.iter().map(|&i| values[i]).sum::<f64>() / idx.len() as f64
}

/// Solves the 4×4 system `a x = b` (Gaussian elimination, partial pivoting).
fn solve4(mut a: [[f64; 4]; 4], mut b: [f64; 4]) -> [f64; 4] {
    for c in 0..4 {
        let pivot = (c..4)
            .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
            .unwrap_or(c);
        a.swap(c, pivot);
        b.swap(c, pivot);
        if a[c][c].abs() < 1e-15 {
            continue;
        }
        for r in 0..4 {
            if r != c {
                let k = a[r][c] / a[c][c];
                let row = a[c];
                for (x, y) in a[r].iter_mut().zip(row) {
                    *x -= k * y;
                }
                b[r] -= k * b[c];
            }
        }
    }
    std::array::from_fn(|i| if a[i][i].abs() < 1e-15 { 0.0 } else { b[i] / a[i][i] })
}

/// 1 − R² of the best fit `Y ≈ a·albedo + c·(albedo · n)` of the input's
/// luminance from the candidate's renders (albedo: ambient light only;
/// `albedo · n_axis`: a light along +axis minus one along −axis).
fn shading_misfit(g: &ProcGraph, y_in: &[f64], m_in: &[bool]) -> f64 {
    let mesh = decode(g, &DecodeOptions::auto());
    let base = RenderOptions {
        background: Background::Solid([0.0; 3]),
        tint: [1.0; 3],
        ..RenderOptions::studio(SIDE as u32)
    };
    let albedo = render(
        &mesh,
        &RenderOptions {
            ambient: 1.0,
            diffuse: 0.0,
            ..base
        },
    );
    let m_c = albedo.mask();
    let lit = RenderOptions {
        ambient: 0.0,
        diffuse: 1.0,
        ..base
    };
    let mut features = vec![luminance(&albedo.rgb)];
    for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
        let plus = luminance(&render(&mesh, &RenderOptions { light: axis, ..lit }).rgb);
        let minus = luminance(&render(&mesh, &RenderOptions { light: -axis, ..lit }).rgb);
        features.push(plus.iter().zip(&minus).map(|(a, b)| a - b).collect());
    }
    let rows: Vec<([f64; 4], f64)> = blocks()
        .filter(|idx| idx.iter().all(|&i| m_in[i] && m_c[i]))
        .map(|idx| {
            (
                std::array::from_fn(|j| mean_of(&features[j], &idx)),
                mean_of(y_in, &idx),
            )
        })
        .collect();
    if rows.len() < 8 {
        return 1.0;
    }
    let (mut ata, mut atb) = ([[0.0; 4]; 4], [0.0; 4]);
    for (f, y) in &rows {
        for i in 0..4 {
            for j in 0..4 {
                ata[i][j] += f[i] * f[j];
            }
            atb[i] += f[i] * y;
        }
    }
    let x = solve4(ata, atb);
    let mean = rows.iter().map(|r| r.1).sum::<f64>() / rows.len() as f64;
    let (mut residual, mut total) = (0.0, 0.0);
    for (f, y) in &rows {
        let fit: f64 = (0..4).map(|i| x[i] * f[i]).sum();
        residual += (y - fit).powi(2);
        total += (y - mean).powi(2);
    }
    if total > 0.0 {
        residual / total
    } else {
        1.0
    }
}

/// Mean squared RGB difference, over blocks either mask touches, between
/// the picture and the candidate rendered under the picture's own light,
/// tint and texture seed.
fn true_light_misfit(g: &ProcGraph, seed: u64, input: &Render) -> f64 {
    let opts = RenderOptions::random(&mut Rng::derive(seed, RENDER_STREAM), SIDE as u32);
    let r = render(&decode(g, &DecodeOptions::auto()), &opts);
    let (mi, mc) = (input.mask(), r.mask());
    let (mut sum, mut n) = (0.0, 0usize);
    for idx in blocks().filter(|idx| idx.iter().any(|&i| mi[i] || mc[i])) {
        for ch in 0..3 {
            let avg = |img: &[[u8; 3]]| idx.iter().map(|&i| img[i][ch] as f64).sum::<f64>() / idx.len() as f64;
            sum += (avg(&input.rgb) - avg(&r.rgb)).powi(2);
        }
        n += 1;
    }
    sum / n.max(1) as f64
}

fn argmin(v: &[f64]) -> usize {
    (0..v.len()).min_by(|&x, &y| v[x].total_cmp(&v[y])).unwrap_or(0)
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        bail!("usage: neighbour_choice CATEGORY SEEDS K");
    }
    let category = Category::from_name(&args[1]).context("unknown category")?;
    let seeds: usize = args[2].parse().context("SEEDS")?;
    let k: usize = args[3].parse().context("K")?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    if k < 2 || k > bank.len() {
        bail!("K must lie in 2..={}", bank.len());
    }
    let mut sums = [0.0f64; 6];
    for seed in Split::Val.seeds().take(seeds) {
        let s = dataset::sample(category, seed, SIDE as u32)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let mut scored: Vec<(f64, usize)> = mask_ious(&bank, &input)?.into_iter().zip(0..).collect();
        // Highest IoU first, lower index on ties (the baseline's order).
        scored.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
        let cands = &scored[..k];
        let graphs: Vec<Box<ProcGraph>> = cands
            .iter()
            .map(|&(_, i)| bank::graph(&bank, i))
            .collect::<Result<_>>()?;
        let truth = surface(&s.graph, 4000, seed);
        let points: Vec<Vec<Vec3>> = graphs
            .iter()
            .zip(cands)
            .map(|(g, &(_, i))| surface(g, 2000, i as u64))
            .collect();
        let cd: Vec<f64> = points
            .iter()
            .map(|p| chamfer::chamfer(p, &truth).map_or(f64::NAN, |c| c.0))
            .collect();
        let risk: Vec<f64> = (0..k)
            .map(|i| {
                (0..k)
                    .filter(|&j| j != i)
                    .map(|j| chamfer::chamfer(&points[i], &points[j]).map_or(1.0, |c| c.0) * cands[j].0.powi(8))
                    .sum()
            })
            .collect();
        let (y_in, m_in) = (luminance(&s.image.rgb), s.image.mask());
        let shading: Vec<f64> = graphs.iter().map(|g| shading_misfit(g, &y_in, &m_in)).collect();
        let light: Vec<f64> = graphs.iter().map(|g| true_light_misfit(g, seed, &s.image)).collect();
        let picks = [
            cd[0],
            cd.iter().copied().fold(f64::INFINITY, f64::min),
            cd.iter().sum::<f64>() / k as f64,
            cd[argmin(&risk)],
            cd[argmin(&shading)],
            cd[argmin(&light)],
        ];
        for (sum, v) in sums.iter_mut().zip(picks) {
            *sum += v;
        }
    }
    let f = |v: f64| format!("{:.3}", v / seeds as f64 * 1e3);
    println!("| category | seeds | K | best mask | oracle | mean | MBR | shading fit | true light |");
    println!(
        "| {} | {seeds} | {k} | {} |",
        category.name(),
        sums.iter().map(|&v| f(v)).collect::<Vec<_>>().join(" | ")
    );
    Ok(())
}
