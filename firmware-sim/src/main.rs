//! procgen3d as firmware.
//!
//! A `#![no_std]`, `#![no_main]` x86-64 Linux executable with **no global
//! allocator** and no libc: the proof that the core runs where there is no
//! operating system to lean on. Linux here only stands in for a board: the
//! program's inputs are compiled in (`include_bytes!`), every buffer is a
//! static ([`memory`]), its stack is a static painted to measure its peak
//! ([`rt`]), and its outputs go to standard output through two system calls.
//!
//! What it does:
//!
//! 1. decodes each example graph from its postcard bytes and emits its token
//!    stream `S(G)` in the text form the host's `procgen3d tokenize` prints;
//! 2. reconstructs the embedded cactus test image with the embedded int8
//!    cactus model and MCTS (seed 0, the host's defaults) — the search
//!    copying and editing, and a retrieval-augmented model reading, the
//!    sample of the embedded retrieval bank whose mask best matches the
//!    image, as the host does — draws the input,
//!    the silhouette overlay and the projected graph on an embedded-graphics
//!    Rgb565 framebuffer, and emits the graph (postcard) and the frame.
//!
//! Output: `PG3F`, then records of a 4-byte tag, a little-endian u32 length
//! and the payload: five `TOKS` (one stream each), `GRPH`, `FBUF` (128×128
//! Rgb565, little-endian) and `STAT` (`key=value` lines). The host reads it
//! with `procgen3d firmware-out`; the tests in `procgen3d-tests` check the
//! streams and the graph against the host byte for byte.

#![no_std]
#![no_main]

#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
compile_error!("procgen3d-firmware-sim simulates a board on x86-64 Linux only");

mod frame;
mod memory;
mod out;
mod rt;

use core::fmt::Write as _;

use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::mcts::{Buffers, MctsConfig, States, MASK_SIDE};
use procgen3d_core::model::{Decoder, Lanes, Model, Workspace};
use procgen3d_core::quant::Kernel;
use procgen3d_core::raster::Bitmask;
use procgen3d_core::reconstruct::{reconstruct, retrieve, Method};
use procgen3d_core::retrieval::Bank;
use procgen3d_core::tokens::{text, Vocab};

use out::{Out, SliceWriter};

/// The embedded graphs, in the order their streams are emitted.
static GRAPHS: [(&str, &[u8]); 5] = [
    ("cactus", include_bytes!("../assets/cactus.postcard")),
    ("tree", include_bytes!("../assets/tree.postcard")),
    ("leafy_tree", include_bytes!("../assets/leafy_tree.postcard")),
    ("pine", include_bytes!("../assets/pine.postcard")),
    ("bridge", include_bytes!("../assets/bridge.postcard")),
];

/// The shipped int8 cactus model: flash.
static MODEL: &[u8] = include_bytes!("../../models/cactus/model.pg3d");

/// The retrieval bank shipped beside it (reduced masks and token streams):
/// flash too, borrowed in place.
static BANK: &[u8] = include_bytes!("../../models/cactus/cactus.pgbk");

/// The model input of cactus test seed 9600 (128×128 RGB with the
/// background zeroed, and the mask), as `procgen3d generate` renders it.
static INPUT: &[u8; 128 * 128 * 4] = include_bytes!("../assets/cactus_9600.rgba");

/// Seed of the search (the host's default).
const SEED: u64 = 0;

/// Entry point, called by `_start` in [`rt`].
pub extern "C" fn firmware_main() -> ! {
    let mut out = Out::stdout();
    let Some(mem) = memory::take() else {
        fail(&mut out, "memory", "the static buffers were taken twice")
    };
    if out.push(b"PG3F").is_err() {
        rt::exit(1);
    }

    // 1. Token streams of the embedded graphs.
    let (codec, stream) = (&mut *mem.codec, &mut mem.stream[..]);
    for (name, bytes) in GRAPHS.iter() {
        let graph: ProcGraph = match postcard::from_bytes(bytes) {
            Ok(g) => g,
            Err(_) => fail(&mut out, name, "cannot decode the embedded postcard graph"),
        };
        let len = match codec.encode(&graph, graph.category().default_order(), stream) {
            Ok(len) => len,
            Err(_) => fail(&mut out, name, "cannot tokenise the embedded graph"),
        };
        let mut w = SliceWriter::new(&mut mem.graph_bytes[..]);
        if text::write_stream(&Vocab::of(graph.schema()), &stream[..len], &mut w).is_err() {
            fail(&mut out, name, "the token text does not fit its buffer");
        }
        let n = w.len();
        emit(&mut out, b"TOKS", &mem.graph_bytes[..n]);
    }

    let stack_after_tokens = rt::stack_peak();

    // 2. Reconstruction of the embedded image.
    let model = match Model::load(MODEL, Some(Category::Cactus)) {
        Ok(m) => m,
        Err(_) => fail(&mut out, "model", "the embedded model does not load"),
    };
    let ws = Workspace {
        f32s: &mut mem.f32s[..],
        i8s: &mut mem.i8s[..],
        kv: &mut mem.kv[..],
        kv_scales: &mut mem.kv_scales[..],
    };
    let mut decoder = match Decoder::new(&model, ws, Kernel::detect()) {
        Ok(d) => d,
        Err(_) => fail(&mut out, "model", "the static workspace is too small for the model"),
    };
    let [target, base, scratch] = &mut *mem.masks;
    let mut buffers = Buffers {
        nodes: &mut mem.nodes[..],
        target: &mut target[..],
        base: &mut base[..],
        scratch: &mut scratch[..],
        silhouette: &mut *mem.silhouette,
        // No kept decoder states on the device: RAM goes to the model's
        // workspace; the graph is the same either way (mcts module docs).
        states: States::none(),
        lanes: Lanes::none(),
    };
    let bank = match Bank::parse(BANK, Some(Category::Cactus)) {
        Ok(b) => b,
        Err(_) => fail(&mut out, "bank", "the embedded retrieval bank does not load"),
    };
    let cfg = MctsConfig::for_category(Category::Cactus);
    let (neighbour_index, neighbour_len) = if model.config().retrieves() || cfg.copy {
        match retrieve(&bank, &INPUT[..], &mut mem.query[..], &mut mem.stream[..]) {
            Ok(Some((m, n))) => (m.index, n),
            _ => fail(&mut out, "bank", "retrieval found no neighbour"),
        }
    } else {
        (usize::MAX, 0)
    };
    let graph = &mut *mem.graph;
    let neighbour = &mem.stream[..neighbour_len];
    let outcome = match reconstruct(
        &mut decoder,
        &INPUT[..],
        neighbour,
        graph,
        &Method::Mcts(cfg),
        SEED,
        &mut buffers,
    ) {
        Ok(o) => o,
        Err(_) => fail(&mut out, "reconstruct", "the reconstruction failed"),
    };
    let n = match postcard::to_slice(&*graph, &mut mem.graph_bytes[..]) {
        Ok(b) => b.len(),
        Err(_) => fail(&mut out, "graph", "the graph does not fit its output buffer"),
    };
    emit(&mut out, b"GRPH", &mem.graph_bytes[..n]);

    // 3. The display: input, silhouette overlay, projected graph.
    let Ok(mut sil) = Bitmask::new(buffers.scratch, MASK_SIDE) else {
        fail(&mut out, "frame", "no mask for the overlay")
    };
    buffers.silhouette.reset();
    buffers.silhouette.draw_graph(graph, &mut sil);
    let mut fb = frame::Frame::new(mem.frame);
    frame::draw(&mut fb, &INPUT[..], &sil, graph);
    emit_frame(&mut out, fb.pixels());

    // 4. Figures.
    let search = outcome.search.unwrap_or_default();
    let mut w = SliceWriter::new(&mut mem.graph_bytes[..]);
    let _ = write!(
        w,
        "edges={}\ncommits={}\nsimulations={}\npushes={}\niou_ppm={}\nkernel={}\nstack_peak_tokens={}\nstack_peak={}\nstack_size={}\nmodel_bytes={}\nbank_bytes={}\nneighbour={}\nneighbour_tokens={}\n",
        outcome.edges,
        search.commits,
        search.simulations,
        search.pushes,
        (outcome.iou * 1e6) as u32,
        decoder.kernel().name(),
        stack_after_tokens,
        rt::stack_peak(),
        rt::STACK_SIZE,
        MODEL.len(),
        BANK.len(),
        neighbour_index as isize,
        neighbour_len
    );
    let n = w.len();
    emit(&mut out, b"STAT", &mem.graph_bytes[..n]);
    if out.flush().is_err() {
        rt::exit(1);
    }
    rt::exit(0)
}

/// Writes one record (exits on a write error: nothing else can be done).
fn emit(out: &mut Out, tag: &[u8; 4], payload: &[u8]) {
    let len = (payload.len() as u32).to_le_bytes();
    if out.push(tag).is_err() || out.push(&len).is_err() || out.push(payload).is_err() {
        rt::exit(1);
    }
}

/// The framebuffer record, pixels little-endian.
fn emit_frame(out: &mut Out, pixels: &[u16]) {
    let len = ((pixels.len() * 2) as u32).to_le_bytes();
    if out.push(b"FBUF").is_err() || out.push(&len).is_err() {
        rt::exit(1);
    }
    for p in pixels {
        if out.push(&p.to_le_bytes()).is_err() {
            rt::exit(1);
        }
    }
}

fn fail(out: &mut Out, name: &str, what: &str) -> ! {
    let _ = out.flush();
    rt::write_all(2, b"procgen3d-firmware-sim: ");
    rt::write_all(2, name.as_bytes());
    rt::write_all(2, b": ");
    rt::write_all(2, what.as_bytes());
    rt::write_all(2, b"\n");
    rt::exit(1)
}
