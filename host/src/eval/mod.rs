//! `procgen3d eval`: reconstructions of held-out samples scored against
//! their ground truth (DESIGN §10), for our method with and without MCTS
//! and for two baselines on the same seeds.
//!
//! * [`chamfer`] — surface samples, unit-cube normalisation, k-d tree, CD.
//! * [`topo`] — Topo-Sim from the Zhang–Shasha tree edit distance (plants)
//!   or a graph edit distance bound (bridges).
//! * [`ssim`] — structural similarity of renders.
//!
//! Methods: **w/o MCTS** (greedy decoding of the prior), **w/ MCTS** (the
//! search of [`procgen3d_core::mcts`]), **prior** (the model sampled with
//! no picture at all: an all-zero input, top-k 50 / top-p 0.95) and
//! **retrieval** (the training sample whose mask has the highest IoU with
//! the input's, from a [`crate::bank`] of the first `bank` training seeds
//! with masks reduced to `bank_side`², or from a bank file; the graph is the
//! sample's token stream detokenised, on the token grid as every method's).
//! Every method's time is its own single-threaded work per sample (samples
//! run in parallel, one per core); the retrieval bank is built once and not
//! counted.

pub mod chamfer;
pub mod command;
pub mod page;
pub mod ssim;
pub mod topo;

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use glam::Vec3;
use procgen3d_core::graph::{BridgeStructure, Category, ProcGraph};
use procgen3d_core::mcts::MctsConfig;
use procgen3d_core::model::Model;
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method as CoreMethod;
use procgen3d_core::retrieval::Bank;
use procgen3d_core::sample::{SamplerConfig, Stop};
use rayon::prelude::*;

use crate::dataset::{self, Split};
use crate::mesh::{decode, DecodeOptions, Mesh};
use crate::reconstruct::run_model_watched;
use crate::render::{render, RenderOptions};
use procgen3d_core::fit::FitConfig;

/// Surface samples per asset for the Chamfer distance.
pub const SURFACE_SAMPLES: usize = 10_000;

/// Side of the renders compared (masks, SSIM).
pub const RENDER_SIDE: u32 = 128;

/// A way of producing a graph for an input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    /// Nearest training sample by mask IoU.
    Retrieval,
    /// The prior sampled without the picture.
    Prior,
    /// Greedy decoding conditioned on the picture.
    WithoutMcts,
    /// MCTS over the conditioned prior.
    WithMcts,
    /// The retrieved sample, then the silhouette fit ([`procgen3d_core::fit`]).
    RetrievalFit,
    /// The greedy decode, then the silhouette fit.
    WithoutMctsFit,
    /// The search's graph, then the silhouette fit.
    WithMctsFit,
}

impl Method {
    /// Name in tables.
    pub fn name(self) -> &'static str {
        match self {
            Method::Retrieval => "retrieval",
            Method::Prior => "prior",
            Method::WithoutMcts => "w/o MCTS",
            Method::WithMcts => "w/ MCTS",
            Method::RetrievalFit => "retrieval + fit",
            Method::WithoutMctsFit => "w/o MCTS + fit",
            Method::WithMctsFit => "w/ MCTS + fit",
        }
    }

    /// The method whose graph this one fits (`None`: it makes its own).
    pub fn base(self) -> Option<Method> {
        match self {
            Method::RetrievalFit => Some(Method::Retrieval),
            Method::WithoutMctsFit => Some(Method::WithoutMcts),
            Method::WithMctsFit => Some(Method::WithMcts),
            _ => None,
        }
    }

    /// The fitted form of this method, if it has one.
    pub fn fitted(self) -> Option<Method> {
        match self {
            Method::Retrieval => Some(Method::RetrievalFit),
            Method::WithoutMcts => Some(Method::WithoutMctsFit),
            Method::WithMcts => Some(Method::WithMctsFit),
            _ => None,
        }
    }
}

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Category.
    pub category: Category,
    /// Split (test by default).
    pub split: Split,
    /// Samples, from `first` on.
    pub limit: usize,
    /// Seeds of the split skipped before the first one scored (0: from its
    /// start).
    pub first: u64,
    /// Methods, in table order.
    pub methods: Vec<Method>,
    /// Model file.
    pub model: PathBuf,
    /// Output folder (report.md, results.csv, grid.png).
    pub report: PathBuf,
    /// Training seeds in the retrieval bank (when it is built, not read).
    pub bank: usize,
    /// Reduced-mask side of a built bank.
    pub bank_side: usize,
    /// A bank file to read instead of building one (a retrieval-augmented
    /// model's default: the bank beside it, so that retrieval and the
    /// model draw on the same samples).
    pub bank_file: Option<PathBuf>,
    /// A retrieval-augmented model decodes with no neighbour (its own
    /// no-bank mode, the ablation of the neighbour).
    pub no_neighbour: bool,
    /// Rows of the picture grid.
    pub grid_rows: usize,
    /// Seeds shown in 3D on the report's `index.html` (0: no page).
    pub page: usize,
    /// Search settings of "w/ MCTS".
    pub mcts: MctsConfig,
}

/// Scores of one reconstruction against its ground truth.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Metrics {
    /// Chamfer distance, mean of squared distances (unit cube).
    pub cd_sq: f64,
    /// Chamfer distance, mean of distances (unit cube).
    pub cd: f64,
    /// Chamfer distance over graph vertices (mean of distances, scene units).
    pub graph_cd: f64,
    /// Topological similarity.
    pub topo: f64,
    /// Silhouette IoU of the renders.
    pub iou: f64,
    /// Silhouette precision.
    pub precision: f64,
    /// Silhouette recall.
    pub recall: f64,
    /// SSIM of the renders.
    pub ssim: f64,
    /// Seconds of work for this sample.
    pub seconds: f64,
    /// Edges produced.
    pub edges: usize,
    /// Why the prior's decode stopped (w/o MCTS and prior; `None` for the
    /// search, whose tree ends the graph, and for retrieval).
    pub stop: Option<Stop>,
    /// For a bridge: whether it is one connected structure on at least two
    /// supports with consistent members ([`BridgeStructure::is_valid`]).
    pub valid_bridge: Option<bool>,
}

/// One method's figures over the evaluated samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// The method.
    pub method: Method,
    /// Means over the samples where each metric is defined (`stop` unused).
    pub mean: Metrics,
    /// Samples that produced no asset.
    pub failed: usize,
    /// Of the decodes that report a stop, how many chose `<EOS>`, and of how
    /// many (`None` where the method reports none).
    pub eos: Option<(usize, usize)>,
    /// Of the bridges, how many are valid structures, and of how many
    /// (`None` for plants).
    pub valid: Option<(usize, usize)>,
}

/// The ground truth of one seed, prepared once for every method.
struct Truth {
    graph: Box<ProcGraph>,
    input: Vec<u8>,
    rgb: Vec<[u8; 3]>,
    surface: Vec<Vec3>,
    mask: Vec<bool>,
    luma: Vec<f64>,
    render: Vec<[u8; 3]>,
}

/// A predicted asset's render and surface.
struct Asset {
    surface: Vec<Vec3>,
    mask: Vec<bool>,
    luma: Vec<f64>,
    render: Vec<[u8; 3]>,
}

fn asset(mesh: &Mesh, seed: u64) -> Asset {
    let mut surface = chamfer::surface_samples(mesh, SURFACE_SAMPLES, seed);
    chamfer::normalise_unit_cube(&mut surface);
    let r = render(mesh, &RenderOptions::studio(RENDER_SIDE));
    Asset {
        surface,
        mask: r.mask(),
        luma: ssim::luma(&r.rgb),
        render: r.rgb,
    }
}

fn truth(category: Category, seed: u64) -> Result<Truth> {
    let s = dataset::sample(category, seed, RENDER_SIDE)?;
    let a = asset(&decode(&s.graph, &DecodeOptions::auto()), seed);
    Ok(Truth {
        input: s.image.model_input().into_iter().flatten().collect(),
        rgb: s.image.rgb.clone(),
        graph: s.graph,
        surface: a.surface,
        mask: a.mask,
        luma: a.luma,
        render: a.render,
    })
}

/// Scores `pred` against `gt` (everything but the time).
fn score(pred: &ProcGraph, pred_asset: &Asset, gt: &Truth) -> Metrics {
    let (cd_sq, cd) = chamfer::chamfer(&pred_asset.surface, &gt.surface).unwrap_or((f64::NAN, f64::NAN));
    let verts = |g: &ProcGraph| -> Vec<Vec3> { g.nodes().iter().map(|n| Vec3::from(n.pos)).collect() };
    let graph_cd = chamfer::chamfer(&verts(pred), &verts(&gt.graph)).map_or(f64::NAN, |c| c.1);
    let (mut both, mut drawn, mut target) = (0u64, 0u64, 0u64);
    for (&p, &t) in pred_asset.mask.iter().zip(&gt.mask) {
        both += (p && t) as u64;
        drawn += p as u64;
        target += t as u64;
    }
    let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    Metrics {
        cd_sq,
        cd,
        graph_cd,
        topo: topo::topo_sim(pred, &gt.graph),
        iou: ratio(both, drawn + target - both),
        precision: ratio(both, drawn),
        recall: ratio(both, target),
        ssim: ssim::ssim(&pred_asset.luma, &gt.luma, RENDER_SIDE as usize).unwrap_or(f64::NAN),
        seconds: 0.0,
        edges: pred.edges().len(),
        stop: None,
        valid_bridge: (pred.category() == Category::Bridge).then(|| BridgeStructure::of(pred).is_valid()),
    }
}

/// One seed's results: per method, the graph's render and its scores.
struct SeedResult {
    seed: u64,
    truth_rgb: Vec<[u8; 3]>,
    truth_render: Vec<[u8; 3]>,
    rows: Vec<(Method, Vec<[u8; 3]>, Metrics)>,
    /// The seed's part of the results page (the first `page` seeds).
    page: Option<page::PageSeed>,
}

/// Runs `method` on one seed: the graph, the seconds it took and, for the
/// prior's decodes, why they stopped.
fn reconstruct_one(
    method: Method,
    mcts: &MctsConfig,
    category: Category,
    model: &Model<'_>,
    bank: Option<&Bank<'_>>,
    gt: &Truth,
    seed: u64,
) -> Result<(Box<ProcGraph>, f64, Option<Stop>)> {
    let start = Instant::now();
    // The fitted methods are the unfitted ones with the neighbour chosen by
    // the fit and the graph fitted afterwards, as `reconstruct` runs them.
    let fit = method.base().map(|_| FitConfig::for_category(category));
    let run = |input: &[u8], core: CoreMethod, seed: u64| -> Result<(Box<ProcGraph>, Option<Stop>)> {
        // The neighbour is retrieved from the input (a zero image, the
        // prior's, reads none).
        let neighbour = match bank {
            Some(b) if input.iter().any(|&v| v != 0) => {
                crate::reconstruct::neighbour_of(model, Some(b), input, &core, fit.as_ref())?
            }
            _ => Vec::new(),
        };
        let (graph, outcome) = run_model_watched(
            model,
            input,
            &neighbour,
            category,
            &core,
            seed,
            Kernel::detect(),
            fit.as_ref(),
            &mut |_| {},
        )?;
        Ok((graph, outcome.stop))
    };
    let (graph, stop) = match method {
        Method::WithoutMcts | Method::WithoutMctsFit => run(&gt.input, CoreMethod::Prior(SamplerConfig::GREEDY), 0)?,
        Method::WithMcts | Method::WithMctsFit => run(&gt.input, CoreMethod::Mcts(*mcts), seed)?,
        Method::Prior => run(
            &vec![0u8; gt.input.len()],
            CoreMethod::Prior(SamplerConfig::SEARCH),
            seed,
        )?,
        Method::Retrieval => {
            let bank = bank.context("retrieval needs its bank")?;
            let nearest = crate::bank::nearest(bank, &gt.input, None).context("the retrieval bank is empty")?;
            (crate::bank::graph(bank, nearest.index)?, None)
        }
        Method::RetrievalFit => {
            let bank = bank.context("retrieval needs its bank")?;
            let cfg = FitConfig::for_category(category);
            let (_, graph) =
                crate::reconstruct::nearest_fitted(bank, &gt.input, &cfg)?.context("the retrieval bank is empty")?;
            (graph, None)
        }
    };
    Ok((graph, start.elapsed().as_secs_f64(), stop))
}

/// Runs the evaluation and writes the report; returns the mean metrics per
/// method.
pub fn run(o: &EvalOptions) -> Result<Vec<Summary>> {
    if o.limit == 0 {
        bail!("--limit must be at least 1");
    }
    let bytes = std::fs::read(&o.model).with_context(|| format!("{}: cannot read the model", o.model.display()))?;
    let model = Model::load(&bytes, Some(o.category)).map_err(|e| anyhow::anyhow!("{}: {e}", o.model.display()))?;
    let seeds: Vec<u64> = o.split.seeds().skip(o.first as usize).take(o.limit).collect();
    if seeds.is_empty() {
        bail!(
            "no seeds: the split has {} and {} are skipped",
            o.split.seeds().count(),
            o.first
        );
    }
    let reads =
        (model.config().retrieves() || (o.mcts.copy && o.methods.contains(&Method::WithMcts))) && !o.no_neighbour;
    // The bank beside the model when the model or the search reads one and
    // it exists; otherwise one is built (both baseline and method use it).
    let bank_file = o.bank_file.clone().or_else(|| {
        let beside = crate::reconstruct::default_bank(&o.model, o.category);
        (reads && beside.exists()).then_some(beside)
    });
    let bank_bytes = match (&bank_file, o.methods.contains(&Method::Retrieval) || reads) {
        (_, false) => None,
        (Some(path), true) => Some(crate::bank::BankBytes::read(path)?),
        (None, true) => {
            eprintln!(
                "building the retrieval bank: {} training samples, masks {}²",
                o.bank, o.bank_side
            );
            Some(crate::bank::BankBytes {
                bytes: crate::bank::build(o.category, o.bank, o.bank_side)?,
                source: "the built retrieval bank".to_string(),
            })
        }
    };
    let bank = bank_bytes.as_ref().map(|b| b.parse(o.category)).transpose()?;
    // The model reads its neighbour from the bank unless told not to.
    let model_bank = if reads { bank.as_ref() } else { None };
    let bar = crate::progress::bar(seeds.len() as u64, &format!("eval {}", o.category.name()));
    let results: Vec<SeedResult> = seeds
        .par_iter()
        .enumerate()
        .map(|(i, &seed)| -> Result<SeedResult> {
            let gt = truth(o.category, seed)?;
            let on_page = i < o.page;
            let mut assets = Vec::new();
            if on_page {
                let mesh = decode(&gt.graph, &DecodeOptions::auto());
                assets.push(("ground truth".to_string(), crate::mesh::export::glb(&mesh)));
            }
            let mut rows = Vec::new();
            for &m in o.methods.iter().filter(|m| m.base().is_none()) {
                let bank = if m == Method::Retrieval {
                    bank.as_ref()
                } else {
                    model_bank
                };
                let (graph, seconds, stop) = reconstruct_one(m, &o.mcts, o.category, &model, bank, &gt, seed)?;
                // A fitted method whose neighbour is the nearest mask's fits
                // this method's graph; one that chooses its neighbour
                // otherwise (among several, or of the prior's family) runs
                // afresh.
                let fitted = match m.fitted().filter(|f| o.methods.contains(f)) {
                    Some(f) if FitConfig::for_category(o.category).chooses_neighbour() => {
                        let (g, s, _) = reconstruct_one(f, &o.mcts, o.category, &model, bank, &gt, seed)?;
                        Some((f, g, s))
                    }
                    Some(f) => {
                        let start = Instant::now();
                        let mut g = graph.clone();
                        crate::reconstruct::fit_graph(&gt.input, &mut g)?;
                        Some((f, g, seconds + start.elapsed().as_secs_f64()))
                    }
                    None => None,
                };
                for (m, graph, seconds) in std::iter::once((m, graph, seconds)).chain(fitted) {
                    let mesh = decode(&graph, &DecodeOptions::auto());
                    let a = asset(&mesh, seed);
                    if on_page {
                        assets.push((m.name().to_string(), crate::mesh::export::glb(&mesh)));
                    }
                    let mut metrics = score(&graph, &a, &gt);
                    metrics.seconds = seconds;
                    metrics.stop = if m.base().is_none() { stop } else { None };
                    rows.push((m, a.render, metrics));
                }
            }
            bar.inc(1);
            let page = if on_page {
                Some(page::PageSeed {
                    seed,
                    input_png: crate::imageio::png_rgb(RENDER_SIDE, RENDER_SIDE, &gt.rgb)?,
                    assets,
                })
            } else {
                None
            };
            Ok(SeedResult {
                seed,
                truth_rgb: gt.rgb,
                truth_render: gt.render,
                rows,
                page,
            })
        })
        .collect::<Result<_>>()?;
    bar.finish();
    let means = summarise(&o.methods, &results);
    let fitted = FitConfig::for_category(o.category);
    let any_fitted = o.methods.iter().any(|m| m.base().is_some());
    let of_family = if fitted.family {
        " of the family the prior decodes"
    } else {
        ""
    };
    let fitted_choice = if !any_fitted || !fitted.chooses_neighbour() {
        String::new()
    } else if fitted.rank == procgen3d_core::fit::Rank::Medoid {
        format!(
            "; the fitted methods' neighbour is the medoid of the shapes of the {} nearest samples{of_family}",
            fitted.candidates
        )
    } else {
        format!(
            "; the fitted methods' neighbour is the best fitted of the {} nearest samples{of_family}",
            fitted.candidates
        )
    };
    let fitted_choice = if any_fitted && fitted.share != 1.0 {
        format!("{fitted_choice}; the fit keeps {} of its moves", fitted.share)
    } else {
        fitted_choice
    };
    let bank_note = match (&bank, &bank_bytes) {
        (Some(b), Some(bytes)) => format!(
            "{} ({} samples, masks {}²); the model {}{}",
            bytes.source,
            b.len(),
            b.side(),
            if reads {
                "reads its nearest sample as its neighbour"
            } else {
                "reads no neighbour"
            },
            if reads { fitted_choice.as_str() } else { "" }
        ),
        _ => "none".to_string(),
    };
    write_report(o, &bank_note, &results, &means)?;
    Ok(means)
}

/// The one-line JSON of `eval --json`: the run and each method's means.
pub fn summary_json(o: &EvalOptions, means: &[Summary]) -> String {
    let num = |v: f64| {
        if v.is_finite() {
            serde_json::json!(v)
        } else {
            serde_json::Value::Null
        }
    };
    let methods: Vec<serde_json::Value> = means
        .iter()
        .map(|m| {
            serde_json::json!({
                "method": m.method.name(),
                "cd_sq": num(m.mean.cd_sq),
                "cd": num(m.mean.cd),
                "graph_cd": num(m.mean.graph_cd),
                "topo_sim": num(m.mean.topo),
                "iou": num(m.mean.iou),
                "ssim": num(m.mean.ssim),
                "seconds": num(m.mean.seconds),
                "failed": m.failed,
                "eos": m.eos.map(|(n, of)| serde_json::json!([n, of])),
                "valid_bridges": m.valid.map(|(n, of)| serde_json::json!([n, of])),
            })
        })
        .collect();
    let first = o.split.seeds().start + o.first;
    serde_json::json!({
        "category": o.category.name(),
        "seeds": [first, first + o.limit as u64],
        "model": o.model.display().to_string(),
        "report": o.report.display().to_string(),
        "methods": methods,
    })
    .to_string()
}

/// Means per method over the samples where the metric is defined, how many
/// samples produced no asset, and how many decodes chose `<EOS>`.
fn summarise(methods: &[Method], results: &[SeedResult]) -> Vec<Summary> {
    methods
        .iter()
        .map(|&m| {
            let rows: Vec<&Metrics> = results
                .iter()
                .flat_map(|r| r.rows.iter().filter(|x| x.0 == m).map(|x| &x.2))
                .collect();
            let mean = |f: &dyn Fn(&Metrics) -> f64| {
                let v: Vec<f64> = rows.iter().map(|r| f(r)).filter(|x| x.is_finite()).collect();
                if v.is_empty() {
                    f64::NAN
                } else {
                    v.iter().sum::<f64>() / v.len() as f64
                }
            };
            let failed = rows.iter().filter(|r| !r.cd.is_finite()).count();
            let stops: Vec<Stop> = rows.iter().filter_map(|r| r.stop).collect();
            let eos = (!stops.is_empty()).then(|| (stops.iter().filter(|&&s| s == Stop::Eos).count(), stops.len()));
            let bridges: Vec<bool> = rows.iter().filter_map(|r| r.valid_bridge).collect();
            let valid = (!bridges.is_empty()).then(|| (bridges.iter().filter(|&&v| v).count(), bridges.len()));
            let mean = Metrics {
                cd_sq: mean(&|r| r.cd_sq),
                cd: mean(&|r| r.cd),
                graph_cd: mean(&|r| r.graph_cd),
                topo: mean(&|r| r.topo),
                iou: mean(&|r| r.iou),
                precision: mean(&|r| r.precision),
                recall: mean(&|r| r.recall),
                ssim: mean(&|r| r.ssim),
                seconds: mean(&|r| r.seconds),
                edges: mean(&|r| r.edges as f64).round() as usize,
                stop: None,
                valid_bridge: None,
            };
            Summary {
                method: m,
                mean,
                failed,
                eos,
                valid,
            }
        })
        .collect()
}

/// The Markdown table of `summaries` (one row per method). The `<EOS>`
/// column counts the prior's decodes that ended in `<EOS>` rather than at a
/// limit; for bridges a last column counts the valid structures.
pub fn table(summaries: &[Summary]) -> String {
    let bridges = summaries.iter().any(|x| x.valid.is_some());
    let mut s = String::from(
        "| method | CD² ×10³ ↓ | CD ↓ | graph CD ↓ | Topo-Sim ↑ | IoU ↑ | precision | recall | SSIM ↑ | s / sample | edges | failed | `<EOS>` |",
    );
    s.push_str(if bridges { " valid bridges |\n" } else { "\n" });
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    s.push_str(if bridges { "---|\n" } else { "\n" });
    for x in summaries {
        let (m, r) = (x.method, &x.mean);
        let eos = x.eos.map_or("—".to_string(), |(e, n)| format!("{e}/{n}"));
        let valid = match (bridges, x.valid) {
            (false, _) => String::new(),
            (true, Some((v, n))) => format!(" {v}/{n} |"),
            (true, None) => " — |".to_string(),
        };
        let _ = writeln!(
            s,
            "| {} | {:.3} | {:.4} | {:.4} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} | {} |{valid}",
            m.name(),
            r.cd_sq * 1e3,
            r.cd,
            r.graph_cd,
            r.topo,
            r.iou,
            r.precision,
            r.recall,
            r.ssim,
            r.seconds,
            r.edges,
            x.failed,
            eos
        );
    }
    s
}

/// The `stop` column of `results.csv`: `eos`, `full` or `stuck` for a
/// prior's decode, empty for the search and retrieval.
fn stop_name(stop: Option<Stop>) -> &'static str {
    stop.map_or("", Stop::name)
}

fn write_report(o: &EvalOptions, bank_note: &str, results: &[SeedResult], means: &[Summary]) -> Result<()> {
    let split = match o.split {
        Split::Train => "train",
        Split::Val => "val",
        Split::Test => "test",
    };
    let first = o.split.seeds().start + o.first;
    let c = &o.mcts;
    let mut md = format!(
        "# Evaluation: {} ({} split, seeds {}–{})\n\nModel `{}`; {} surface samples per asset; renders {}²; retrieval bank: {}; MCTS c {}, λ {}, L {}, ratio {}, {} candidates, top-k {}, top-p {}, {} nodes, copy and edit {}.\n\n",
        o.category.name(),
        split,
        first,
        first + results.len() as u64 - 1,
        o.model.display(),
        SURFACE_SAMPLES,
        RENDER_SIDE,
        bank_note,
        c.exploration,
        c.lambda,
        c.rollout,
        c.ratio,
        c.candidates,
        c.top_k,
        c.top_p,
        c.nodes,
        if c.copy {
            format!("on (edit margin {})", c.edit_margin)
        } else {
            "off".to_string()
        }
    );
    md.push_str(&table(means));
    // The grid's columns are each seed's rows, in their order: every method
    // followed by its fitted variant (not the order methods were asked in).
    md.push_str("\n`grid.png`: input | ground truth | ");
    let columns: Vec<&str> = match results.first() {
        Some(r) => r.rows.iter().map(|(m, _, _)| m.name()).collect(),
        None => o.methods.iter().map(|m| m.name()).collect(),
    };
    md.push_str(&columns.join(" | "));
    md.push_str("; per-seed figures in `results.csv`");
    // The per-seed plot compares each method with retrieval's.
    let per_seed_plot = o.methods.contains(&Method::Retrieval) && o.methods.len() > 1;
    if per_seed_plot {
        md.push_str(", and `cd_per_seed.png`: each method's CD² of a seed against retrieval's");
    }
    md.push_str(".\n");
    if o.page > 0 {
        md.push_str("\n`index.html`: this table and the first seeds' input, ground truth and assets in interactive 3D (opens offline).\n");
    }
    let mut csv = String::from(
        "seed,method,cd_sq,cd,graph_cd,topo_sim,iou,precision,recall,ssim,seconds,edges,stop,valid_bridge\n",
    );
    for r in results {
        for (m, _, x) in &r.rows {
            let _ = writeln!(
                csv,
                "{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4},{},{},{}",
                r.seed,
                m.name(),
                x.cd_sq,
                x.cd,
                x.graph_cd,
                x.topo,
                x.iou,
                x.precision,
                x.recall,
                x.ssim,
                x.seconds,
                x.edges,
                stop_name(x.stop),
                x.valid_bridge.map_or("", |v| if v { "1" } else { "0" })
            );
        }
    }
    // Grid: input | ground truth | each method.
    let side = RENDER_SIDE as usize;
    let cols = 2 + o.methods.len();
    let rows = results.len().min(o.grid_rows.max(1));
    let (w, h) = (cols * side, rows * side);
    let mut grid = vec![[255u8; 3]; w * h];
    for (row, r) in results.iter().take(rows).enumerate() {
        let mut panels: Vec<&[[u8; 3]]> = vec![&r.truth_rgb, &r.truth_render];
        panels.extend(r.rows.iter().map(|x| x.1.as_slice()));
        for (col, p) in panels.into_iter().enumerate() {
            for y in 0..side {
                for x in 0..side {
                    grid[(row * side + y) * w + col * side + x] = p[y * side + x];
                }
            }
        }
    }
    std::fs::create_dir_all(&o.report).with_context(|| format!("cannot create {}", o.report.display()))?;
    crate::imageio::write_rgb(&o.report.join("grid.png"), w as u32, h as u32, &grid)?;
    crate::fsio::write_atomic(&o.report.join("results.csv"), csv.as_bytes())?;
    if per_seed_plot {
        crate::plot::per_seed(&o.report.join("results.csv"), &o.report.join("cd_per_seed.png"))?;
    }
    if o.page > 0 {
        let seeds: Vec<&page::PageSeed> = results.iter().filter_map(|r| r.page.as_ref()).collect();
        let title = format!(
            "procgen3d eval: {} ({split} seeds {first}–{})",
            o.category.name(),
            first + results.len() as u64 - 1
        );
        let intro = format!(
            "Model {}; retrieval bank: {bank_note}. Means over {} seeds; the first {} in 3D below.",
            o.model.display(),
            results.len(),
            seeds.len()
        );
        page::write(&o.report, &title, &intro, &table(means), &seeds)?;
    }
    crate::fsio::write_atomic(&o.report.join("report.md"), md.as_bytes())
}
