//! procgen3d as firmware.
//!
//! A `#![no_std]`, `#![no_main]` x86-64 Linux executable with **no global
//! allocator** and no libc: the proof that the core runs where there is no
//! operating system to lean on. Linux here only stands in for a board: the
//! program's inputs are compiled in (`include_bytes!`), its outputs go to
//! standard output, and it uses two system calls (see [`rt`]).
//!
//! What it does today: decodes each example graph from its postcard bytes and
//! prints its token stream `S(G)`, one line per graph, in the text form the
//! host's `procgen3d tokenize` prints. The test `firmware` in `procgen3d-tests`
//! checks the two agree byte for byte.

#![no_std]
#![no_main]

#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
compile_error!("procgen3d-firmware-sim simulates a board on x86-64 Linux only");

mod out;
mod rt;

use procgen3d_core::graph::ProcGraph;
use procgen3d_core::tokens::{text, ProcCodec, Token, Vocab, MAX_STREAM_TOKENS};

use out::Out;

/// The embedded graphs, in the order their streams are printed.
static GRAPHS: [(&str, &[u8]); 5] = [
    ("cactus", include_bytes!("../assets/cactus.postcard")),
    ("tree", include_bytes!("../assets/tree.postcard")),
    ("leafy_tree", include_bytes!("../assets/leafy_tree.postcard")),
    ("pine", include_bytes!("../assets/pine.postcard")),
    ("bridge", include_bytes!("../assets/bridge.postcard")),
];

/// Entry point, called by `_start` in [`rt`].
pub extern "C" fn firmware_main() -> ! {
    let mut out = Out::stdout();
    let mut codec = ProcCodec::new();
    let mut stream = [0 as Token; MAX_STREAM_TOKENS];
    for (name, bytes) in GRAPHS.iter() {
        let graph: ProcGraph = match postcard::from_bytes(bytes) {
            Ok(g) => g,
            Err(_) => fail(&mut out, name, "cannot decode the embedded postcard graph"),
        };
        let len = match codec.encode(&graph, graph.category().default_order(), &mut stream) {
            Ok(len) => len,
            Err(_) => fail(&mut out, name, "cannot tokenise the embedded graph"),
        };
        let vocab = Vocab::of(graph.schema());
        if text::write_stream(&vocab, &stream[..len], &mut out).is_err() || out.push(b"\n").is_err() {
            fail(&mut out, name, "cannot write to standard output");
        }
    }
    if out.flush().is_err() {
        rt::exit(1);
    }
    rt::exit(0)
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
