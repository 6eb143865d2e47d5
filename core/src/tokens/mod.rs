//! Edge tokens (DESIGN §4, the paper's §3.1).
//!
//! An edge is `τ(e) = (v_a, A_va, v_b, A_vb, A_e)`: the quantised attributes of
//! its two endpoints and its own categorical attributes, `p` tokens in all.
//! A graph is the flat stream `S(G) = e1 <&> e2 <&> … e_m <EOS>` with edges in
//! a deterministic spatial order ([`Order`]): every edge after the first
//! starts at a vertex that an earlier edge reached, so a prefix of the stream
//! is always a connected partial graph.
//!
//! * [`Vocab`] — token ids of a category: bins, categorical classes, specials.
//! * [`Codec`] — graph → stream (traversal) and stream → graph
//!   (detokenisation), over scratch it owns.
//! * [`grammar`] — which tokens each slot may hold.
//! * [`builder`] — growing a graph from sampled edges under the full grammar.
//! * [`table`] — a hash table from vertex keys to a graph's vertices, for
//!   the copying search's look-ups.
//! * [`text`] — the human-readable interchange form of a stream.

pub mod builder;
mod codec;
pub mod grammar;
pub mod table;
pub mod text;

pub use codec::Codec;

use core::ops::Range;

use crate::graph::{Category, Schema, BINS};

/// A token id. Every vocabulary fits in `u16` (in fact in `u8`).
pub type Token = u16;

/// Most tokens one edge carries (bridges: 11).
pub const MAX_TOKENS_PER_EDGE: usize = 11;

/// Longest stream `S(G)` of a [`crate::graph::ProcGraph`]: every edge
/// followed by `<&>` or, for the last, `<EOS>`.
pub const MAX_STREAM_TOKENS: usize = crate::graph::MAX_EDGES * (MAX_TOKENS_PER_EDGE + 1);

/// A [`Codec`] sized for [`crate::graph::ProcGraph`].
pub type ProcCodec = Codec<{ crate::graph::MAX_NODES }, { crate::graph::MAX_EDGES }>;

/// First id of the categorical range `[128, 128 + n)`.
pub const CATEGORICAL_BASE: Token = BINS;

/// Traversal order of the edges in a stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Order {
    /// Depth-first from the root; the paper's order for plants.
    Dfs,
    /// Breadth-first from the root; the paper's order for bridges.
    Bfs,
}

impl Order {
    /// The name used on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Order::Dfs => "dfs",
            Order::Bfs => "bfs",
        }
    }

    /// Parses [`Order::name`].
    pub fn from_name(name: &str) -> Option<Order> {
        match name {
            "dfs" => Some(Order::Dfs),
            "bfs" => Some(Order::Bfs),
            _ => None,
        }
    }
}

/// Token ids of one category: `[0, 128)` continuous bins, `[128, 128 + n)`
/// categorical classes (n = the widest categorical slot), then `SEP` (the
/// paper's `<&>`), `BOS` and `EOS`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Vocab {
    /// Tokens per edge, `p`.
    pub tokens_per_edge: usize,
    /// Width `n` of the categorical range.
    pub categorical_width: u8,
}

impl Vocab {
    /// The vocabulary of `schema`.
    pub fn of(schema: &Schema) -> Vocab {
        Vocab {
            tokens_per_edge: schema.tokens_per_edge(),
            categorical_width: schema.categorical_width(),
        }
    }

    /// The vocabulary of `category`.
    pub fn of_category(category: Category) -> Vocab {
        Vocab::of(category.schema())
    }

    /// Edge separator `<&>`.
    pub const fn sep(&self) -> Token {
        CATEGORICAL_BASE + self.categorical_width as Token
    }

    /// Beginning of sequence (the model's start position; never in `S(G)`).
    pub const fn bos(&self) -> Token {
        self.sep() + 1
    }

    /// End of sequence.
    pub const fn eos(&self) -> Token {
        self.sep() + 2
    }

    /// Number of token ids.
    pub const fn size(&self) -> usize {
        self.sep() as usize + 3
    }

    /// Whether `t` is one of the specials.
    pub const fn is_special(&self, t: Token) -> bool {
        t >= self.sep() && (t as usize) < self.size()
    }
}

/// The ids of categorical class `class`.
pub const fn class_token(class: u8) -> Token {
    CATEGORICAL_BASE + class as Token
}

/// The legal range of a continuous slot.
pub const BIN_RANGE: Range<Token> = 0..BINS;
