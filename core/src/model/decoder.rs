//! The int8 decoder: image prefix, one causal position per edge, pre-LN
//! blocks, and the within-edge head (DESIGN §5).
//!
//! * The image (128×128, 4 channels) is cut into `patch`² patches, each
//!   projected to d and given a 2D position (row + column embeddings); the
//!   prefix attends to itself fully and is computed once.
//! * A retrieval-augmented model ([`Config::neighbours`] > 0) then reads
//!   the edges of a retrieved neighbour graph, `N` positions: neighbour edge
//!   `i` is embedded like an output edge (its slot embeddings projected)
//!   plus position embedding `i + 1` — the one output edge `i` gets — plus
//!   the segment vector, so the model can copy what fits and change what
//!   does not. `N` is 0 for a plain model or an empty neighbour.
//! * Position `C = P + N` is BOS; edge `t` sits at `C + 1 + t`, embedded
//!   as the projection of its p concatenated slot embeddings plus its
//!   position embedding. Neighbour and edge positions attend causally.
//! * A model with canvas feedback ([`Config::canvas`]) adds, at BOS and at
//!   every edge position after it, the projection of the canvas its caller
//!   set ([`Decoder::set_canvas`], [`super::canvas`]): what the graph drawn
//!   up to that edge leaves uncovered and overdraws, per patch.
//! * The KV cache is int8 with one scale per (position, head), head-major:
//!   `[layer][k|v][head][position][head_dim]`. [`Decoder::mark`] records the
//!   committed length and [`Decoder::rollback`] returns to it, so a search
//!   can use the positions after it as scratch.
//! * The within-edge head predicts slot j from
//!   `LN(h) + Σ_{i<j} E'_i[tok_i] + P_j` through a GELU MLP, with logits
//!   over slot j's range (slot 0 also has `<EOS>`).
//!
//! Matrix products are int8 ([`crate::quant`]); LayerNorm, softmax, GELU and
//! residuals are f32 in a fixed order. Nothing allocates.

use super::config::{slot_outputs, slot_size, Config, Role, COPY_OFFSETS, IMAGE_SIDE};
use super::file::{ModelError, ModelFile};
use super::region::{three, two, Region};
use super::weights::Weights;
use crate::graph::Category;
use crate::quant::{code, float, gemm_lanes, gemv, quantize_range_with, quantize_with, Code, Kernel, Le32};
use crate::tokens::grammar::slot_range;
use crate::tokens::{Token, MAX_TOKENS_PER_EDGE};

/// Buffer sizes a [`Workspace`] needs for a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WorkspaceSizes {
    /// f32 scratch.
    pub f32s: usize,
    /// int8 activation scratch.
    pub i8s: usize,
    /// int8 KV cache.
    pub kv: usize,
    /// f32 KV scales.
    pub kv_scales: usize,
}

impl WorkspaceSizes {
    /// Sizes for `config` and `category`.
    pub fn of(config: &Config, category: Category) -> WorkspaceSizes {
        let positions = config.max_positions();
        let layout = Layout::of(config, category);
        WorkspaceSizes {
            // The f32 regions are laid out by `Layout`; the int8 scratch holds
            // the widest quantised activation.
            f32s: layout.total,
            i8s: layout.widest,
            kv: config.layers as usize * 2 * positions * config.d as usize,
            kv_scales: config.layers as usize * 2 * config.heads as usize * positions,
        }
    }

    /// Total bytes.
    pub fn bytes(&self) -> usize {
        4 * self.f32s + self.i8s + self.kv + 4 * self.kv_scales
    }
}

/// Caller-provided buffers of a decoder.
pub struct Workspace<'a> {
    /// f32 scratch ([`WorkspaceSizes::f32s`] or more).
    pub f32s: &'a mut [f32],
    /// int8 scratch.
    pub i8s: &'a mut [i8],
    /// KV cache.
    pub kv: &'a mut [i8],
    /// KV scales.
    pub kv_scales: &'a mut [f32],
}

/// What one position's saved state takes ([`Decoder::save_last`]): its int8
/// keys and values in every layer and head, their scales, and its hidden
/// state — everything a later position or [`Decoder::slot_logits`] reads of
/// it, so a search can put a state it has computed once back in place of
/// recomputing it ([`Decoder::restore_edge`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StateSizes {
    /// int8 keys and values: `layers × 2 × d`.
    pub kv: usize,
    /// Their scales: `layers × 2 × heads`.
    pub scales: usize,
    /// The hidden state (`LN_f` output): `d`.
    pub hidden: usize,
}

impl StateSizes {
    /// Sizes for `config`.
    pub const fn of(config: &Config) -> StateSizes {
        let (layers, d, heads) = (config.layers as usize, config.d as usize, config.heads as usize);
        StateSizes {
            kv: layers * 2 * d,
            scales: layers * 2 * heads,
            hidden: d,
        }
    }
}

/// Most lanes one [`Decoder::push_lanes`] call computes.
pub const MAX_LANES: usize = 16;

/// What one lane of [`Decoder::push_lanes`] takes: its f32 activations
/// (hidden, normed, fused QKV, attention, projection, MLP) and one int8
/// code of the widest of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LaneSizes {
    /// f32s: `7·d + ffn`.
    pub f32s: usize,
    /// i8s: `max(d, ffn)`.
    pub i8s: usize,
}

impl LaneSizes {
    /// Sizes for `config`.
    pub const fn of(config: &Config) -> LaneSizes {
        let (d, ffn) = (config.d as usize, config.ffn as usize);
        // The lane's stretch ends with its MLP region.
        let last = LaneLayout::of(config).ffn;
        LaneSizes {
            f32s: last.at + last.len,
            i8s: if d > ffn { d } else { ffn },
        }
    }
}

/// Where a lane's activations sit in its [`LaneSizes::f32s`] stretch:
/// hidden, normed, fused QKV, attention, projection, MLP.
struct LaneLayout {
    x: Region,
    xn: Region,
    qkv: Region,
    att: Region,
    tmp: Region,
    ffn: Region,
}

impl LaneLayout {
    const fn of(config: &Config) -> LaneLayout {
        let (d, ffn) = (config.d as usize, config.ffn as usize);
        LaneLayout {
            x: Region::new(0, d),
            xn: Region::new(d, d),
            qkv: Region::new(2 * d, 3 * d),
            att: Region::new(5 * d, d),
            tmp: Region::new(6 * d, d),
            ffn: Region::new(7 * d, ffn),
        }
    }
}

/// Caller-provided scratch for [`Decoder::push_lanes`], [`LaneSizes`] per
/// lane.
pub struct Lanes<'a> {
    /// f32 activations, `lanes × LaneSizes::f32s`.
    pub f32s: &'a mut [f32],
    /// int8 codes, `lanes × LaneSizes::i8s`.
    pub i8s: &'a mut [i8],
}

impl Lanes<'static> {
    /// No lanes: nothing is batched.
    pub fn none() -> Lanes<'static> {
        Lanes {
            f32s: &mut [],
            i8s: &mut [],
        }
    }
}

impl Lanes<'_> {
    /// How many lanes fit, for a model of `sizes` (at most [`MAX_LANES`]).
    pub fn count(&self, sizes: &LaneSizes) -> usize {
        let fit = |len: usize, each: usize| len.checked_div(each).unwrap_or(0);
        fit(self.f32s.len(), sizes.f32s)
            .min(fit(self.i8s.len(), sizes.i8s))
            .min(MAX_LANES)
    }
}

/// A loaded model: the file's header and its tensors by role.
pub struct Model<'a> {
    /// The parsed file.
    pub file: ModelFile<'a>,
}

impl<'a> Model<'a> {
    /// Parses and checks `bytes` (see [`super::file::parse`]).
    pub fn load(bytes: &'a [u8], expected: Option<Category>) -> Result<Model<'a>, ModelError> {
        let file = super::file::parse(bytes, expected)?;
        Ok(Model { file })
    }

    /// [`Model::load`] into the caller's `slot`, in place: the tensor table
    /// is read straight into it and never passes through the stack by value
    /// (what a microcontroller needs, whose stack is small: the firmware
    /// keeps the slot in a static). `Ok`: the slot holds the model; on an
    /// error it is left empty.
    pub fn load_in(
        slot: &mut Option<Model<'a>>,
        bytes: &'a [u8],
        expected: Option<Category>,
    ) -> Result<(), ModelError> {
        let model = slot.insert(Model { file: ModelFile::EMPTY });
        let parsed = super::file::parse_into(bytes, expected, &mut model.file);
        if parsed.is_err() {
            *slot = None;
        }
        parsed
    }

    /// Configuration.
    pub fn config(&self) -> &Config {
        &self.file.config
    }

    /// Category.
    pub fn category(&self) -> Category {
        self.file.category
    }

    /// Bytes of all weights (int8 data, scales, row sums, f32 tensors).
    pub fn weight_bytes(&self) -> usize {
        self.file
            .tensors
            .iter()
            .map(|t| t.data.len() + t.scales.len() + t.rowsum.len())
            .sum()
    }
}

/// Offsets of the f32 scratch regions.
#[derive(Clone, Copy)]
struct Layout {
    /// The prefix positions' hidden states, `prefix × d`.
    prefix_x: Region,
    /// The hidden state of the position being run.
    x: Region,
    /// LayerNorm output.
    xn: Region,
    /// Fused Q, K, V (`3·d`; Q is also where a query is kept).
    qkv: Region,
    /// Attention output.
    att: Region,
    /// Projection output, and the scaled query.
    tmp: Region,
    /// MLP hidden units.
    ffn: Region,
    /// Attention scores over every position.
    scores: Region,
    /// The within-edge head's input.
    head_x: Region,
    /// The within-edge head's hidden units.
    head_u: Region,
    /// A patch's pixels, or an edge's slot embeddings (the widest input).
    input: Region,
    /// `LN_f` of the last position ([`Decoder::hidden`]).
    last: Region,
    /// `last` as it was at the committed length (restored by rollback).
    marked: Region,
    /// The canvas for the next decision position (empty without canvas
    /// feedback).
    canvas: Region,
    /// The aligned neighbour edge's slot embeddings for the next decision
    /// position (empty without [`Config::aligned`]).
    aligned: Region,
    /// The tokens of the neighbour edges read (p values each, exact as f32;
    /// empty without [`Config::aligned`]): the decoder reads the aligned
    /// edge of any position it is at, pushed, restored or rolled back to,
    /// from here, so a search supplies nothing beside the edges it pushes.
    neighbour: Region,
    /// f32s used in all.
    total: usize,
    /// Widest activation (patch, edge input, d, ffn, head hidden).
    widest: usize,
}

impl Layout {
    fn of(c: &Config, category: Category) -> Layout {
        let (d, ffn, hh) = (c.d as usize, c.ffn as usize, c.head_hidden as usize);
        let p = category.schema().tokens_per_edge();
        let prefix = c.prefix_len();
        let widest = d
            .max(ffn)
            .max(hh)
            .max(c.patch_inputs())
            .max(p * c.slot_dim as usize)
            .max(c.canvas_inputs());
        let mut at = 0;
        let mut take = |n: usize| {
            let r = Region::new(at, n);
            at += n;
            r
        };
        let mut layout = Layout {
            prefix_x: take(prefix * d),
            x: take(d),
            xn: take(d),
            qkv: take(3 * d),
            att: take(d),
            tmp: take(d),
            ffn: take(ffn),
            scores: take(c.max_positions()),
            head_x: take(d),
            head_u: take(hh),
            input: take(widest),
            last: take(d),
            marked: take(d),
            canvas: take(c.canvas_inputs()),
            aligned: take(if c.aligned { p * c.slot_dim as usize } else { 0 }),
            neighbour: take(if c.aligned { p * c.neighbours as usize } else { 0 }),
            total: 0,
            widest,
        };
        layout.total = at;
        layout
    }
}

/// Autoregressive int8 decoder over a [`Model`] and a [`Workspace`].
pub struct Decoder<'m, 'w> {
    model: &'w Model<'m>,
    ws: Workspace<'w>,
    kernel: Kernel,
    layout: Layout,
    /// Positions filled (prefix + neighbour + BOS + edges).
    len: usize,
    /// Position of BOS (prefix + neighbour edges read).
    bos: usize,
    committed: usize,
    /// Whether a canvas was set since the last decision position read one.
    canvas_set: bool,
}

/// `x += y`, element by element (a residual). Not inlined: the firmware's
/// flash holds one copy of the loop for every residual of the decoder.
#[inline(never)]
fn add(x: &mut [f32], y: &[f32]) {
    for (a, b) in x.iter_mut().zip(y) {
        *a += b;
    }
}

/// `x += w[from..]`, element by element (an embedding added to a hidden
/// state); not inlined, as [`add`].
#[inline(never)]
fn add_le(x: &mut [f32], w: Le32<'_>, from: usize) {
    w.add_f32(from, x);
}

fn layer_norm(x: &[f32], g: Le32<'_>, b: Le32<'_>, out: &mut [f32]) {
    let n = x.len() as f32;
    let mean = x.iter().sum::<f32>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
    let inv = 1.0 / libm::sqrtf(var + 1e-5);
    let (gs, short_g) = g.words_from(0, x.len());
    let (bs, short_b) = b.words_from(0, x.len());
    if short_g + short_b > 0 {
        for (i, (o, v)) in out.iter_mut().zip(x).enumerate() {
            *o = (v - mean) * inv * g.f32(i) + b.f32(i);
        }
        return;
    }
    // One pass over whole words (vectorised), the same arithmetic.
    let word = |w: &[u8]| f32::from_le_bytes([w[0], w[1], w[2], w[3]]);
    for (((o, v), gw), bw) in out.iter_mut().zip(x).zip(gs).zip(bs) {
        *o = (v - mean) * inv * word(gw) + word(bw);
    }
}

pub use crate::quant::float::{gelu, tanh};

impl<'m, 'w> Decoder<'m, 'w> {
    /// A decoder for `model` over `ws`; fails if a buffer is too small.
    pub fn new(model: &'w Model<'m>, ws: Workspace<'w>, kernel: Kernel) -> Result<Self, ModelError> {
        let need = WorkspaceSizes::of(model.config(), model.category());
        if ws.f32s.len() < need.f32s
            || ws.i8s.len() < need.i8s
            || ws.kv.len() < need.kv
            || ws.kv_scales.len() < need.kv_scales
        {
            return Err(ModelError::WorkspaceTooSmall);
        }
        let kernel = if kernel.available() { kernel } else { Kernel::Scalar };
        Ok(Decoder {
            model,
            layout: Layout::of(model.config(), model.category()),
            ws,
            kernel,
            len: 0,
            bos: model.config().prefix_len(),
            committed: 0,
            canvas_set: false,
        })
    }

    /// Positions filled.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing has been encoded yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Edges pushed after BOS.
    pub fn edges(&self) -> usize {
        self.len.saturating_sub(self.bos + 1)
    }

    /// Neighbour edges read by the last [`Decoder::encode`].
    pub fn neighbour_edges(&self) -> usize {
        self.bos - self.model.config().prefix_len()
    }

    /// Records the current length as committed, with the last position's
    /// hidden state, so [`Decoder::slot_logits`] is valid after a rollback.
    pub fn mark(&mut self) {
        self.committed = self.len;
        let (d, lay) = (self.model.config().d as usize, self.layout);
        self.ws.f32s.copy_within(lay.last.first(d).range(), lay.marked.at);
    }

    /// Returns to the committed length (later positions become scratch) and
    /// restores the committed position's hidden state.
    pub fn rollback(&mut self) {
        self.len = self.committed;
        let (d, lay) = (self.model.config().d as usize, self.layout);
        self.ws.f32s.copy_within(lay.marked.first(d).range(), lay.last.at);
    }

    /// Edges that can still be pushed before the sequence is full.
    pub fn room(&self) -> usize {
        (self.model.config().max_edges as usize).saturating_sub(self.edges())
    }

    /// Edges at the committed length.
    pub fn committed_edges(&self) -> usize {
        self.committed.saturating_sub(self.bos + 1)
    }

    /// The model's configuration.
    pub fn config(&self) -> &Config {
        self.model.config()
    }

    /// The kernel in use.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// `LN_f` of the last position's hidden state.
    pub fn hidden(&self) -> &[f32] {
        self.layout.last.of(self.ws.f32s)
    }

    fn w(&self) -> Weights<'w, 'm> {
        Weights::new(&self.model.file)
    }

    /// Encodes the image (128×128 pixels × 4 channels, row-major, u8) as the
    /// prefix, then the BOS position, with no neighbour; resets the sequence.
    pub fn encode_image(&mut self, image: &[u8]) -> Result<(), ModelError> {
        self.encode(image, &[])
    }

    /// Encodes the image as the prefix, then — for a retrieval-augmented
    /// model — the first [`Config::neighbours`] edges of `neighbour`, a
    /// stream `S(G)` (edges of p tokens, each followed by `<&>` or
    /// `<EOS>`: a bank entry, [`crate::retrieval::Bank::tokens`]), then BOS;
    /// resets the sequence. A plain model reads no neighbour, whatever is
    /// passed. A neighbour token outside its slot's range is
    /// [`ModelError::BadToken`].
    pub fn encode(&mut self, image: &[u8], neighbour: &[Token]) -> Result<(), ModelError> {
        let c = *self.model.config();
        if image.len() != IMAGE_SIDE * IMAGE_SIDE * 4 {
            return Err(ModelError::BadImage { bytes: image.len() });
        }
        let p = self.model.category().schema().tokens_per_edge();
        let (d, grid, patch) = (c.d as usize, c.grid(), c.patch as usize);
        let prefix = c.prefix_len();
        let lay = self.layout;
        let (patch_w, patch_b) = (self.w().q(Role::PatchW), self.w().f(Role::PatchB));
        let (row_emb, col_emb) = (self.w().f(Role::RowEmb), self.w().f(Role::ColEmb));
        for gy in 0..grid {
            for gx in 0..grid {
                let pi = gy * grid + gx;
                let pixels = lay.input.first(c.patch_inputs());
                super::config::patch_input(image, patch, gx, gy, pixels.of_mut(self.ws.f32s));
                let (input, out) = two(self.ws.f32s, pixels, lay.prefix_x.row(pi, d));
                let qv = quantize_with(self.kernel, input, &mut self.ws.i8s[..pixels.len]);
                gemv(self.kernel, &patch_w, &qv, Some(patch_b), out);
                for (k, o) in out.iter_mut().enumerate() {
                    *o += row_emb.f32(gy * d + k) + col_emb.f32(gx * d + k);
                }
            }
        }
        for l in 0..c.layers as usize {
            // Keys and values of every prefix position first, then full
            // attention. A position's query is projected again from its
            // input (unchanged until its own `finish_block`) rather than kept
            // for all 64 positions: 32 KiB less scratch for d 128, which a
            // microcontroller's SRAM needs more than the 1/3 extra projection
            // of the prefix costs.
            for i in 0..prefix {
                self.project_qkv(l, lay.prefix_x.row(i, d), i, None);
            }
            for i in 0..prefix {
                self.project(l, lay.prefix_x.row(i, d), d);
                self.store_q(lay.tmp);
                self.attend(l, lay.tmp, prefix);
                self.finish_block(l, lay.prefix_x.row(i, d));
            }
        }
        self.len = prefix;
        self.bos = prefix;
        let edges = neighbour.chunks(p + 1).filter(|e| e.len() >= p);
        for (i, e) in edges.take(c.neighbours as usize).enumerate() {
            self.embed_edge(&e[..p], i + 1, true)?;
            self.run_position(lay.x)?;
            if c.aligned {
                let kept = lay.neighbour.row(i, p).of_mut(self.ws.f32s);
                for (k, &t) in kept.iter_mut().zip(&e[..p]) {
                    *k = f32::from(t);
                }
            }
        }
        self.bos = self.len;
        // BOS.
        let bos = self.w().f(Role::Bos);
        let pos = self.w().f(Role::PosEmb);
        let x = lay.x.of_mut(self.ws.f32s);
        bos.copy_f32(0, x);
        add_le(x, pos, 0);
        self.add_canvas()?;
        self.add_aligned(0)?;
        self.run_position(lay.x)?;
        self.mark();
        Ok(())
    }

    /// Whether the model reads canvas feedback ([`Config::canvas`]): then
    /// [`Decoder::set_canvas`] must come before [`Decoder::encode`] (the
    /// canvas with nothing drawn) and before every [`Decoder::push_edge`]
    /// (with the pushed edge drawn).
    pub fn reads_canvas(&self) -> bool {
        self.model.config().canvas
    }

    /// Sets the canvas the next decision position reads
    /// ([`super::canvas::features`]; [`Config::canvas_inputs`] values). A
    /// model without canvas feedback ignores it; a canvas of another
    /// length is [`ModelError::Canvas`].
    pub fn set_canvas(&mut self, canvas: &[f32]) -> Result<(), ModelError> {
        if self.reads_canvas() && canvas.len() != self.layout.canvas.len {
            return Err(ModelError::Canvas);
        }
        self.set_canvas_with(|out| out.copy_from_slice(canvas));
        Ok(())
    }

    /// Sets the canvas the next decision position reads by letting `fill`
    /// write it in place (its [`Config::canvas_inputs`] values; a
    /// [`super::canvas::Canvas`]'s features, say), with no copy on the
    /// stack. A model without canvas feedback does not call `fill`.
    pub fn set_canvas_with(&mut self, fill: impl FnOnce(&mut [f32])) {
        if self.reads_canvas() {
            fill(self.layout.canvas.of_mut(self.ws.f32s));
            self.canvas_set = true;
        }
    }

    /// The aligned edge of decision `r` ([`Config::aligned`]): neighbour
    /// edge `r` of those [`Decoder::encode`] read (the decision at BOS
    /// reads edge 0, the one after edge t edge t + 1), none past their end
    /// or for a model without aligned inputs. Its first p tokens are the
    /// edge's.
    fn aligned_edge(&self, r: usize) -> Option<[Token; MAX_TOKENS_PER_EDGE]> {
        if !self.model.config().aligned || r >= self.neighbour_edges() {
            return None;
        }
        let p = self.model.category().schema().tokens_per_edge();
        let mut edge = [0; MAX_TOKENS_PER_EDGE];
        for (t, &k) in edge.iter_mut().zip(self.layout.neighbour.row(r, p).of(self.ws.f32s)) {
            // Exact: written from a token by `encode`.
            *t = k as Token;
        }
        Some(edge)
    }

    /// Writes the p slot embeddings of `tokens` (each in its slot's range,
    /// else [`ModelError::BadToken`]) one after another into `into`: an
    /// edge's input before its projection, whether the edge is read or
    /// aligned.
    fn slot_embeddings(&mut self, tokens: &[Token], into: Region) -> Result<(), ModelError> {
        let schema = self.model.category().schema();
        let sd = self.model.config().slot_dim as usize;
        for (j, &tok) in tokens.iter().enumerate() {
            let range = slot_range(schema, j).ok_or(ModelError::BadToken)?;
            if !range.contains(&tok) {
                return Err(ModelError::BadToken);
            }
            let emb = self.w().f(Role::TokEmb(j as u8));
            emb.copy_f32((tok - range.start) as usize * sd, into.row(j, sd).of_mut(self.ws.f32s));
        }
        Ok(())
    }

    /// Writes the projection of decision `r`'s aligned edge
    /// ([`Decoder::aligned_edge`]) into `tmp`; false, writing nothing, for
    /// a model without aligned inputs or past the neighbour's end.
    fn aligned_projection(&mut self, r: usize) -> Result<bool, ModelError> {
        let Some(edge) = self.aligned_edge(r) else {
            return Ok(false);
        };
        let p = self.model.category().schema().tokens_per_edge();
        self.slot_embeddings(&edge[..p], self.layout.aligned)?;
        self.project_input(Role::AlignW, self.layout.aligned);
        Ok(true)
    }

    /// Adds the projection of decision `r`'s aligned edge to the position
    /// input in `x` (nothing where [`Decoder::aligned_projection`] has
    /// none).
    fn add_aligned(&mut self, r: usize) -> Result<(), ModelError> {
        if self.aligned_projection(r)? {
            self.add_tmp_to_x();
        }
        Ok(())
    }

    /// Adds the projection of the canvas set to the position input in `x`
    /// (a model with canvas feedback; nothing otherwise), which then needs
    /// a new one. No canvas set is [`ModelError::Canvas`].
    fn add_canvas(&mut self) -> Result<(), ModelError> {
        if !self.reads_canvas() {
            return Ok(());
        }
        if !self.canvas_set {
            return Err(ModelError::Canvas);
        }
        self.canvas_set = false;
        self.project_input(Role::CanvasW, self.layout.canvas);
        self.add_tmp_to_x();
        Ok(())
    }

    /// `tmp = W·input` for the int8 matrix of `role` and the f32 `input`
    /// (the canvas, or the aligned edge's slot embeddings). One copy of the
    /// product for both: the firmware's flash is tight.
    #[inline(never)]
    fn project_input(&mut self, role: Role, input: Region) {
        let lay = self.layout;
        let w = self.w().q(role);
        let (v, out) = two(self.ws.f32s, input, lay.tmp);
        let qv = quantize_with(self.kernel, v, &mut self.ws.i8s[..input.len]);
        gemv(self.kernel, &w, &qv, None, out);
    }

    /// `x += tmp`: a projection [`Decoder::project_input`] wrote, added to the
    /// position input (one copy in the firmware's flash).
    #[inline(never)]
    fn add_tmp_to_x(&mut self) {
        let lay = self.layout;
        let (x, tmp) = two(self.ws.f32s, lay.x, lay.tmp);
        add(x, tmp);
    }

    /// Whether another edge position fits: a picture encoded
    /// ([`ModelError::NotEncoded`] if not), fewer than `max_edges` edges and
    /// a free position ([`ModelError::SequenceFull`] if not). The one check
    /// of [`Decoder::push_edge`], [`Decoder::restore_edge`] and
    /// [`Decoder::push_lanes`].
    fn edge_room(&self) -> Result<(), ModelError> {
        let c = self.model.config();
        if self.len == 0 {
            Err(ModelError::NotEncoded)
        } else if self.edges() >= c.max_edges as usize || self.len >= c.max_positions() {
            Err(ModelError::SequenceFull)
        } else {
            Ok(())
        }
    }

    /// Saves the state of the last position (an edge just pushed) into the
    /// three buffers ([`StateSizes`] long, or longer).
    pub fn save_last(&self, kv: &mut [i8], scales: &mut [f32], hidden: &mut [f32]) -> Result<(), ModelError> {
        let c = *self.model.config();
        let sizes = StateSizes::of(&c);
        if self.len == 0 {
            return Err(ModelError::NotEncoded);
        }
        if kv.len() < sizes.kv || scales.len() < sizes.scales || hidden.len() < sizes.hidden {
            return Err(ModelError::WorkspaceTooSmall);
        }
        let (positions, hd, pos) = (c.max_positions(), c.head_dim(), self.len - 1);
        for (i, scale) in scales[..sizes.scales].iter_mut().enumerate() {
            let slot = i * positions + pos;
            *scale = self.ws.kv_scales[slot];
            kv[i * hd..(i + 1) * hd].copy_from_slice(&self.ws.kv[slot * hd..(slot + 1) * hd]);
        }
        hidden[..sizes.hidden].copy_from_slice(self.layout.last.first(sizes.hidden).of(self.ws.f32s));
        Ok(())
    }

    /// Appends an edge position from a state [`Decoder::save_last`] saved
    /// at this same position after the same earlier positions: the decoder
    /// is then exactly as [`Decoder::push_edge`] of that edge leaves it, for
    /// the cost of a copy. Fails as `push_edge` would when the sequence is
    /// full.
    pub fn restore_edge(&mut self, kv: &[i8], scales: &[f32], hidden: &[f32]) -> Result<(), ModelError> {
        let c = *self.model.config();
        let sizes = StateSizes::of(&c);
        if kv.len() < sizes.kv || scales.len() < sizes.scales || hidden.len() < sizes.hidden {
            return Err(ModelError::WorkspaceTooSmall);
        }
        self.edge_room()?;
        let (positions, hd, pos) = (c.max_positions(), c.head_dim(), self.len);
        for (i, &scale) in scales[..sizes.scales].iter().enumerate() {
            let slot = i * positions + pos;
            self.ws.kv_scales[slot] = scale;
            self.ws.kv[slot * hd..(slot + 1) * hd].copy_from_slice(&kv[i * hd..(i + 1) * hd]);
        }
        self.layout
            .last
            .first(sizes.hidden)
            .of_mut(self.ws.f32s)
            .copy_from_slice(&hidden[..sizes.hidden]);
        self.len = pos + 1;
        Ok(())
    }

    /// Rewinds the sequence to its first `edges` edges, appends a saved
    /// position there ([`Decoder::restore_edge`]) and commits the result
    /// ([`Decoder::mark`]): how a search that ran ahead on a guessed edge
    /// takes the edge another search committed instead (`mcts::Searcher`).
    /// More edges than the sequence holds is [`ModelError::PastEnd`],
    /// changing nothing.
    pub fn restore_edge_at(
        &mut self,
        edges: usize,
        kv: &[i8],
        scales: &[f32],
        hidden: &[f32],
    ) -> Result<(), ModelError> {
        if self.len == 0 {
            return Err(ModelError::NotEncoded);
        }
        let held = self.edges();
        if edges > held {
            return Err(ModelError::PastEnd { edges, held });
        }
        let len = self.len;
        self.len = self.bos + 1 + edges;
        if let Err(e) = self.restore_edge(kv, scales, hidden) {
            self.len = len;
            return Err(e);
        }
        self.mark();
        Ok(())
    }

    /// Computes, in lanes, the positions of several *sibling* edges — each
    /// one that [`Decoder::push_edge`] would append to the current
    /// sequence — and saves lane `k`'s state as [`Decoder::save_last`]
    /// would after pushing edge `k` alone (slot `k` of `kv`, `scales` and
    /// `hidden`); the sequence itself is left as it was, so each sibling
    /// is later put in place with [`Decoder::restore_edge`]. Every weight
    /// matrix is read once for all lanes ([`gemm_lanes`]); each lane's
    /// arithmetic is its single push's, so the states are bit for bit the
    /// ones single pushes give. `edges` holds the siblings' p tokens one
    /// after another; returns how many there were. Fails, computing
    /// nothing, where a single push of any of them would, or where the
    /// lanes or state buffers are too small.
    pub fn push_lanes(
        &mut self,
        edges: &[Token],
        lanes: &mut Lanes<'_>,
        kv: &mut [i8],
        scales: &mut [f32],
        hidden: &mut [f32],
    ) -> Result<usize, ModelError> {
        let c = *self.model.config();
        let category = self.model.category();
        let p = category.schema().tokens_per_edge();
        if p == 0 || !edges.len().is_multiple_of(p) {
            return Err(ModelError::BadToken);
        }
        if c.canvas {
            // Each lane's edge would need its own canvas.
            return Err(ModelError::Canvas);
        }
        let count = edges.len() / p;
        let (ls, ss) = (LaneSizes::of(&c), StateSizes::of(&c));
        if count > lanes.count(&ls)
            || kv.len() < count * ss.kv
            || scales.len() < count * ss.scales
            || hidden.len() < count * ss.hidden
        {
            return Err(ModelError::WorkspaceTooSmall);
        }
        self.edge_room()?;
        let t = self.edges();
        for e in edges.chunks_exact(p) {
            for (j, &tok) in e.iter().enumerate() {
                if !slot_range(category.schema(), j).is_some_and(|r| r.contains(&tok)) {
                    return Err(ModelError::BadToken);
                }
            }
        }
        let (d, ffn, heads, hd) = (c.d as usize, c.ffn as usize, c.heads as usize, c.head_dim());
        let (positions, pos, lay) = (c.max_positions(), self.len, self.layout);
        let (fw, iw) = (ls.f32s, ls.i8s);
        let r = LaneLayout::of(&c);
        // Lane k's stretch of the lanes' f32s, and region `at` of it.
        let lane = move |k: usize| Region::new(k * fw, fw);
        let at = move |k: usize, at: Region| Region::new(k * fw + at.at, at.len);
        let mut codes = [Code::default(); MAX_LANES];
        // Siblings share their decision, so their aligned edge: its
        // projection is computed once, kept in `tmp` (which `embed_edge`
        // leaves alone) and added to each lane's input as a push adds it.
        let aligned = self.aligned_projection(t + 1)?;
        for (k, e) in edges.chunks_exact(p).enumerate() {
            self.embed_edge(e, t + 1, false)?;
            if aligned {
                self.add_tmp_to_x();
            }
            at(k, r.x).of_mut(lanes.f32s).copy_from_slice(lay.x.of(self.ws.f32s));
        }
        // Each lane's normed hidden in `xn`, coded into its int8 region.
        let kernel = self.kernel;
        let norm_and_code = |lanes: &mut Lanes<'_>, codes: &mut [Code], g: Le32<'_>, b: Le32<'_>| {
            for (k, code) in codes.iter_mut().enumerate().take(count) {
                let (x, xn) = two(lane(k).of_mut(lanes.f32s), r.x, r.xn);
                layer_norm(x, g, b, xn);
                *code = Code::of(&quantize_with(kernel, xn, &mut lanes.i8s[k * iw..k * iw + d]));
            }
        };
        // x += the lane's projection in `tmp`.
        let add_tmp = |lanes: &mut Lanes<'_>| {
            for k in 0..count {
                let (x, tmp) = two(lane(k).of_mut(lanes.f32s), r.x, r.tmp);
                add(x, tmp);
            }
        };
        for l in 0..c.layers as usize {
            let l8 = l as u8;
            let w = self.w();
            let (g1, b1n) = (w.f(Role::Ln1G(l8)), w.f(Role::Ln1B(l8)));
            let (wqkv, bqkv) = (w.q(Role::Wqkv(l8)), w.f(Role::Bqkv(l8)));
            let (wo, bo) = (w.q(Role::Wo(l8)), w.f(Role::Bo(l8)));
            let (g2, b2n) = (w.f(Role::Ln2G(l8)), w.f(Role::Ln2B(l8)));
            let (w1, b1, w2, b2) = (
                w.q(Role::W1(l8)),
                w.f(Role::B1(l8)),
                w.q(Role::W2(l8)),
                w.f(Role::B2(l8)),
            );
            norm_and_code(lanes, &mut codes, g1, b1n);
            gemm_lanes(
                kernel,
                &wqkv,
                lanes.i8s,
                iw,
                &codes[..count],
                Some(bqkv),
                lanes.f32s,
                r.qkv.at,
                fw,
            );
            // Attention lane by lane through the decoder's own path: the
            // lane's K and V sit at `pos` (scratch past the sequence) while
            // it attends, and are saved as its state.
            for k in 0..count {
                lay.qkv
                    .of_mut(self.ws.f32s)
                    .copy_from_slice(at(k, r.qkv).of(lanes.f32s));
                self.store_kv_and_q(l, pos, Some(lay.tmp));
                self.attend(l, lay.tmp, pos + 1);
                at(k, r.att)
                    .of_mut(lanes.f32s)
                    .copy_from_slice(lay.att.of(self.ws.f32s));
                for i in (l * 2 * heads)..((l + 1) * 2 * heads) {
                    let slot = i * positions + pos;
                    scales[k * ss.scales + i] = self.ws.kv_scales[slot];
                    let dst = k * ss.kv + i * hd;
                    kv[dst..dst + hd].copy_from_slice(&self.ws.kv[slot * hd..(slot + 1) * hd]);
                }
            }
            // Output projection and residual.
            for (k, code) in codes.iter_mut().enumerate().take(count) {
                *code = Code::of(&quantize_with(
                    self.kernel,
                    at(k, r.att).of(lanes.f32s),
                    &mut lanes.i8s[k * iw..k * iw + d],
                ));
            }
            gemm_lanes(
                kernel,
                &wo,
                lanes.i8s,
                iw,
                &codes[..count],
                Some(bo),
                lanes.f32s,
                r.tmp.at,
                fw,
            );
            add_tmp(lanes);
            // LN2, MLP and residual.
            norm_and_code(lanes, &mut codes, g2, b2n);
            gemm_lanes(
                kernel,
                &w1,
                lanes.i8s,
                iw,
                &codes[..count],
                Some(b1),
                lanes.f32s,
                r.ffn.at,
                fw,
            );
            for (k, code) in codes.iter_mut().enumerate().take(count) {
                let hidden = at(k, r.ffn).of_mut(lanes.f32s);
                float::gelu_all(kernel, hidden);
                *code = Code::of(&quantize_range_with(
                    self.kernel,
                    hidden,
                    &mut lanes.i8s[k * iw..k * iw + ffn],
                ));
            }
            gemm_lanes(
                kernel,
                &w2,
                lanes.i8s,
                iw,
                &codes[..count],
                Some(b2),
                lanes.f32s,
                r.tmp.at,
                fw,
            );
            add_tmp(lanes);
        }
        let (g, b) = (self.w().f(Role::LnfG), self.w().f(Role::LnfB));
        for k in 0..count {
            layer_norm(
                at(k, r.x).of(lanes.f32s),
                g,
                b,
                &mut hidden[k * ss.hidden..k * ss.hidden + d],
            );
        }
        Ok(count)
    }

    /// Appends edge `tokens` (p tokens, each in its slot's range).
    pub fn push_edge(&mut self, tokens: &[Token]) -> Result<(), ModelError> {
        let category = self.model.category();
        let schema = category.schema();
        let p = schema.tokens_per_edge();
        if tokens.len() != p {
            return Err(ModelError::BadToken);
        }
        self.edge_room()?;
        let t = self.edges();
        self.embed_edge(tokens, t + 1, false)?;
        self.add_canvas()?;
        self.add_aligned(t + 1)?;
        self.run_position(self.layout.x)
    }

    /// Writes the input of an edge position into `x`: the projection of the
    /// p slot embeddings of `tokens`, plus position embedding `pos`, plus the
    /// segment vector for a neighbour edge.
    fn embed_edge(&mut self, tokens: &[Token], pos_index: usize, neighbour: bool) -> Result<(), ModelError> {
        let c = *self.model.config();
        let schema = self.model.category().schema();
        let p = schema.tokens_per_edge();
        let (d, sd) = (c.d as usize, c.slot_dim as usize);
        let lay = self.layout;
        self.slot_embeddings(tokens, lay.input)?;
        let (edge_w, edge_b, pos) = (
            self.w().q(Role::EdgeW),
            self.w().f(Role::EdgeB),
            self.w().f(Role::PosEmb),
        );
        {
            let (input, x) = two(self.ws.f32s, lay.input.first(p * sd), lay.x);
            let qv = quantize_with(self.kernel, input, &mut self.ws.i8s[..p * sd]);
            gemv(self.kernel, &edge_w, &qv, Some(edge_b), x);
        }
        let seg = self.w().f(Role::SegEmb);
        for (k, x) in lay.x.of_mut(self.ws.f32s).iter_mut().enumerate() {
            let s = if neighbour { seg.f32(k) } else { 0.0 };
            *x += pos.f32(pos_index * d + k) + s;
        }
        Ok(())
    }

    /// Runs the blocks for the new position whose input is in `x`, stores
    /// its K/V, and keeps `LN_f` of the result as [`Decoder::hidden`].
    fn run_position(&mut self, x: Region) -> Result<(), ModelError> {
        let c = *self.model.config();
        if self.len >= c.max_positions() {
            return Err(ModelError::SequenceFull);
        }
        let pos = self.len;
        let qbuf = self.layout.tmp;
        for l in 0..c.layers as usize {
            self.project_qkv(l, x, pos, Some(qbuf));
            self.attend(l, qbuf, pos + 1);
            self.finish_block(l, x);
        }
        self.len = pos + 1;
        let (g, b) = (self.w().f(Role::LnfG), self.w().f(Role::LnfB));
        let (x, last) = two(self.ws.f32s, x, self.layout.last);
        layer_norm(x, g, b, last);
        Ok(())
    }

    /// LN1, fused QKV for the hidden in `x`; K and V go to the cache at
    /// `pos`, Q (scaled by 1/√head_dim) to `q_out`.
    fn project_qkv(&mut self, l: usize, x: Region, pos: usize, q_out: Option<Region>) {
        let d = self.model.config().d as usize;
        self.project(l, x, 3 * d);
        self.store_kv_and_q(l, pos, q_out);
    }

    /// LN₁ of the input in `x`, times the first `rows` rows of layer `l`'s
    /// fused QKV weights (`3·d`: Q, K and V; `d`: Q alone, the same values),
    /// into `qkv`.
    fn project(&mut self, l: usize, x: Region, rows: usize) {
        let lay = self.layout;
        let l8 = l as u8;
        let (g, b) = (self.w().f(Role::Ln1G(l8)), self.w().f(Role::Ln1B(l8)));
        let (wqkv, bqkv) = (self.w().q(Role::Wqkv(l8)), self.w().f(Role::Bqkv(l8)));
        let (x, xn) = two(self.ws.f32s, x, lay.xn);
        layer_norm(x, g, b, xn);
        let qv = quantize_with(self.kernel, xn, &mut self.ws.i8s[..lay.xn.len]);
        // `gemv` computes as many rows as its output holds, each the same
        // whatever the count (blocks of four from the first row).
        gemv(
            self.kernel,
            &wqkv,
            &qv,
            Some(bqkv),
            lay.qkv.first(rows).of_mut(self.ws.f32s),
        );
    }

    /// From the fused projection in `qkv`: K and V quantised into the cache
    /// at `pos` (one scale per head), Q scaled by 1/√head_dim to `q_out`.
    fn store_kv_and_q(&mut self, l: usize, pos: usize, q_out: Option<Region>) {
        let c = *self.model.config();
        let (d, heads, hd) = (c.d as usize, c.heads as usize, c.head_dim());
        let positions = c.max_positions();
        let lay = self.layout;
        for h in 0..heads {
            // K is the fused projection's second d-wide row, V its third.
            for kv in [0usize, 1] {
                let src = lay.qkv.row(1 + kv, d).row(h, hd).of(self.ws.f32s);
                let amax = src.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                let scale = if amax > 0.0 && amax.is_finite() {
                    amax / 127.0
                } else {
                    0.0
                };
                let slot = ((l * 2 + kv) * heads + h) * positions + pos;
                self.ws.kv_scales[slot] = scale;
                let dst = &mut self.ws.kv[slot * hd..(slot + 1) * hd];
                for (o, v) in dst.iter_mut().zip(src) {
                    *o = if scale > 0.0 { code(v / scale) } else { 0 };
                }
            }
        }
        if let Some(q) = q_out {
            self.store_q(q);
        }
    }

    /// Q from the projection in `qkv`, scaled by 1/√head_dim, to `q_out`.
    fn store_q(&mut self, q_out: Region) {
        let c = *self.model.config();
        let (d, hd) = (c.d as usize, c.head_dim());
        let inv = 1.0 / libm::sqrtf(hd as f32);
        let (q, qkv) = two(self.ws.f32s, q_out.first(d), self.layout.qkv.first(d));
        for (o, v) in q.iter_mut().zip(qkv.iter()) {
            *o = v * inv;
        }
    }

    /// Attention of the query in `q` over cache positions `0..upto`, per
    /// head, into `att` ([`float::attend_head`]: scalar, or its AVX2 twin bit
    /// for bit where the kernel is an x86-64 SIMD one).
    fn attend(&mut self, l: usize, q: Region, upto: usize) {
        let c = *self.model.config();
        let (heads, hd) = (c.heads as usize, c.head_dim());
        let positions = c.max_positions();
        let lay = self.layout;
        let upto = upto.min(positions);
        for h in 0..heads {
            let kslot = (l * 2 * heads + h) * positions;
            let vslot = ((l * 2 + 1) * heads + h) * positions;
            let (qh, scores, att) = three(self.ws.f32s, q.row(h, hd), lay.scores, lay.att.row(h, hd));
            let (kv, scales) = (&*self.ws.kv, &*self.ws.kv_scales);
            float::attend_head(
                self.kernel,
                qh,
                kv.get(kslot * hd..(kslot + upto) * hd).unwrap_or(&[]),
                scales.get(kslot..kslot + upto).unwrap_or(&[]),
                kv.get(vslot * hd..(vslot + upto) * hd).unwrap_or(&[]),
                scales.get(vslot..vslot + upto).unwrap_or(&[]),
                scores,
                att,
            );
        }
    }

    /// Output projection and residual, then LN2, MLP and residual, for the
    /// hidden in `x` (attention result in `att`).
    fn finish_block(&mut self, l: usize, x: Region) {
        let c = *self.model.config();
        let (d, ffn) = (c.d as usize, c.ffn as usize);
        let lay = self.layout;
        let l8 = l as u8;
        let (wo, bo) = (self.w().q(Role::Wo(l8)), self.w().f(Role::Bo(l8)));
        let (g, b) = (self.w().f(Role::Ln2G(l8)), self.w().f(Role::Ln2B(l8)));
        let (w1, b1, w2, b2) = (
            self.w().q(Role::W1(l8)),
            self.w().f(Role::B1(l8)),
            self.w().q(Role::W2(l8)),
            self.w().f(Role::B2(l8)),
        );
        let f = &mut *self.ws.f32s;
        // x += Wo·att
        let qv = quantize_with(self.kernel, lay.att.of(f), &mut self.ws.i8s[..d]);
        let (xs, tmp) = two(f, x, lay.tmp);
        gemv(self.kernel, &wo, &qv, Some(bo), tmp);
        add(xs, tmp);
        // ffn = gelu(W1·LN2(x))
        let (xs, xn) = two(f, x, lay.xn);
        layer_norm(xs, g, b, xn);
        let qv = quantize_with(self.kernel, xn, &mut self.ws.i8s[..d]);
        let hidden = lay.ffn.of_mut(f);
        gemv(self.kernel, &w1, &qv, Some(b1), hidden);
        float::gelu_all(self.kernel, hidden);
        // x += W2·ffn
        let qv = quantize_range_with(self.kernel, lay.ffn.of(f), &mut self.ws.i8s[..ffn]);
        let (xs, tmp) = two(f, x, lay.tmp);
        gemv(self.kernel, &w2, &qv, Some(b2), tmp);
        add(xs, tmp);
    }

    /// Logits of slot `j` given the edge's earlier slots `prev` (j tokens):
    /// `slot_outputs(j)` values into `out` (slot 0's last is `<EOS>`).
    /// Returns the count.
    pub fn slot_logits(&mut self, j: usize, prev: &[Token], out: &mut [f32]) -> Result<usize, ModelError> {
        let c = *self.model.config();
        let category = self.model.category();
        let schema = category.schema();
        let p = schema.tokens_per_edge();
        if j >= p || prev.len() != j {
            return Err(ModelError::BadToken);
        }
        let (d, hh) = (c.d as usize, c.head_hidden as usize);
        let n = slot_outputs(category, j);
        if out.len() < n {
            return Err(ModelError::WorkspaceTooSmall);
        }
        let lay = self.layout;
        let pos = self.w().f(Role::HeadPos);
        let (head_x, last) = two(self.ws.f32s, lay.head_x, lay.last);
        head_x.copy_from_slice(last);
        add_le(head_x, pos, j * d);
        for (i, &tok) in prev.iter().enumerate() {
            let range = slot_range(schema, i).ok_or(ModelError::BadToken)?;
            if !range.contains(&tok) || slot_size(category, i) == 0 {
                return Err(ModelError::BadToken);
            }
            let emb = self.w().f(Role::HeadEmb(i as u8));
            let idx = (tok - range.start) as usize;
            add_le(lay.head_x.of_mut(self.ws.f32s), emb, idx * d);
        }
        let (hw, hb) = (self.w().q(Role::HeadW), self.w().f(Role::HeadB));
        let (ow, ob) = (self.w().q(Role::OutW(j as u8)), self.w().f(Role::OutB(j as u8)));
        let (head_x, head_u) = two(self.ws.f32s, lay.head_x, lay.head_u);
        let qv = quantize_with(self.kernel, head_x, &mut self.ws.i8s[..d]);
        gemv(self.kernel, &hw, &qv, Some(hb), head_u);
        float::gelu_all(self.kernel, head_u);
        let qv = quantize_range_with(self.kernel, head_u, &mut self.ws.i8s[..hh]);
        gemv(self.kernel, &ow, &qv, Some(ob), &mut out[..n]);
        if let Some(edge) = self.aligned_edge(self.edges()) {
            self.add_copy_gates(j, edge[j], &mut out[..n]);
        }
        Ok(n)
    }

    /// The copy head ([`Config::aligned`]): adds to slot `j`'s logits, at
    /// the aligned edge's token there (`token`) and the bins beside it,
    /// gates from the head's hidden units (f32, in one order on every
    /// kernel).
    fn add_copy_gates(&self, j: usize, token: Token, out: &mut [f32]) {
        let category = self.model.category();
        let Some(range) = slot_range(category.schema(), j) else {
            return;
        };
        let size = slot_size(category, j) as i32;
        let hh = self.model.config().head_hidden as usize;
        let (cw, cb) = (self.w().f(Role::CopyW), self.w().f(Role::CopyB));
        let u = self.layout.head_u.of(self.ws.f32s);
        let at = i32::from(token) - i32::from(range.start);
        for (k, off) in COPY_OFFSETS.iter().enumerate() {
            let idx = at + off;
            if !(0..size).contains(&idx) {
                continue;
            }
            let row = j * COPY_OFFSETS.len() + k;
            let mut g = cb.f32(row);
            for (i, &v) in u.iter().enumerate() {
                g += cw.f32(row * hh + i) * v;
            }
            if let Some(o) = out.get_mut(idx as usize) {
                *o += g;
            }
        }
    }
}
