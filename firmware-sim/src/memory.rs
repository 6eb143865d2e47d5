//! Every buffer the reconstruction needs, as statics: what a board's RAM
//! holds. They are handed out once, as `&'static mut`, by [`take`]; a second
//! call gets `None`, which is what makes handing them out sound.
//!
//! Sizes fit the shipped cactus model (d 128, 4 layers, up to 128 edges
//! and a neighbour of up to 128 edges: the decoder checks them and refuses
//! a model that needs more).

use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicBool, Ordering};

use procgen3d_core::graph::{Category, ProcGraph, MAX_NODES};
use procgen3d_core::mcts::{Node, MASK_WORDS};
use procgen3d_core::raster::Silhouette;
use procgen3d_core::retrieval::MAX_WORDS;
use procgen3d_core::tokens::{ProcCodec, Token, MAX_STREAM_TOKENS};

/// f32 scratch of the decoder.
pub const F32S: usize = 20_480;
/// int8 activation scratch.
pub const I8S: usize = 2_048;
/// Positions: 64 image patches, 128 neighbour edges, BOS, 128 edges.
pub const POSITIONS: usize = 64 + 128 + 1 + 128;
/// int8 KV cache: layers × (K, V) × positions × d.
pub const KV: usize = 4 * 2 * POSITIONS * 128;
/// KV scales: layers × 2 × heads × positions.
pub const KV_SCALES: usize = 4 * 2 * 4 * POSITIONS;
/// Search arena (the default node cap).
pub const NODES: usize = 256;
/// Output buffer of the postcard graph.
pub const GRAPH_BYTES: usize = 48 * 1024;
/// Framebuffer side (pixels).
pub const FRAME: usize = 128;

/// The buffers, borrowed for the rest of the program.
pub struct Memory {
    /// Decoder f32 scratch.
    pub f32s: &'static mut [f32; F32S],
    /// Decoder int8 scratch.
    pub i8s: &'static mut [i8; I8S],
    /// KV cache.
    pub kv: &'static mut [i8; KV],
    /// KV scales.
    pub kv_scales: &'static mut [f32; KV_SCALES],
    /// Search arena.
    pub nodes: &'static mut [Node; NODES],
    /// Target, committed and scratch masks.
    pub masks: &'static mut [[u64; MASK_WORDS]; 3],
    /// Silhouette drawer.
    pub silhouette: &'static mut Silhouette<MAX_NODES>,
    /// The graph being reconstructed.
    pub graph: &'static mut ProcGraph,
    /// Postcard bytes of the graph.
    pub graph_bytes: &'static mut [u8; GRAPH_BYTES],
    /// Rgb565 framebuffer, row-major.
    pub frame: &'static mut [u16; FRAME * FRAME],
    /// Tokeniser state.
    pub codec: &'static mut ProcCodec,
    /// A token stream (the examples', then the retrieved neighbour's).
    pub stream: &'static mut [Token; MAX_STREAM_TOKENS],
    /// The reduced mask retrieval compares against the bank.
    pub query: &'static mut [u64; MAX_WORDS],
}

static mut F32_BUF: [f32; F32S] = [0.0; F32S];
static mut I8_BUF: [i8; I8S] = [0; I8S];
static mut KV_BUF: [i8; KV] = [0; KV];
static mut KV_SCALE_BUF: [f32; KV_SCALES] = [0.0; KV_SCALES];
static mut NODE_BUF: [Node; NODES] = [Node::EMPTY; NODES];
static mut MASK_BUF: [[u64; MASK_WORDS]; 3] = [[0; MASK_WORDS]; 3];
// The drawer's camera is computed at run time (libm), so it starts uninit.
static mut SILHOUETTE: MaybeUninit<Silhouette<MAX_NODES>> = MaybeUninit::uninit();
static mut GRAPH: ProcGraph = ProcGraph::new(Category::Cactus);
static mut GRAPH_OUT: [u8; GRAPH_BYTES] = [0; GRAPH_BYTES];
static mut FRAME_BUF: [u16; FRAME * FRAME] = [0; FRAME * FRAME];
static mut CODEC: ProcCodec = ProcCodec::new();
static mut STREAM: [Token; MAX_STREAM_TOKENS] = [0; MAX_STREAM_TOKENS];
static mut QUERY: [u64; MAX_WORDS] = [0; MAX_WORDS];

static TAKEN: AtomicBool = AtomicBool::new(false);

/// The one `&'static mut` to a static.
///
/// # Safety
/// `p` points to a static that nothing else references, now or later.
unsafe fn own<T>(p: *mut T) -> &'static mut T {
    // SAFETY: the caller's contract.
    unsafe { &mut *p }
}

/// The buffers, the first time; `None` afterwards.
pub fn take() -> Option<Memory> {
    if TAKEN.swap(true, Ordering::AcqRel) {
        return None;
    }
    // SAFETY: `TAKEN` lets this block run once in the program's life, so
    // each `&mut` below is the only reference to its static ever made; the
    // statics are not touched anywhere else. The drawer is initialised by
    // `write` before its reference is handed out.
    unsafe {
        Some(Memory {
            f32s: own(&raw mut F32_BUF),
            i8s: own(&raw mut I8_BUF),
            kv: own(&raw mut KV_BUF),
            kv_scales: own(&raw mut KV_SCALE_BUF),
            nodes: own(&raw mut NODE_BUF),
            masks: own(&raw mut MASK_BUF),
            silhouette: own(&raw mut SILHOUETTE).write(Silhouette::new()),
            graph: own(&raw mut GRAPH),
            graph_bytes: own(&raw mut GRAPH_OUT),
            frame: own(&raw mut FRAME_BUF),
            codec: own(&raw mut CODEC),
            stream: own(&raw mut STREAM),
            query: own(&raw mut QUERY),
        })
    }
}
