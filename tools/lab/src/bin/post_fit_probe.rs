//! Probe: what a deterministic change of the fitted retrieval ("retrieval +
//! fit", the shipped neighbour and fit) does to its Chamfer distance on
//! validation pictures — the choices a single picture leaves open, set to
//! the guess that errs least on average rather than to the copied
//! neighbour's.
//!
//! - bridges, `yaw α`: the plan's long axis turned from its own yaw towards
//!   the nearer of the picture plane (0°) and the view axis (90°), keeping
//!   a share α of the angle (the projected width kept, as `yaw_probe`'s
//!   turns): the silhouette does not tell a yaw φ from −φ (the mirror
//!   in depth), whose midpoints are those two axes;
//! - plants, `depth α`: every vertex's depth offset from the root kept by
//!   the share α (as `FitConfig::depth`, after the fit);
//! - plants, `round`: the depth offsets rescaled so their spread matches
//!   the fitted graph's spread across (a pine is round about its trunk).
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin post_fit_probe -- CATEGORY SEEDS`
//! (CD² ×10³ over 4,000 / 2,000 surface samples; run from the checkout).
use anyhow::{bail, Context, Result};
use procgen3d::dataset::{self, Split};
use procgen3d::eval::chamfer;
use procgen3d::reconstruct::nearest_fitted;
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::{dequantize_coord, quantize_coord, Category, ProcGraph};
use procgen3d_lab::{shipped_bank, surface, Tally};

/// The depth shares tried on plants.
const SHARES: [f32; 5] = [0.95, 0.9, 0.85, 0.8, 0.7];

/// The plan's long axis (degrees in (−90, 90]; 0 along x) and its centre.
fn plan_axis(g: &ProcGraph) -> (f32, f32, f32) {
    let n = g.nodes().len().max(1) as f32;
    let (cx, cz) = g
        .nodes()
        .iter()
        .fold((0.0, 0.0), |(x, z), v| (x + v.pos[0] / n, z + v.pos[2] / n));
    let (mut sxx, mut sxz, mut szz) = (0.0f32, 0.0f32, 0.0f32);
    for v in g.nodes() {
        let (x, z) = (v.pos[0] - cx, v.pos[2] - cz);
        sxx += x * x;
        sxz += x * z;
        szz += z * z;
    }
    let angle = 0.5 * (2.0 * sxz).atan2(sxx - szz);
    (angle.to_degrees(), cx, cz)
}

/// `g` turned about its plan's centre by `deg` (towards +z from +x), scaled
/// in plan to keep its width across the picture.
fn turned(g: &ProcGraph, deg: f32, cx: f32, cz: f32) -> ProcGraph {
    let mut h = g.clone();
    let (s, c) = deg.to_radians().sin_cos();
    let width = |f: &dyn Fn(f32, f32) -> f32| {
        let (lo, hi) = g
            .nodes()
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
                let x = f(v.pos[0] - cx, v.pos[2] - cz);
                (lo.min(x), hi.max(x))
            });
        hi - lo
    };
    let k = width(&|x, _| x) / width(&|x, z| c * x - s * z).max(1e-3);
    for v in h.nodes_mut() {
        let (x, z) = (v.pos[0] - cx, v.pos[2] - cz);
        v.pos[0] = dequantize_coord(quantize_coord(k * (c * x - s * z) + cx));
        v.pos[2] = dequantize_coord(quantize_coord(k * (s * x + c * z) + cz));
    }
    h
}

fn root(g: &ProcGraph) -> usize {
    let nodes = g.nodes();
    (0..nodes.len())
        .min_by(|&a, &b| nodes[a].pos[1].total_cmp(&nodes[b].pos[1]).then(a.cmp(&b)))
        .unwrap_or(0)
}

fn depth_scaled(g: &ProcGraph, share: f32) -> ProcGraph {
    let mut h = g.clone();
    let z0 = g.nodes()[root(g)].pos[2];
    for v in h.nodes_mut() {
        v.pos[2] = dequantize_coord(quantize_coord(z0 + share * (v.pos[2] - z0)));
    }
    h
}

/// Depth offsets from the root rescaled to the spread of the across ones.
fn rounded(g: &ProcGraph) -> ProcGraph {
    let r = g.nodes()[root(g)].pos;
    let spread = |a: usize| (g.nodes().iter().map(|v| (v.pos[a] - r[a]).powi(2)).sum::<f32>()).sqrt();
    depth_scaled(g, spread(0) / spread(2).max(1e-3))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 {
        bail!("usage: post_fit_probe CATEGORY SEEDS");
    }
    let category = Category::from_name(&args[1]).context("unknown category")?;
    let seeds: usize = args[2].parse().context("SEEDS")?;
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let cfg = FitConfig::for_category(category);
    let names: Vec<String> = if category == Category::Bridge {
        ["fit", "yaw 0.75", "yaw 0.5", "yaw 0.25", "yaw 0"]
            .map(String::from)
            .to_vec()
    } else {
        let mut v = vec!["fit".to_string()];
        v.extend(SHARES.iter().map(|a| format!("depth {a}")));
        v.push("round".into());
        v
    };
    let mut tally = Tally::new(names.len(), 0);
    for seed in Split::Val.seeds().take(seeds) {
        let s = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let (_, g) = nearest_fitted(&bank, &input, &cfg)?.context("empty bank")?;
        let truth = surface(&s.graph, 4000, seed);
        let variants: Vec<ProcGraph> = if category == Category::Bridge {
            let (phi, cx, cz) = plan_axis(&g);
            let axis = if phi.abs() < 45.0 { 0.0 } else { 90.0f32.copysign(phi) };
            [1.0f32, 0.75, 0.5, 0.25, 0.0]
                .iter()
                .map(|&a| turned(&g, (axis + a * (phi - axis)) - phi, cx, cz))
                .collect()
        } else {
            let mut v = vec![(*g).clone()];
            v.extend(SHARES.iter().map(|&a| depth_scaled(&g, a)));
            v.push(rounded(&g));
            v
        };
        let cds: Vec<f64> = variants
            .iter()
            .map(|h| chamfer::chamfer(&surface(h, 2000, 1), &truth).map_or(f64::NAN, |c| c.0))
            .collect();
        tally.add(seed, &cds);
    }
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    tally.print(&names, "fit");
    Ok(())
}
