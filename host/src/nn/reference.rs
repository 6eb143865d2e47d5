//! The f32 reference decoder: the core's architecture and operation order,
//! without quantisation. It checks the int8 decoder and is the forward pass
//! the trainer differentiates.

use procgen3d_core::model::config::{patch_input, slot_outputs, Config, Role, COPY_OFFSETS};
use procgen3d_core::model::decoder::gelu;
use procgen3d_core::tokens::grammar::slot_range;
use procgen3d_core::tokens::Token;

use super::FloatModel;

/// `out = W x + b` for row-major `W` of `x.len()` columns.
pub fn linear(w: &[f32], b: &[f32], x: &[f32], out: &mut [f32]) {
    let cols = x.len();
    for (r, o) in out.iter_mut().enumerate() {
        let row = &w[r * cols..(r + 1) * cols];
        let mut s = 0.0f32;
        for (a, v) in row.iter().zip(x) {
            s += a * v;
        }
        *o = s + b.get(r).copied().unwrap_or(0.0);
    }
}

/// LayerNorm with gain and bias (eps 1e-5).
pub fn layer_norm(x: &[f32], g: &[f32], b: &[f32], out: &mut [f32]) {
    let n = x.len() as f32;
    let mean = x.iter().sum::<f32>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
    let inv = 1.0 / (var + 1e-5).sqrt();
    for (i, (o, v)) in out.iter_mut().zip(x).enumerate() {
        *o = (v - mean) * inv * g[i] + b[i];
    }
}

/// The float decoder state.
pub struct FloatDecoder<'m> {
    model: &'m FloatModel,
    /// K and V per layer, `[position][d]`.
    keys: Vec<Vec<f32>>,
    values: Vec<Vec<f32>>,
    last: Vec<f32>,
    len: usize,
    /// Position of BOS (prefix + neighbour edges).
    bos: usize,
    /// The canvas the next decision position reads (a model with canvas
    /// feedback; see the core decoder's `set_canvas`).
    canvas: Vec<f32>,
    /// The neighbour stream the last `encode` read (a model with aligned
    /// inputs reads its edges at each decision).
    neighbour: Vec<Token>,
}

impl<'m> FloatDecoder<'m> {
    /// A decoder for `model`.
    pub fn new(model: &'m FloatModel) -> FloatDecoder<'m> {
        let c = model.config;
        let cap = c.max_positions() * c.d as usize;
        FloatDecoder {
            model,
            keys: vec![vec![0.0; cap]; c.layers as usize],
            values: vec![vec![0.0; cap]; c.layers as usize],
            last: vec![0.0; c.d as usize],
            len: 0,
            bos: c.prefix_len(),
            canvas: vec![0.0; c.canvas_inputs()],
            neighbour: Vec::new(),
        }
    }

    /// Adds the projection of neighbour edge `r`'s slot embeddings (a
    /// model with aligned inputs; nothing past the neighbour's end).
    fn add_aligned(&self, r: usize, x: &mut [f32]) {
        if !self.c().aligned {
            return;
        }
        let Some(e) = self.aligned_edge(r) else {
            return;
        };
        let input = self.slot_embeddings(e);
        let mut out = vec![0.0f32; x.len()];
        linear(self.model.get(Role::AlignW), &[], &input, &mut out);
        for (a, b) in x.iter_mut().zip(&out) {
            *a += b;
        }
    }

    /// Sets the canvas the next decision position reads (ignored by a
    /// model without canvas feedback; the length is the caller's to get
    /// right, as the core decoder checks it).
    pub fn set_canvas(&mut self, canvas: &[f32]) {
        let n = self.canvas.len().min(canvas.len());
        self.canvas[..n].copy_from_slice(&canvas[..n]);
    }

    /// Adds the canvas projection to a decision position's input.
    fn add_canvas(&self, x: &mut [f32]) {
        if self.c().canvas {
            let mut out = vec![0.0f32; x.len()];
            linear(self.model.get(Role::CanvasW), &[], &self.canvas, &mut out);
            for (a, b) in x.iter_mut().zip(&out) {
                *a += b;
            }
        }
    }

    fn c(&self) -> Config {
        self.model.config
    }

    /// `LN_f` of the last position.
    pub fn hidden(&self) -> &[f32] {
        &self.last
    }

    /// Encodes the image prefix and BOS (see the core decoder).
    pub fn encode_image(&mut self, image: &[u8]) {
        self.encode(image, &[]);
    }

    /// Encodes the image prefix, the neighbour stream's first
    /// `neighbours` edges (retrieval-augmented models only) and BOS.
    pub fn encode(&mut self, image: &[u8], neighbour: &[Token]) {
        let c = self.c();
        let (d, grid, patch) = (c.d as usize, c.grid(), c.patch as usize);
        let prefix = c.prefix_len();
        let mut xs = vec![vec![0.0f32; d]; prefix];
        let mut input = vec![0.0f32; c.patch_inputs()];
        for gy in 0..grid {
            for gx in 0..grid {
                patch_input(image, patch, gx, gy, &mut input);
                let out = &mut xs[gy * grid + gx];
                linear(self.model.get(Role::PatchW), self.model.get(Role::PatchB), &input, out);
                let (re, ce) = (self.model.get(Role::RowEmb), self.model.get(Role::ColEmb));
                for k in 0..d {
                    out[k] += re[gy * d + k] + ce[gx * d + k];
                }
            }
        }
        for l in 0..c.layers as usize {
            let mut qs = vec![vec![0.0f32; d]; prefix];
            for (i, x) in xs.iter().enumerate() {
                qs[i] = self.project(l, x, i);
            }
            for (i, x) in xs.iter_mut().enumerate() {
                let att = self.attend(l, &qs[i], prefix);
                self.finish(l, x, &att);
            }
        }
        self.len = prefix;
        let p = self.model.category.schema().tokens_per_edge();
        let edges = neighbour.chunks(p + 1).filter(|e| e.len() >= p);
        for (i, e) in edges.take(c.neighbours as usize).enumerate() {
            let mut x = self.embed_edge(&e[..p], i + 1);
            let seg = self.model.get(Role::SegEmb);
            for k in 0..d {
                x[k] += seg[k];
            }
            self.run(&mut x);
        }
        self.bos = self.len;
        let (bos, pos) = (self.model.get(Role::Bos), self.model.get(Role::PosEmb));
        let mut x: Vec<f32> = (0..d).map(|k| bos[k] + pos[k]).collect();
        self.add_canvas(&mut x);
        self.neighbour = neighbour.to_vec();
        self.add_aligned(0, &mut x);
        self.run(&mut x);
    }

    /// Appends an edge.
    pub fn push_edge(&mut self, tokens: &[Token]) {
        let t = self.len - self.bos - 1;
        let mut x = self.embed_edge(tokens, t + 1);
        self.add_canvas(&mut x);
        self.add_aligned(t + 1, &mut x);
        self.run(&mut x);
    }

    /// An edge's input: its slot embeddings projected, plus position
    /// embedding `pos_index`.
    fn embed_edge(&self, tokens: &[Token], pos_index: usize) -> Vec<f32> {
        let d = self.c().d as usize;
        let input = self.slot_embeddings(tokens);
        let mut x = vec![0.0f32; d];
        linear(self.model.get(Role::EdgeW), self.model.get(Role::EdgeB), &input, &mut x);
        let pos = self.model.get(Role::PosEmb);
        for k in 0..d {
            x[k] += pos[pos_index * d + k];
        }
        x
    }

    /// The slot embeddings of `tokens`, one after another: an edge's input
    /// before its projection, whether the edge is read or aligned.
    fn slot_embeddings(&self, tokens: &[Token]) -> Vec<f32> {
        let schema = self.model.category.schema();
        let sd = self.c().slot_dim as usize;
        let mut input = vec![0.0f32; tokens.len() * sd];
        for (j, &tok) in tokens.iter().enumerate() {
            let start = slot_range(schema, j).map_or(0, |r| r.start);
            let idx = (tok - start) as usize;
            input[j * sd..(j + 1) * sd]
                .copy_from_slice(&self.model.get(Role::TokEmb(j as u8))[idx * sd..(idx + 1) * sd]);
        }
        input
    }

    /// Edge `r` of the neighbour edges the last `encode` read (the first
    /// [`Config::neighbours`] of its stream), if it has one: the aligned
    /// edge of decision `r`.
    fn aligned_edge(&self, r: usize) -> Option<&[Token]> {
        let p = self.model.category.schema().tokens_per_edge();
        if r >= self.c().neighbours as usize {
            return None;
        }
        self.neighbour.get(r * (p + 1)..).and_then(|s| s.get(..p))
    }

    fn run(&mut self, x: &mut [f32]) {
        let c = self.c();
        let pos = self.len;
        for l in 0..c.layers as usize {
            let q = self.project(l, x, pos);
            let att = self.attend(l, &q, pos + 1);
            self.finish(l, x, &att);
        }
        self.len = pos + 1;
        let mut out = vec![0.0; c.d as usize];
        layer_norm(x, self.model.get(Role::LnfG), self.model.get(Role::LnfB), &mut out);
        self.last = out;
    }

    fn project(&mut self, l: usize, x: &[f32], pos: usize) -> Vec<f32> {
        let c = self.c();
        let d = c.d as usize;
        let l8 = l as u8;
        let mut xn = vec![0.0; d];
        layer_norm(
            x,
            self.model.get(Role::Ln1G(l8)),
            self.model.get(Role::Ln1B(l8)),
            &mut xn,
        );
        let mut qkv = vec![0.0; 3 * d];
        linear(
            self.model.get(Role::Wqkv(l8)),
            self.model.get(Role::Bqkv(l8)),
            &xn,
            &mut qkv,
        );
        self.keys[l][pos * d..(pos + 1) * d].copy_from_slice(&qkv[d..2 * d]);
        self.values[l][pos * d..(pos + 1) * d].copy_from_slice(&qkv[2 * d..]);
        let inv = 1.0 / (c.head_dim() as f32).sqrt();
        qkv[..d].iter().map(|v| v * inv).collect()
    }

    fn attend(&self, l: usize, q: &[f32], upto: usize) -> Vec<f32> {
        let c = self.c();
        let (d, hd) = (c.d as usize, c.head_dim());
        let mut out = vec![0.0f32; d];
        for h in 0..c.heads as usize {
            let scores: Vec<f32> = (0..upto)
                .map(|t| {
                    let k = &self.keys[l][t * d + h * hd..t * d + (h + 1) * hd];
                    q[h * hd..(h + 1) * hd].iter().zip(k).map(|(a, b)| a * b).sum()
                })
                .collect();
            let max = scores.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            let e: Vec<f32> = scores.iter().map(|s| (s - max).exp()).collect();
            let sum: f32 = e.iter().sum();
            for (t, w) in e.iter().enumerate() {
                let v = &self.values[l][t * d + h * hd..t * d + (h + 1) * hd];
                for k in 0..hd {
                    out[h * hd + k] += w / sum * v[k];
                }
            }
        }
        out
    }

    fn finish(&self, l: usize, x: &mut [f32], att: &[f32]) {
        let c = self.c();
        let (d, ffn) = (c.d as usize, c.ffn as usize);
        let l8 = l as u8;
        let mut o = vec![0.0; d];
        linear(self.model.get(Role::Wo(l8)), self.model.get(Role::Bo(l8)), att, &mut o);
        for k in 0..d {
            x[k] += o[k];
        }
        let mut xn = vec![0.0; d];
        layer_norm(
            x,
            self.model.get(Role::Ln2G(l8)),
            self.model.get(Role::Ln2B(l8)),
            &mut xn,
        );
        let mut h = vec![0.0; ffn];
        linear(self.model.get(Role::W1(l8)), self.model.get(Role::B1(l8)), &xn, &mut h);
        for v in &mut h {
            *v = gelu(*v);
        }
        linear(self.model.get(Role::W2(l8)), self.model.get(Role::B2(l8)), &h, &mut o);
        for k in 0..d {
            x[k] += o[k];
        }
    }

    /// Logits of slot `j` after earlier slots `prev`.
    pub fn slot_logits(&self, j: usize, prev: &[Token]) -> Vec<f32> {
        self.slot_logits_from(&self.last, j, prev)
    }

    /// [`FloatDecoder::slot_logits`] from another final hidden state (for
    /// diagnostics: the float head on the int8 backbone's state).
    pub fn slot_logits_from(&self, last: &[f32], j: usize, prev: &[Token]) -> Vec<f32> {
        let c = self.c();
        let category = self.model.category;
        let schema = category.schema();
        let (d, hh) = (c.d as usize, c.head_hidden as usize);
        let pos = self.model.get(Role::HeadPos);
        let mut x: Vec<f32> = (0..d).map(|k| last[k] + pos[j * d + k]).collect();
        for (i, &tok) in prev.iter().enumerate() {
            let start = slot_range(schema, i).map_or(0, |r| r.start);
            let idx = (tok - start) as usize;
            let emb = self.model.get(Role::HeadEmb(i as u8));
            for k in 0..d {
                x[k] += emb[idx * d + k];
            }
        }
        let mut u = vec![0.0; hh];
        linear(self.model.get(Role::HeadW), self.model.get(Role::HeadB), &x, &mut u);
        for v in &mut u {
            *v = gelu(*v);
        }
        let mut out = vec![0.0; slot_outputs(category, j)];
        linear(
            self.model.get(Role::OutW(j as u8)),
            self.model.get(Role::OutB(j as u8)),
            &u,
            &mut out,
        );
        self.add_copy_gates(j, &u, &mut out);
        out
    }

    /// The copy head of a model with aligned inputs: slot `j`'s gates from
    /// the head's hidden units `u`, added at the aligned edge's token of
    /// the decision the decoder stands at (and the bins beside it).
    fn add_copy_gates(&self, j: usize, u: &[f32], out: &mut [f32]) {
        if !self.c().aligned {
            return;
        }
        let Some(e) = self.aligned_edge(self.len.saturating_sub(self.bos + 1)) else {
            return;
        };
        for (idx, _, g) in copy_gates(self.model, j, e[j], u) {
            out[idx] += g;
        }
    }
}

/// The copy head's gates for slot `j` of `model` (a model with aligned
/// inputs) when the aligned edge's token there is `token` and the head's
/// hidden units are `u`: for each of [`COPY_OFFSETS`] that stays in the
/// slot's range, the logit index it raises, its gate row and the gate —
/// the one computation the reference decoder and the trainer share.
pub fn copy_gates(model: &FloatModel, j: usize, token: Token, u: &[f32]) -> Vec<(usize, usize, f32)> {
    let category = model.category;
    let start = slot_range(category.schema(), j).map_or(0, |r| r.start);
    let size = procgen3d_core::model::config::slot_size(category, j) as i32;
    let hh = model.config.head_hidden as usize;
    let (cw, cb) = (model.get(Role::CopyW), model.get(Role::CopyB));
    let mut gates = Vec::with_capacity(COPY_OFFSETS.len());
    for (k, off) in COPY_OFFSETS.iter().enumerate() {
        let idx = i32::from(token) - i32::from(start) + off;
        if !(0..size).contains(&idx) {
            continue;
        }
        let row = j * COPY_OFFSETS.len() + k;
        let mut g = cb[row];
        for (i, &v) in u.iter().enumerate().take(hh) {
            g += cw[row * hh + i] * v;
        }
        gates.push((idx as usize, row, g));
    }
    gates
}
