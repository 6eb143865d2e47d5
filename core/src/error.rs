//! Typed errors of the core. Nothing in the core panics on bad input; every
//! failure is one of these values, small and `Copy` so it can cross any
//! boundary (firmware, host CLI, tests) unchanged.

use core::fmt;

use crate::tokens::Token;

/// Result alias used throughout the core.
pub type Result<T> = core::result::Result<T, Error>;

/// Which fixed capacity ran out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Capacity {
    /// Vertices of a graph.
    Nodes,
    /// Edges of a graph.
    Edges,
    /// Tokens of an output stream buffer.
    Tokens,
}

impl Capacity {
    fn name(self) -> &'static str {
        match self {
            Capacity::Nodes => "nodes",
            Capacity::Edges => "edges",
            Capacity::Tokens => "tokens",
        }
    }
}

/// Every way a core operation can fail.
///
/// Positions (`at`) are token indices into the stream being decoded; `node` and
/// `edge` are indices into the graph being read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error {
    /// A fixed-capacity buffer is full.
    CapacityExceeded {
        /// The buffer that is full.
        what: Capacity,
        /// Its capacity.
        limit: u32,
    },
    /// A token outside the legal range of its slot.
    IllegalToken {
        /// Position in the stream.
        at: u32,
        /// Slot within the edge (`p` is the separator slot).
        slot: u8,
        /// The offending token.
        token: Token,
    },
    /// The stream ended, or a special token appeared, before an edge had all
    /// of its `p` tokens.
    TruncatedEdge {
        /// Position where the edge was cut.
        at: u32,
    },
    /// The stream ended without `EOS`.
    MissingEos,
    /// Tokens follow `EOS`.
    TrailingTokens {
        /// Position of the first token after `EOS`.
        at: u32,
    },
    /// The graph (or stream) has no edge.
    EmptyGraph,
    /// The bytes are not a postcard graph (truncated or garbled).
    Malformed,
    /// A bitmask of side `side` does not fit its buffer of `words` words
    /// (or the side is outside 1–4096).
    MaskBuffer {
        /// The side asked for.
        side: u32,
        /// Words the buffer has.
        words: u32,
    },
    /// Two bitmasks that must match have different sides.
    MaskMismatch {
        /// This mask's side.
        side: u32,
        /// The other's.
        other: u32,
    },
    /// A vertex cannot be reached from the root.
    Disconnected {
        /// First unreachable vertex.
        node: u16,
    },
    /// A vertex has a NaN or infinite attribute.
    NonFinite {
        /// The vertex.
        node: u16,
    },
    /// An edge names a vertex that does not exist.
    NodeOutOfRange {
        /// The edge.
        edge: u16,
        /// The missing vertex index.
        node: u16,
    },
    /// An edge joins a vertex to itself (after quantisation, when decoding).
    SelfLoop {
        /// The edge.
        edge: u16,
    },
    /// The same pair of vertices is joined twice in a token stream.
    DuplicateEdge {
        /// The second occurrence.
        edge: u16,
    },
    /// A categorical attribute is outside its class range.
    AttributeOutOfRange {
        /// Index of the vertex (or edge, see `on_edge`).
        index: u16,
        /// Whether `index` is an edge.
        on_edge: bool,
        /// The value found.
        value: u8,
        /// Number of classes of the attribute.
        classes: u8,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::CapacityExceeded { what, limit } => {
                write!(f, "capacity exceeded: more than {limit} {}", what.name())
            }
            Error::IllegalToken { at, slot, token } => {
                write!(f, "illegal token {token} at position {at} (edge slot {slot})")
            }
            Error::TruncatedEdge { at } => write!(f, "truncated edge at position {at}"),
            Error::MissingEos => write!(f, "token stream ends without <EOS>"),
            Error::TrailingTokens { at } => write!(f, "tokens after <EOS> at position {at}"),
            Error::EmptyGraph => write!(f, "graph has no edge"),
            Error::Malformed => write!(f, "not a postcard graph (truncated or corrupt)"),
            Error::MaskBuffer { side, words } => {
                if side == 0 || side > crate::raster::MAX_SIZE {
                    write!(f, "mask side {side} is outside 1–{}", crate::raster::MAX_SIZE)
                } else {
                    let need = crate::raster::Bitmask::words_for(side);
                    write!(f, "a {side}×{side} mask needs {need} words; its buffer has {words}")
                }
            }
            Error::MaskMismatch { side, other } => {
                write!(f, "masks of different sides ({side} and {other}) cannot be combined")
            }
            Error::Disconnected { node } => {
                write!(f, "graph is disconnected: vertex {node} is not reachable from the root")
            }
            Error::NonFinite { node } => write!(f, "vertex {node} has a non-finite attribute"),
            Error::NodeOutOfRange { edge, node } => {
                write!(f, "edge {edge} names vertex {node}, which does not exist")
            }
            Error::SelfLoop { edge } => write!(f, "edge {edge} joins a vertex to itself"),
            Error::DuplicateEdge { edge } => {
                write!(f, "edge {edge} repeats a pair of vertices already joined")
            }
            Error::AttributeOutOfRange {
                index,
                on_edge,
                value,
                classes,
            } => write!(
                f,
                "{} {index} has class {value}, but the attribute has {classes} classes",
                if on_edge { "edge" } else { "vertex" }
            ),
        }
    }
}

impl core::error::Error for Error {}
