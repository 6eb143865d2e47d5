//! `procgen3d reconstruct`: a photo (PNG or JPEG) and its object mask in,
//! a procedural graph, its asset and a preview out.
//!
//! The mask comes from the image's alpha channel, or from `--mask`; without
//! either the command says how to give one. The image is cropped to the
//! mask's bounding square with a 5% margin (the framing image-aligned
//! normalisation trains the model on), resized to 128×128, its background
//! zeroed, and decoded by the core with the category's model.

pub mod ahead;
pub mod batch;
pub mod command;
pub mod drawer;
pub mod medoid;
pub mod parts;
mod wait;

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use image::{imageops::FilterType, DynamicImage, GenericImageView, GrayImage, RgbImage};
use procgen3d_core::family::Family;
use procgen3d_core::fit::{fit, FitConfig, FitStats, Rank};
use procgen3d_core::graph::{Category, ProcGraph, MAX_NODES};
use procgen3d_core::mcts::{Buffers, MctsConfig, MctsStats, Node, States, MASK_WORDS};
use procgen3d_core::model::{Config, Decoder, LaneSizes, Lanes, Model, StateSizes, MAX_LANES};
use procgen3d_core::quant::Kernel;
use procgen3d_core::raster::Silhouette;
use procgen3d_core::reconstruct::{candidates, prior_family, refine_helped, retrieve_fitted_helped, Method, Outcome};
use procgen3d_core::retrieval::{words_for, Bank, Match, MAX_CANDIDATES};
use procgen3d_core::sample::SamplerConfig;
use procgen3d_core::tokens::Token;

use crate::graph_io::{write_graph, GraphFile};
use crate::mesh::{decode, export::write_mesh, DecodeOptions};
use crate::nn::OwnedWorkspace;
use crate::render::{render, RenderOptions};

/// A prepared model input: 128×128 RGB with the background zeroed, and the mask.
pub struct Input {
    /// 128×128×4 bytes (RGB, mask as 0/255).
    pub rgba: Vec<u8>,
    /// The cropped, resized RGB (for the preview).
    pub rgb: Vec<[u8; 3]>,
    /// The mask.
    pub mask: Vec<bool>,
}

/// Fewest mask pixels taken as an object: below this the crop would blow a
/// few stray pixels up to the whole frame.
pub const MIN_MASK_PIXELS: u64 = 16;

/// Largest side of an input image, in pixels.
pub const MAX_SIDE: u32 = 16384;

/// Largest decoded image, in bytes (the `image` crate's default allocation
/// limit): a header that promises more is refused before any pixel is read.
pub const MAX_DECODED_BYTES: u64 = 512 << 20;

/// Loads an image and its mask and frames them for the model.
pub fn prepare(image_path: &Path, mask_path: Option<&Path>) -> Result<Input> {
    let read = |path: &Path, what: &str| -> Result<(String, Vec<u8>)> {
        let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read the {what}", path.display()))?;
        Ok((path.display().to_string(), bytes))
    };
    let (image_name, image) = read(image_path, "image")?;
    let mask = mask_path.map(|m| read(m, "mask")).transpose()?;
    prepare_bytes(
        (&image_name, &image),
        mask.as_ref().map(|(name, bytes)| (name.as_str(), bytes.as_slice())),
    )
}

/// Decodes a PNG or JPEG from bytes (the format from its signature, not a
/// file name), within [`MAX_SIDE`] and [`MAX_DECODED_BYTES`].
fn decode_image(name: &str, bytes: &[u8], what: &str) -> Result<DynamicImage> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .with_context(|| format!("{name}: cannot read the {what}"))?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(MAX_DECODED_BYTES);
    reader.limits(limits);
    reader.decode().with_context(|| {
        format!("{name}: cannot read the {what} (PNG or JPEG expected, at most {MAX_SIDE} pixels a side)")
    })
}

/// [`prepare`] on bytes in memory: `(name, bytes)` of the image and of the
/// optional mask, the names only for messages. The path every `reconstruct`
/// takes, and the one the image fuzz target drives.
pub fn prepare_bytes(image: (&str, &[u8]), mask: Option<(&str, &[u8])>) -> Result<Input> {
    let (image_name, image_bytes) = image;
    let img = decode_image(image_name, image_bytes, "image")?;
    let (w, h) = img.dimensions();
    if w == 0 || h == 0 {
        bail!("{image_name}: image size {w}×{h} is not supported (1 to {MAX_SIDE} pixels a side)");
    }
    let mask_source = mask.map_or(image_name, |(name, _)| name);
    let mask: GrayImage = match mask {
        Some((name, bytes)) => {
            let mi = decode_image(name, bytes, "mask")?;
            if mi.dimensions() != (w, h) {
                bail!("{name}: mask is {}×{}, the image is {w}×{h}", mi.width(), mi.height());
            }
            mi.to_luma8()
        }
        None => {
            if !img.color().has_alpha() {
                bail!(
                    "{image_name}: no mask: give the object's mask as the image's alpha channel, or as a separate image with --mask MASK.png (white = object)"
                );
            }
            let rgba = img.to_rgba8();
            GrayImage::from_fn(w, h, |x, y| image::Luma([rgba.get_pixel(x, y)[3]]))
        }
    };
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0u32, 0u32);
    let mut area = 0u64;
    for (x, y, p) in mask.enumerate_pixels() {
        if p[0] >= 128 {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            area += 1;
        }
    }
    if x0 == u32::MAX {
        bail!("{mask_source}: the mask is empty (no pixel ≥ 128): nothing to reconstruct");
    }
    if area < MIN_MASK_PIXELS {
        bail!(
            "{mask_source}: the mask covers only {area} pixel(s), too little of an object to reconstruct (at least {MIN_MASK_PIXELS})"
        );
    }
    // Bounding square of the mask with a 5% margin, centred on the mask.
    let side = ((x1 - x0 + 1).max(y1 - y0 + 1) as f32 / 0.9).ceil() as i64;
    let (cx, cy) = ((x0 + x1) as i64 / 2, (y0 + y1) as i64 / 2);
    let (sx, sy) = (cx - side / 2, cy - side / 2);
    let rgb = img.to_rgb8();
    let crop_rgb = RgbImage::from_fn(side as u32, side as u32, |x, y| {
        let (ix, iy) = (sx + x as i64, sy + y as i64);
        if ix >= 0 && iy >= 0 && (ix as u32) < w && (iy as u32) < h {
            *rgb.get_pixel(ix as u32, iy as u32)
        } else {
            image::Rgb([0, 0, 0])
        }
    });
    let crop_mask = GrayImage::from_fn(side as u32, side as u32, |x, y| {
        let (ix, iy) = (sx + x as i64, sy + y as i64);
        if ix >= 0 && iy >= 0 && (ix as u32) < w && (iy as u32) < h {
            *mask.get_pixel(ix as u32, iy as u32)
        } else {
            image::Luma([0])
        }
    });
    let small_rgb = DynamicImage::ImageRgb8(crop_rgb)
        .resize_exact(128, 128, FilterType::Triangle)
        .to_rgb8();
    let small_mask = DynamicImage::ImageLuma8(crop_mask)
        .resize_exact(128, 128, FilterType::Triangle)
        .to_luma8();
    let mut rgba = Vec::with_capacity(128 * 128 * 4);
    let mut out_rgb = Vec::with_capacity(128 * 128);
    let mut out_mask = Vec::with_capacity(128 * 128);
    for (c, m) in small_rgb.pixels().zip(small_mask.pixels()) {
        let on = m[0] >= 128;
        out_rgb.push(c.0);
        out_mask.push(on);
        if on {
            rgba.extend_from_slice(&[c[0], c[1], c[2], 255]);
        } else {
            rgba.extend_from_slice(&[0, 0, 0, 0]);
        }
    }
    // Framing blows the mask's bounding square up or down to 128×128: a
    // mask spread thin (a 1-pixel strip, a few far-apart pixels) can vanish
    // in the resize. The model would then search for nothing and report an
    // overlap of 0, so the framed mask is checked as the original was.
    let framed = out_mask.iter().filter(|&&on| on).count() as u64;
    if framed < MIN_MASK_PIXELS {
        bail!(
            "{mask_source}: the mask covers {framed} pixel(s) of the 128×128 frame after cropping to its bounding square and resizing (at least {MIN_MASK_PIXELS}): the object is too thin or too scattered to reconstruct"
        );
    }
    Ok(Input {
        rgba,
        rgb: out_rgb,
        mask: out_mask,
    })
}

/// The default model of a category, relative to a models folder:
/// `<family>/model.pg3d` (leafy trees share the tree model).
pub fn default_model(category: Category) -> PathBuf {
    PathBuf::from("models")
        .join(category.model_family().name())
        .join("model.pg3d")
}

/// Environment variable naming a folder of installed models.
pub const MODELS_ENV: &str = "PROCGEN3D_MODELS";

/// Where a category's model is looked for when `--model` is not given, in
/// order: `$PROCGEN3D_MODELS/<family>/model.pg3d`, then `models/` beside the
/// executable (an installed copy), then `models/` in the working folder
/// (a checkout run from its root).
pub fn model_candidates(category: Category) -> Vec<PathBuf> {
    let relative = default_model(category);
    let inside = relative.strip_prefix("models").unwrap_or(&relative).to_path_buf();
    let mut places = Vec::new();
    if let Some(dir) = std::env::var_os(MODELS_ENV).filter(|d| !d.is_empty()) {
        places.push(PathBuf::from(dir).join(&inside));
    }
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        places.push(dir.join(&relative));
    }
    places.push(relative);
    places
}

/// The model file for `category`: `given` if there is one, else the first
/// of [`model_candidates`] that exists; the error lists every place looked.
pub fn find_model(category: Category, given: Option<PathBuf>) -> Result<PathBuf> {
    if let Some(path) = given {
        return Ok(path);
    }
    let places = model_candidates(category);
    if let Some(found) = places.iter().find(|p| p.is_file()) {
        return Ok(found.clone());
    }
    let list: Vec<String> = places.iter().map(|p| format!("  {}", p.display())).collect();
    bail!(
        "no {} model found (give --model FILE, or set {MODELS_ENV} to a folder of models); looked in:\n{}",
        category.name(),
        list.join("\n")
    )
}

/// Heap buffers of a search (allocated once per reconstruction; the core's
/// search itself never allocates).
pub struct OwnedSearch {
    nodes: Vec<Node>,
    target: Vec<u64>,
    base: Vec<u64>,
    scratch: Vec<u64>,
    silhouette: Box<Silhouette<MAX_NODES>>,
    states: (Vec<i8>, Vec<f32>, Vec<f32>),
    lanes: (Vec<f32>, Vec<i8>),
    keys: Vec<u16>,
}

/// Slots of the copy's key table: twice the vertex capacity, rounded up to
/// a power of two (the table stays at most half full).
const KEY_SLOTS: usize = (2 * MAX_NODES).next_power_of_two();

impl OwnedSearch {
    /// Buffers with an arena of `nodes` search states.
    pub fn new(nodes: usize) -> OwnedSearch {
        OwnedSearch {
            nodes: vec![Node::EMPTY; nodes.max(2)],
            target: vec![0; MASK_WORDS],
            base: vec![0; MASK_WORDS],
            scratch: vec![0; MASK_WORDS],
            silhouette: Box::new(Silhouette::new()),
            states: (Vec::new(), Vec::new(), Vec::new()),
            lanes: (Vec::new(), Vec::new()),
            keys: vec![0; KEY_SLOTS],
        }
    }

    /// The same buffers with a kept-state slot for every arena node and
    /// [`MAX_LANES`] lanes, for a model of `config` (the search recomputes
    /// nothing it has computed since its last commit, and computes the
    /// root's children together; see [`procgen3d_core::mcts`]).
    pub fn with_states(mut self, config: &Config) -> OwnedSearch {
        let sizes = StateSizes::of(config);
        let n = self.nodes.len();
        self.states = (
            vec![0; n * sizes.kv],
            vec![0.0; n * sizes.scales],
            vec![0.0; n * sizes.hidden],
        );
        let lane = LaneSizes::of(config);
        self.lanes = (vec![0.0; MAX_LANES * lane.f32s], vec![0; MAX_LANES * lane.i8s]);
        self
    }

    /// Buffers sized for `method` with a model of `config`: its arena, with
    /// kept states, for MCTS; the smallest arena otherwise (the prior path
    /// uses only the masks).
    pub fn for_method(method: &Method, config: &Config) -> OwnedSearch {
        match method {
            // A kept subtree is staged past the nodes in use: twice the
            // arena (mcts `Search::keep`).
            Method::Mcts(c) => {
                OwnedSearch::new(c.nodes as usize * if c.keep_subtree { 2 } else { 1 }).with_states(config)
            }
            Method::Prior(_) => OwnedSearch::new(2),
        }
    }

    /// The borrowed view the core takes.
    pub fn view(&mut self) -> Buffers<'_, MAX_NODES> {
        Buffers {
            nodes: &mut self.nodes,
            target: &mut self.target,
            base: &mut self.base,
            scratch: &mut self.scratch,
            silhouette: &mut self.silhouette,
            states: States {
                kv: &mut self.states.0,
                scales: &mut self.states.1,
                hidden: &mut self.states.2,
            },
            lanes: Lanes {
                f32s: &mut self.lanes.0,
                i8s: &mut self.lanes.1,
            },
            keys: &mut self.keys,
        }
    }
}

/// Fits `graph` to the mask of `input` (a model input) in place with the
/// category's shipped settings ([`procgen3d_core::fit`]; what `reconstruct`
/// does after the prior or the search unless told not to).
pub fn fit_graph(input: &[u8], graph: &mut ProcGraph) -> Result<FitStats> {
    let cfg = FitConfig::for_category(graph.category());
    let mut buffers = OwnedSearch::new(2);
    fit(input, graph, &cfg, &mut buffers.view()).map_err(|e| anyhow!("silhouette fit: {e}"))
}

/// The search settings `reconstruct` uses for a category
/// ([`MctsConfig::for_category`], shared with the firmware).
pub fn mcts_config(category: Category) -> MctsConfig {
    MctsConfig::for_category(category)
}

/// Runs the core on a prepared input with the model in `bytes` (and, for
/// a retrieval-augmented model, its bank), then the category's silhouette
/// fit, as `reconstruct` does by default: the graph and what the core
/// reports. `model_name` names the model in errors.
pub fn run_core(
    input: &[u8],
    category: Category,
    bytes: &[u8],
    model_name: &str,
    bank: Option<&Bank<'_>>,
    method: &Method,
    seed: u64,
) -> Result<(Box<ProcGraph>, Outcome)> {
    let fit = Some(FitConfig::for_category(category));
    let model = Model::load(bytes, Some(category)).map_err(|e| anyhow!("{model_name}: {e}"))?;
    let neighbour =
        neighbour_of(&model, bank, input, method, fit.as_ref()).map_err(|e| anyhow!("{model_name}: {e}"))?;
    run_model_watched(
        &model,
        input,
        &neighbour,
        category,
        method,
        seed,
        Kernel::detect(),
        fit.as_ref(),
        &mut |_| {},
    )
    .map_err(|e| anyhow!("{model_name}: {e}"))
}

/// Whether `method` with `model` uses a retrieved neighbour: the model
/// reads one, or the search copies and edits one.
pub fn uses_neighbour(model: &Model<'_>, method: &Method) -> bool {
    model.config().retrieves() || matches!(method, Method::Mcts(cfg) if cfg.copy)
}

/// The neighbour `model` and `method` use for `input` ([`uses_neighbour`]):
/// the nearest sample of `bank` (which fails without a bank) — with a
/// `fit` that chooses it, of the family `model` decodes for the picture
/// ([`prior_family`]) and of several candidates the one that fits the mask
/// best ([`procgen3d_core::reconstruct::retrieve_fitted`]) — or nothing.
pub fn neighbour_of(
    model: &Model<'_>,
    bank: Option<&Bank<'_>>,
    input: &[u8],
    method: &Method,
    fit: Option<&FitConfig>,
) -> Result<Vec<Token>> {
    neighbour_on(model, bank, input, method, fit, 1)
}

/// [`neighbour_of`] on `threads` threads: with two or more, the fits that
/// rank the candidates draw on two ([`drawer`]); the same neighbour.
pub fn neighbour_on(
    model: &Model<'_>,
    bank: Option<&Bank<'_>>,
    input: &[u8],
    method: &Method,
    fit: Option<&FitConfig>,
    threads: usize,
) -> Result<Vec<Token>> {
    if !uses_neighbour(model, method) {
        return Ok(Vec::new());
    }
    let bank = bank.ok_or_else(|| {
        anyhow!(
            "the model or the search uses a retrieved neighbour and needs a bank (--bank; `procgen3d bank` makes one)"
        )
    })?;
    let chosen = match fit {
        Some(cfg) => {
            let mut graph = Box::new(ProcGraph::new(bank.category()));
            let family = if cfg.family && !cfg.is_off() {
                let mut ws = OwnedWorkspace::new(model.config(), bank.category());
                let mut dec = Decoder::new(model, ws.view(), Kernel::detect())?;
                let family = prior_family(&mut dec, input, &mut *graph, &mut OwnedSearch::new(2).view())
                    .map_err(|e| anyhow!("the prior's family: {e}"))?;
                Some(family)
            } else {
                None
            };
            chosen_sample(bank, input, cfg, family, &mut graph, threads)?.map(|(_, s)| s)
        }
        None => crate::bank::nearest(bank, input, None).map(|m| crate::bank::stream(bank, m.index)),
    };
    chosen.ok_or_else(|| anyhow!("the retrieval bank is empty"))
}

/// The bank sample [`procgen3d_core::reconstruct::retrieve_fitted`] chooses for `input` with `cfg` and
/// no model (so of any family), and its graph fitted to the mask (`None`
/// for an empty bank): the "retrieval + fit" baseline.
pub fn nearest_fitted(bank: &Bank<'_>, input: &[u8], cfg: &FitConfig) -> Result<Option<(Match, Box<ProcGraph>)>> {
    let Some((m, mut graph)) = chosen_neighbour(bank, input, cfg)? else {
        return Ok(None);
    };
    fit(input, &mut graph, cfg, &mut OwnedSearch::new(2).view()).map_err(|e| anyhow!("silhouette fit: {e}"))?;
    Ok(Some((m, graph)))
}

/// The bank sample [`nearest_fitted`] chooses and its graph before the fit
/// (what a probe of other fits starts from).
pub fn chosen_neighbour(bank: &Bank<'_>, input: &[u8], cfg: &FitConfig) -> Result<Option<(Match, Box<ProcGraph>)>> {
    let mut graph = Box::new(ProcGraph::new(bank.category()));
    let Some((m, _)) = chosen_sample(bank, input, cfg, None, &mut graph, 1)? else {
        return Ok(None);
    };
    // The graph the ranking scored (as the copying search copies it).
    bank.graph_into(m.index, &mut *graph)
        .map_err(|e| anyhow!("bank sample {}: {e}", m.index))?;
    Ok(Some((m, graph)))
}

/// [`procgen3d_core::reconstruct::retrieve_fitted`] over owned scratch
/// (`graph` among it), its fits ([`drawer`]) or its medoid's pairs
/// ([`medoid`]) on two threads where `threads` allows: the chosen sample
/// and its stream.
fn chosen_sample(
    bank: &Bank<'_>,
    input: &[u8],
    cfg: &FitConfig,
    family: Option<Family>,
    graph: &mut ProcGraph,
    threads: usize,
) -> Result<Option<(Match, Vec<Token>)>> {
    let mut query = vec![0u64; words_for(bank.side())];
    let choosing = cfg.candidates > 1 && !cfg.is_off();
    if threads >= 2 && choosing && cfg.rank == Rank::Medoid {
        // The core's choice (`retrieve_fitted`), its pairs weighed on both
        // cores: the candidates, then their medoid.
        let mut near = [Match { index: 0, iou: 0.0 }; MAX_CANDIDATES];
        let found = candidates(bank, input, &mut query, graph, cfg, family, &mut near)
            .map_err(|e| anyhow!("retrieval: {e}"))?;
        let chosen = medoid::medoid_on_two_threads(bank, &near[..found])?;
        return Ok(chosen.map(|m| (m, crate::bank::stream(bank, m.index))));
    }
    let longest = (0..bank.len()).map(|i| bank.tokens(i).len()).max().unwrap_or(0);
    let mut stream = vec![0 as Token; longest];
    let mut buffers = OwnedSearch::new(2);
    let fitted = choosing && cfg.rank == Rank::Fitted;
    let chosen = drawer::with_helper(input, threads >= 2 && fitted, |helper| {
        let (query, buffers) = (&mut query, &mut buffers.view());
        retrieve_fitted_helped(bank, input, query, graph, cfg, family, buffers, &mut stream, helper)
            .map_err(|e| anyhow!("retrieval: {e}"))
    })?;
    Ok(chosen.map(|(m, n)| {
        stream.truncate(n);
        (m, stream)
    }))
}

/// Runs the core with a loaded model, the neighbour it reads (empty for a
/// plain prior) and `kernel` (allocating its workspace and search buffers
/// once, up front).
pub fn run_model(
    model: &Model<'_>,
    input: &[u8],
    neighbour: &[Token],
    category: Category,
    method: &Method,
    seed: u64,
    kernel: Kernel,
) -> Result<(Box<ProcGraph>, Outcome)> {
    run_model_watched(
        model,
        input,
        neighbour,
        category,
        method,
        seed,
        kernel,
        None,
        &mut |_| {},
    )
}

/// [`run_model`], then the silhouette fit with `fit` (none: unfitted), with
/// `watch` called after every edge the search commits (the CLI's progress;
/// the graph does not depend on it).
#[allow(clippy::too_many_arguments)]
pub fn run_model_watched(
    model: &Model<'_>,
    input: &[u8],
    neighbour: &[Token],
    category: Category,
    method: &Method,
    seed: u64,
    kernel: Kernel,
    fit: Option<&FitConfig>,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<(Box<ProcGraph>, Outcome)> {
    run_model_on(model, input, neighbour, category, method, seed, kernel, fit, 1, watch)
}

/// [`run_model_watched`] on `threads` threads: with two or more, a search
/// runs on two — each decision's parts spread over them where it has two
/// or more ([`parts`]), else two searchers leapfrogging ([`ahead`]);
/// either way the same graph and decisions as on one, and more threads
/// are not used by one search. The prior path and a search that keeps
/// subtrees (whose decisions depend on each other) run on one. The fit
/// after either draws on two ([`drawer`]), again the one-thread graph.
#[allow(clippy::too_many_arguments)]
pub fn run_model_on(
    model: &Model<'_>,
    input: &[u8],
    neighbour: &[Token],
    category: Category,
    method: &Method,
    seed: u64,
    kernel: Kernel,
    fit: Option<&FitConfig>,
    threads: usize,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<(Box<ProcGraph>, Outcome)> {
    let mut graph = Box::new(ProcGraph::new(category));
    // The search's buffers (on two threads, each thread has its own: the
    // masks and the drawer then suffice) also serve the report's overlap
    // and the fit, both done after the search.
    let (mut outcome, mut buffers) = match method {
        Method::Mcts(cfg) if threads >= 2 && !cfg.keep_subtree => {
            let cfg = cfg.with_seed(seed);
            let stats = if cfg.parts >= 2 {
                parts::search_parts_two_threads(model, input, neighbour, &mut graph, &cfg, kernel, watch)?
            } else if cfg.batch >= 2 {
                batch::search_batched_two_threads(model, input, neighbour, &mut graph, &cfg, kernel, watch)?
            } else {
                ahead::search_two_threads(model, input, neighbour, &mut graph, &cfg, kernel, watch)?.0
            };
            let mut buffers = OwnedSearch::new(2);
            let overlap = procgen3d_core::mcts::overlap(input, &*graph, &mut buffers.view())?;
            let outcome = Outcome {
                edges: graph.edges().len(),
                reward: overlap.reward(method.lambda()),
                iou: overlap.iou(),
                search: Some(stats),
                stop: None,
                fit: None,
            };
            (outcome, buffers)
        }
        _ => {
            let mut ws = OwnedWorkspace::new(model.config(), category);
            let mut dec = Decoder::new(model, ws.view(), kernel)?;
            let mut buffers = OwnedSearch::for_method(method, model.config());
            let outcome = procgen3d_core::reconstruct::reconstruct_watched(
                &mut dec,
                input,
                neighbour,
                &mut graph,
                method,
                seed,
                &mut buffers.view(),
                watch,
            )?;
            (outcome, buffers)
        }
    };
    if let Some(cfg) = fit {
        let (graph, buffers, outcome) = (&mut *graph, &mut buffers.view(), &mut outcome);
        drawer::with_helper(input, threads >= 2 && !cfg.is_off(), |helper| {
            Ok(refine_helped(input, graph, method, cfg, buffers, outcome, helper)?)
        })?;
    }
    Ok((graph, outcome))
}

/// How to reconstruct.
#[derive(Clone, Copy, Debug, Default)]
pub struct Options {
    /// Search with MCTS, with these settings.
    pub mcts: Option<MctsConfig>,
    /// Seed (search, or sampling without search; greedy without search
    /// when absent).
    pub seed: Option<u64>,
    /// The silhouette fit after the prior or the search (`None`: the graph
    /// as drawn).
    pub fit: Option<FitConfig>,
    /// Threads the search may use ([`run_model_on`]; 0 and 1: one). The
    /// graph does not depend on it.
    pub threads: usize,
}

impl Options {
    /// The core method these options ask for.
    pub fn method(&self) -> Method {
        if let Some(cfg) = self.mcts {
            Method::Mcts(cfg)
        } else if self.seed.is_some() {
            Method::Prior(SamplerConfig::SEARCH)
        } else {
            Method::Prior(SamplerConfig::GREEDY)
        }
    }
}

/// What `reconstruct` writes.
pub struct Outputs<'a> {
    /// Graph JSON.
    pub graph: Option<&'a Path>,
    /// Mesh (GLB / OBJ / PLY).
    pub mesh: Option<&'a Path>,
    /// Preview PNG.
    pub preview: Option<&'a Path>,
}

/// The retrieval bank of `category` beside a model (`<category>.pgbk` in
/// its folder: the tree model's folder holds `tree.pgbk` and
/// `leafy_tree.pgbk`, whose masks differ for the same graphs).
pub fn default_bank(model_path: &Path, category: Category) -> PathBuf {
    model_path.with_file_name(format!("{}.pgbk", category.name()))
}

/// Runs the whole reconstruction: nothing is written unless every step
/// before the writes succeeded. A retrieval-augmented model reads its
/// neighbour from `bank_path` (default: [`default_bank`]). `watch` sees the
/// search's figures after every committed edge.
#[allow(clippy::too_many_arguments)]
pub fn reconstruct(
    image: &Path,
    mask: Option<&Path>,
    category: Category,
    model_path: &Path,
    bank_path: Option<&Path>,
    options: &Options,
    out: &Outputs<'_>,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<(Box<ProcGraph>, Outcome)> {
    if let Some(p) = out.mesh {
        crate::mesh::export::check_extension(p)?;
    }
    let input = prepare(image, mask)?;
    let bytes =
        std::fs::read(model_path).with_context(|| format!("{}: cannot read the model", model_path.display()))?;
    let name = model_path.display().to_string();
    let model = Model::load(&bytes, Some(category)).map_err(|e| anyhow!("{name}: {e}"))?;
    let mut method = options.method();
    let beside = default_bank(model_path, category);
    let bank_bytes = match (uses_neighbour(&model, &method), bank_path) {
        (false, _) => None,
        (true, Some(p)) => Some(crate::bank::BankBytes::read(p)?),
        // A plain model's search without a bank beside it is the plain
        // search; a retrieval-augmented model needs its bank.
        (true, None) if !beside.exists() && !model.config().retrieves() => {
            eprintln!(
                "note: no retrieval bank at {}: the plain search (--bank F to copy and edit a retrieved sample)",
                beside.display()
            );
            if let Method::Mcts(cfg) = &mut method {
                cfg.copy = false;
            }
            None
        }
        (true, None) => Some(crate::bank::BankBytes::read(&beside)?),
    };
    let bank = bank_bytes.as_ref().map(|b| b.parse(category)).transpose()?;
    let neighbour = neighbour_on(
        &model,
        bank.as_ref(),
        &input.rgba,
        &method,
        options.fit.as_ref(),
        options.threads,
    )
    .map_err(|e| anyhow!("{name}: {e}"))?;
    let seed = options.seed.unwrap_or(0);
    let (graph, outcome) = run_model_on(
        &model,
        &input.rgba,
        &neighbour,
        category,
        &method,
        seed,
        Kernel::detect(),
        options.fit.as_ref(),
        options.threads,
        watch,
    )
    .map_err(|e| anyhow!("{name}: {e}"))?;
    if graph.edges().is_empty() {
        bail!("{}: the model produced no edge for this image", image.display());
    }
    let mesh = decode(&graph, &DecodeOptions::auto());
    let preview = match out.preview {
        Some(_) => Some(preview(&input, &graph, &mesh)?),
        None => None,
    };
    if let Some(p) = out.graph {
        write_graph(p, &GraphFile::new(graph.clone()))?;
    }
    if let Some(p) = out.mesh {
        write_mesh(p, &mesh)?;
    }
    if let (Some(p), Some(canvas)) = (out.preview, preview) {
        crate::imageio::write_rgb(p, 384, 128, &canvas)?;
    }
    Ok((graph, outcome))
}

/// The one-line JSON summary of `reconstruct --json`: what was read, the
/// graph's size, the fit, the search's figures and what was written.
pub fn summary_json(
    image: &Path,
    category: Category,
    model: &Path,
    graph: &ProcGraph,
    outcome: &Outcome,
    seconds: f64,
    out: &Outputs<'_>,
) -> String {
    let path = |p: Option<&Path>| p.map(|p| p.display().to_string());
    let stop = outcome.stop.map(|s| s.name());
    let fit = outcome.fit.map(|f| {
        serde_json::json!({
            "trials": f.trials,
            "moves": f.moves,
            "iou_before": f.iou_before,
        })
    });
    let search = outcome.search.map(|s| {
        serde_json::json!({
            "commits": s.commits,
            "direct": s.direct,
            "early": s.early,
            "simulations": s.simulations,
            "pushes": s.pushes,
            "restores": s.restores,
            "copies": s.copies,
        })
    });
    serde_json::json!({
        "image": image.display().to_string(),
        "category": category.name(),
        "model": model.display().to_string(),
        "vertices": graph.nodes().len(),
        "edges": graph.edges().len(),
        "iou": outcome.iou,
        "reward": outcome.reward,
        "stop": stop,
        "search": search,
        "fit": fit,
        "seconds": seconds,
        "outputs": {
            "graph": path(out.graph),
            "mesh": path(out.mesh),
            "preview": path(out.preview),
        },
    })
    .to_string()
}

/// The preview: input | silhouette over the input | asset render.
fn preview(input: &Input, graph: &ProcGraph, mesh: &crate::mesh::Mesh) -> Result<Vec<[u8; 3]>> {
    let sil = crate::silhouette::silhouette(graph, 128)?;
    let asset = render(mesh, &RenderOptions::studio(128));
    let mut canvas = vec![[255u8; 3]; 384 * 128];
    for y in 0..128 {
        for x in 0..128 {
            let i = y * 128 + x;
            canvas[y * 384 + x] = input.rgb[i];
            let c = input.rgb[i];
            canvas[y * 384 + 128 + x] = if sil[i] {
                [255, (c[1] as u16 / 2) as u8, 0]
            } else {
                [c[0] / 2, c[1] / 2, c[2] / 2]
            };
            canvas[y * 384 + 256 + x] = asset.rgb[i];
        }
    }
    Ok(canvas)
}
