//! The `procgen3d` command line (DESIGN §11). Each subcommand is a thin shell
//! over the library: parse arguments, read inputs, call, write outputs
//! atomically. Errors name the input and exit non-zero.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Parser, Subcommand, ValueEnum};
use procgen3d_core::graph::Category;
use procgen3d_core::tokens::Order;

use crate::commands;
use crate::dataset::Split;

/// Image-to-3D reconstruction through procedural graphs.
#[derive(Debug, Parser)]
#[command(name = "procgen3d", version, about)]
pub struct Cli {
    /// No progress on standard error and no human summary on standard
    /// output (errors still go to standard error; `--json` still prints).
    #[arg(long, global = true)]
    pub quiet: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Plot a training log's loss against the step, or an evaluation's
    /// Chamfer distance per seed against retrieval's (what `train` and
    /// `eval --report` draw, from their CSV files).
    Plot(PlotArgs),
    /// Measure a model's card figures on validation seeds: validation loss
    /// and slot accuracy, int8 agreement with the float network, how many
    /// greedy decodes end and their silhouette IoU.
    ModelCard(ModelCardArgs),
    /// Print the token stream S(G) of a graph.
    Tokenize(TokenizeArgs),
    /// Turn a token stream back into a graph.
    Detokenize(DetokenizeArgs),
    /// Write dataset samples: image, mask, graph and tokens per seed.
    Generate(GenerateArgs),
    /// Render a graph's asset under the canonical camera.
    Render(RenderArgs),
    /// Decode a graph into a mesh (GLB, OBJ or PLY by extension).
    Mesh(MeshArgs),
    /// Render the sample gallery: per category, samples as image, mask and a second view.
    Gallery(GalleryArgs),
    /// Draw a graph's silhouette with the core rasterizer.
    Silhouette(SilhouetteArgs),
    /// Build a retrieval bank: the first training samples' reduced masks
    /// and token streams, for `eval --bank-file` and the core's retrieval.
    Bank(BankArgs),
    /// Solve a CEM topology (the `input` of a reference file, or a bare input object).
    Cem(CemArgs),
    /// Reconstruct a procedural graph and its asset from a picture.
    Reconstruct(ReconstructArgs),
    /// Train a category's model (resumable).
    Train(TrainArgs),
    /// Export a float checkpoint to an int8 model file.
    Export(ExportArgs),
    /// Score reconstructions of held-out samples against their ground truth
    /// (always without MCTS; with --mcts and baselines as asked).
    Eval(EvalArgs),
    /// Turn the firmware simulator's output into a graph JSON and a PNG.
    FirmwareOut(FirmwareOutArgs),
    /// Throughput figures of the hot paths.
    Bench(BenchArgs),
}

/// Arguments of `procgen3d plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Which plot.
    #[arg(value_enum)]
    pub kind: PlotKind,
    /// The CSV: `train.csv` for `loss`, an eval's `results.csv` for `seeds`.
    pub csv: PathBuf,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `procgen3d model-card`.
#[derive(Debug, Args)]
pub struct ModelCardArgs {
    /// The model's folder (checkpoint.safetensors and model.pg3d).
    pub dir: PathBuf,
    /// Validation seeds to measure on.
    #[arg(long, default_value_t = 50)]
    pub seeds: u64,
    /// Pictures of this category (default: the model's; leafy_tree runs
    /// the tree model on leafy pictures).
    #[arg(long, value_enum)]
    pub category: Option<CategoryArg>,
}

/// Arguments of `procgen3d tokenize`.
#[derive(Debug, Args)]
pub struct TokenizeArgs {
    /// Graph JSON file.
    pub graph: PathBuf,
    /// Edge order (default: dfs for plants, bfs for bridges).
    #[arg(long, value_enum)]
    pub order: Option<OrderArg>,
    /// Write the stream to this file instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Arguments of `procgen3d detokenize`.
#[derive(Debug, Args)]
pub struct DetokenizeArgs {
    /// Token stream in text form (as printed by `tokenize`).
    pub tokens: PathBuf,
    /// Category of the stream.
    #[arg(long, value_enum)]
    pub category: CategoryArg,
    /// Output graph JSON file.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `procgen3d generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Category.
    #[arg(long, value_enum)]
    pub category: CategoryArg,
    /// Number of samples.
    #[arg(long)]
    pub count: u64,
    /// Offset of the first seed within the split.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Split whose seeds to use.
    #[arg(long, value_enum, default_value = "train")]
    pub split: SplitArg,
    /// Image size in pixels.
    #[arg(long, default_value_t = 128)]
    pub size: u32,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `procgen3d render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Graph JSON file.
    pub graph: PathBuf,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the object mask.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Add leaves (trees).
    #[arg(long)]
    pub leafy: bool,
    /// Image size in pixels.
    #[arg(long, default_value_t = 128)]
    pub size: u32,
    /// Random background and light from this seed (default: studio light).
    #[arg(long)]
    pub seed: Option<u64>,
}

/// Arguments of `procgen3d mesh`.
#[derive(Debug, Args)]
pub struct MeshArgs {
    /// Graph JSON file.
    pub graph: PathBuf,
    /// Output mesh.
    #[arg(long)]
    pub out: PathBuf,
    /// Add leaves (trees).
    #[arg(long)]
    pub leafy: bool,
}

/// Arguments of `procgen3d gallery`.
#[derive(Debug, Args)]
pub struct GalleryArgs {
    /// Output PNG.
    #[arg(long, default_value = "docs/gallery.png")]
    pub out: PathBuf,
    /// Samples per category.
    #[arg(long, default_value_t = 8)]
    pub per_category: u64,
}

/// Arguments of `procgen3d silhouette`.
#[derive(Debug, Args)]
pub struct SilhouetteArgs {
    /// Graph JSON file.
    pub graph: PathBuf,
    /// Output mask PNG.
    #[arg(long)]
    pub out: PathBuf,
    /// Side in pixels.
    #[arg(long, default_value_t = 128)]
    pub size: u32,
}

/// Arguments of `procgen3d bank`.
#[derive(Debug, Args)]
pub struct BankArgs {
    /// Category.
    #[arg(long, value_enum)]
    pub category: CategoryArg,
    /// Training samples, from seed 0.
    #[arg(long, default_value_t = 2000)]
    pub count: usize,
    /// Side of the reduced masks (8 to 128, a power of two).
    #[arg(long, default_value_t = crate::bank::DEFAULT_SIDE)]
    pub side: usize,
    /// Edge order of the streams: a model trained with `train --order`
    /// copies its neighbour in its own order. [default: the category's,
    /// dfs for plants, bfs for bridges]
    #[arg(long, value_enum)]
    pub order: Option<OrderArg>,
    /// Output bank file.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `procgen3d cem`.
#[derive(Debug, Args)]
pub struct CemArgs {
    /// Topology JSON.
    pub topology: PathBuf,
    /// Output form JSON (node_xyz, reaction_forces, edges, iterations_t).
    #[arg(long)]
    pub out: PathBuf,
    /// Most sweeps, as compas_cem's `tmax` (default: the file's, else 100).
    #[arg(long)]
    pub tmax: Option<usize>,
    /// Convergence threshold on the summed node displacement of a sweep,
    /// checked from the second sweep (t = 1) on, as compas_cem's `eta`
    /// (default: the file's, else 1e-6).
    #[arg(long)]
    pub eta: Option<f64>,
}

/// Arguments of `procgen3d export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// checkpoint.safetensors.
    pub checkpoint: PathBuf,
    /// Output model file.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the checkpoint here without its optimiser moments
    /// (what a shipped model keeps when no run continues from it).
    #[arg(long)]
    pub weights_only: Option<PathBuf>,
}

/// Arguments of `procgen3d firmware-out`.
#[derive(Debug, Args)]
pub struct FirmwareOutArgs {
    /// The firmware's standard output, saved to a file.
    pub input: PathBuf,
    /// Output graph JSON.
    #[arg(long)]
    pub graph: Option<PathBuf>,
    /// Output PNG of its framebuffer.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

/// Arguments of `procgen3d bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Samples per category for the generate figure.
    #[arg(long, default_value_t = 40)]
    pub samples: u64,
}

/// Overrides of the search's settings (defaults: `MctsConfig::for_category`).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct MctsArgs {
    /// UCB exploration constant c.
    #[arg(long = "mcts-c")]
    pub exploration: Option<f32>,
    /// Precision weight λ of the overlap reward.
    #[arg(long = "mcts-lambda")]
    pub lambda: Option<f32>,
    /// Rollout length L in edges.
    #[arg(long = "mcts-rollout")]
    pub rollout: Option<u16>,
    /// Simulations per distinct root candidate.
    #[arg(long = "mcts-ratio")]
    pub ratio: Option<u16>,
    /// Draws per expansion (most children per state).
    #[arg(long = "mcts-candidates")]
    pub candidates: Option<u8>,
    /// Arena nodes per committed edge.
    #[arg(long = "mcts-nodes")]
    pub nodes: Option<u32>,
    /// Copy and edit the retrieved neighbour (`true`/`false`; needs a
    /// bank): offer its next edge at every expansion and complete each
    /// simulation by copying the rest of it.
    #[arg(long = "mcts-copy")]
    pub copy: Option<bool>,
    /// How much better than copying an edit must score to be committed.
    #[arg(long = "mcts-edit-margin")]
    pub edit_margin: Option<f32>,
    /// Keep the committed child's subtree for the next edge's search
    /// (`true`/`false`): its visits count towards the next budget.
    #[arg(long = "mcts-keep-subtree")]
    pub keep_subtree: Option<bool>,
    /// Parts each decision's root children are dealt into, searched one
    /// after another or, with --threads 2, on both cores (the same graph).
    #[arg(long = "mcts-parts", value_parser = clap::value_parser!(u8).range(1..))]
    pub parts: Option<u8>,
    /// Simulations gathered per round with virtual loss, their rewards
    /// added together; with --threads 2 the second core plays them too
    /// whenever it is free (the same graph).
    #[arg(long = "mcts-batch", value_parser = clap::value_parser!(u8).range(1..=16))]
    pub batch: Option<u8>,
}

impl MctsArgs {
    /// `base` with the overrides applied.
    pub fn apply(&self, base: procgen3d_core::mcts::MctsConfig) -> procgen3d_core::mcts::MctsConfig {
        procgen3d_core::mcts::MctsConfig {
            exploration: self.exploration.unwrap_or(base.exploration),
            lambda: self.lambda.unwrap_or(base.lambda),
            rollout: self.rollout.unwrap_or(base.rollout),
            ratio: self.ratio.unwrap_or(base.ratio),
            candidates: self.candidates.unwrap_or(base.candidates),
            nodes: self.nodes.unwrap_or(base.nodes),
            copy: self.copy.unwrap_or(base.copy),
            edit_margin: self.edit_margin.unwrap_or(base.edit_margin),
            keep_subtree: self.keep_subtree.unwrap_or(base.keep_subtree),
            parts: self.parts.unwrap_or(base.parts),
            batch: self.batch.unwrap_or(base.batch),
            ..base
        }
    }
}

/// `--baseline` values.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum BaselineArg {
    /// The prior sampled without the picture.
    Prior,
    /// The training sample with the most similar mask.
    Retrieval,
}

/// `--split` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SplitArg {
    /// Seeds 0–9499.
    Train,
    /// Seeds 9500–9599.
    Val,
    /// Seeds 9600–9999.
    Test,
}

impl From<SplitArg> for Split {
    fn from(s: SplitArg) -> Split {
        match s {
            SplitArg::Train => Split::Train,
            SplitArg::Val => Split::Val,
            SplitArg::Test => Split::Test,
        }
    }
}

/// What `plot` draws.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum PlotKind {
    /// A training log's loss curve (`train.csv`).
    Loss,
    /// An evaluation's CD² per seed against retrieval's (`results.csv`).
    Seeds,
}

#[derive(Debug, Args)]
pub struct ReconstructArgs {
    /// Input image (PNG or JPEG; the alpha channel is the mask unless --mask).
    pub image: PathBuf,
    /// Object mask (white = object).
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Category.
    #[arg(long, value_enum, default_value = "cactus")]
    pub category: CategoryArg,
    /// Model file (default: the category's model from $PROCGEN3D_MODELS,
    /// then models/ beside the executable, then ./models).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Retrieval bank a retrieval-augmented model reads its neighbour
    /// and a copying search copies from (default: CATEGORY.pgbk beside
    /// the model).
    #[arg(long)]
    pub bank: Option<PathBuf>,
    /// Steer the prior with MCTS towards the mask (silhouette overlap).
    #[arg(long)]
    pub mcts: bool,
    /// Search settings.
    #[command(flatten)]
    pub search: MctsArgs,
    /// Seed of the search, or, without --mcts, sample with it (top-k 50,
    /// top-p 0.95) instead of decoding greedily.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output mesh (GLB, OBJ or PLY).
    #[arg(long)]
    pub out_mesh: Option<PathBuf>,
    /// Output graph JSON.
    #[arg(long)]
    pub out_graph: Option<PathBuf>,
    /// Output preview PNG (input | silhouette over input | asset).
    #[arg(long)]
    pub preview: Option<PathBuf>,
    /// Print the result as one line of JSON (for scripts and regression
    /// suites) instead of the human summary.
    #[arg(long)]
    pub json: bool,
    /// Threads the reconstruction runs on (default: every core; it uses at
    /// most two: the second searches ahead on the edge the first is likely
    /// to commit, and draws the fit's next trial while the first draws
    /// one). The graph does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Keep the graph as the prior or the search drew it: no silhouette fit
    /// of its branches and vertices to the mask afterwards, and the
    /// neighbour is the nearest mask (not chosen by the fit or the prior's
    /// family).
    #[arg(long)]
    pub no_fit: bool,
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Category.
    #[arg(long, value_enum)]
    pub category: CategoryArg,
    /// Output folder (checkpoint.safetensors, train.csv, model.pg3d).
    #[arg(long)]
    pub out: PathBuf,
    /// Total optimiser steps (with --resume, a larger value than the
    /// checkpoint's extends its schedule: a warm restart of the cosine).
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Sequences per step [default: 16; on --resume, the checkpoint's].
    #[arg(long)]
    pub batch: Option<usize>,
    /// Peak learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f32,
    /// Continue from the folder's checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Steps between checkpoints and validations [default: 50; on
    /// --resume, the checkpoint's].
    #[arg(long)]
    pub every: Option<u64>,
    /// Stop after this many steps (checkpointed; continue with --resume).
    #[arg(long)]
    pub stop_after: Option<u64>,
    /// Model width d (default: the category's size; the FFN is 4·d).
    /// Ignored when resuming: the checkpoint fixes the sizes.
    #[arg(long)]
    pub width: Option<u16>,
    /// Decoder blocks (default: the category's size; ignored when resuming).
    #[arg(long)]
    pub layers: Option<u8>,
    /// Patch side in pixels of the picture encoder (default: the
    /// category's, 16; 8 reads the 128² picture as 256 patches instead of
    /// 64, issue 20's lever 3). With --init from another patch size the
    /// patch projection and the grid embeddings are resampled from the
    /// checkpoint's (`train::run::warm_start`). Ignored when resuming.
    #[arg(long)]
    pub patch: Option<u8>,
    /// Quantisation-aware training: take each step's gradients at the
    /// int8 rounding of the weights (straight-through), so the export
    /// is the network trained and validated; a checkpoint keeps it on
    /// for later resumes. Meant for a short fine-tune at the end.
    #[arg(long)]
    pub qat: bool,
    /// Input noise against exposure bias: the share of edges (0–1)
    /// whose input to the backbone has one vertex coordinate moved a
    /// bin, the targets kept true. [default: 0; on --resume, the
    /// checkpoint's]
    #[arg(long)]
    pub input_noise: Option<f64>,
    /// Rollouts per step beside the batch: training pictures decoded
    /// greedily by the model as it stands; each decode that runs past
    /// twice its true edge count (and 16) without `<EOS>` is trained on
    /// the stop alone, `<EOS>` from its prefix that best matches the
    /// mask on. Costs a greedy decode each. [default: 0; on --resume,
    /// the checkpoint's]
    #[arg(long)]
    pub rollouts: Option<usize>,
    /// A retrieval-augmented prior: the model reads up to this many
    /// edges of the nearest other bank sample between the picture and
    /// BOS (at most the category's edge limit; 0: the plain prior).
    /// Needs --bank. Ignored when resuming: the checkpoint fixes it.
    #[arg(long, default_value_t = 0)]
    pub neighbours: u16,
    /// Canvas feedback: every decision position also reads, per patch,
    /// what the graph drawn so far leaves uncovered of the mask and draws
    /// outside it (issue 20's lever 2; its projection starts at zero in a
    /// fine-tune from --init). Ignored when resuming: the checkpoint fixes
    /// it.
    #[arg(long)]
    pub canvas: bool,
    /// Aligned neighbour inputs (with --neighbours): every decision
    /// position also reads the neighbour's edge of the index it predicts,
    /// projected into its input (starting at zero in a fine-tune from
    /// --init), a copy path that needs no attention. Ignored when
    /// resuming: the checkpoint fixes it.
    #[arg(long)]
    pub aligned: bool,
    /// The bank file (`procgen3d bank`) a --neighbours model trains
    /// with; repeat it for the tree model's bare and leafy banks (each
    /// picture reads the bank of its kind). On --resume, the
    /// checkpoint's unless given.
    #[arg(long)]
    pub bank: Vec<PathBuf>,
    /// Share of sequences (0–1) trained without their neighbour, so the
    /// model also decodes without a bank. [default: 0.2; on --resume,
    /// the checkpoint's]
    #[arg(long)]
    pub neighbour_drop: Option<f64>,
    /// Share of the sequences with a neighbour (0–1) that read their own
    /// graph, disturbed (half of the vertices moved up to 4 bins, every
    /// edge in its place), instead of the nearest other bank
    /// sample: neighbours that fit, for the model to learn to copy.
    /// [default: 0; on --resume, the checkpoint's]
    #[arg(long)]
    pub neighbour_own: Option<f64>,
    /// How far an own neighbour (--neighbour-own) is also warped as a
    /// whole: each axis scaled about the centre by a factor within 1 ± W
    /// and shifted by up to W·64 bins, before its local moves — neighbours
    /// that differ as retrieved ones do, in span, height and place.
    /// [default: 0; on --resume, the checkpoint's]
    #[arg(long)]
    pub neighbour_warp: Option<f64>,
    /// Start from this checkpoint's weights (sizes too; its optimiser
    /// state is not used): a fine-tune, say a plain prior into a
    /// --neighbours one. Not with --width/--layers or --resume.
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Edge order of the training streams (the paper's ablation of DFS
    /// against BFS). [default: dfs for plants, bfs for bridges; on
    /// --resume, the checkpoint's]
    #[arg(long, value_enum)]
    pub order: Option<OrderArg>,
    /// Picture channels the model reads: `rgbm`, the masked colour
    /// picture and its mask, or `mask`, the mask alone (the paper's
    /// ablation of the input; the model's colour weights stay zero, so it
    /// ignores colour whatever picture it is given). [default: rgbm; on
    /// --resume, the checkpoint's]
    #[arg(long, value_enum)]
    pub picture: Option<PictureArg>,
}

/// `--picture` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PictureArg {
    /// The masked colour picture and its mask.
    Rgbm,
    /// The mask alone.
    Mask,
}

impl From<PictureArg> for crate::train::data::Picture {
    fn from(p: PictureArg) -> Self {
        match p {
            PictureArg::Rgbm => crate::train::data::Picture::Rgbm,
            PictureArg::Mask => crate::train::data::Picture::Mask,
        }
    }
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Category.
    #[arg(long, value_enum)]
    pub category: CategoryArg,
    /// Split to evaluate on.
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitArg,
    /// Samples from the start of the split.
    #[arg(long, default_value_t = 100)]
    pub limit: usize,
    /// Seeds A to B−1 instead (`A..B`, within the split).
    #[arg(long, conflicts_with = "limit")]
    pub seeds: Option<String>,
    /// Also evaluate with MCTS.
    #[arg(long)]
    pub mcts: bool,
    /// Search settings.
    #[command(flatten)]
    pub search: MctsArgs,
    /// Baselines to run on the same seeds (repeatable).
    #[arg(long, value_enum)]
    pub baseline: Vec<BaselineArg>,
    /// Model file (default: the category's model from $PROCGEN3D_MODELS,
    /// then models/ beside the executable, then ./models).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Training samples in the retrieval bank.
    #[arg(long, default_value_t = 2000)]
    pub bank: usize,
    /// Side of the bank's reduced masks (8 to 128, a power of two).
    #[arg(long, default_value_t = crate::bank::DEFAULT_SIDE)]
    pub bank_side: usize,
    /// Read the retrieval bank from this file (from `procgen3d bank`)
    /// instead of building it.
    #[arg(long)]
    pub bank_file: Option<PathBuf>,
    /// A retrieval-augmented model decodes with no neighbour (its
    /// no-bank mode: the neighbour's ablation).
    #[arg(long)]
    pub no_neighbour: bool,
    /// Threads the samples are spread over (default: every core); each
    /// sample's figures do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output folder: report.md, results.csv, grid.png, cd_per_seed.png
    /// and index.html (the results page, with its viewer).
    #[arg(long)]
    pub report: PathBuf,
    /// Seeds shown in interactive 3D on index.html (0: no page).
    #[arg(long, default_value_t = 3)]
    pub page: usize,
    /// Print the means as one line of JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also score each method's graph after the silhouette fit (rows
    /// "… + fit", from the same graphs).
    #[arg(long)]
    pub fit: bool,
}

/// `--order` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum OrderArg {
    /// Depth-first.
    Dfs,
    /// Breadth-first.
    Bfs,
}

impl From<OrderArg> for Order {
    fn from(o: OrderArg) -> Order {
        match o {
            OrderArg::Dfs => Order::Dfs,
            OrderArg::Bfs => Order::Bfs,
        }
    }
}

/// `--category` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum CategoryArg {
    /// Cacti.
    Cactus,
    /// Bare trees.
    Tree,
    /// Leafy trees.
    #[value(name = "leafy_tree", alias = "leafy-tree")]
    LeafyTree,
    /// Pine trees.
    Pine,
    /// Bridges.
    Bridge,
}

impl From<CategoryArg> for Category {
    fn from(c: CategoryArg) -> Category {
        match c {
            CategoryArg::Cactus => Category::Cactus,
            CategoryArg::Tree => Category::Tree,
            CategoryArg::LeafyTree => Category::LeafyTree,
            CategoryArg::Pine => Category::Pine,
            CategoryArg::Bridge => Category::Bridge,
        }
    }
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    let quiet = cli.quiet;
    crate::progress::set_quiet(quiet);
    match cli.command {
        Command::Plot(a) => match a.kind {
            PlotKind::Loss => crate::plot::loss_curve(&a.csv, &a.out),
            PlotKind::Seeds => crate::plot::per_seed(&a.csv, &a.out),
        },
        Command::ModelCard(a) => crate::card::model_card(&a.dir, a.seeds, a.category.map(Category::from)),
        Command::Tokenize(a) => commands::tokenize(&a.graph, a.order.map(Order::from), a.out.as_deref()),
        Command::Detokenize(a) => commands::detokenize(&a.tokens, a.category.into(), &a.out),
        Command::Generate(a) => commands::generate(a.category.into(), a.count, a.seed, a.split.into(), a.size, &a.out),
        Command::Render(a) => commands::render(&a.graph, &a.out, a.mask.as_deref(), a.leafy, a.size, a.seed),
        Command::Mesh(a) => commands::mesh(&a.graph, &a.out, a.leafy),
        Command::Gallery(a) => commands::gallery(&a.out, a.per_category),
        Command::Silhouette(a) => commands::silhouette(&a.graph, &a.out, a.size),
        Command::Bank(a) => commands::bank(a.category.into(), a.count, a.side, a.order.map(Order::from), &a.out),
        Command::Cem(a) => commands::cem(&a.topology, &a.out, a.tmax, a.eta),
        Command::Train(a) => crate::train::command::command(a),
        Command::Reconstruct(a) => crate::reconstruct::command::command(a, quiet),
        Command::Export(a) => commands::export(&a.checkpoint, &a.out, a.weights_only.as_deref()),
        Command::Eval(a) => crate::eval::command::command(a, quiet),
        Command::FirmwareOut(a) => commands::firmware_out(&a.input, a.graph.as_deref(), a.png.as_deref()),
        Command::Bench(a) => crate::bench::bench(a.samples),
    }
}
