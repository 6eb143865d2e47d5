//! Mask retrieval over a bank of training samples, borrowed zero-copy from
//! a bank file, so that a device can retrieve from flash as the host does.
//!
//! A bank holds, per sample, its object mask reduced to `side × side` cells
//! (a cell is on when at least a quarter of its 128/side × 128/side block of
//! the model input's mask is) and its token stream `S(G)` (one byte a token:
//! every vocabulary has fewer than 256 ids). [`Bank::nearest`] returns the
//! sample whose reduced mask has the highest IoU with the query's — the
//! retrieval baseline, and the neighbour a retrieval-augmented prior reads.
//!
//! The file (postcard, like the model file): magic `PGBK`, format version,
//! category, side, sample count, the masks (`count × words` u64, little
//! endian), the token offsets (`count + 1` u32) and the tokens, under a
//! CRC-32. Loading checks every length, the offsets, every token against
//! the category's vocabulary and the CRC; nothing panics on any input.

use serde::{Deserialize, Serialize};

use crate::crc::Crc32;
use crate::graph::{Category, Graph};
use crate::quant::Le32;
use crate::tokens::builder::append_edge;
use crate::tokens::{Token, Vocab, MAX_TOKENS_PER_EDGE};

/// Bank file magic.
pub const BANK_MAGIC: [u8; 4] = *b"PGBK";
/// Bank format version.
pub const BANK_VERSION: u16 = 1;
/// Side of the model input the masks are reduced from.
pub const INPUT_SIDE: usize = 128;
/// Largest reduced-mask side (the input's own).
pub const MAX_SIDE: usize = INPUT_SIDE;
/// Words of the largest reduced mask.
pub const MAX_WORDS: usize = MAX_SIDE * MAX_SIDE / 64;
/// The most samples [`Bank::nearest_k`] ranks at once.
pub const MAX_CANDIDATES: usize = 16;

/// The pairs of [`MAX_CANDIDATES`] candidates a medoid weighs.
pub const MAX_PAIRS: usize = MAX_CANDIDATES * (MAX_CANDIDATES - 1) / 2;

/// The pairs `(a, b)`, a < b, of `n` candidates, `a` then `b` ascending: the
/// order of [`Bank::medoid_of`]'s distances.
fn pairs(n: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..n).flat_map(move |a| (a + 1..n).map(move |b| (a, b)))
}

/// The serialised bank (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct BankFile<'a> {
    /// [`BANK_MAGIC`].
    pub magic: [u8; 4],
    /// [`BANK_VERSION`].
    pub version: u16,
    /// The samples' category.
    pub category: Category,
    /// Reduced-mask side: 8, 16, 32, 64 or 128.
    pub side: u16,
    /// Samples.
    pub count: u32,
    /// `count × side² / 64` u64 words, little endian, row-major bits.
    #[serde(borrow)]
    pub masks: &'a [u8],
    /// `count + 1` u32 token offsets, little endian, from 0 to `tokens.len()`.
    #[serde(borrow)]
    pub offsets: &'a [u8],
    /// Every sample's token stream, one byte a token.
    #[serde(borrow)]
    pub tokens: &'a [u8],
    /// CRC-32 of `masks`, `offsets` and `tokens`.
    pub crc: u32,
}

/// Why bytes are not a bank.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BankError {
    /// Not a postcard bank file (truncated or garbled).
    Malformed,
    /// The magic is not `PGBK`.
    BadMagic,
    /// A format version this build does not read.
    BadVersion(u16),
    /// The bank is for another category.
    WrongCategory {
        /// Category wanted.
        expected: Category,
        /// Category in the file.
        found: Category,
    },
    /// The side is not a power of two from 8 to 128.
    BadSide(u16),
    /// A length or offset does not fit the count and side.
    BadLayout,
    /// A token outside the category's vocabulary, in sample `0`.
    BadToken(u32),
    /// The checksum does not match.
    BadCrc,
}

impl core::fmt::Display for BankError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BankError::Malformed => write!(f, "not a procgen3d bank file (truncated or corrupt)"),
            BankError::BadMagic => write!(f, "not a procgen3d bank file (bad magic)"),
            BankError::BadVersion(v) => {
                write!(
                    f,
                    "bank format version {v} is not supported (this build reads {BANK_VERSION})"
                )
            }
            BankError::WrongCategory { expected, found } => {
                write!(f, "the bank is for {}, not {}", found.name(), expected.name())
            }
            BankError::BadSide(s) => write!(f, "mask side {s} is not 8, 16, 32, 64 or 128"),
            BankError::BadLayout => write!(f, "the bank's lengths do not fit its sample count"),
            BankError::BadToken(i) => write!(f, "sample {i} has a token outside the vocabulary"),
            BankError::BadCrc => write!(f, "checksum mismatch: the bank is corrupt"),
        }
    }
}

impl core::error::Error for BankError {}

/// The CRC of a bank's three regions.
pub fn bank_crc(masks: &[u8], offsets: &[u8], tokens: &[u8]) -> u32 {
    let mut c = Crc32::new();
    c.update(masks);
    c.update(offsets);
    c.update(tokens);
    c.finish()
}

/// A checked bank borrowed from its file's bytes.
#[derive(Clone, Copy, Debug)]
pub struct Bank<'a> {
    category: Category,
    side: usize,
    count: usize,
    masks: &'a [u8],
    offsets: Le32<'a>,
    tokens: &'a [u8],
}

/// A retrieved sample: its index in the bank and the IoU of its reduced
/// mask with the query's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// Index in the bank.
    pub index: usize,
    /// Intersection over union of the reduced masks (0 when both are empty).
    pub iou: f32,
}

/// Whether `side` is a reduced-mask side a bank may have: a power of two
/// from 8 to [`MAX_SIDE`].
pub const fn side_ok(side: usize) -> bool {
    side.is_power_of_two() && side >= 8 && side <= MAX_SIDE
}

/// Words of a `side × side` reduced mask.
pub const fn words_for(side: usize) -> usize {
    (side * side).div_ceil(64)
}

impl<'a> Bank<'a> {
    /// Parses and checks a bank file; `expected` refuses a bank of another
    /// category's vocabulary (a tree bank serves leafy trees only if built
    /// from leafy trees, so categories must match exactly).
    pub fn parse(bytes: &'a [u8], expected: Option<Category>) -> Result<Bank<'a>, BankError> {
        if bytes.len() >= 4 && bytes[..4] != BANK_MAGIC {
            return Err(BankError::BadMagic);
        }
        let file: BankFile<'a> = postcard::from_bytes(bytes).map_err(|_| BankError::Malformed)?;
        if file.magic != BANK_MAGIC {
            return Err(BankError::BadMagic);
        }
        if file.version != BANK_VERSION {
            return Err(BankError::BadVersion(file.version));
        }
        if let Some(expected) = expected {
            if expected != file.category {
                return Err(BankError::WrongCategory {
                    expected,
                    found: file.category,
                });
            }
        }
        let side = file.side as usize;
        if !side_ok(side) {
            return Err(BankError::BadSide(file.side));
        }
        let count = file.count as usize;
        let mask_bytes = count.checked_mul(words_for(side) * 8);
        let offset_bytes = count.checked_add(1).and_then(|n| n.checked_mul(4));
        if mask_bytes != Some(file.masks.len()) || offset_bytes != Some(file.offsets.len()) {
            return Err(BankError::BadLayout);
        }
        let offsets = Le32(file.offsets);
        let span = |i: usize| (offsets.i32(i) as u32 as usize, offsets.i32(i + 1) as u32 as usize);
        let mut at = 0usize;
        for i in 0..count {
            let (start, end) = span(i);
            if start != at || end < start || end > file.tokens.len() {
                return Err(BankError::BadLayout);
            }
            at = end;
        }
        if at != file.tokens.len() {
            return Err(BankError::BadLayout);
        }
        if bank_crc(file.masks, file.offsets, file.tokens) != file.crc {
            return Err(BankError::BadCrc);
        }
        let vocab = Vocab::of_category(file.category);
        for i in 0..count {
            let (start, end) = span(i);
            if file.tokens[start..end].iter().any(|&t| t as usize >= vocab.size()) {
                return Err(BankError::BadToken(i as u32));
            }
        }
        Ok(Bank {
            category: file.category,
            side,
            count,
            masks: file.masks,
            offsets,
            tokens: file.tokens,
        })
    }

    /// The samples' category.
    pub fn category(&self) -> Category {
        self.category
    }

    /// Reduced-mask side.
    pub fn side(&self) -> usize {
        self.side
    }

    /// Samples.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether the bank has no sample.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Word `w` of sample `i`'s reduced mask (0 past the end).
    pub fn mask_word(&self, i: usize, w: usize) -> u64 {
        let at = (i * words_for(self.side) + w) * 8;
        match self.masks.get(at..at + 8) {
            Some(b) => u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
            None => 0,
        }
    }

    /// Sample `i`'s token stream, one byte a token (empty past the end).
    pub fn tokens(&self, i: usize) -> &'a [u8] {
        if i >= self.count {
            return &[];
        }
        let (start, end) = (
            self.offsets.i32(i) as u32 as usize,
            self.offsets.i32(i + 1) as u32 as usize,
        );
        let tokens: &'a [u8] = self.tokens;
        tokens.get(start..end).unwrap_or(&[])
    }

    /// Copies sample `i`'s stream into `out` as [`Token`]s; returns how many
    /// (`None` if `out` is too short).
    pub fn copy_tokens(&self, i: usize, out: &mut [Token]) -> Option<usize> {
        let t = self.tokens(i);
        let out = out.get_mut(..t.len())?;
        for (o, &b) in out.iter_mut().zip(t) {
            *o = b as Token;
        }
        Some(t.len())
    }

    /// The sample whose reduced mask has the highest IoU with `query` (a
    /// `side × side` reduced mask, see [`reduce_input`]); the first on ties;
    /// `exclude` leaves one sample out (a training sample's own entry).
    /// `None` for an empty bank or a query of the wrong length.
    pub fn nearest(&self, query: &[u64], exclude: Option<usize>) -> Option<Match> {
        let mut one = [Match { index: 0, iou: 0.0 }];
        (self.nearest_k(query, exclude, &mut one) == 1).then_some(one[0])
    }

    /// The `out.len()` samples whose reduced masks best match `query`, best
    /// first (ties: the lower index, so `out[0]` is [`Bank::nearest`]'s);
    /// `exclude` leaves one out. Returns how many were written (fewer for a
    /// small bank; 0 for a query of the wrong length).
    pub fn nearest_k(&self, query: &[u64], exclude: Option<usize>, out: &mut [Match]) -> usize {
        self.scan(query, exclude, out, &mut |_| true)
    }

    /// [`Bank::nearest_k`] among the samples `keep` accepts, asking `keep`
    /// about as few samples as it can (a costly test, such as decoding the
    /// sample's graph): the [`MAX_CANDIDATES`] nearest masks in order
    /// first — when enough of them are kept, they are the answer — and only
    /// otherwise the whole bank, asking about each sample that would enter
    /// the best so far.
    pub fn nearest_k_where(
        &self,
        query: &[u64],
        exclude: Option<usize>,
        out: &mut [Match],
        keep: &mut dyn FnMut(usize) -> bool,
    ) -> usize {
        let cap = out.len().min(MAX_CANDIDATES);
        let mut top = [Match { index: 0, iou: 0.0 }; MAX_CANDIDATES];
        let n = self.scan(query, exclude, &mut top, &mut |_| true);
        let mut found = 0;
        for m in &top[..n] {
            if found < cap && keep(m.index) {
                out[found] = *m;
                found += 1;
            }
        }
        if found == cap || n < MAX_CANDIDATES {
            return found;
        }
        self.scan(query, exclude, out, keep)
    }

    /// The best `out.len()` (at most [`MAX_CANDIDATES`]) of the samples
    /// `keep` accepts, asking it about each sample that would enter them.
    fn scan(
        &self,
        query: &[u64],
        exclude: Option<usize>,
        out: &mut [Match],
        keep: &mut dyn FnMut(usize) -> bool,
    ) -> usize {
        let words = words_for(self.side);
        if query.len() != words || out.is_empty() {
            return 0;
        }
        // (inter, union) per kept entry, compared exactly in integers.
        let mut kept = 0usize;
        let mut counts = [(0u32, 0u32); MAX_CANDIDATES];
        let cap = out.len().min(MAX_CANDIDATES);
        for i in (0..self.count).filter(|&i| Some(i) != exclude) {
            let (inter, union) = self.overlap(i, query);
            let beats =
                |(bi, bu): (u32, u32)| (inter as u64) * (bu.max(1) as u64) > (bi as u64) * (union.max(1) as u64);
            // Insertion: the first kept entry this one beats.
            let at = (0..kept).find(|&j| beats(counts[j])).unwrap_or(kept);
            if at >= cap || !keep(i) {
                continue;
            }
            let end = kept.min(cap - 1);
            for j in (at..end).rev() {
                counts[j + 1] = counts[j];
                out[j + 1] = out[j];
            }
            counts[at] = (inter, union);
            out[at] = Match {
                index: i,
                iou: if union == 0 { 0.0 } else { inter as f32 / union as f32 },
            };
            kept = (kept + 1).min(cap);
        }
        kept
    }

    /// Intersection and union of sample `i`'s reduced mask with `query`.
    fn overlap(&self, i: usize, query: &[u64]) -> (u32, u32) {
        let (mut inter, mut union) = (0u32, 0u32);
        for (w, q) in query.iter().enumerate() {
            let m = self.mask_word(i, w);
            inter += (m & q).count_ones();
            union += (m | q).count_ones();
        }
        (inter, union)
    }

    /// Of the matches `near`, the medoid of their shapes: the one whose
    /// vertices lie nearest the others' (the sum over the others of their
    /// mask IoU⁸ times the symmetric vertex Chamfer distance,
    /// [`Bank::vertex_distance`]); the first on ties, `None` for no
    /// matches. When one picture admits several of the bank's shapes, the
    /// medoid is the guess that errs least on average in 3D (minimum Bayes
    /// risk), where the nearest mask is one draw among them
    /// (docs/results.md).
    pub fn medoid(&self, near: &[Match]) -> Option<Match> {
        let mut distances = [0.0f32; MAX_PAIRS];
        self.pair_distances(near, 0, 1, &mut distances);
        self.medoid_of(near, &distances)
    }

    /// [`Bank::medoid`] with its pair distances given: `distances[i]` is
    /// [`Bank::vertex_distance`] of the `i`-th pair `(a, b)`, a < b, in the
    /// order `a` then `b` ascending ([`Bank::pair_distances`] fills them).
    /// Whoever computed them, the same sums in the same order: the same
    /// medoid.
    pub fn medoid_of(&self, near: &[Match], distances: &[f32; MAX_PAIRS]) -> Option<Match> {
        let near = near.get(..near.len().min(MAX_CANDIDATES))?;
        // IoU⁸ by squaring: exact on every target, unlike `powi`.
        let weight = |m: &Match| {
            let w = m.iou * m.iou;
            let w = w * w;
            w * w
        };
        // Each pair's distance once, added to both risks.
        let mut risk = [0.0f32; MAX_CANDIDATES];
        for (i, (a, b)) in pairs(near.len()).enumerate() {
            let d = distances[i];
            risk[a] += weight(&near[b]) * d;
            risk[b] += weight(&near[a]) * d;
        }
        let mut best: Option<(f32, Match)> = None;
        for (m, &r) in near.iter().zip(&risk) {
            if best.is_none_or(|(b, _)| r < b) {
                best = Some((r, *m));
            }
        }
        best.map(|(_, m)| m)
    }

    /// The distances of [`Bank::medoid_of`]'s pairs of `near` whose index is
    /// `part` modulo `parts` (0 of 1: all), into `distances` (the others left
    /// as they were): a medoid's work dealt out to `parts` threads, the
    /// pairs interleaved so that each gets samples of every size.
    pub fn pair_distances(&self, near: &[Match], part: usize, parts: usize, distances: &mut [f32; MAX_PAIRS]) {
        let near = &near[..near.len().min(MAX_CANDIDATES)];
        let parts = parts.max(1);
        for (i, (a, b)) in pairs(near.len()).enumerate() {
            if i % parts == part {
                distances[i] = self.vertex_distance(near[a].index, near[b].index);
            }
        }
    }

    /// The symmetric Chamfer distance between samples `a` and `b`'s
    /// vertices (their edges' endpoints, in squared quantisation bins): the
    /// mean over each one's endpoints of the squared distance to the other's
    /// nearest, summed both ways. Read straight off the token streams.
    pub fn vertex_distance(&self, a: usize, b: usize) -> f32 {
        self.mean_nearest(a, b) + self.mean_nearest(b, a)
    }

    /// The mean over sample `a`'s endpoints of the squared distance to the
    /// nearest of `b`'s (0 when either has none). Never inlined: the
    /// firmware's flash holds one copy.
    ///
    /// An edge's first endpoint usually repeats the previous edge's first
    /// or second (a sibling or a chain in depth-first order): `a`'s repeat
    /// reuses the distance found for it, and `b`'s is not compared again.
    /// Both leave the figure exactly what comparing every pair of endpoints
    /// gives, with about a quarter of the comparisons.
    #[inline(never)]
    fn mean_nearest(&self, a: usize, b: usize) -> f32 {
        let (ea, eb) = (self.ends(a), self.ends(b));
        // `b`'s endpoints as columns, searched by a loop the compiler
        // vectorises (the same minimum: exact integers); a sample with more
        // than the columns hold is searched along its stream instead.
        let mut cols = EndColumns::new();
        let columns = cols.fill(&eb);
        let (mut sum, mut count) = (0u64, 0u32);
        let mut prev = [None::<([u8; 3], u32)>; 2];
        for e in 0..ea.edges {
            let mut here = [None; 2];
            for (side, slot) in here.iter_mut().enumerate() {
                let Some(p) = ea.at(e, side) else { continue };
                // Only a first endpoint repeats the previous edge's.
                let known = (side == 0)
                    .then(|| prev.iter().flatten().find(|(q, _)| *q == p))
                    .flatten();
                let d = match known {
                    Some(&(_, d)) => Some(d),
                    None if columns => cols.nearest(p),
                    None => eb.nearest(p),
                };
                if let Some(d) = d {
                    sum += d as u64;
                    count += 1;
                    *slot = Some((p, d));
                }
            }
            prev = here;
        }
        if count == 0 {
            0.0
        } else {
            sum as f32 / count as f32
        }
    }

    /// Sample `i`'s edge endpoints, read off its stream.
    fn ends(&self, i: usize) -> Ends<'a> {
        let schema = self.category.schema();
        let (p, n) = (schema.tokens_per_edge(), schema.node_attrs.len());
        let tokens = self.tokens(i);
        let edges = tokens.len() / (p + 1) + usize::from(tokens.len() % (p + 1) >= p);
        Ends {
            tokens,
            stride: p + 1,
            second: n,
            edges,
        }
    }

    /// Decodes sample `i`'s stream into `graph` (reset first, to the
    /// bank's category) edge by edge, as the copying search would copy it.
    pub fn graph_into<const N: usize, const M: usize>(&self, i: usize, graph: &mut Graph<N, M>) -> crate::Result<()> {
        graph.reset(self.category);
        let p = self.category.schema().tokens_per_edge();
        let mut edge = [0 as Token; MAX_TOKENS_PER_EDGE];
        for chunk in self.tokens(i).chunks(p + 1) {
            if chunk.len() < p {
                break;
            }
            for (e, &t) in edge.iter_mut().zip(&chunk[..p]) {
                *e = t as Token;
            }
            append_edge(graph, &edge[..p])?;
        }
        Ok(())
    }
}

/// The edge endpoints of one bank sample's stream: edge `e`'s first
/// vertex's tokens begin at `e * stride`, its second's `second` after; every
/// schema's vertex tokens begin with the quantised (x, y, z) position
/// (tested).
struct Ends<'a> {
    tokens: &'a [u8],
    stride: usize,
    second: usize,
    edges: usize,
}

impl Ends<'_> {
    /// Edge `e`'s first (`side` 0) or second endpoint as (x, y, z) bins.
    fn at(&self, e: usize, side: usize) -> Option<[u8; 3]> {
        let at = e * self.stride + side * self.second;
        let t = self.tokens.get(at..at + 3)?;
        Some([t[0], t[1], t[2]])
    }

    /// Its endpoints in stream order, but for a first endpoint equal to the
    /// previous edge's first or second, which adds nothing to a nearest
    /// search (what it repeats is there already, or itself repeats one
    /// that is).
    fn distinct(&self) -> impl Iterator<Item = [u8; 3]> + '_ {
        let mut prev = [None; 2];
        (0..self.edges).flat_map(move |e| {
            let here = [self.at(e, 0), self.at(e, 1)];
            let first = here[0].filter(|q| !prev.contains(&Some(*q)));
            prev = here;
            [first, here[1]].into_iter().flatten()
        })
    }

    /// The squared distance in bins from `p` to the nearest endpoint
    /// (`None`: there are none), over [`Ends::distinct`]; an exact hit ends
    /// the scan.
    fn nearest(&self, p: [u8; 3]) -> Option<u32> {
        let mut best = None::<u32>;
        for q in self.distinct() {
            let d = squared_bins(p, q);
            best = Some(best.map_or(d, |b| b.min(d)));
            if d == 0 {
                break;
            }
        }
        best
    }
}

/// Most endpoints [`EndColumns`] holds (a cactus has at most 256, a tree
/// or pine up to 1,280; 3 KiB of stack).
const END_COLUMNS: usize = 1024;

/// A sample's endpoints, those [`Ends::nearest`] compares
/// ([`Ends::distinct`]), as three columns of bins.
struct EndColumns {
    x: [u8; END_COLUMNS],
    y: [u8; END_COLUMNS],
    z: [u8; END_COLUMNS],
    len: usize,
}

impl EndColumns {
    fn new() -> EndColumns {
        EndColumns {
            x: [0; END_COLUMNS],
            y: [0; END_COLUMNS],
            z: [0; END_COLUMNS],
            len: 0,
        }
    }

    /// Takes `ends`' endpoints ([`Ends::distinct`]); false (and empty) if
    /// they do not fit.
    fn fill(&mut self, ends: &Ends<'_>) -> bool {
        self.len = 0;
        for q in ends.distinct() {
            if self.len == END_COLUMNS {
                self.len = 0;
                return false;
            }
            (self.x[self.len], self.y[self.len], self.z[self.len]) = (q[0], q[1], q[2]);
            self.len += 1;
        }
        true
    }

    /// [`Ends::nearest`] over the columns: the least squared distance in
    /// bins from `p` (`None`: no endpoint).
    fn nearest(&self, p: [u8; 3]) -> Option<u32> {
        let n = self.len.min(END_COLUMNS);
        let (px, py, pz) = (p[0] as i32, p[1] as i32, p[2] as i32);
        let best = self.x[..n]
            .iter()
            .zip(&self.y[..n])
            .zip(&self.z[..n])
            .map(|((&x, &y), &z)| {
                let (dx, dy, dz) = (x as i32 - px, y as i32 - py, z as i32 - pz);
                (dx * dx + dy * dy + dz * dz) as u32
            })
            .fold(u32::MAX, u32::min);
        (n > 0).then_some(best)
    }
}

/// The squared distance between two bin triples.
fn squared_bins(p: [u8; 3], q: [u8; 3]) -> u32 {
    (0..3).map(|k| (p[k] as i32 - q[k] as i32).unsigned_abs().pow(2)).sum()
}

/// Reduces the mask of a model input (128×128×4 bytes, mask in channel 3,
/// on at ≥ 128) to `side × side` cells into `out` (at least
/// [`words_for`]`(side)` words): a cell is on when at least a quarter of
/// its block is, so one- and two-pixel branches survive the reduction.
/// Returns the words written, or `None` for a side no bank may have
/// ([`side_ok`]) or a short buffer.
pub fn reduce_input(input: &[u8], side: usize, out: &mut [u64]) -> Option<usize> {
    let words = words_for(side);
    if !side_ok(side) || input.len() < INPUT_SIDE * INPUT_SIDE * 4 || out.len() < words {
        return None;
    }
    let block = INPUT_SIDE / side;
    let need = (block * block).div_ceil(4);
    out[..words].fill(0);
    for cy in 0..side {
        for cx in 0..side {
            let mut on = 0;
            for y in cy * block..(cy + 1) * block {
                for x in cx * block..(cx + 1) * block {
                    on += (input[(y * INPUT_SIDE + x) * 4 + 3] >= 128) as usize;
                }
            }
            if on >= need {
                let bit = cy * side + cx;
                out[bit / 64] |= 1 << (bit % 64);
            }
        }
    }
    Some(words)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input_with_box(x0: usize, y0: usize, x1: usize, y1: usize) -> std::vec::Vec<u8> {
        let mut v = std::vec![0u8; INPUT_SIDE * INPUT_SIDE * 4];
        for y in y0..y1 {
            for x in x0..x1 {
                v[(y * INPUT_SIDE + x) * 4 + 3] = 255;
            }
        }
        v
    }

    /// A bank of `masks` (8×8, one word each) with streams `tokens[i]`.
    fn bank_bytes<'b>(masks: &[u64], tokens: &[&[u8]], buf: &'b mut [u8]) -> &'b mut [u8] {
        let mut m = std::vec::Vec::new();
        for w in masks {
            m.extend_from_slice(&w.to_le_bytes());
        }
        let (mut offsets, mut all) = (std::vec::Vec::new(), std::vec::Vec::new());
        offsets.extend_from_slice(&0u32.to_le_bytes());
        for t in tokens {
            all.extend_from_slice(t);
            offsets.extend_from_slice(&(all.len() as u32).to_le_bytes());
        }
        let file = BankFile {
            magic: BANK_MAGIC,
            version: BANK_VERSION,
            category: Category::Cactus,
            side: 8,
            count: masks.len() as u32,
            masks: &m,
            offsets: &offsets,
            tokens: &all,
            crc: bank_crc(&m, &offsets, &all),
        };
        postcard::to_slice(&file, buf).unwrap()
    }

    #[test]
    fn the_nearest_mask_wins_first_on_ties_and_exclusion_works() {
        let mut buf = [0u8; 512];
        let bytes = bank_bytes(
            &[0xff, 0xff00, 0xff, 0xf0f0],
            &[&[1, 2, 3], &[4], &[], &[5, 6]],
            &mut buf,
        );
        let bank = Bank::parse(bytes, Some(Category::Cactus)).unwrap();
        assert_eq!((bank.len(), bank.side()), (4, 8));
        let m = bank.nearest(&[0x0f], None).unwrap();
        assert_eq!((m.index, m.iou), (0, 0.5), "samples 0 and 2 tie; the first wins");
        assert_eq!(bank.nearest(&[0x0f], Some(0)).unwrap().index, 2);
        assert_eq!(bank.nearest(&[0xf0f0], None).unwrap(), Match { index: 3, iou: 1.0 });
        assert_eq!(bank.nearest(&[0, 0], None), None, "a query of the wrong length");
        let mut t = [0 as Token; 4];
        assert_eq!(bank.copy_tokens(0, &mut t), Some(3));
        assert_eq!(t[..3], [1, 2, 3]);
        assert_eq!(bank.copy_tokens(0, &mut t[..2]), None);
        assert_eq!(bank.tokens(9), &[] as &[u8]);
        assert_eq!(
            Bank::parse(bytes, Some(Category::Tree)).unwrap_err(),
            BankError::WrongCategory {
                expected: Category::Tree,
                found: Category::Cactus
            }
        );
    }

    #[test]
    fn the_medoid_is_the_shape_nearest_the_others_by_their_weights() {
        // Three one-edge cacti rising 10, 20 and 30 bins from one root.
        let sep = Vocab::of_category(Category::Cactus).sep() as u8;
        let edge = |top: u8| [10, 10, 10, 5, 10, 10 + top, 10, 5, sep];
        let (a, b, c) = (edge(10), edge(20), edge(30));
        let mut buf = [0u8; 512];
        let bytes = bank_bytes(&[0xff, 0xff, 0xff], &[&a, &b, &c], &mut buf);
        let bank = Bank::parse(bytes, Some(Category::Cactus)).unwrap();
        // Half of each one's endpoints (the root) sit on the other's.
        assert_eq!(bank.vertex_distance(0, 1), 50.0 + 50.0);
        assert_eq!(bank.vertex_distance(0, 2), 50.0 + 200.0);
        assert_eq!(bank.vertex_distance(1, 1), 0.0);
        let m = |index: usize, iou: f32| Match { index, iou };
        let near = [m(0, 1.0), m(1, 1.0), m(2, 1.0)];
        assert_eq!(bank.medoid(&near), Some(near[1]), "the middle one");
        // Only the first has weight: the one nearest it, itself.
        let near = [m(0, 1.0), m(1, 0.0), m(2, 0.0)];
        assert_eq!(bank.medoid(&near), Some(near[0]));
        // Ties go to the first; no matches, no medoid.
        assert_eq!(bank.medoid(&[m(2, 1.0), m(0, 1.0)]), Some(m(2, 1.0)));
        assert_eq!(bank.medoid(&[]), None);
        // What `endpoint` reads: a vertex's first three tokens are x, y, z.
        use crate::graph::Attr;
        for c in Category::ALL {
            assert_eq!(c.schema().node_attrs[..3], [Attr::X, Attr::Y, Attr::Z], "{c:?}");
        }
    }

    #[test]
    fn every_damage_is_a_typed_error() {
        let mut buf = [0u8; 512];
        let good = bank_bytes(&[0xff, 0xff00], &[&[1, 2], &[3]], &mut buf).to_vec();
        assert_eq!(Bank::parse(b"GIF89a", None).unwrap_err(), BankError::BadMagic);
        assert_eq!(
            Bank::parse(&good[..good.len() / 2], None).unwrap_err(),
            BankError::Malformed
        );
        let mut v = good.clone();
        v[4] = 7; // version
        assert_eq!(Bank::parse(&v, None).unwrap_err(), BankError::BadVersion(7));
        let mut v = good.clone();
        let n = v.len();
        v[n - 6] ^= 1; // inside the tokens
        assert_eq!(Bank::parse(&v, None).unwrap_err(), BankError::BadCrc);
        let mut buf2 = [0u8; 512];
        let bad_token = bank_bytes(&[0xff], &[&[250]], &mut buf2);
        assert_eq!(Bank::parse(bad_token, None).unwrap_err(), BankError::BadToken(0));
        // Offsets that run past the tokens, or a count the masks do not fit.
        let file: BankFile<'_> = postcard::from_bytes(&good).unwrap();
        let mut wrong = file;
        wrong.count = 3;
        let mut buf3 = [0u8; 512];
        assert_eq!(
            Bank::parse(postcard::to_slice(&wrong, &mut buf3).unwrap(), None).unwrap_err(),
            BankError::BadLayout
        );
        let mut wrong = file;
        wrong.side = 12;
        assert_eq!(
            Bank::parse(postcard::to_slice(&wrong, &mut buf3).unwrap(), None).unwrap_err(),
            BankError::BadSide(12)
        );
    }

    #[test]
    fn reduction_keeps_thin_parts_and_refuses_bad_sides() {
        let mut out = [0u64; MAX_WORDS];
        // A one-pixel vertical line: a quarter of each 4×4 block.
        let line = input_with_box(10, 0, 11, 128);
        assert_eq!(reduce_input(&line, 32, &mut out), Some(16));
        let on: u32 = out[..16].iter().map(|w| w.count_ones()).sum();
        assert_eq!(on, 32, "one cell per row of the 32×32 grid");
        assert_eq!(reduce_input(&line, 48, &mut out), None);
        assert_eq!(reduce_input(&line[..100], 32, &mut out), None);
        assert_eq!(reduce_input(&line, 128, &mut out[..10]), None);
        // At full side the reduction is the mask itself.
        let b = input_with_box(0, 0, 64, 2);
        reduce_input(&b, 128, &mut out).unwrap();
        assert_eq!(out[..4], [u64::MAX, 0, u64::MAX, 0]);
    }
}
