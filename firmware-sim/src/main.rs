//! procgen3d as firmware.
//!
//! A `#![no_std]`, `#![no_main]` program with **no global allocator** and no
//! libc, built for two targets from the same code:
//!
//! * a **Cortex-M7** (`thumbv7em-none-eabihf`), run by QEMU's `mps2-an500`
//!   machine (`tools/m7/run`): a real part's memory map (`cortex-m7.ld`:
//!   2 MiB of internal flash for code and model, 512 KiB of SRAM for
//!   everything writable, the inputs — retrieval bank, test picture and
//!   example graphs — in a memory-mapped external flash), output over
//!   semihosting;
//! * an x86-64 Linux static executable, where Linux stands in for a board
//!   and the output goes through two system calls.
//!
//! The program's inputs are compiled in (`include_bytes!`), every buffer is
//! a static ([`memory`]), its stack is painted to measure its peak ([`rt`]).
//!
//! What it does:
//!
//! 1. decodes each example graph from its postcard bytes, in place, and
//!    emits its token stream `S(G)` in the text form the host's `procgen3d
//!    tokenize` prints;
//! 2. reconstructs the embedded cactus test image with the embedded int8
//!    cactus model and MCTS (seed 0, the host's defaults) — the search
//!    copying and editing, and a retrieval-augmented model reading, the
//!    sample of the embedded retrieval bank whose mask best matches the
//!    image, as the host does — fits it to the picture's silhouette
//!    ([`procgen3d_core::fit`], as the host's `reconstruct`), draws the input, the silhouette overlay and
//!    the projected graph on an embedded-graphics Rgb565 framebuffer, a band
//!    of rows at a time, and emits the graph (postcard) and the frame.
//!
//! Output: `PG3F`, then records of a 4-byte tag, a little-endian u32 length
//! and the payload: five `TOKS` (one stream each), `GRPH`, `FBUF` (128×128
//! Rgb565, little-endian) and `STAT` (`key=value` lines). The host reads it
//! with `procgen3d firmware-out`; the tests in `procgen3d-tests` check the
//! streams and the graph against the host byte for byte, on both targets.

#![no_std]
#![no_main]

mod frame;
mod memory;
mod out;
mod probe;
mod rt;

use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::Category;
use procgen3d_core::mcts::{Buffers, MctsConfig, States, MASK_SIDE};
use procgen3d_core::model::{Decoder, Lanes, Model, Workspace};
use procgen3d_core::quant::{agrees_with_scalar, Kernel};
use procgen3d_core::raster::Bitmask;
use procgen3d_core::reconstruct::{prior_family, reconstruct, refine, retrieve_fitted, Method};
use procgen3d_core::retrieval::Bank;
use procgen3d_core::rng::Rng;
use procgen3d_core::sample::SamplerConfig;
use procgen3d_core::tokens::{text, Vocab};

use out::{Counter, Out};

/// The embedded graphs, in the order their streams are emitted.
static GRAPHS: [(&str, &[u8]); 5] = [
    ("cactus", &CACTUS_GRAPH),
    ("tree", &TREE_GRAPH),
    ("leafy_tree", &LEAFY_TREE_GRAPH),
    ("pine", &PINE_GRAPH),
    ("bridge", &BRIDGE_GRAPH),
];

/// An embedded input file as a static of its own length: on the Cortex-M7
/// in the external flash (`.xflash`, `cortex-m7.ld`) beside the bank and the
/// picture, which leaves the internal 2 MiB to the model and the code.
macro_rules! external {
    ($name:ident, $section:literal, $path:literal) => {
        #[cfg_attr(target_arch = "arm", link_section = $section)]
        static $name: [u8; include_bytes!($path).len()] = *include_bytes!($path);
    };
}

external!(CACTUS_GRAPH, ".xflash.graphs", "../assets/cactus.postcard");
external!(TREE_GRAPH, ".xflash.graphs", "../assets/tree.postcard");
external!(LEAFY_TREE_GRAPH, ".xflash.graphs", "../assets/leafy_tree.postcard");
external!(PINE_GRAPH, ".xflash.graphs", "../assets/pine.postcard");
external!(BRIDGE_GRAPH, ".xflash.graphs", "../assets/bridge.postcard");

/// The shipped int8 cactus model: flash.
static MODEL: &[u8] = include_bytes!("../../models/cactus/model.pg3d");

/// The retrieval bank shipped beside it (reduced masks and token streams),
/// borrowed in place: on the Cortex-M7 in the external flash (`.xflash`,
/// `cortex-m7.ld`), which the internal 2 MiB cannot hold beside the model.
static BANK: &[u8] = &BANK_BYTES;

external!(BANK_BYTES, ".xflash.bank", "../../models/cactus/cactus.pgbk");

/// The model input of cactus test seed 9600 (128×128 RGB with the
/// background zeroed, and the mask), as `procgen3d generate` renders it: it
/// stands in for a camera frame, and on the Cortex-M7 it sits in the
/// external flash beside the bank.
static INPUT: &[u8; 128 * 128 * 4] = &INPUT_BYTES;

external!(INPUT_BYTES, ".xflash.input", "../assets/cactus_9600.rgba");

/// Seed of the search (the host's default).
const SEED: u64 = 0;

/// Entry point, called by the runtime's reset or start code ([`rt`]).
pub extern "C" fn firmware_main() -> ! {
    let mut out = Out::stdout();
    let Some(mem) = memory::take() else {
        fail(&mut out, "memory", "the static buffers were taken twice")
    };
    let memory::Memory {
        codec,
        mut overlay,
        f32s,
        i8s,
        kv_scales,
        model: model_slot,
        arena,
        masks,
        silhouette,
        graph,
        band,
        neighbour: neighbour_buf,
        query,
    } = mem;
    if out.push(b"PG3F").is_err() {
        rt::exit(1);
    }
    rt::start_ticks();

    // 1. Token streams of the embedded graphs, each decoded in place.
    {
        let bufs = overlay.tokens();
        let (graph, stream) = (&mut bufs.graph, &mut bufs.stream[..]);
        for (name, bytes) in GRAPHS.iter() {
            if graph.read_postcard(bytes).is_err() {
                fail(&mut out, name, "cannot decode the embedded postcard graph");
            }
            let len = match codec.encode(graph, graph.category().default_order(), stream) {
                Ok(len) => len,
                Err(_) => fail(&mut out, name, "cannot tokenise the embedded graph"),
            };
            let vocab = Vocab::of(graph.schema());
            let tokens = &stream[..len];
            if emit_text(&mut out, b"TOKS", |mut w| text::write_stream(&vocab, tokens, &mut w)).is_err() {
                fail(&mut out, name, "the token text cannot be written");
            }
        }
    }

    let stack_after_tokens = rt::stack_peak();

    // 2. Reconstruction of the embedded image.
    if Model::load_in(model_slot, MODEL, Some(Category::Cactus)).is_err() {
        fail(&mut out, "model", "the embedded model does not load");
    }
    let Some(model) = model_slot.as_ref() else {
        fail(&mut out, "model", "the embedded model does not load")
    };
    if model.config().max_edges as usize > memory::EDGES {
        fail(
            &mut out,
            "model",
            "the model draws more edges than the firmware's graph holds",
        );
    }
    let ws = Workspace {
        f32s: &mut f32s[..],
        i8s: &mut i8s[..],
        kv: &mut overlay.kv()[..],
        kv_scales: &mut kv_scales[..],
    };
    let mut decoder = match Decoder::new(model, ws, Kernel::detect()) {
        Ok(d) => d,
        Err(_) => fail(&mut out, "model", "the static workspace is too small for the model"),
    };
    let [target, base, scratch] = masks;
    let mut buffers = Buffers {
        nodes: &mut arena[..],
        target: &mut target[..],
        base: &mut base[..],
        scratch: &mut scratch[..],
        silhouette,
        // No kept decoder states on the device: RAM goes to the model's
        // workspace; the graph is the same either way (mcts module docs).
        states: States::none(),
        lanes: Lanes::none(),
        // No key table either: a cactus has tens of vertices, which the
        // copy scans cheaply (the same graph).
        keys: &mut [],
    };
    let bank = match Bank::parse(BANK, Some(Category::Cactus)) {
        Ok(b) => b,
        Err(_) => fail(&mut out, "bank", "the embedded retrieval bank does not load"),
    };
    let cfg = MctsConfig::for_category(Category::Cactus);
    let fit = FitConfig::for_category(Category::Cactus);
    let ticks_at = || rt::ticks().unwrap_or(0);
    // The neighbour: the nearest mask of the family the prior reads in the
    // picture (the graph buffer is the scratch of both until the search).
    let tf = ticks_at();
    let (neighbour_index, neighbour_len) = if model.config().retrieves() || cfg.copy {
        let family = if fit.family {
            match prior_family(&mut decoder, &INPUT[..], graph, &mut buffers) {
                Ok(f) => Some(f),
                Err(_) => fail(&mut out, "reconstruct", "the prior's family could not be decoded"),
            }
        } else {
            None
        };
        let chosen = retrieve_fitted(
            &bank,
            &INPUT[..],
            &mut query[..],
            graph,
            &fit,
            family,
            &mut buffers,
            &mut neighbour_buf[..],
        );
        match chosen {
            Ok(Some((m, n))) => (m.index, n),
            _ => fail(&mut out, "bank", "retrieval found no neighbour that fits"),
        }
    } else {
        (usize::MAX, 0)
    };
    let neighbour = &neighbour_buf[..neighbour_len];
    // The costs of encoding the picture and the neighbour alone, and of a
    // reconstruction without search (a greedy decode: its graph is not
    // emitted; the search below encodes afresh, so its graph does not
    // depend on either).
    let te = ticks_at();
    if decoder.encode(&INPUT[..], neighbour).is_err() {
        fail(&mut out, "model", "the picture does not encode");
    }
    let t0 = ticks_at();
    let greedy = Method::Prior(SamplerConfig::GREEDY);
    let greedy_edges = match reconstruct(&mut decoder, &INPUT[..], neighbour, graph, &greedy, SEED, &mut buffers) {
        Ok(o) => o.edges,
        Err(_) => fail(&mut out, "reconstruct", "the greedy reconstruction failed"),
    };
    let t1 = ticks_at();
    let method = Method::Mcts(cfg);
    let mut outcome = match reconstruct(&mut decoder, &INPUT[..], neighbour, graph, &method, SEED, &mut buffers) {
        Ok(o) => o,
        Err(_) => fail(&mut out, "reconstruct", "the reconstruction failed"),
    };
    let t2 = ticks_at();
    // The silhouette fit, as the host's `reconstruct` does after the search.
    if refine(&INPUT[..], graph, &method, &fit, &mut buffers, &mut outcome).is_err() {
        fail(&mut out, "reconstruct", "the silhouette fit failed");
    }
    let t3 = ticks_at();
    if emit_postcard(&mut out, b"GRPH", &*graph).is_err() {
        fail(&mut out, "graph", "the graph cannot be written");
    }

    // 3. The display: input, silhouette overlay, projected graph, drawn and
    // sent one band of rows at a time.
    let Ok(mut sil) = Bitmask::new(buffers.scratch, MASK_SIDE) else {
        fail(&mut out, "frame", "no mask for the overlay")
    };
    buffers.silhouette.reset();
    buffers.silhouette.draw_graph(graph, &mut sil);
    let frame_bytes = ((memory::FRAME * memory::FRAME * 2) as u32).to_le_bytes();
    if out.push(b"FBUF").is_err() || out.push(&frame_bytes).is_err() {
        rt::exit(1);
    }
    for top in (0..memory::FRAME).step_by(memory::BAND) {
        let mut fb = frame::Frame::band(band, top);
        frame::draw(&mut fb, &INPUT[..], &sil, graph);
        for p in fb.pixels() {
            if out.push(&p.to_le_bytes()).is_err() {
                rt::exit(1);
            }
        }
    }

    // 4. The kernel against its scalar twin, on this target: every int8
    // tensor of the model with one pseudo-random activation vector.
    let kernel = decoder.kernel();
    let checked = match check_kernel(kernel, model) {
        Some(n) => n,
        None => fail(&mut out, "kernel", "the int8 kernel disagrees with the scalar one"),
    };

    // 5. What the float functions cost here (the Cortex-M7's figures).
    let floats = probe::measure();

    // 6. Figures.
    let search = outcome.search.unwrap_or_default();
    let stat = |w: &mut dyn core::fmt::Write| {
        write!(
            w,
            "ticks_neighbour={}\nticks_encode={}\ngreedy_edges={}\nticks_greedy={}\nticks_mcts={}\nticks_fit={}\nfit_trials={}\nfit_moves={}\nticks_{}_calls_empty={}\nticks_libm_exp={}\nticks_micromath_exp={}\nticks_libm_sqrt={}\nticks_micromath_sqrt={}\nmicromath_exp_error_ppm={}\nmicromath_sqrt_error_ppm={}\nedges={}\ncommits={}\nsimulations={}\npushes={}\niou_ppm={}\nkernel={}\nkernel_matrices_equal_to_scalar={}\nstack_peak_tokens={}\nstack_peak={}\nstack_size={}\nmodel_bytes={}\nbank_bytes={}\nneighbour={}\nneighbour_tokens={}\n",
            te.wrapping_sub(tf),
            t0.wrapping_sub(te),
            greedy_edges,
            t1.wrapping_sub(t0),
            t2.wrapping_sub(t1),
            t3.wrapping_sub(t2),
            outcome.fit.map_or(0, |f| f.trials),
            outcome.fit.map_or(0, |f| f.moves),
            probe::CALLS,
            floats.empty,
            floats.libm_exp,
            floats.micromath_exp,
            floats.libm_sqrt,
            floats.micromath_sqrt,
            floats.exp_error_ppm,
            floats.sqrt_error_ppm,
            outcome.edges,
            search.commits,
            search.simulations,
            search.pushes,
            (outcome.iou * 1e6) as u32,
            kernel.name(),
            checked,
            stack_after_tokens,
            rt::stack_peak(),
            rt::stack_size(),
            MODEL.len(),
            BANK.len(),
            neighbour_index as isize,
            neighbour_len
        )
    };
    if emit_text(&mut out, b"STAT", stat).is_err() || out.flush().is_err() {
        rt::exit(1);
    }
    rt::exit(0)
}

/// Compares `kernel`'s dots with the scalar kernel's over every int8
/// tensor of `model`; the number of tensors, or `None` at the first that
/// differs.
fn check_kernel(kernel: Kernel, model: &Model<'_>) -> Option<usize> {
    let mut x = [0i8; 1024];
    let mut rng = Rng::new(SEED);
    let mut n = 0;
    for w in model.file.tensors.iter().filter_map(|t| t.matrix()) {
        let x = x.get_mut(..w.cols())?;
        for v in x.iter_mut() {
            // The whole range quantised activations take, ±127.
            *v = ((rng.next_u32() % 255) as i32 - 127) as i8;
        }
        if !agrees_with_scalar(kernel, &w, x) {
            return None;
        }
        n += 1;
    }
    Some(n)
}

/// Writes one record of text: its length (counted by a first pass of
/// `write`), then the text (a second pass straight into the output).
fn emit_text<F>(out: &mut Out, tag: &[u8; 4], mut write: F) -> Result<(), core::fmt::Error>
where
    F: FnMut(&mut dyn core::fmt::Write) -> core::fmt::Result,
{
    let mut count = Counter::default();
    write(&mut count)?;
    header(out, tag, count.bytes).map_err(|_| core::fmt::Error)?;
    write(out)
}

/// Writes one record of postcard: length counted first, as [`emit_text`].
fn emit_postcard(out: &mut Out, tag: &[u8; 4], value: &memory::CactusGraph) -> Result<(), postcard::Error> {
    let mut count = Counter::default();
    postcard::serialize_with_flavor(value, &mut count)?;
    header(out, tag, count.bytes).map_err(|_| postcard::Error::SerializeBufferFull)?;
    postcard::serialize_with_flavor(value, out)
}

/// A record's tag and little-endian u32 length.
fn header(out: &mut Out, tag: &[u8; 4], len: usize) -> Result<(), out::WriteError> {
    out.push(tag)?;
    out.push(&(len as u32).to_le_bytes())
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
