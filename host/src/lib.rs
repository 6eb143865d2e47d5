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
//! * [`generators`] — procedural cacti, trees and pines, normalised to the camera.
//! * [`mesh`] — graphs decoded into closed meshes; GLB, OBJ, PLY export.
//! * [`render`] — the software renderer and object masks.
//! * [`dataset`] — samples by seed and split, written to disk.
//! * [`reconstruct`] — pictures framed for the model, the core run, outputs.
//! * [`eval`] — reconstructions scored against ground truth, with baselines.
//! * [`firmware`] — reading the firmware simulator's output.
//! * [`imageio`], [`noise`] — PNG output and deterministic noise.
//! * [`cli`] — the `procgen3d` command line.

pub mod bank;
pub mod bench;
pub mod card;
pub mod cem;
pub mod cli;
pub mod commands;
pub mod dataset;
pub mod eval;
pub mod firmware;
pub mod fsio;
pub mod generators;
pub mod graph_io;
pub mod imageio;
pub mod mesh;
pub mod nn;
pub mod noise;
pub mod plot;
pub mod progress;
pub mod reconstruct;
pub mod render;
pub mod silhouette;
pub mod token_io;
pub mod train;

pub use procgen3d_core as core;
