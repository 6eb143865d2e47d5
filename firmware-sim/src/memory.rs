//! Every buffer the firmware needs, as statics: what a board's SRAM holds
//! (the Cortex-M7 build's memory map, `cortex-m7.ld`, gives everything
//! writable 512 KiB, the stack included, and the linker refuses a build
//! that does not fit). They are handed out once, as `&'static mut`, by
//! [`take`]; a second call gets `None`, which is what makes handing them out
//! sound.
//!
//! Sizes fit the shipped cactus model (d 128, 4 layers, up to 128 edges and
//! a neighbour of up to 128 edges: the decoder checks them and refuses a
//! model that needs more). Two things keep them inside 512 KiB:
//!
//! * the reconstruction's graph and drawer hold a cactus — at most
//!   [`EDGES`] edges (the model's limit) and [`NODES`] vertices (two per
//!   edge at most) — not the 640 vertices and 1,024 edges of every
//!   category's [`ProcGraph`];
//! * the tokeniser's graph and stream (a [`ProcGraph`] and a full token
//!   stream: 45 KB), needed only while the example graphs are tokenised,
//!   share their memory with the KV cache, needed only afterwards
//!   ([`Overlay`]). (The tokeniser's scratch is a static of its own: its
//!   `const` initial value is all zeros, so it costs no flash and no stack,
//!   where writing it into shared memory at run time would build its 27 KB
//!   on the stack first.)

use core::mem::{ManuallyDrop, MaybeUninit};
use core::sync::atomic::{AtomicBool, Ordering};

use procgen3d_core::graph::{Category, Graph, ProcGraph};
use procgen3d_core::mcts::{Node, MASK_WORDS};
use procgen3d_core::model::Model;
use procgen3d_core::raster::Silhouette;
use procgen3d_core::retrieval::MAX_WORDS;
use procgen3d_core::tokens::{ProcCodec, Token, MAX_STREAM_TOKENS, MAX_TOKENS_PER_EDGE};

/// f32 scratch of the decoder (the model needs 11,457).
pub const F32S: usize = 11_520;
/// int8 activation scratch.
pub const I8S: usize = 2_048;
/// Positions: 64 image patches, 128 neighbour edges, BOS, 128 edges.
pub const POSITIONS: usize = 64 + 128 + 1 + 128;
/// int8 KV cache: layers × (K, V) × positions × d.
pub const KV: usize = 4 * 2 * POSITIONS * 128;
/// KV scales: layers × 2 × heads × positions.
pub const KV_SCALES: usize = 4 * 2 * 4 * POSITIONS;
/// Search arena (the default node cap).
pub const ARENA: usize = 256;
/// Edges of the reconstructed graph: the cactus model's limit.
pub const EDGES: usize = 128;
/// Vertices of the reconstructed graph: an edge adds at most two.
pub const NODES: usize = 2 * EDGES;
/// Tokens of the retrieved neighbour's stream: [`EDGES`] edges of at most
/// [`MAX_TOKENS_PER_EDGE`] tokens and a separator each.
pub const NEIGHBOUR_TOKENS: usize = EDGES * (MAX_TOKENS_PER_EDGE + 1);
/// Framebuffer side (pixels).
pub const FRAME: usize = 128;
/// Rows of the framebuffer band drawn and sent at a time.
pub const BAND: usize = 16;

/// The graph a reconstruction builds.
pub type CactusGraph = Graph<NODES, EDGES>;

/// The tokeniser's graph and stream.
pub struct TokenBufs {
    /// The example graph being tokenised.
    pub graph: ProcGraph,
    /// Its token stream.
    pub stream: [Token; MAX_STREAM_TOKENS],
}

/// The memory the tokeniser and the KV cache take turns at.
#[repr(C)]
union Shared {
    tokens: ManuallyDrop<MaybeUninit<TokenBufs>>,
    kv: [i8; KV],
}

const _: () = assert!(
    core::mem::size_of::<TokenBufs>() <= KV,
    "the tokeniser must fit in the KV cache's memory"
);

/// The shared memory, and through `&mut self` one of its two uses at a
/// time: the borrow checker keeps the tokeniser's graph and stream and the KV cache
/// from being alive together.
pub struct Overlay {
    shared: &'static mut Shared,
}

impl Overlay {
    /// The tokeniser's graph and stream, freshly initialised.
    pub fn tokens(&mut self) -> &mut TokenBufs {
        // SAFETY: `tokens` is a `MaybeUninit` (behind a `ManuallyDrop`, both
        // transparent), valid for any bytes; both
        // fields are written before the reference is handed out, so what
        // the KV cache left there is never read as a graph.
        unsafe {
            let bufs = (&raw mut self.shared.tokens).cast::<TokenBufs>();
            (&raw mut (*bufs).graph).write(ProcGraph::new(Category::Cactus));
            (&raw mut (*bufs).stream)
                .cast::<Token>()
                .write_bytes(0, MAX_STREAM_TOKENS);
            &mut *bufs
        }
    }

    /// The KV cache (whatever the tokeniser left in it: the decoder writes
    /// every position before it reads it).
    pub fn kv(&mut self) -> &mut [i8; KV] {
        // SAFETY: every byte pattern is a valid `[i8; KV]`.
        unsafe { &mut self.shared.kv }
    }
}

/// The buffers, borrowed for the rest of the program.
pub struct Memory {
    /// Tokeniser scratch.
    pub codec: &'static mut ProcCodec,
    /// The tokeniser's graph and stream, then the KV cache.
    pub overlay: Overlay,
    /// Decoder f32 scratch.
    pub f32s: &'static mut [f32; F32S],
    /// Decoder int8 scratch.
    pub i8s: &'static mut [i8; I8S],
    /// KV scales.
    pub kv_scales: &'static mut [f32; KV_SCALES],
    /// The loaded model (its tensor table; the weights stay in flash).
    pub model: &'static mut Option<Model<'static>>,
    /// Search arena.
    pub arena: &'static mut [Node; ARENA],
    /// Target, committed and scratch masks.
    pub masks: &'static mut [[u64; MASK_WORDS]; 3],
    /// Silhouette drawer.
    pub silhouette: &'static mut Silhouette<NODES>,
    /// The graph being reconstructed.
    pub graph: &'static mut CactusGraph,
    /// Rgb565 framebuffer band, row-major.
    pub band: &'static mut [u16; FRAME * BAND],
    /// The retrieved neighbour's token stream.
    pub neighbour: &'static mut [Token; NEIGHBOUR_TOKENS],
    /// The reduced mask retrieval compares against the bank.
    pub query: &'static mut [u64; MAX_WORDS],
}

static mut CODEC: ProcCodec = ProcCodec::new();
static mut SHARED: Shared = Shared { kv: [0; KV] };
static mut F32_BUF: [f32; F32S] = [0.0; F32S];
static mut I8_BUF: [i8; I8S] = [0; I8S];
static mut KV_SCALE_BUF: [f32; KV_SCALES] = [0.0; KV_SCALES];
// Written at run time, so that neither takes flash for an initial image
// (`None` and `Node::EMPTY` are not all zeros, which would put them in
// `.data`: 19 KB of the 2 MiB).
static mut MODEL: MaybeUninit<Option<Model<'static>>> = MaybeUninit::uninit();
static mut ARENA_BUF: MaybeUninit<[Node; ARENA]> = MaybeUninit::uninit();
static mut MASK_BUF: [[u64; MASK_WORDS]; 3] = [[0; MASK_WORDS]; 3];
// The drawer's camera is computed at run time (libm), so it starts uninit.
static mut SILHOUETTE: MaybeUninit<Silhouette<NODES>> = MaybeUninit::uninit();
static mut GRAPH: CactusGraph = Graph::new(Category::Cactus);
static mut BAND_BUF: [u16; FRAME * BAND] = [0; FRAME * BAND];
static mut NEIGHBOUR: [Token; NEIGHBOUR_TOKENS] = [0; NEIGHBOUR_TOKENS];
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
    // statics are not touched anywhere else. The model slot, the arena and
    // the drawer are initialised before their references are handed out.
    unsafe {
        Some(Memory {
            codec: own(&raw mut CODEC),
            overlay: Overlay {
                shared: own(&raw mut SHARED),
            },
            f32s: own(&raw mut F32_BUF),
            i8s: own(&raw mut I8_BUF),
            kv_scales: own(&raw mut KV_SCALE_BUF),
            model: own(&raw mut MODEL).write(None),
            arena: {
                let arena = (&raw mut ARENA_BUF).cast::<Node>();
                for i in 0..ARENA {
                    arena.add(i).write(Node::EMPTY);
                }
                own(&raw mut ARENA_BUF).assume_init_mut()
            },
            masks: own(&raw mut MASK_BUF),
            silhouette: own(&raw mut SILHOUETTE).write(Silhouette::new()),
            graph: own(&raw mut GRAPH),
            band: own(&raw mut BAND_BUF),
            neighbour: own(&raw mut NEIGHBOUR),
            query: own(&raw mut QUERY),
        })
    }
}
