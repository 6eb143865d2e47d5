//! The whole model's loss and gradients for one sequence (teacher-forced,
//! or a stop sequence over the model's own decode, [`super::rollout`]): the
//! float reference's forward (prefix, BOS, edges, blocks with the prefix
//! mask, final LayerNorm, within-edge head) with every activation kept, and
//! the backward through it. The loss is the mean cross-entropy over every
//! predicted slot: at decision position t (BOS, then each edge read) the p
//! slots of target edge t, and at the last position `<EOS>` on slot 0. A
//! stop sequence has one row per position, on slot 0 only: "not `<EOS>`",
//! then `<EOS>`.
//!
//! Laid out as llm.c lays out GPT-2: the embeddings (`embed_forward`,
//! keeping an `EmbedCache`, and `embed_backward`), each transformer block
//! (`block_forward`, keeping a `LayerCache`, and `block_backward`) and the
//! head with its loss (`head_loss`, forward and backward in one, since
//! nothing after it needs its activations); [`loss_and_grads`] runs them in
//! order and back.

// Index loops mirror the maths (llm.c style); iterator chains would hide it.
#![allow(clippy::needless_range_loop)]

use procgen3d_core::graph::{Attr, Category, BINS};
use procgen3d_core::model::config::{patch_input, slot_outputs, Role};
use procgen3d_core::model::weights::role_id;
use procgen3d_core::rng::Rng;
use procgen3d_core::tokens::grammar::slot_range;
use procgen3d_core::tokens::Token;

use super::ops::*;
use super::scratch::{copy, scratch, zeros, Buf};
use crate::nn::FloatModel;

/// One training sequence.
#[derive(Clone, Debug)]
pub struct Sequence {
    /// The model input image, 128×128×4 bytes.
    pub image: Vec<u8>,
    /// Edges, p tokens each: the targets.
    pub edges: Vec<Vec<Token>>,
    /// What the backbone reads for each edge, where it differs from
    /// `edges` (input noise, [`Sequence::jitter_inputs`]; the model's own
    /// decode, [`Sequence::stop`]); `None`: the edges themselves (plain
    /// teacher forcing).
    pub inputs: Option<Vec<Vec<Token>>>,
    /// A stop sequence ([`Sequence::stop`]): `edges` is empty and every
    /// position trains only the stop decision, `<EOS>` from this many
    /// edges on, anything else before.
    pub stop_at: Option<usize>,
    /// The retrieved neighbour's edges (p tokens each) a
    /// retrieval-augmented model reads between the image and BOS; empty:
    /// none (always for a plain model).
    pub neighbour: Vec<Vec<Token>>,
    /// The category whose renderer drew the picture, where known (the tree
    /// model's pictures are bare or leafy): which bank its neighbour comes
    /// from.
    pub rendered: Option<Category>,
}

impl Sequence {
    /// A teacher-forced sequence: the backbone reads the targets.
    pub fn new(image: Vec<u8>, edges: Vec<Vec<Token>>) -> Sequence {
        Sequence {
            image,
            edges,
            inputs: None,
            stop_at: None,
            neighbour: Vec::new(),
            rendered: None,
        }
    }

    /// A stop sequence: the backbone reads `inputs` (the model's own
    /// decode of `image`, [`super::rollout`]) and at each position (BOS,
    /// then each edge read) learns only whether to end the stream: to go on
    /// while fewer than `stop_at` edges are read, to emit `<EOS>` from there
    /// on. Teacher forcing shows the model only true prefixes; this shows
    /// it its own.
    pub fn stop(image: Vec<u8>, inputs: Vec<Vec<Token>>, stop_at: usize) -> Sequence {
        Sequence {
            image,
            edges: Vec::new(),
            inputs: Some(inputs),
            stop_at: Some(stop_at),
            neighbour: Vec::new(),
            rendered: None,
        }
    }

    /// The same sequence reading `neighbour` (edges of p tokens) as its
    /// retrieved neighbour.
    pub fn with_neighbour(mut self, neighbour: Vec<Vec<Token>>) -> Sequence {
        self.neighbour = neighbour;
        self
    }

    /// How many edges the backbone reads.
    pub fn reads(&self) -> usize {
        self.inputs.as_ref().map_or(self.edges.len(), Vec::len)
    }

    /// The tokens the backbone reads for edge `t`.
    fn input(&self, t: usize) -> &[Token] {
        match &self.inputs {
            Some(x) => &x[t],
            None => &self.edges[t],
        }
    }

    /// Input noise against exposure bias: each edge the backbone reads
    /// has, with probability `rate`, one of its vertex coordinates moved a
    /// bin (±1, clamped), while every target stays the true token. A greedy
    /// decode that places a vertex a bin beside an existing one (the
    /// bridge prior's runaways, models/bridge/card.md) then meets states
    /// the model was trained on: it learns to continue the true graph and
    /// to stop. The within-edge head still reads the true earlier slots.
    pub fn jitter_inputs(&mut self, category: Category, rate: f64, rng: &mut Rng) {
        let schema = category.schema();
        let n = schema.node_attrs.len();
        let coords: Vec<usize> = (0..2 * n)
            .filter(|&j| matches!(schema.node_attrs[j % n], Attr::X | Attr::Y | Attr::Z))
            .collect();
        let mut inputs = self.edges.clone();
        for e in &mut inputs {
            if coords.is_empty() || !rng.chance(rate) {
                continue;
            }
            let j = coords[rng.range(0, coords.len() as u32) as usize];
            let up = rng.chance(0.5);
            e[j] = match (e[j], up) {
                (0, false) => 1,
                (t, false) => t - 1,
                (t, true) if t + 1 >= BINS => t - 1,
                (t, true) => t + 1,
            };
        }
        self.inputs = Some(inputs);
    }
}

/// Gradients shaped like a model's tensors.
pub type Grads = Vec<Vec<f32>>;

/// Zero gradients for `model`.
pub fn zero_grads(model: &FloatModel) -> Grads {
    model.tensors.iter().map(|t| vec![0.0; t.len()]).collect()
}

/// What a block's backward needs of its forward: its input, every
/// intermediate activation and the LayerNorms' (mean, 1/σ) per row.
struct LayerCache {
    x: Buf,
    ln1: Buf,
    ln1s: Vec<(f32, f32)>,
    qkv: Buf,
    probs: Buf,
    att: Buf,
    mid: Buf,
    ln2: Buf,
    ln2s: Vec<(f32, f32)>,
    pre: Buf,
    act: Buf,
}

/// Index of `role`'s tensor (and its gradient) in `model`.
fn tensor_id(model: &FloatModel, role: Role) -> usize {
    role_id(role, model.category.schema().tokens_per_edge(), &model.config)
}

/// Block `l` forward over `t_len` positions (the prefix attends within
/// itself, every later position to all before it): `h` becomes
/// `mid + MLP(LN2(mid))` with `mid = h + Attn(LN1(h))`. Returns the cache
/// its backward reads.
fn block_forward(model: &FloatModel, l: usize, h: &mut [f32], t_len: usize) -> LayerCache {
    let c = model.config;
    let (d, ffn, heads, prefix) = (c.d as usize, c.ffn as usize, c.heads as usize, c.prefix_len());
    let w = |r: Role| model.get(r);
    let l8 = l as u8;
    let x = copy(h);
    let mut ln1 = scratch(t_len * d);
    let ln1s = layernorm_fwd(&x, w(Role::Ln1G(l8)), w(Role::Ln1B(l8)), t_len, d, &mut ln1);
    let mut qkv = scratch(t_len * 3 * d);
    linear_fwd(&ln1, w(Role::Wqkv(l8)), w(Role::Bqkv(l8)), t_len, d, 3 * d, &mut qkv);
    let mut att = scratch(t_len * d);
    let probs = attention_fwd(&qkv, t_len, d, heads, prefix, &mut att);
    let mut o = scratch(t_len * d);
    linear_fwd(&att, w(Role::Wo(l8)), w(Role::Bo(l8)), t_len, d, d, &mut o);
    let mut mid = scratch(t_len * d);
    for ((m, a), b) in mid.iter_mut().zip(x.iter()).zip(o.iter()) {
        *m = a + b;
    }
    let mut ln2 = scratch(t_len * d);
    let ln2s = layernorm_fwd(&mid, w(Role::Ln2G(l8)), w(Role::Ln2B(l8)), t_len, d, &mut ln2);
    let mut pre = scratch(t_len * ffn);
    linear_fwd(&ln2, w(Role::W1(l8)), w(Role::B1(l8)), t_len, d, ffn, &mut pre);
    let mut act = scratch(t_len * ffn);
    gelu_fwd(&pre, &mut act);
    linear_fwd(&act, w(Role::W2(l8)), w(Role::B2(l8)), t_len, ffn, d, &mut o);
    for ((hv, a), b) in h.iter_mut().zip(mid.iter()).zip(o.iter()) {
        *hv = a + b;
    }
    LayerCache {
        x,
        ln1,
        ln1s,
        qkv,
        probs,
        att,
        mid,
        ln2,
        ln2s,
        pre,
        act,
    }
}

/// Block `l` backward: from the loss's gradient `dh` at the block's output,
/// adds its parameters' gradients into `grads` and returns the gradient at
/// its input.
fn block_backward(model: &FloatModel, l: usize, cch: &LayerCache, dh: &[f32], t_len: usize, grads: &mut Grads) -> Buf {
    let c = model.config;
    let (d, ffn, heads) = (c.d as usize, c.ffn as usize, c.heads as usize);
    let w = |r: Role| model.get(r);
    let id = |r: Role| tensor_id(model, r);
    let l8 = l as u8;
    // h = mid + W2·gelu(W1·LN2(mid))
    let mut dact = zeros(t_len * ffn);
    {
        let (gw, gb) = two_mut(grads, id(Role::W2(l8)), id(Role::B2(l8)));
        linear_bwd(&cch.act, w(Role::W2(l8)), dh, t_len, ffn, d, &mut dact, gw, gb);
    }
    let mut dpre = zeros(t_len * ffn);
    gelu_bwd(&cch.pre, &dact, &mut dpre);
    let mut dln2 = zeros(t_len * d);
    {
        let (gw, gb) = two_mut(grads, id(Role::W1(l8)), id(Role::B1(l8)));
        linear_bwd(&cch.ln2, w(Role::W1(l8)), &dpre, t_len, d, ffn, &mut dln2, gw, gb);
    }
    let mut dmid = copy(dh);
    {
        let (gg, gb) = two_mut(grads, id(Role::Ln2G(l8)), id(Role::Ln2B(l8)));
        layernorm_bwd(
            &cch.mid,
            w(Role::Ln2G(l8)),
            &cch.ln2s,
            &dln2,
            t_len,
            d,
            &mut dmid,
            gg,
            gb,
        );
    }
    // mid = x + Wo·att
    let mut datt = zeros(t_len * d);
    {
        let (gw, gb) = two_mut(grads, id(Role::Wo(l8)), id(Role::Bo(l8)));
        linear_bwd(&cch.att, w(Role::Wo(l8)), &dmid, t_len, d, d, &mut datt, gw, gb);
    }
    let mut dqkv = zeros(t_len * 3 * d);
    attention_bwd(&cch.qkv, &cch.probs, &datt, t_len, d, heads, &mut dqkv);
    let mut dln1 = zeros(t_len * d);
    {
        let (gw, gb) = two_mut(grads, id(Role::Wqkv(l8)), id(Role::Bqkv(l8)));
        linear_bwd(&cch.ln1, w(Role::Wqkv(l8)), &dqkv, t_len, d, 3 * d, &mut dln1, gw, gb);
    }
    let mut dx = dmid;
    {
        let (gg, gb) = two_mut(grads, id(Role::Ln1G(l8)), id(Role::Ln1B(l8)));
        layernorm_bwd(&cch.x, w(Role::Ln1G(l8)), &cch.ln1s, &dln1, t_len, d, &mut dx, gg, gb);
    }
    dx
}

/// Index of a token within its slot's range.
fn slot_index(model: &FloatModel, j: usize, t: Token) -> usize {
    let start = slot_range(model.category.schema(), j).map_or(0, |r| r.start);
    t.saturating_sub(start) as usize
}

/// Writes the p slot embeddings of `tokens` one after another into `out`
/// (`p · slot_dim` values): an edge's input before its projection, read or
/// aligned.
fn slot_embeddings(model: &FloatModel, tokens: &[Token], out: &mut [f32]) {
    let sd = model.config.slot_dim as usize;
    for (j, &tok) in tokens.iter().enumerate() {
        let idx = slot_index(model, j, tok);
        out[j * sd..(j + 1) * sd].copy_from_slice(&model.get(Role::TokEmb(j as u8))[idx * sd..(idx + 1) * sd]);
    }
}

/// The backward of [`slot_embeddings`]: adds `g` (`p · slot_dim` values)
/// into the gradients of the slot embeddings `tokens` read.
fn slot_embeddings_backward(model: &FloatModel, tokens: &[Token], g: &[f32], grads: &mut Grads) {
    let sd = model.config.slot_dim as usize;
    for (j, &tok) in tokens.iter().enumerate() {
        let idx = slot_index(model, j, tok);
        let row = &mut grads[tensor_id(model, Role::TokEmb(j as u8))][idx * sd..(idx + 1) * sd];
        for (a, b) in row.iter_mut().zip(&g[j * sd..(j + 1) * sd]) {
            *a += b;
        }
    }
}

/// Where a sequence's rows sit: the image prefix, the neighbour edges a
/// retrieval-augmented model reads, BOS, then the edges the backbone reads.
struct Positions<'s> {
    /// Neighbour edges read (before BOS).
    nb: usize,
    /// Edges read after BOS (each a decision position).
    e: usize,
    /// Context before BOS: the prefix and the neighbour edges.
    ctx: usize,
    /// Every position.
    t_len: usize,
    /// Every edge-embedded row, neighbour edges first: its tokens, its
    /// position-embedding row and its place in the sequence.
    embedded: Vec<(&'s [Token], usize, usize)>,
}

impl<'s> Positions<'s> {
    fn of(model: &FloatModel, seq: &'s Sequence) -> Positions<'s> {
        let c = model.config;
        let prefix = c.prefix_len();
        let e = seq.reads().min(c.max_edges as usize);
        let nb = seq.neighbour.len().min(c.neighbours as usize);
        let ctx = prefix + nb;
        let embedded = (0..nb)
            .map(|i| (&seq.neighbour[i][..], i + 1, prefix + i))
            .chain((0..e).map(|t| (seq.input(t), t + 1, ctx + 1 + t)))
            .collect();
        Positions {
            nb,
            e,
            ctx,
            t_len: ctx + 1 + e,
            embedded,
        }
    }
}

/// What the embeddings' backward needs of their forward: the patches'
/// pixels, the edge rows' concatenated slot embeddings and, for a model
/// with canvas feedback, every decision position's canvas.
struct EmbedCache {
    patches: Buf,
    edge_in: Buf,
    canvas: Buf,
    aligned: Buf,
}

/// The aligned neighbour edge decision position `r` reads
/// ([`Config::aligned`]; BOS is 0, then each edge read): the neighbour's
/// edge r, if the prefix reads one (`neighbours` of them).
///
/// [`Config::aligned`]: procgen3d_core::model::config::Config::aligned
fn aligned_edge(seq: &Sequence, r: usize, neighbours: u16) -> Option<&[Token]> {
    seq.neighbour.get(r).filter(|_| r < neighbours as usize).map(|e| &e[..])
}

/// Every decision position's aligned edge, of the first `dec`
/// ([`aligned_edge`]).
fn aligned_edges(seq: &Sequence, dec: usize, neighbours: u16) -> impl Iterator<Item = (usize, &[Token])> {
    (0..dec).filter_map(move |r| aligned_edge(seq, r, neighbours).map(|e| (r, e)))
}

/// The canvas every decision position of `seq` reads (`dec` of them: BOS,
/// then each edge read), row after row: what the graph of the edges read
/// up to it leaves uncovered and overdraws against the picture's mask,
/// drawn as the core draws it for a decode ([`procgen3d_core::model::canvas`]).
/// An edge that does not build (input noise can make one) is not drawn.
pub fn canvas_rows(model: &FloatModel, seq: &Sequence, dec: usize) -> Buf {
    use procgen3d_core::graph::{ProcGraph, MAX_NODES};
    use procgen3d_core::mcts::{mask_from_image, MASK_SIDE, MASK_WORDS};
    use procgen3d_core::model::canvas::Canvas;
    use procgen3d_core::raster::{Bitmask, Silhouette};
    use procgen3d_core::tokens::builder::append_edge;
    let n = model.config.canvas_inputs();
    let mut rows = zeros(dec * n);
    let (mut tw, mut dw) = (vec![0u64; MASK_WORDS], vec![0u64; MASK_WORDS]);
    let (Ok(mut target), Ok(drawn)) = (Bitmask::new(&mut tw, MASK_SIDE), Bitmask::new(&mut dw, MASK_SIDE)) else {
        return rows;
    };
    mask_from_image(&seq.image, &mut target);
    let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
    let mut canvas = Canvas::new(&target, drawn, &mut *drawer, model.config.grid());
    let mut graph = Box::new(ProcGraph::new(model.category));
    canvas.features(&mut rows[..n]);
    for t in 1..dec {
        let edges = graph.edges().len();
        if append_edge(&mut *graph, seq.input(t - 1)).is_ok() {
            canvas.draw(&*graph, edges);
        }
        canvas.features(&mut rows[t * n..(t + 1) * n]);
    }
    rows
}

/// The embeddings into `h` (`t_len × d`): each patch projected plus its row
/// and column embeddings, BOS, and each edge row's slot embeddings
/// projected plus its position (and, for a neighbour edge, the segment)
/// embedding.
fn embed_forward(model: &FloatModel, seq: &Sequence, at: &Positions<'_>, h: &mut [f32]) -> EmbedCache {
    let c = model.config;
    let (d, grid, patch, pin) = (c.d as usize, c.grid(), c.patch as usize, c.patch_inputs());
    let prefix = c.prefix_len();
    let p = model.category.schema().tokens_per_edge();
    let sd = c.slot_dim as usize;
    let w = |r: Role| model.get(r);
    let mut patches = scratch(prefix * pin);
    for gy in 0..grid {
        for gx in 0..grid {
            let row = &mut patches[(gy * grid + gx) * pin..(gy * grid + gx + 1) * pin];
            patch_input(&seq.image, patch, gx, gy, row);
        }
    }
    linear_fwd(
        &patches,
        w(Role::PatchW),
        w(Role::PatchB),
        prefix,
        pin,
        d,
        &mut h[..prefix * d],
    );
    for gy in 0..grid {
        for gx in 0..grid {
            for k in 0..d {
                h[(gy * grid + gx) * d + k] += w(Role::RowEmb)[gy * d + k] + w(Role::ColEmb)[gx * d + k];
            }
        }
    }
    for k in 0..d {
        h[at.ctx * d + k] = w(Role::Bos)[k] + w(Role::PosEmb)[k];
    }
    let rows_in = at.embedded.len();
    let mut edge_in = scratch(rows_in * p * sd);
    for (r, &(tokens, _, _)) in at.embedded.iter().enumerate() {
        slot_embeddings(model, &tokens[..p], &mut edge_in[r * p * sd..(r + 1) * p * sd]);
    }
    if rows_in > 0 {
        let mut emb = scratch(rows_in * d);
        linear_fwd(&edge_in, w(Role::EdgeW), w(Role::EdgeB), rows_in, p * sd, d, &mut emb);
        for (r, &(_, pos, row)) in at.embedded.iter().enumerate() {
            for k in 0..d {
                let seg = if r < at.nb { w(Role::SegEmb)[k] } else { 0.0 };
                h[row * d + k] = emb[r * d + k] + w(Role::PosEmb)[pos * d + k] + seg;
            }
        }
    }
    let dec = at.e + 1;
    // Each decision position's input += `role`'s projection of its row of
    // `rows` (`width` values a row).
    let mut add_rows = |rows: &[f32], role: Role, width: usize| {
        let mut proj = scratch(dec * d);
        linear_fwd(rows, w(role), &[], dec, width, d, &mut proj);
        for (hv, v) in h[at.ctx * d..(at.ctx + dec) * d].iter_mut().zip(proj.iter()) {
            *hv += v;
        }
    };
    let canvas = if c.canvas {
        let rows = canvas_rows(model, seq, dec);
        add_rows(&rows, Role::CanvasW, c.canvas_inputs());
        rows
    } else {
        scratch(0)
    };
    let aligned = if c.aligned {
        let width = p * sd;
        let mut rows = zeros(dec * width);
        for (r, tokens) in aligned_edges(seq, dec, c.neighbours) {
            slot_embeddings(model, &tokens[..p], &mut rows[r * width..(r + 1) * width]);
        }
        add_rows(&rows, Role::AlignW, width);
        rows
    } else {
        scratch(0)
    };
    EmbedCache {
        patches,
        edge_in,
        canvas,
        aligned,
    }
}

/// The embeddings' backward from the gradient `dh` at the first block's
/// input: adds the patch projection's, the prefix and position
/// embeddings', BOS's, the segment's, the edge projection's and the slot
/// embeddings' gradients into `grads` (none for the pixels themselves).
fn embed_backward(
    model: &FloatModel,
    seq: &Sequence,
    at: &Positions<'_>,
    cache: &EmbedCache,
    dh: &[f32],
    grads: &mut Grads,
) {
    let c = model.config;
    let (d, grid, pin) = (c.d as usize, c.grid(), c.patch_inputs());
    let prefix = c.prefix_len();
    let p = model.category.schema().tokens_per_edge();
    let sd = c.slot_dim as usize;
    let id = |r: Role| tensor_id(model, r);
    let w = |r: Role| model.get(r);
    {
        let (gw, gb) = two_mut(grads, id(Role::PatchW), id(Role::PatchB));
        linear_bwd(
            &cache.patches,
            w(Role::PatchW),
            &dh[..prefix * d],
            prefix,
            pin,
            d,
            &mut [],
            gw,
            gb,
        );
    }
    for gy in 0..grid {
        for gx in 0..grid {
            for k in 0..d {
                let g = dh[(gy * grid + gx) * d + k];
                grads[id(Role::RowEmb)][gy * d + k] += g;
                grads[id(Role::ColEmb)][gx * d + k] += g;
            }
        }
    }
    for k in 0..d {
        grads[id(Role::Bos)][k] += dh[at.ctx * d + k];
        grads[id(Role::PosEmb)][k] += dh[at.ctx * d + k];
    }
    if c.canvas {
        let dec = at.e + 1;
        linear_bwd(
            &cache.canvas,
            w(Role::CanvasW),
            &dh[at.ctx * d..(at.ctx + dec) * d],
            dec,
            c.canvas_inputs(),
            d,
            &mut [],
            &mut grads[id(Role::CanvasW)],
            &mut [],
        );
    }
    if c.aligned {
        let (dec, width) = (at.e + 1, p * sd);
        let mut din = zeros(dec * width);
        linear_bwd(
            &cache.aligned,
            w(Role::AlignW),
            &dh[at.ctx * d..(at.ctx + dec) * d],
            dec,
            width,
            d,
            &mut din,
            &mut grads[id(Role::AlignW)],
            &mut [],
        );
        for (r, tokens) in aligned_edges(seq, dec, c.neighbours) {
            slot_embeddings_backward(model, &tokens[..p], &din[r * width..(r + 1) * width], grads);
        }
    }
    let rows_in = at.embedded.len();
    if rows_in == 0 {
        return;
    }
    let mut demb = scratch(rows_in * d);
    for (r, &(_, pos, row)) in at.embedded.iter().enumerate() {
        let g = &dh[row * d..(row + 1) * d];
        demb[r * d..(r + 1) * d].copy_from_slice(g);
        for k in 0..d {
            grads[id(Role::PosEmb)][pos * d + k] += g[k];
        }
        if r < at.nb {
            for k in 0..d {
                grads[id(Role::SegEmb)][k] += g[k];
            }
        }
    }
    let mut dedge = zeros(rows_in * p * sd);
    {
        let (gw, gb) = two_mut(grads, id(Role::EdgeW), id(Role::EdgeB));
        linear_bwd(
            &cache.edge_in,
            w(Role::EdgeW),
            &demb,
            rows_in,
            p * sd,
            d,
            &mut dedge,
            gw,
            gb,
        );
    }
    for (t, &(tokens, _, _)) in at.embedded.iter().enumerate() {
        slot_embeddings_backward(model, &tokens[..p], &dedge[t * p * sd..(t + 1) * p * sd], grads);
    }
}

/// The head's rows: (decision position, slot, target) for every predicted
/// slot — the p slots of each target edge, `<EOS>` on slot 0 at the end;
/// for a stop sequence one row per position, "not `<EOS>`" then `<EOS>`.
fn head_rows(model: &FloatModel, seq: &Sequence, dec: usize) -> Vec<(usize, usize, Target)> {
    let p = model.category.schema().tokens_per_edge();
    let eos = slot_outputs(model.category, 0) - 1;
    let mut rows = Vec::new();
    for i in 0..dec {
        match seq.stop_at {
            Some(m) if i < m => rows.push((i, 0, Target::Not(eos))),
            Some(_) => rows.push((i, 0, Target::Is(eos))),
            None if i < seq.edges.len() => {
                for j in 0..p {
                    rows.push((i, j, Target::Is(slot_index(model, j, seq.edges[i][j]))));
                }
            }
            None => rows.push((i, 0, Target::Is(eos))),
        }
    }
    rows
}

/// The final LayerNorm, the within-edge head and the loss over the `dec`
/// decision positions `hdec` (BOS and the edges read), forward and
/// backward: returns the mean cross-entropy over the head's rows and their
/// count, adds the head's gradients into `grads` and the gradient at
/// `hdec` into `dhdec`.
fn head_loss(
    model: &FloatModel,
    seq: &Sequence,
    hdec: &[f32],
    dec: usize,
    dhdec: &mut [f32],
    grads: &mut Grads,
) -> (f32, usize) {
    let c = model.config;
    let (d, hh) = (c.d as usize, c.head_hidden as usize);
    let p = model.category.schema().tokens_per_edge();
    let id = |r: Role| tensor_id(model, r);
    let w = |r: Role| model.get(r);
    let mut hf = scratch(dec * d);
    let hfs = layernorm_fwd(hdec, w(Role::LnfG), w(Role::LnfB), dec, d, &mut hf);
    let rows = head_rows(model, seq, dec);
    // Every position has a row (the last at least `<EOS>`), so r ≥ 1.
    let r = rows.len();
    // A row's input: its position's hidden state, the slot's embedding and
    // the embeddings of the edge's earlier (true) slots.
    let mut xh = scratch(r * d);
    for (n, &(i, j, _)) in rows.iter().enumerate() {
        let row = &mut xh[n * d..(n + 1) * d];
        for k in 0..d {
            row[k] = hf[i * d + k] + w(Role::HeadPos)[j * d + k];
        }
        for kk in 0..j {
            let idx = slot_index(model, kk, seq.edges[i][kk]);
            let emb = &w(Role::HeadEmb(kk as u8))[idx * d..(idx + 1) * d];
            for k in 0..d {
                row[k] += emb[k];
            }
        }
    }
    let mut upre = scratch(r * hh);
    linear_fwd(&xh, w(Role::HeadW), w(Role::HeadB), r, d, hh, &mut upre);
    let mut u = scratch(r * hh);
    gelu_fwd(&upre, &mut u);
    // Each slot's output layer over its rows, its cross-entropy, and the
    // gradient back to the rows' hidden units.
    let total = r as f32;
    let mut loss = 0.0f32;
    let mut du = zeros(r * hh);
    for j in 0..p {
        let members: Vec<usize> = (0..r).filter(|&n| rows[n].1 == j).collect();
        if members.is_empty() {
            continue;
        }
        let v = slot_outputs(model.category, j);
        let m = members.len();
        let mut uj = scratch(m * hh);
        for (q, &n) in members.iter().enumerate() {
            uj[q * hh..(q + 1) * hh].copy_from_slice(&u[n * hh..(n + 1) * hh]);
        }
        let mut logits = scratch(m * v);
        linear_fwd(
            &uj,
            w(Role::OutW(j as u8)),
            w(Role::OutB(j as u8)),
            m,
            hh,
            v,
            &mut logits,
        );
        // The copy head: each row's gates at its aligned neighbour token
        // and the bins beside it (`gates[q]`: logit index and gate row).
        let mut gates: Vec<Vec<(usize, usize)>> = vec![Vec::new(); m];
        if c.aligned {
            for (q, &n) in members.iter().enumerate() {
                let Some(e) = aligned_edge(seq, rows[n].0, c.neighbours) else {
                    continue;
                };
                for (idx, row, g) in crate::nn::reference::copy_gates(model, j, e[j], &u[n * hh..(n + 1) * hh]) {
                    logits[q * v + idx] += g;
                    gates[q].push((idx, row));
                }
            }
        }
        let targets: Vec<(Target, f32)> = members.iter().map(|&n| (rows[n].2, 1.0)).collect();
        let group = m as f32;
        let mut dl = zeros(m * v);
        // cross_entropy averages over its rows; rescale to the mean over
        // all rows.
        loss += cross_entropy(&logits, &targets, v, &mut dl) * group;
        for g in dl.iter_mut() {
            *g *= group / total;
        }
        let mut duj = zeros(m * hh);
        let (ow, ob) = (id(Role::OutW(j as u8)), id(Role::OutB(j as u8)));
        let (gw, gb) = two_mut(grads, ow, ob);
        linear_bwd(&uj, w(Role::OutW(j as u8)), &dl, m, hh, v, &mut duj, gw, gb);
        for (q, &n) in members.iter().enumerate() {
            for k in 0..hh {
                du[n * hh + k] += duj[q * hh + k];
            }
        }
        for (q, &n) in members.iter().enumerate() {
            for &(idx, row) in &gates[q] {
                let g = dl[q * v + idx];
                grads[id(Role::CopyB)][row] += g;
                for i in 0..hh {
                    grads[id(Role::CopyW)][row * hh + i] += g * u[n * hh + i];
                    du[n * hh + i] += g * w(Role::CopyW)[row * hh + i];
                }
            }
        }
    }
    let loss = loss / total;
    // The head's backward, then the final LayerNorm's.
    let mut dupre = zeros(r * hh);
    gelu_bwd(&upre, &du, &mut dupre);
    let mut dxh = zeros(r * d);
    {
        let (gw, gb) = two_mut(grads, id(Role::HeadW), id(Role::HeadB));
        linear_bwd(&xh, w(Role::HeadW), &dupre, r, d, hh, &mut dxh, gw, gb);
    }
    let mut dhf = zeros(dec * d);
    for (n, &(i, j, _)) in rows.iter().enumerate() {
        let g = &dxh[n * d..(n + 1) * d];
        for k in 0..d {
            dhf[i * d + k] += g[k];
            grads[id(Role::HeadPos)][j * d + k] += g[k];
        }
        for kk in 0..j {
            let idx = slot_index(model, kk, seq.edges[i][kk]);
            let ge = &mut grads[id(Role::HeadEmb(kk as u8))][idx * d..(idx + 1) * d];
            for k in 0..d {
                ge[k] += g[k];
            }
        }
    }
    let (gg, gb) = two_mut(grads, id(Role::LnfG), id(Role::LnfB));
    layernorm_bwd(hdec, w(Role::LnfG), &hfs, &dhf, dec, d, dhdec, gg, gb);
    (loss, r)
}

/// Mean loss over the sequence's predicted slots, and its count; gradients
/// (of the mean) are added into `grads`.
pub fn loss_and_grads(model: &FloatModel, seq: &Sequence, grads: &mut Grads) -> (f32, usize) {
    let d = model.config.d as usize;
    let at = Positions::of(model, seq);
    let mut h = scratch(at.t_len * d);
    let embedded = embed_forward(model, seq, &at, &mut h);
    let caches: Vec<LayerCache> = (0..model.config.layers as usize)
        .map(|l| block_forward(model, l, &mut h, at.t_len))
        .collect();
    let mut dh = zeros(at.t_len * d);
    let (loss, count) = head_loss(model, seq, &h[at.ctx * d..], at.e + 1, &mut dh[at.ctx * d..], grads);
    for l in (0..caches.len()).rev() {
        dh = block_backward(model, l, &caches[l], &dh, at.t_len, grads);
    }
    embed_backward(model, seq, &at, &embedded, &dh, grads);
    (loss, count)
}

/// Two distinct tensors' gradients at once.
fn two_mut(g: &mut Grads, a: usize, b: usize) -> (&mut [f32], &mut [f32]) {
    assert!(a < b, "tensor ids in layout order");
    let (lo, hi) = g.split_at_mut(b);
    (&mut lo[a], &mut hi[0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use procgen3d_core::graph::Category;
    use procgen3d_core::model::config::Config;
    use procgen3d_core::rng::Rng;

    fn tiny() -> Config {
        Config {
            d: 16,
            layers: 2,
            heads: 2,
            ffn: 24,
            slot_dim: 4,
            head_hidden: 12,
            max_edges: 8,
            patch: 32,
            neighbours: 0,
            canvas: false,
            aligned: false,
        }
    }

    /// Three edges of a sample and a random picture: a short sequence that
    /// still ends in `<EOS>`.
    fn short_sequence(category: Category) -> Sequence {
        let mut rng = Rng::new(5);
        let image: Vec<u8> = (0..128 * 128 * 4).map(|_| rng.next_u32() as u8).collect();
        let g = crate::generators::sample(category, 3).unwrap();
        let stream = crate::token_io::tokenize(&g, category.default_order()).unwrap();
        let p = category.schema().tokens_per_edge();
        let edges: Vec<Vec<Token>> = stream.chunks(p + 1).take(3).map(|c| c[..p].to_vec()).collect();
        Sequence::new(image, edges)
    }

    /// The first `n` edges of another sample: a neighbour to read.
    fn neighbour(category: Category, n: usize) -> Vec<Vec<Token>> {
        let g = crate::generators::sample(category, 8).unwrap();
        let stream = crate::token_io::tokenize(&g, category.default_order()).unwrap();
        let p = category.schema().tokens_per_edge();
        stream.chunks(p + 1).take(n).map(|c| c[..p].to_vec()).collect()
    }

    /// Finite differences on a few entries of every tensor of a tiny model
    /// (the bridge with its `<EOS>` row weighted 3 and every input edge
    /// jittered, so the inputs differ from the targets; the tree as a stop
    /// sequence, whose rows are "go on" twice, then `<EOS>` twice; cactus
    /// and bridge again as retrieval-augmented models reading a neighbour
    /// of 4 edges, 3 of them within capacity; the tree and the bridge once
    /// more reading canvas feedback; every retrieval-augmented case once
    /// more with aligned neighbour inputs).
    #[test]
    fn whole_model_gradients_match_finite_differences() {
        let cases = [
            (Category::Cactus, 0, false),
            (Category::Bridge, 0, false),
            (Category::Tree, 0, false),
            (Category::Cactus, 3, false),
            (Category::Bridge, 3, false),
            (Category::Tree, 0, true),
            (Category::Bridge, 3, true),
        ];
        // The retrieval-augmented cases again with aligned neighbour inputs.
        let aligned = cases.iter().filter(|c| c.1 > 0).map(|&(c, n, v)| (c, n, v, true));
        let cases = cases.iter().map(|&(c, n, v)| (c, n, v, false)).chain(aligned);
        for (category, neighbours, canvas, aligned) in cases {
            let config = Config {
                neighbours,
                canvas,
                aligned,
                ..tiny()
            };
            let mut model = FloatModel::random(category, config, 4);
            let mut seq = short_sequence(category);
            if neighbours > 0 {
                seq.neighbour = neighbour(category, 4);
            }
            if category == Category::Bridge {
                seq.jitter_inputs(category, 1.0, &mut Rng::new(9));
            }
            if category == Category::Tree {
                seq = Sequence::stop(seq.image, seq.edges, 2);
            }
            let loss = |model: &FloatModel, grads: &mut Grads| loss_and_grads(model, &seq, grads).0;
            let mut grads = zero_grads(&model);
            loss(&model, &mut grads);
            let mut worst = (0.0f64, String::new());
            for t in 0..model.tensors.len() {
                let n = model.tensors[t].len();
                for &i in &[0, n / 3, n - 1] {
                    let old = model.tensors[t][i];
                    let eps = 1e-2f32;
                    model.tensors[t][i] = old + eps;
                    let mut tmp = zero_grads(&model);
                    let up = loss(&model, &mut tmp) as f64;
                    model.tensors[t][i] = old - eps;
                    let down = loss(&model, &mut tmp) as f64;
                    model.tensors[t][i] = old;
                    let numeric = (up - down) / (2.0 * eps as f64);
                    let analytic = grads[t][i] as f64;
                    // f32 central differences of a loss near 5 carry ~5e-5 of
                    // rounding noise: below 1e-2 in magnitude, compare absolutely.
                    let rel = (numeric - analytic).abs() / (numeric.abs() + analytic.abs()).max(1e-2);
                    if rel > worst.0 {
                        worst = (
                            rel,
                            format!(
                                "{:?} [{i}]: numeric {numeric:e} analytic {analytic:e}",
                                model.specs[t].0
                            ),
                        );
                    }
                }
            }
            println!(
                "{}: worst gradient error {:.2e} at {}",
                category.name(),
                worst.0,
                worst.1
            );
            assert!(
                worst.0 <= 1e-2,
                "{}: worst relative error {:e} at {}",
                category.name(),
                worst.0,
                worst.1
            );
        }
    }

    /// A stop sequence's loss is the mean over its positions of −log(1 − p)
    /// before `stop_at` and −log p from it on, p the `<EOS>` probability
    /// that the float reference decoder gives on the same inputs.
    /// With a neighbour too (a retrieval-augmented model), and with canvas
    /// feedback: the trainer's forward is the reference decoder's.
    #[test]
    fn a_stop_sequence_trains_the_stop_on_the_inputs_it_reads() {
        for (neighbours, canvas) in [(0, false), (4, false), (0, true), (4, true)] {
            stop_sequence_matches_the_reference(neighbours, canvas, false);
        }
        stop_sequence_matches_the_reference(4, false, true);
        stop_sequence_matches_the_reference(4, true, true);
    }

    fn stop_sequence_matches_the_reference(neighbours: u16, canvas: bool, aligned: bool) {
        let config = Config {
            neighbours,
            canvas,
            aligned,
            ..tiny()
        };
        let mut model = FloatModel::random(Category::Pine, config, 4);
        // Random weights of the usual 0.1 would drown the rest in a canvas
        // of up to 32 ones; what matters is that it is read.
        for w in model.get_mut(Role::CanvasW) {
            *w *= 0.3;
        }
        let seq = short_sequence(Category::Pine);
        let inputs = seq.edges.clone();
        let near = if neighbours > 0 {
            neighbour(Category::Pine, 4)
        } else {
            Vec::new()
        };
        let rows = canvas_rows(&model, &seq, inputs.len() + 1);
        let n = model.config.canvas_inputs();
        if canvas {
            assert!(rows.iter().any(|&v| v > 0.0) && rows[..n] != rows[n..2 * n]);
        }
        let mut dec = crate::nn::reference::FloatDecoder::new(&model);
        dec.set_canvas(&rows[..n]);
        dec.encode(&seq.image, &super::super::rollout::stream_of(&near, Category::Pine));
        let mut p_eos = Vec::new();
        for t in 0..=inputs.len() {
            let logits = dec.slot_logits(0, &[]);
            let max = logits.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b)) as f64;
            let sum: f64 = logits.iter().map(|&x| (x as f64 - max).exp()).sum();
            p_eos.push((logits[logits.len() - 1] as f64 - max).exp() / sum);
            if t < inputs.len() {
                dec.set_canvas(&rows[(t + 1) * n..(t + 2) * n]);
                dec.push_edge(&inputs[t]);
            }
        }
        for stop_at in [0, 2, 4] {
            let stop = Sequence::stop(seq.image.clone(), inputs.clone(), stop_at).with_neighbour(near.clone());
            let (loss, rows) = loss_and_grads(&model, &stop, &mut zero_grads(&model));
            assert_eq!(rows, inputs.len() + 1);
            let want: f64 = p_eos
                .iter()
                .enumerate()
                .map(|(t, &p)| if t < stop_at { -(1.0 - p).ln() } else { -p.ln() })
                .sum::<f64>()
                / rows as f64;
            assert!(
                (loss as f64 - want).abs() < 1e-4,
                "stop at {stop_at}: {loss} against {want}"
            );
        }
    }

    /// Input noise moves one vertex coordinate of an input edge by one bin
    /// (about `rate` of the edges), never a target, never another slot;
    /// it changes the loss, and rate 0 reads the targets.
    #[test]
    fn input_noise_moves_one_coordinate_a_bin_and_keeps_the_targets() {
        for category in Category::ALL {
            let g = crate::generators::sample(category, 7).unwrap();
            let stream = crate::token_io::tokenize(&g, category.default_order()).unwrap();
            let p = category.schema().tokens_per_edge();
            let edges: Vec<Vec<Token>> = stream.chunks(p + 1).map(|c| c[..p].to_vec()).collect();
            let mut seq = Sequence::new(vec![0; 128 * 128 * 4], edges.clone());
            seq.jitter_inputs(category, 0.5, &mut Rng::new(3));
            assert_eq!(seq.edges, edges, "{}: targets kept", category.name());
            let inputs = seq.inputs.as_ref().unwrap();
            let mut moved = 0;
            for (a, b) in edges.iter().zip(inputs) {
                let diff: Vec<usize> = (0..p).filter(|&j| a[j] != b[j]).collect();
                assert!(diff.len() <= 1, "{}: {a:?} -> {b:?}", category.name());
                if let Some(&j) = diff.first() {
                    let n = category.schema().node_attrs.len();
                    assert!(j < 2 * n && matches!(category.schema().node_attrs[j % n], Attr::X | Attr::Y | Attr::Z));
                    assert_eq!((a[j] as i32 - b[j] as i32).abs(), 1);
                    assert!(b[j] < BINS);
                    moved += 1;
                }
            }
            let share = moved as f64 / edges.len() as f64;
            assert!(
                edges.len() < 20 || (0.3..0.7).contains(&share),
                "{}: {share}",
                category.name()
            );
        }
        let model = FloatModel::random(Category::Bridge, tiny(), 4);
        let mut seq = short_sequence(Category::Bridge);
        let clean = loss_and_grads(&model, &seq, &mut zero_grads(&model)).0;
        seq.jitter_inputs(Category::Bridge, 0.0, &mut Rng::new(3));
        assert_eq!(loss_and_grads(&model, &seq, &mut zero_grads(&model)).0, clean);
        seq.jitter_inputs(Category::Bridge, 1.0, &mut Rng::new(3));
        assert_ne!(loss_and_grads(&model, &seq, &mut zero_grads(&model)).0, clean);
    }
}
