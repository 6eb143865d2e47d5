//! Training the stop on the model's own decodes: a training picture is
//! decoded greedily by the model as it stands, and a decode that runs away
//! (no `<EOS>` by twice the true edge count and 16 more) becomes a stop
//! sequence ([`Sequence::stop`]): the backbone reads the decode, and at
//! every position the only target is whether the stream should end there —
//! go on before the prefix whose silhouette best matches the picture's
//! mask, `<EOS>` from there on.
//!
//! Teacher forcing shows the model only true prefixes. A greedy decode
//! leaves the true path early (a second endpoint a bin or two beside an
//! existing vertex makes a new one), and on states it never trained on the
//! model does not stop: the bridge prior's runaways grow to the edge limit
//! with `<EOS>` never above 5% on the way (models/bridge/card.md).
//!
//! Where should its own decode stop? Not where a full expert would say
//! (DAgger: the next true edge the decode does not cover yet, `<EOS>` once
//! every one is covered): no greedy decode of the first 20 validation
//! pictures ever covered its true graph with vertices matched within 2
//! bins, and on 13 of them most true edges had no decoded edge between
//! vertices within 6 bins of their ends (session 9), so that expert has no
//! answer where it matters. Nor at the true edge count: tried (1,200
//! steps), every test decode stopped, but a decode that wanders needs more
//! edges than the truth to cover the object, and the greedy CD² doubled
//! (2.42 → 5.04 ×10⁻³, recall 0.44 → 0.34). The silhouette IoU against the
//! mask — the figure the search itself climbs — measures a prefix of any
//! shape: the first prefix within [`IOU_SLACK`] of the best is the stop.

use procgen3d_core::graph::{Category, ProcGraph, MAX_NODES};
use procgen3d_core::mcts::{mask_from_image, MASK_SIDE, MASK_WORDS};
use procgen3d_core::model::canvas::Canvas;
use procgen3d_core::model::{Decoder, Model, ModelError};
use procgen3d_core::quant::Kernel;
use procgen3d_core::raster::{Bitmask, Overlap, Silhouette};
use procgen3d_core::reconstruct::take_edge;
use procgen3d_core::rng::Rng;
use procgen3d_core::sample::{sample_edge, Drawn, SamplerConfig, Stop};
use procgen3d_core::tokens::Token;

use super::model::Sequence;
use crate::nn::OwnedWorkspace;

/// Edges a stop sequence reads past its stop: positions beyond the first
/// few `<EOS>` targets teach nothing new.
pub const PAST_END: usize = 8;

/// How far below the best prefix's IoU the stop may be: the first prefix
/// this close wins, so a decode is not taught to add many edges for a
/// sliver of silhouette.
pub const IOU_SLACK: f32 = 0.01;

/// A greedy decode of a training picture.
pub struct Decode {
    /// The edges, p tokens each.
    pub edges: Vec<Vec<Token>>,
    /// The graph they build.
    pub graph: Box<ProcGraph>,
    /// Whether the model ended the stream itself (`<EOS>`), rather than
    /// the cap, the grammar or a capacity.
    pub ended: bool,
}

/// Decodes `image` greedily with `model` (the int8 decoder, as the
/// evaluation decodes), reading `neighbour` (edges of p tokens; a
/// retrieval-augmented model only) and, for a model with canvas feedback,
/// the canvas of what it has drawn, until the model ends the stream or
/// `cap` edges.
pub fn greedy_decode(
    model: &Model,
    image: &[u8],
    neighbour: &[Vec<Token>],
    category: Category,
    cap: usize,
) -> anyhow::Result<Decode> {
    let p = category.schema().tokens_per_edge();
    let err = |e: ModelError| anyhow::anyhow!("greedy decode of a training picture: {e}");
    let bad = |e| anyhow::anyhow!("greedy decode of a training picture: {e}");
    let mut ws = OwnedWorkspace::new(model.config(), category);
    let mut dec = Decoder::new(model, ws.view(), Kernel::detect()).map_err(err)?;
    let (mut tw, mut dw) = (vec![0u64; MASK_WORDS], vec![0u64; MASK_WORDS]);
    let mut target = Bitmask::new(&mut tw, MASK_SIDE).map_err(bad)?;
    mask_from_image(image, &mut target);
    let drawn = Bitmask::new(&mut dw, MASK_SIDE).map_err(bad)?;
    // A drawer only for a model with canvas feedback.
    let mut drawer = dec.reads_canvas().then(|| Box::new(Silhouette::<MAX_NODES>::new()));
    let grid = model.config().grid();
    let mut canvas = drawer.as_deref_mut().map(|d| Canvas::new(&target, drawn, d, grid));
    if let Some(c) = &canvas {
        dec.set_canvas_with(|out| c.features(out));
    }
    dec.encode(image, &stream_of(neighbour, category)).map_err(err)?;
    let mut graph = Box::new(ProcGraph::new(category));
    // Greedy draws no random numbers; the generator only fills the slot.
    let mut rng = Rng::new(0);
    let mut edges: Vec<Vec<Token>> = Vec::new();
    let mut ended = false;
    while edges.len() < cap {
        let tokens = match sample_edge(&mut dec, &*graph, &SamplerConfig::GREEDY, &mut rng).map_err(err)? {
            Drawn::Edge(t) => t[..p].to_vec(),
            Drawn::End(stop) => {
                ended = stop == Stop::Eos;
                break;
            }
        };
        if !take_edge(&mut dec, &mut *graph, &tokens, canvas.as_mut()) {
            break;
        }
        edges.push(tokens);
    }
    Ok(Decode { edges, graph, ended })
}

/// The silhouette IoU against the mask of `image` (channel 3, as the
/// search reads it) of every prefix of `graph`'s edges: entry k is that of
/// the first k edges (entry 0, nothing drawn, is 0). Drawn edge by edge
/// after one [`Silhouette::prepare`] of the whole graph, as the search
/// draws its simulations.
pub fn prefix_ious(graph: &ProcGraph, image: &[u8]) -> anyhow::Result<Vec<f32>> {
    let bad = |e| anyhow::anyhow!("prefix silhouettes: {e}");
    let (mut tw, mut dw) = (vec![0u64; MASK_WORDS], vec![0u64; MASK_WORDS]);
    let mut target = Bitmask::new(&mut tw, MASK_SIDE).map_err(bad)?;
    mask_from_image(image, &mut target);
    let mut drawn = Bitmask::new(&mut dw, MASK_SIDE).map_err(bad)?;
    let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
    drawer.prepare(graph);
    let mut ious = Vec::with_capacity(graph.edges().len() + 1);
    ious.push(0.0);
    for i in 0..graph.edges().len() {
        drawer.draw_edge(graph, i, &mut drawn);
        ious.push(Overlap::of(&target, &drawn).iou());
    }
    Ok(ious)
}

/// Where a stream with prefix IoUs `ious` should stop: the first prefix
/// (of at least one edge) within [`IOU_SLACK`] of the best.
pub fn best_stop(ious: &[f32]) -> usize {
    let best = ious.iter().skip(1).fold(0.0f32, |a, &b| a.max(b));
    (1..ious.len())
        .find(|&k| ious[k] >= best - IOU_SLACK)
        .unwrap_or(ious.len().saturating_sub(1).max(1))
}

/// Edges a decode may reach before it counts as a runaway: twice the true
/// graph's and 16 more, within the model's positions (5 of the first 12
/// validation decodes of the step-9,300 bridge prior passed it, the edge
/// limit's runaways and long decodes that would have stopped later).
pub fn runaway_cap(model: &Model, true_edges: usize) -> usize {
    (2 * true_edges + 16).min(model.config().max_edges as usize)
}

/// The stop sequence of `image`, a picture of a graph of `true_edges`
/// edges, if the greedy decode of `model` runs away: it does not end by
/// [`runaway_cap`]. Its stop is at [`best_stop`], and it reads the decode
/// to [`PAST_END`] edges past that. A decode that ends by itself gives
/// none: its stop is the model's own, taught by teacher forcing, and
/// reading it back would only confirm it (tried: rewarding every decode's
/// best prefix, stops included, collapsed to 1-edge decodes within 1,200
/// steps, each early stop confirming itself).
pub fn stop_sequence(
    model: &Model,
    image: Vec<u8>,
    neighbour: Vec<Vec<Token>>,
    category: Category,
    true_edges: usize,
) -> anyhow::Result<Option<Sequence>> {
    let mut d = greedy_decode(model, &image, &neighbour, category, runaway_cap(model, true_edges))?;
    if d.ended {
        return Ok(None);
    }
    let stop = best_stop(&prefix_ious(&d.graph, &image)?);
    d.edges.truncate(stop + PAST_END);
    Ok(Some(Sequence::stop(image, d.edges, stop).with_neighbour(neighbour)))
}

/// Edges (p tokens each) as a stream `S(G)`: each followed by `<&>`, the
/// last by `<EOS>` — the form [`Decoder::encode`] reads a neighbour in.
pub fn stream_of(edges: &[Vec<Token>], category: Category) -> Vec<Token> {
    let vocab = procgen3d_core::tokens::Vocab::of_category(category);
    let mut out = Vec::with_capacity(edges.len() * (vocab.tokens_per_edge + 1));
    for (i, e) in edges.iter().enumerate() {
        out.extend_from_slice(e);
        out.push(if i + 1 == edges.len() { vocab.eos() } else { vocab.sep() });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::FloatModel;

    #[test]
    fn the_stop_is_the_first_prefix_near_the_best() {
        assert_eq!(best_stop(&[0.0, 0.2, 0.5, 0.498, 0.6, 0.591]), 4);
        assert_eq!(best_stop(&[0.0, 0.3, 0.309]), 1);
        assert_eq!(best_stop(&[0.0, 0.1, 0.2, 0.3]), 3);
        // Nothing drawn is never the stop: a stream has an edge.
        assert_eq!(best_stop(&[0.0]), 1);
        assert_eq!(best_stop(&[0.0, 0.0, 0.0]), 1);
    }

    /// The last prefix IoU is the whole graph's silhouette IoU as the
    /// reports measure it; a graph's own picture is matched better by the
    /// whole graph than by its first edge.
    #[test]
    fn prefix_ious_end_at_the_whole_silhouette() {
        for category in [Category::Cactus, Category::Bridge] {
            let s = crate::dataset::sample(category, 11, 128).unwrap();
            let image: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
            let ious = prefix_ious(&s.graph, &image).unwrap();
            assert_eq!(ious.len(), s.graph.edges().len() + 1);
            let mask: Vec<bool> = image.chunks(4).map(|px| px[3] >= 128).collect();
            let whole = crate::silhouette::iou(&crate::silhouette::silhouette(&s.graph, 128).unwrap(), &mask);
            assert!(
                (ious[ious.len() - 1] - whole).abs() < 1e-6,
                "{}: {ious:?} against {whole}",
                category.name()
            );
            assert!(whole > ious[1] && whole > 0.5, "{}: {ious:?}", category.name());
        }
    }

    /// A runaway's stop sequence reads the decode up to [`PAST_END`] edges
    /// past its stop, which lies within the decode; a decode that ends by
    /// itself gives none.
    #[test]
    fn a_runaway_gives_a_stop_sequence_and_an_ending_decode_none() {
        let config = crate::train::run::default_config(Category::Cactus);
        for (bias, runaway) in [(-40.0, true), (40.0, false)] {
            let mut model = FloatModel::random(Category::Cactus, config, 2);
            *model
                .get_mut(procgen3d_core::model::config::Role::OutB(0))
                .last_mut()
                .unwrap() = bias;
            let bytes = crate::nn::export::export(
                &model,
                procgen3d_core::model::file::Provenance {
                    seed_lo: 0,
                    seed_hi: 0,
                    steps: 0,
                    commit: "test",
                },
            )
            .unwrap();
            let int8 = Model::load(&bytes, Some(Category::Cactus)).unwrap();
            let s = crate::dataset::sample(Category::Cactus, 3, 128).unwrap();
            let image: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
            let d = greedy_decode(&int8, &image, &[], Category::Cactus, runaway_cap(&int8, 20)).unwrap();
            assert_eq!(d.graph.edges().len(), d.edges.len());
            assert_eq!(d.ended, !runaway, "bias {bias}");
            let seq = stop_sequence(&int8, image, Vec::new(), Category::Cactus, 20).unwrap();
            if !runaway {
                assert!(seq.is_none());
                continue;
            }
            assert_eq!(d.edges.len(), 56);
            let seq = seq.unwrap();
            let stop = seq.stop_at.unwrap();
            assert!(seq.edges.is_empty());
            assert!((1..=56).contains(&stop));
            assert_eq!(seq.reads(), 56.min(stop + PAST_END));
        }
    }
}
