//! Image in, graph out: the one entry point that binds a model's decoder,
//! a graph buffer and the search's buffers, and turns a model input
//! (128×128 RGB with the background zeroed, plus the mask as channel 3)
//! into a procedural graph — from the prior alone or with MCTS — reading,
//! for a retrieval-augmented model, the bank sample [`retrieve`] finds.
//! Nothing allocates; every failure is a [`ModelError`].

use crate::family::Family;
use crate::fit::{self, Alone, FitConfig, FitStats, Helper, Rank};
use crate::graph::Graph;
use crate::mcts::{self, Buffers, MctsConfig, MctsStats};
use crate::model::canvas::Canvas;
use crate::model::{Decoder, ModelError};
use crate::raster::Bitmask;
use crate::retrieval::{reduce_input, words_for, Bank, Match, MAX_CANDIDATES};
use crate::rng::Rng;
use crate::sample::{sample_edge, Drawn, SamplerConfig, Stop};
use crate::tokens::builder::append_edge;
use crate::tokens::Token;

/// How the graph is drawn from the prior.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Edge by edge from the prior (greedy or sampled): no search.
    Prior(SamplerConfig),
    /// MCTS over the prior, rewarded by silhouette overlap.
    Mcts(MctsConfig),
}

impl Method {
    /// The λ of the reward reported for this method's graphs: the search's,
    /// or 0.5 (precision and recall alike) without search.
    pub fn lambda(&self) -> f32 {
        match self {
            Method::Prior(_) => 0.5,
            Method::Mcts(cfg) => cfg.lambda,
        }
    }
}

/// What a reconstruction produced, beside the graph.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// Edges of the graph.
    pub edges: usize,
    /// The overlap reward of the whole graph against the input mask (with
    /// the search's λ, or 0.5 without search).
    pub reward: f32,
    /// Silhouette IoU against the input mask.
    pub iou: f32,
    /// The search's statistics (MCTS only).
    pub search: Option<MctsStats>,
    /// Why the prior's decode stopped (prior only: the search ends a graph
    /// where its tree does).
    pub stop: Option<Stop>,
    /// What the silhouette fit did ([`refine`]; `None`: not fitted).
    pub fit: Option<FitStats>,
}

/// The bank sample whose reduced mask best matches the mask of `image` (a
/// model input), its stream copied into `out` as tokens: the neighbour a
/// retrieval-augmented model reads. `query` is scratch of at least
/// [`words_for`]`(bank.side())` words. Returns the match and the tokens
/// written; `Ok(None)` for an empty bank. `out` too short for the sample's
/// stream is [`ModelError::WorkspaceTooSmall`].
pub fn retrieve(
    bank: &Bank<'_>,
    image: &[u8],
    query: &mut [u64],
    out: &mut [Token],
) -> Result<Option<(Match, usize)>, ModelError> {
    let query = reduced_query(bank, image, query)?;
    copied(bank, bank.nearest(query, None), out)
}

/// `image`'s mask reduced to `bank`'s side in the front of `query`.
fn reduced_query<'q>(bank: &Bank<'_>, image: &[u8], query: &'q mut [u64]) -> Result<&'q [u64], ModelError> {
    let query = query
        .get_mut(..words_for(bank.side()))
        .ok_or(ModelError::WorkspaceTooSmall)?;
    reduce_input(image, bank.side(), query).ok_or(ModelError::BadImage { bytes: image.len() })?;
    Ok(query)
}

/// The match `m` (if any) with its sample's stream copied into `out`.
fn copied(bank: &Bank<'_>, m: Option<Match>, out: &mut [Token]) -> Result<Option<(Match, usize)>, ModelError> {
    let Some(m) = m else { return Ok(None) };
    let n = bank.copy_tokens(m.index, out).ok_or(ModelError::WorkspaceTooSmall)?;
    Ok(Some((m, n)))
}

/// [`retrieve`], choosing among the `cfg.candidates` bank samples with the
/// nearest reduced masks — of `family` only, when given and the bank holds
/// any ([`prior_family`]) — by `cfg.rank`: the one whose graph, fitted to
/// the mask of `image` ([`crate::fit`] with `cfg`), has the highest
/// silhouette IoU, the nearer mask on ties ([`Rank::Fitted`]), or the
/// medoid of their shapes ([`Rank::Medoid`]); with one candidate (or a fit
/// that is off) the nearest mask of the family. Candidates are decoded into `graph`, which
/// is left holding scratch; `buffers` provides the fit's masks and drawer.
#[allow(clippy::too_many_arguments)]
pub fn retrieve_fitted<const N: usize, const M: usize>(
    bank: &Bank<'_>,
    image: &[u8],
    query: &mut [u64],
    graph: &mut Graph<N, M>,
    cfg: &FitConfig,
    family: Option<Family>,
    buffers: &mut Buffers<'_, N>,
    out: &mut [Token],
) -> Result<Option<(Match, usize)>, ModelError> {
    retrieve_fitted_helped(bank, image, query, graph, cfg, family, buffers, out, &mut Alone)
}

/// [`retrieve_fitted`] with the candidates' fits helped by `helper`
/// ([`fit::fit_helped`]): the same choice.
#[allow(clippy::too_many_arguments)]
pub fn retrieve_fitted_helped<const N: usize, const M: usize, H: Helper<N, M> + ?Sized>(
    bank: &Bank<'_>,
    image: &[u8],
    query: &mut [u64],
    graph: &mut Graph<N, M>,
    cfg: &FitConfig,
    family: Option<Family>,
    buffers: &mut Buffers<'_, N>,
    out: &mut [Token],
    helper: &mut H,
) -> Result<Option<(Match, usize)>, ModelError> {
    let k = (cfg.candidates as usize).clamp(1, MAX_CANDIDATES);
    let family = family.filter(|_| !cfg.is_off());
    if (k == 1 || cfg.is_off()) && family.is_none() {
        return retrieve(bank, image, query, out);
    }
    let mut near = [Match { index: 0, iou: 0.0 }; MAX_CANDIDATES];
    let found = candidates(bank, image, query, graph, cfg, family, &mut near)?;
    if k == 1 || found <= 1 {
        return copied(bank, (found > 0).then_some(near[0]), out);
    }
    if cfg.rank == Rank::Medoid {
        return copied(bank, bank.medoid(&near[..found]), out);
    }
    let mut best: Option<(f32, Match)> = None;
    let rank = cfg.quick();
    for (i, m) in near[..found].iter().enumerate() {
        // A sample that does not decode into `graph` is passed over.
        if bank.graph_into(m.index, graph).is_err() {
            continue;
        }
        let iou = fit::fit_helped(image, graph, &rank, buffers, helper)?.iou_after;
        // The nearest mask keeps its place unless beaten by the margin.
        let score = if i == 0 { iou + cfg.swap_margin } else { iou };
        if best.is_none_or(|(b, _)| score > b) {
            best = Some((score, *m));
        }
    }
    copied(bank, best.map(|(_, m)| m), out)
}

/// The bank samples [`retrieve_fitted`] chooses among, into the front of
/// `near` (their count): the `cfg.candidates` nearest reduced masks, of
/// `family` when given and the bank holds any. `graph` is left holding
/// scratch. A host that weighs a medoid's pairs on several threads
/// ([`Bank::pair_distances`], [`Bank::medoid_of`]) starts from these.
#[allow(clippy::too_many_arguments)]
pub fn candidates<const N: usize, const M: usize>(
    bank: &Bank<'_>,
    image: &[u8],
    query: &mut [u64],
    graph: &mut Graph<N, M>,
    cfg: &FitConfig,
    family: Option<Family>,
    near: &mut [Match; MAX_CANDIDATES],
) -> Result<usize, ModelError> {
    let k = (cfg.candidates as usize).clamp(1, MAX_CANDIDATES);
    let family = family.filter(|_| !cfg.is_off());
    let query = reduced_query(bank, image, query)?;
    let mut found = 0;
    if let Some(f) = family {
        // A sample that does not decode is of no family.
        let mut of_family = |i: usize| bank.graph_into(i, graph).is_ok() && Family::of(graph) == f;
        found = bank.nearest_k_where(query, None, &mut near[..k], &mut of_family);
    }
    if found == 0 {
        found = bank.nearest_k(query, None, &mut near[..k]);
    }
    Ok(found)
}

/// The [`Family`] of the graph the prior decodes greedily for `image` with
/// no neighbour (decoded into `graph`, left holding it): the kind of shape
/// the model reads in the picture, which [`retrieve_fitted`] then copies
/// from. It tells a cactus's family from colours and shading that the mask
/// alone lacks (docs/results.md).
pub fn prior_family<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    image: &[u8],
    graph: &mut Graph<N, M>,
    buffers: &mut Buffers<'_, N>,
) -> Result<Family, ModelError> {
    let greedy = Method::Prior(SamplerConfig::GREEDY);
    reconstruct(decoder, image, &[], graph, &greedy, 0, buffers)?;
    Ok(Family::of(graph))
}

/// Reconstructs a graph for `image` (see [`Decoder::encode_image`]; channel 3
/// is the mask) into `graph` (cleared first, its category kept) with
/// `method`; a retrieval-augmented model reads `neighbour` (a stream, see
/// [`Decoder::encode`]; empty: none). `seed` seeds the sampler or the
/// search (it replaces [`MctsConfig::seed`]). `buffers` holds the search
/// arena and masks; the prior path uses only its masks (for the report).
pub fn reconstruct<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    image: &[u8],
    neighbour: &[Token],
    graph: &mut Graph<N, M>,
    method: &Method,
    seed: u64,
    buffers: &mut Buffers<'_, N>,
) -> Result<Outcome, ModelError> {
    reconstruct_watched(decoder, image, neighbour, graph, method, seed, buffers, &mut |_| {})
}

/// [`reconstruct`], with `watch` called after every edge the search
/// commits (see [`mcts::search`]; never without search). The graph does not
/// depend on it.
#[allow(clippy::too_many_arguments)]
pub fn reconstruct_watched<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    image: &[u8],
    neighbour: &[Token],
    graph: &mut Graph<N, M>,
    method: &Method,
    seed: u64,
    buffers: &mut Buffers<'_, N>,
    watch: &mut dyn FnMut(&mcts::MctsStats),
) -> Result<Outcome, ModelError> {
    let (search, stop) = match method {
        Method::Prior(cfg) => (
            None,
            Some(decode_graph_in(decoder, image, neighbour, graph, cfg, seed, buffers)?),
        ),
        Method::Mcts(cfg) => {
            let cfg = cfg.with_seed(seed);
            (
                Some(mcts::search(decoder, image, neighbour, graph, &cfg, buffers, watch)?),
                None,
            )
        }
    };
    let overlap = mcts::overlap(image, graph, buffers)?;
    Ok(Outcome {
        edges: graph.edges().len(),
        reward: overlap.reward(method.lambda()),
        iou: overlap.iou(),
        search,
        stop,
        fit: None,
    })
}

/// Fits a reconstruction of `image` to its silhouette ([`crate::fit`]) in
/// place with `cfg`, and updates `outcome` (from [`reconstruct`] with
/// `method`) to the fitted graph's reward and IoU. The search's buffers are
/// free again once it has returned, so the fit draws with them.
pub fn refine<const N: usize, const M: usize>(
    image: &[u8],
    graph: &mut Graph<N, M>,
    method: &Method,
    cfg: &FitConfig,
    buffers: &mut Buffers<'_, N>,
    outcome: &mut Outcome,
) -> Result<(), ModelError> {
    refine_helped(image, graph, method, cfg, buffers, outcome, &mut Alone)
}

/// [`refine`] with the fit helped by `helper` ([`fit::fit_helped`]): the
/// same graph and figures.
pub fn refine_helped<const N: usize, const M: usize, H: Helper<N, M> + ?Sized>(
    image: &[u8],
    graph: &mut Graph<N, M>,
    method: &Method,
    cfg: &FitConfig,
    buffers: &mut Buffers<'_, N>,
    outcome: &mut Outcome,
    helper: &mut H,
) -> Result<(), ModelError> {
    let stats = fit::fit_helped(image, graph, cfg, buffers, helper)?;
    let overlap = mcts::overlap(image, graph, buffers)?;
    outcome.reward = overlap.reward(method.lambda());
    outcome.iou = overlap.iou();
    outcome.fit = Some(stats);
    Ok(())
}

/// Decodes a graph for `image` (reading `neighbour`, see
/// [`Decoder::encode`]) from the prior alone into `graph` (cleared first),
/// drawing each edge with `cfg`, and says why it stopped: at
/// `<EOS>`, at the model's edge limit or the graph's capacity, or where the
/// grammar left nothing (see [`Stop`]). The edges are `graph.edges()`. A
/// model with canvas feedback needs [`decode_graph_in`], which has masks to
/// draw it with ([`ModelError::Canvas`] here).
pub fn decode_graph<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    image: &[u8],
    neighbour: &[Token],
    graph: &mut Graph<N, M>,
    cfg: &SamplerConfig,
    seed: u64,
) -> Result<Stop, ModelError> {
    decode(decoder, image, neighbour, graph, cfg, seed, None)
}

/// [`decode_graph`] for any model: one with canvas feedback reads, at each
/// decision, the canvas of what it has drawn ([`crate::model::canvas`]),
/// kept in the masks and the drawer of `buffers`.
pub fn decode_graph_in<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    image: &[u8],
    neighbour: &[Token],
    graph: &mut Graph<N, M>,
    cfg: &SamplerConfig,
    seed: u64,
    buffers: &mut Buffers<'_, N>,
) -> Result<Stop, ModelError> {
    if !decoder.reads_canvas() {
        return decode(decoder, image, neighbour, graph, cfg, seed, None);
    }
    let mut target = Bitmask::new(&mut *buffers.target, mcts::MASK_SIDE).map_err(ModelError::Mask)?;
    mcts::mask_from_image(image, &mut target);
    let drawn = Bitmask::new(&mut *buffers.scratch, mcts::MASK_SIDE).map_err(ModelError::Mask)?;
    let grid = decoder.config().grid();
    let mut canvas = Canvas::new(&target, drawn, &mut *buffers.silhouette, grid);
    decode(decoder, image, neighbour, graph, cfg, seed, Some(&mut canvas))
}

fn decode<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    image: &[u8],
    neighbour: &[Token],
    graph: &mut Graph<N, M>,
    cfg: &SamplerConfig,
    seed: u64,
    mut canvas: Option<&mut Canvas<'_, '_, N>>,
) -> Result<Stop, ModelError> {
    let category = graph.category();
    graph.reset(category);
    if let Some(c) = canvas.as_deref() {
        decoder.set_canvas_with(|out| c.features(out));
    }
    decoder.encode(image, neighbour)?;
    let p = category.schema().tokens_per_edge();
    let mut rng = Rng::new(seed);
    loop {
        let tokens = match sample_edge(decoder, graph, cfg, &mut rng)? {
            Drawn::Edge(tokens) => tokens,
            Drawn::End(stop) => return Ok(stop),
        };
        // `sample_edge` checked the room of both and the grammar offers only
        // vertices that fit, so this does not fail; should it, the graph
        // ends as full, as it was before the edge.
        if !take_edge(decoder, graph, &tokens[..p], canvas.as_deref_mut()) {
            return Ok(Stop::Full);
        }
    }
}

/// Appends a decoded edge (`tokens`, p of them) to `graph` and pushes it
/// through `decoder` with the canvas it reads beside its tokens, the edge
/// drawn (`canvas`, for a model with canvas feedback; a model with aligned
/// neighbour inputs reads them from the neighbour it encoded). False, and
/// `graph` as it was, where the graph or the decoder has no room for it —
/// one step of every prior decode.
pub fn take_edge<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    graph: &mut Graph<N, M>,
    tokens: &[Token],
    canvas: Option<&mut Canvas<'_, '_, N>>,
) -> bool {
    let (nodes, edges) = (graph.nodes().len(), graph.edges().len());
    if append_edge(graph, tokens).is_err() {
        graph.truncate(nodes, edges);
        return false;
    }
    if let Some(c) = canvas {
        c.draw(graph, edges);
        decoder.set_canvas_with(|out| c.features(out));
    }
    if decoder.push_edge(tokens).is_err() {
        graph.truncate(nodes, edges);
        return false;
    }
    true
}
