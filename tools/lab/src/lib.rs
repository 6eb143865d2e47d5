//! What the lab's probes share: the shipped bank and model of a category,
//! the surface samples the Chamfer distances compare, and the tally of
//! variants' distances over seeds.

use anyhow::{anyhow, bail, Context, Result};
use glam::Vec3;
use procgen3d::bank::BankBytes;
use procgen3d::eval::chamfer;
use procgen3d::mesh::{decode, DecodeOptions};
use procgen3d_core::graph::{Category, ProcGraph};

/// `n` area-weighted surface samples of `g`'s decoded mesh (sub-stream
/// `seed`), normalised to the unit cube as `eval` compares them.
pub fn surface(g: &ProcGraph, n: usize, seed: u64) -> Vec<Vec3> {
    let mut s = chamfer::surface_samples(&decode(g, &DecodeOptions::auto()), n, seed);
    chamfer::normalise_unit_cube(&mut s);
    s
}

/// A probe's command line: `CATEGORY FIRST_SEED SEEDS` and then exactly
/// `extra` more arguments, as given; `usage` (the probe's name and its
/// arguments) is the error otherwise.
pub fn seed_args(usage: &str, extra: usize) -> Result<(Category, u64, u64, Vec<String>)> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 3 + extra {
        bail!("usage: {usage}");
    }
    let category = Category::from_name(&args[0]).context("unknown category")?;
    let first: u64 = args[1].parse().context("FIRST_SEED")?;
    let seeds: u64 = args[2].parse().context("SEEDS")?;
    Ok((category, first, seeds, args[3..].to_vec()))
}

/// The folder of `category`'s shipped model and bank (`models/<dir>`, from
/// the checkout's root).
pub fn model_dir(category: Category) -> std::path::PathBuf {
    std::path::Path::new("models").join(category.model_family().name())
}

/// The bytes of `category`'s shipped bank.
pub fn shipped_bank(category: Category) -> Result<BankBytes> {
    BankBytes::read(&model_dir(category).join(format!("{}.pgbk", category.name())))
}

/// The bytes of `category`'s shipped model.
pub fn shipped_model(category: Category) -> Result<Vec<u8>> {
    let path = model_dir(category).join("model.pg3d");
    std::fs::read(&path).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// The reduced-mask IoU of every sample of `bank` with the mask of `input`
/// (a model input), in bank order: what retrieval ranks by.
pub fn mask_ious(bank: &procgen3d_core::retrieval::Bank<'_>, input: &[u8]) -> Result<Vec<f64>> {
    use procgen3d_core::retrieval::{reduce_input, words_for};
    let mut query = vec![0u64; words_for(bank.side())];
    reduce_input(input, bank.side(), &mut query).ok_or_else(|| anyhow!("the input does not reduce"))?;
    Ok((0..bank.len())
        .map(|i| {
            let (mut inter, mut union) = (0u32, 0u32);
            for (w, q) in query.iter().enumerate() {
                let m = bank.mask_word(i, w);
                inter += (m & q).count_ones();
                union += (m | q).count_ones();
            }
            inter as f64 / union.max(1) as f64
        })
        .collect())
}

/// Per-variant sums of CD² over seeds, and how often each variant beat a
/// reference variant: what a probe prints per seed and in the end.
pub struct Tally {
    sums: Vec<f64>,
    wins: Vec<usize>,
    reference: usize,
    seeds: usize,
}

impl Tally {
    /// A tally of `variants` columns whose wins count against column
    /// `reference`.
    pub fn new(variants: usize, reference: usize) -> Tally {
        Tally {
            sums: vec![0.0; variants],
            wins: vec![0; variants],
            reference,
            seeds: 0,
        }
    }

    /// Adds one seed's CD² per variant and prints them (×10³).
    pub fn add(&mut self, seed: u64, cds: &[f64]) {
        let reference = cds.get(self.reference).copied().unwrap_or(f64::NAN);
        for (i, c) in cds.iter().enumerate().take(self.sums.len()) {
            self.sums[i] += c;
            self.wins[i] += usize::from(*c < reference);
        }
        self.seeds += 1;
        let row: Vec<String> = cds.iter().map(|c| format!("{:.3}", c * 1e3)).collect();
        println!("{seed}: {}", row.join("  "));
    }

    /// Prints each variant's mean CD² (×10³) and its wins against the
    /// reference, called `reference` in the lines.
    pub fn print(&self, names: &[&str], reference: &str) {
        for ((name, sum), w) in names.iter().zip(&self.sums).zip(&self.wins) {
            println!(
                "{name}: {:.3} ({w} better than {reference})",
                sum / self.seeds.max(1) as f64 * 1e3
            );
        }
    }
}

/// Each of `picks`' bank samples as a graph, its CD² by `cd`, unfitted
/// and then fitted to `input` with `fit` (two rows of `picks.len()`): what
/// the neighbour-choice probes compare.
pub fn unfitted_then_fitted(
    bank: &procgen3d_core::retrieval::Bank<'_>,
    picks: &[procgen3d_core::retrieval::Match],
    input: &[u8],
    fit: &procgen3d_core::fit::FitConfig,
    search: &mut procgen3d::reconstruct::OwnedSearch,
    cd: impl Fn(&ProcGraph) -> f64,
) -> Result<Vec<f64>> {
    let mut cds = Vec::with_capacity(2 * picks.len());
    for fitted in [false, true] {
        for m in picks {
            let mut g = ProcGraph::new(bank.category());
            bank.graph_into(m.index, &mut g).map_err(|e| anyhow!("{e}"))?;
            if fitted {
                procgen3d_core::fit::fit(input, &mut g, fit, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
            }
            cds.push(cd(&g));
        }
    }
    Ok(cds)
}

/// The column names of [`unfitted_then_fitted`]: `names`, then each with
/// " + fit".
pub fn unfitted_then_fitted_names<S: AsRef<str>>(names: &[S]) -> Vec<String> {
    ["", " + fit"]
        .iter()
        .flat_map(|suffix| names.iter().map(move |n| format!("{}{suffix}", n.as_ref())))
        .collect()
}
