//! # procgen3d (host)
//!
//! The std side of procgen3d: file formats, the CLI and, as the project grows,
//! generators, mesh decoding, rendering and training. Everything that runs on
//! a device lives in [`procgen3d_core`]; this crate feeds it and reads its
//! results, and never the other way round.
//!
//! * [`graph_io`] — graph JSON (DESIGN §11) and postcard blobs.
//! * [`token_io`] — the text form of token streams, with file-level errors.
//! * [`fsio`] — atomic file output (no partial files on failure).
//! * [`cli`] — the `procgen3d` command line.

pub mod cli;
pub mod fsio;
pub mod graph_io;
pub mod token_io;

pub use procgen3d_core as core;
