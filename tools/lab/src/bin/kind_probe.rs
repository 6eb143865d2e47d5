//! Probe: does the prior read a shape's family (a cactus's columnar,
//! globular or prickly pear; a bridge's truss, arch, suspension or
//! cable-stayed) from the picture better than the nearest mask does, and
//! does retrieving within the prior's family lower the Chamfer distance?
//! (Validation seeds; `TOP=K` looks for the family among the K nearest
//! masks only.) The evidence behind `FitConfig::family` (docs/results.md).
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin kind_probe -- CATEGORY SEEDS`
use anyhow::{anyhow, Context, Result};
use procgen3d::bank;
use procgen3d::dataset::{self, Split};
use procgen3d::eval::chamfer;
use procgen3d::reconstruct::run_model;
use procgen3d_core::family::Family;
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::model::Model;
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_core::sample::SamplerConfig;
use procgen3d_lab::{mask_ious, shipped_bank, shipped_model, surface};

/// Bridges: 0 truss, 1 arch, 2 suspension, 3 cable-stayed, 4 other.
fn bridge_kind(g: &ProcGraph) -> usize {
    use procgen3d_core::graph::EdgeType;
    let has = |t: EdgeType| g.edges().iter().any(|e| e.kind == t as u8);
    if has(EdgeType::MainCable) {
        2
    } else if has(EdgeType::Stay) {
        3
    } else if has(EdgeType::ArchRib) {
        1
    } else if has(EdgeType::TrussChord) {
        0
    } else {
        4
    }
}

/// Cacti: the shipped [`Family`] (0 columnar, 1 globular, 2 prickly pear).
fn kind(g: &ProcGraph) -> usize {
    match Family::of(g) {
        Family::Columnar => 0,
        Family::Globular => 1,
        Family::PricklyPear => 2,
        Family::Single => bridge_kind(g),
    }
}

fn main() -> Result<()> {
    let category = Category::from_name(&std::env::args().nth(1).unwrap_or_default()).context("category")?;
    let seeds: usize = std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(100);
    let bytes = shipped_bank(category)?;
    let bank = bytes.parse(category)?;
    let model_bytes = shipped_model(category)?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let kinds: Vec<usize> = (0..bank.len())
        .map(|i| bank::graph(&bank, i).map(|g| kind(&g)))
        .collect::<Result<_>>()?;
    println!(
        "bank kinds: {:?}",
        (0..5)
            .map(|k| kinds.iter().filter(|&&x| x == k).count())
            .collect::<Vec<_>>()
    );
    let mut conf = [[[0usize; 5]; 5]; 3]; // [source][truth][guess]
    let mut sums = [0.0f64; 4];
    for seed in Split::Val.seeds().take(seeds) {
        let s = dataset::sample(category, seed, 128)?;
        let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
        let scores = mask_ious(&bank, &input)?;
        let mut order: Vec<usize> = (0..bank.len()).collect();
        order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
        let top: usize = std::env::var("TOP")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(bank.len());
        let best_of = |k: Option<usize>| {
            order[..top]
                .iter()
                .copied()
                .find(|&i| k.is_none_or(|k| kinds[i] == k))
                .unwrap_or(order[0])
        };
        let r = best_of(None);
        let stream = bank::stream(&bank, r);
        let greedy = Method::Prior(SamplerConfig::GREEDY);
        let decode = |neighbour: &[_]| run_model(&model, &input, neighbour, category, &greedy, 0, Kernel::detect());
        let (with_nb, _) = decode(&stream)?;
        let (without, _) = decode(&[])?;
        let t = kind(&s.graph);
        let guesses = [kinds[r], kind(&with_nb), kind(&without)];
        for (src, g) in guesses.iter().enumerate() {
            conf[src][t][*g] += 1;
        }
        let truth = surface(&s.graph, 4000, seed);
        let cd = |i: usize| -> Result<f64> {
            let g = bank::graph(&bank, i)?;
            Ok(chamfer::chamfer(&surface(&g, 2000, i as u64), &truth).map_or(f64::NAN, |c| c.0))
        };
        let picks = [
            r,
            best_of(Some(guesses[1])),
            best_of(Some(guesses[2])),
            best_of(Some(t)),
        ];
        for (sum, p) in sums.iter_mut().zip(picks) {
            *sum += cd(p)?;
        }
    }
    for (src, name) in ["retrieval", "greedy with neighbour", "greedy without"]
        .iter()
        .enumerate()
    {
        let right: usize = (0..5).map(|k| conf[src][k][k]).sum();
        println!(
            "{name}: kind right {right}/{seeds}, confusion [truth][guess] {:?}",
            conf[src]
        );
    }
    let f = |v: f64| format!("{:.3}", v / seeds as f64 * 1e3);
    println!(
        "CD²: retrieval {} | within greedy-with kind {} | within greedy-without kind {} | within true kind {}",
        f(sums[0]),
        f(sums[1]),
        f(sums[2]),
        f(sums[3])
    );
    Ok(())
}
