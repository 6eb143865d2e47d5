//! Choosing a token from a slot's logits: greedy, or temperature with top-k
//! and top-p (nucleus), over the legal tokens only, with the core's seeded
//! PRNG — deterministic for a seed.
//!
//! [`sample_edge`] draws a whole edge slot by slot from a [`Decoder`] under
//! the grammar of [`crate::tokens::builder`], so every sampled sequence
//! detokenises.

use crate::graph::Graph;
use crate::model::config::slot_outputs;
use crate::model::{Decoder, ModelError};
use crate::rng::Rng;
use crate::tokens::builder::{edge_legal, eos_legal, fill_mask};
use crate::tokens::grammar::slot_range;
use crate::tokens::{Token, MAX_TOKENS_PER_EDGE};

/// Most outputs of one slot (bins plus `<EOS>`).
pub const MAX_OUTPUTS: usize = 160;

/// How to choose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplerConfig {
    /// Softmax temperature; 0 means greedy.
    pub temperature: f32,
    /// Keep only the k most likely (0 = all).
    pub top_k: usize,
    /// Keep the smallest set with cumulative probability ≥ p (1 = all).
    pub top_p: f32,
}

impl SamplerConfig {
    /// Greedy decoding.
    pub const GREEDY: SamplerConfig = SamplerConfig {
        temperature: 0.0,
        top_k: 0,
        top_p: 1.0,
    };
    /// The search's expansion setting (top-k 50, top-p 0.95, temperature 1).
    pub const SEARCH: SamplerConfig = SamplerConfig {
        temperature: 1.0,
        top_k: 50,
        top_p: 0.95,
    };
}

/// Picks an index of `logits` among those with `legal[i]`; `None` if none is
/// legal. Ties go to the lower index; NaN logits are never chosen.
pub fn pick(logits: &[f32], legal: &[bool], cfg: &SamplerConfig, rng: &mut Rng) -> Option<usize> {
    let mut cand = [0u64; MAX_OUTPUTS];
    let mut n = 0;
    for (i, (&l, &ok)) in logits.iter().zip(legal).enumerate().take(MAX_OUTPUTS) {
        if ok && !l.is_nan() {
            cand[n] = rank_key(l, i);
            n += 1;
        }
    }
    if n == 0 {
        return None;
    }
    // Greedy for zero, negative or NaN temperatures: the highest logit,
    // the lowest index on ties.
    if cfg.temperature.is_nan() || cfg.temperature <= 0.0 {
        let best = cand[..n].iter().fold(0, |b, &c| b.max(c));
        return Some(index_of(best));
    }
    let k = if cfg.top_k == 0 { n } else { cfg.top_k.min(n) };
    Some(draw_sorted(top_k(&mut cand[..n], k), logits, cfg, rng))
}

/// A candidate as one integer whose order is the ranking: the higher
/// logit first, the lower index on ties. The high half is the logit's bits
/// made monotone (negative values flipped, the sign bit set on the others;
/// −0 counted as +0, which compares equal to it); the low half the index
/// counted down. One integer comparison instead of a float comparison and
/// a tie-break keeps the heap's inner loop short. `l` must not be NaN.
fn rank_key(l: f32, i: usize) -> u64 {
    let bits = if l == 0.0 { 0 } else { l.to_bits() };
    let monotone = if bits >> 31 == 1 { !bits } else { bits | 1 << 31 };
    (monotone as u64) << 32 | (u32::MAX - i as u32) as u64
}

/// The logit index a [`rank_key`] was made from.
fn index_of(key: u64) -> usize {
    (u32::MAX - key as u32) as usize
}

/// The best `k` of `cand` (at most all), best first, by a partial heapsort
/// in place: O(n + k log n) comparisons, and a few hundred bytes of code
/// where `core`'s generic selection and sort took ten kilobytes of the
/// firmware's flash. The keys are distinct, so the top k in order are one
/// answer however they are found.
fn top_k(cand: &mut [u64], k: usize) -> &[u64] {
    let n = cand.len();
    let k = k.min(n);
    // A heap whose root ranks first; then the best k, one by one, swapped
    // to the back (the best last) as the heap shrinks.
    for i in (0..n / 2).rev() {
        sift_down(cand, i, n);
    }
    for end in (n - k..n).rev() {
        cand.swap(0, end);
        sift_down(cand, 0, end);
    }
    let top = &mut cand[n - k..];
    top.reverse();
    top
}

/// Restores the heap order of `heap[..len]` below `i` (the largest key at
/// the root).
fn sift_down(heap: &mut [u64], mut i: usize, len: usize) {
    let len = len.min(heap.len());
    if i >= len {
        return;
    }
    let item = heap[i];
    loop {
        let left = 2 * i + 1;
        if left >= len {
            break;
        }
        let right = left + 1;
        let child = if right < len && heap[right] > heap[left] {
            right
        } else {
            left
        };
        if heap[child] <= item {
            break;
        }
        heap[i] = heap[child];
        i = child;
    }
    heap[i] = item;
}

/// The temperature / top-p draw over candidates sorted best first (the
/// top k of them, as [`rank_key`]s of `logits`): their index.
fn draw_sorted(cand: &[u64], logits: &[f32], cfg: &SamplerConfig, rng: &mut Rng) -> usize {
    let k = cand.len();
    let logit = |i: usize| logits.get(index_of(cand[i])).copied().unwrap_or(f32::NEG_INFINITY);
    let mut probs = [0.0f32; MAX_OUTPUTS];
    let max = logit(0);
    let mut total = 0.0;
    for (i, slot) in probs.iter_mut().enumerate().take(k) {
        let p = libm::expf((logit(i) - max) / cfg.temperature);
        *slot = if p.is_finite() { p } else { 0.0 };
        total += *slot;
    }
    let mut keep = k;
    if cfg.top_p < 1.0 && total > 0.0 {
        let mut acc = 0.0;
        for (i, p) in probs.iter().enumerate().take(k) {
            acc += p;
            if acc >= cfg.top_p * total {
                keep = i + 1;
                break;
            }
        }
    }
    let mass: f32 = probs[..keep].iter().sum();
    if mass.is_nan() || mass <= 0.0 {
        return index_of(cand[0]);
    }
    let mut u = rng.f32() * mass;
    for i in 0..keep {
        if u < probs[i] {
            return index_of(cand[i]);
        }
        u -= probs[i];
    }
    index_of(cand[keep - 1])
}

/// Why a stream of edges ended.
///
/// Kept apart because they mean different things to a caller: only
/// [`Stop::Eos`] is the model's decision that the object is complete; the
/// others are limits of the buffers or of the grammar.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The model chose `<EOS>` while another edge was still legal.
    Eos,
    /// No room for another edge: the decoder's positions (`max_edges`) or the
    /// graph's capacity (edges, or for a plant, whose every edge adds a
    /// vertex, vertices) are used up.
    Full,
    /// Room was left but no slot had a legal, finite choice (the grammar
    /// closed every continuation, or the logits were NaN).
    Stuck,
}

impl Stop {
    /// `eos`, `full` or `stuck`: the name in reports and JSON summaries.
    pub fn name(self) -> &'static str {
        match self {
            Stop::Eos => "eos",
            Stop::Full => "full",
            Stop::Stuck => "stuck",
        }
    }
}

/// The outcome of drawing one edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drawn {
    /// An edge's p tokens.
    Edge([Token; MAX_TOKENS_PER_EDGE]),
    /// The stream ends, and why.
    End(Stop),
}

/// Draws the next edge from `decoder` for the partial `graph`, slot by slot
/// under the grammar. Does not push it: the caller appends it to the graph
/// and the decoder (or discards it). Where neither has room for another
/// edge it draws nothing and returns [`Stop::Full`].
pub fn sample_edge<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    graph: &Graph<N, M>,
    cfg: &SamplerConfig,
    rng: &mut Rng,
) -> Result<Drawn, ModelError> {
    draw(decoder, graph, cfg, rng, None)
}

/// Entries of a [`SlotMemo`].
pub const SLOT_MEMO: usize = 8;

/// The logits and legal tokens of the slots already drawn from for one
/// decoder state and graph, keyed by slot and earlier tokens: several draws
/// from one state (a search's expansion) share their first slots — all of
/// them slot 0, most of them the first endpoint — and need each computed
/// once. A pure cache: the draws are the ones [`sample_edge`] makes. Clear
/// it whenever the decoder's state or the graph changes.
pub struct SlotMemo {
    keys: [(u8, [Token; MAX_TOKENS_PER_EDGE]); SLOT_MEMO],
    outputs: [u16; SLOT_MEMO],
    logits: [[f32; MAX_OUTPUTS]; SLOT_MEMO],
    legal: [[bool; MAX_OUTPUTS]; SLOT_MEMO],
    len: usize,
}

impl SlotMemo {
    /// An empty memo.
    pub const fn new() -> SlotMemo {
        SlotMemo {
            keys: [(0, [0; MAX_TOKENS_PER_EDGE]); SLOT_MEMO],
            outputs: [0; SLOT_MEMO],
            logits: [[0.0; MAX_OUTPUTS]; SLOT_MEMO],
            legal: [[false; MAX_OUTPUTS]; SLOT_MEMO],
            len: 0,
        }
    }

    /// Forgets every entry (a new decoder state or graph).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Entries held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds nothing.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn find(&self, j: usize, prev: &[Token]) -> Option<usize> {
        (0..self.len).find(|&i| self.keys[i].0 as usize == j && self.keys[i].1[..j] == *prev)
    }
}

impl Default for SlotMemo {
    fn default() -> Self {
        SlotMemo::new()
    }
}

/// [`sample_edge`] reusing and filling `memo` (for draws from one state).
pub fn sample_edge_memo<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    graph: &Graph<N, M>,
    cfg: &SamplerConfig,
    rng: &mut Rng,
    memo: &mut SlotMemo,
) -> Result<Drawn, ModelError> {
    draw(decoder, graph, cfg, rng, Some(memo))
}

fn draw<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    graph: &Graph<N, M>,
    cfg: &SamplerConfig,
    rng: &mut Rng,
    mut memo: Option<&mut SlotMemo>,
) -> Result<Drawn, ModelError> {
    if decoder.room() == 0 || !edge_legal(graph) {
        return Ok(Drawn::End(Stop::Full));
    }
    let category = graph.category();
    let schema = category.schema();
    let p = schema.tokens_per_edge();
    let mut tokens = [0 as Token; MAX_TOKENS_PER_EDGE];
    let mut logits = [0.0f32; MAX_OUTPUTS];
    let mut legal = [false; MAX_OUTPUTS];
    for j in 0..p {
        let range = slot_range(schema, j).ok_or(ModelError::BadToken)?;
        let size = (range.end - range.start) as usize;
        let known = memo.as_deref().and_then(|m| m.find(j, &tokens[..j]));
        let picked = match (known, memo.as_deref()) {
            (Some(i), Some(m)) => {
                let outputs = m.outputs[i] as usize;
                pick(&m.logits[i][..outputs], &m.legal[i][..outputs], cfg, rng)
            }
            _ => {
                let outputs = decoder.slot_logits(j, &tokens[..j], &mut logits)?;
                legal[..outputs].fill(false);
                fill_mask(graph, &tokens[..j], j, &mut legal[..size]);
                if j == 0 {
                    legal[size] = eos_legal(graph);
                    debug_assert_eq!(outputs, slot_outputs(category, 0));
                }
                if let Some(m) = memo.as_deref_mut() {
                    if m.len < SLOT_MEMO {
                        let i = m.len;
                        m.keys[i].0 = j as u8;
                        m.keys[i].1[..j].copy_from_slice(&tokens[..j]);
                        m.outputs[i] = outputs as u16;
                        m.logits[i][..outputs].copy_from_slice(&logits[..outputs]);
                        m.legal[i][..outputs].copy_from_slice(&legal[..outputs]);
                        m.len += 1;
                    }
                }
                pick(&logits[..outputs], &legal[..outputs], cfg, rng)
            }
        };
        match picked {
            Some(i) if j == 0 && i == size => return Ok(Drawn::End(Stop::Eos)),
            Some(i) => tokens[j] = range.start + i as Token,
            None => return Ok(Drawn::End(Stop::Stuck)),
        }
    }
    Ok(Drawn::Edge(tokens))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`pick`] by its definition: every legal candidate sorted by an
    /// insertion sort (descending logit, ascending index), then the same
    /// top-k / top-p draw ([`draw_sorted`], which the test does not vary).
    fn pick_by_definition(logits: &[f32], legal: &[bool], cfg: &SamplerConfig, rng: &mut Rng) -> Option<usize> {
        let mut cand: heapless::Vec<(f32, u16), MAX_OUTPUTS> = heapless::Vec::new();
        for (i, (&l, &ok)) in logits.iter().zip(legal).enumerate().take(MAX_OUTPUTS) {
            if ok && !l.is_nan() {
                cand.push((l, i as u16)).ok()?;
            }
        }
        let n = cand.len();
        for i in 1..n {
            let mut j = i;
            while j > 0 && (cand[j].0 > cand[j - 1].0 || (cand[j].0 == cand[j - 1].0 && cand[j].1 < cand[j - 1].1)) {
                cand.swap(j, j - 1);
                j -= 1;
            }
        }
        let first = cand.first()?.1 as usize;
        if cfg.temperature.is_nan() || cfg.temperature <= 0.0 {
            return Some(first);
        }
        let k = if cfg.top_k == 0 { n } else { cfg.top_k.min(n) };
        let keys: heapless::Vec<u64, MAX_OUTPUTS> = cand[..k].iter().map(|&(l, i)| rank_key(l, i as usize)).collect();
        Some(draw_sorted(&keys, logits, cfg, rng))
    }

    /// The partial-heapsort pick draws what the insertion-sort definition
    /// draws, with ties, ±0, infinities and NaN among the logits, for greedy,
    /// top-k and top-p settings.
    #[test]
    fn pick_matches_its_definition() {
        let mut gen = Rng::new(5);
        for case in 0..4000 {
            let n = 1 + (gen.next_u32() as usize % 200);
            let mut logits = [0.0f32; 200];
            let mut legal = [false; 200];
            for i in 0..n {
                logits[i] = match gen.next_u32() % 16 {
                    0 => 0.0,
                    1 => -0.0,
                    2 => f32::NAN,
                    3 => f32::NEG_INFINITY,
                    4 => f32::INFINITY,
                    5..=8 => (gen.next_u32() % 4) as f32, // ties
                    _ => gen.f32() * 20.0 - 10.0,
                };
                legal[i] = !gen.next_u32().is_multiple_of(5);
            }
            let cfg = SamplerConfig {
                temperature: [0.0, 1.0, 0.7][case % 3],
                top_k: [0, 1, 50, 500][(case / 3) % 4],
                top_p: [1.0, 0.95, 0.5][(case / 12) % 3],
            };
            let seed = gen.next_u32() as u64;
            let (mut a, mut b) = (Rng::new(seed), Rng::new(seed));
            assert_eq!(
                pick(&logits[..n], &legal[..n], &cfg, &mut a),
                pick_by_definition(&logits[..n], &legal[..n], &cfg, &mut b),
                "case {case}"
            );
            assert_eq!(a.next_u32(), b.next_u32());
        }
    }
}
