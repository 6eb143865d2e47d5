//! # procgen3d-core
//!
//! The inference core of procgen3d: everything between an input image and a
//! procedural graph, written for machines without an operating system.
//!
//! * `#![no_std]` and no `alloc`: every buffer is owned by the caller and every
//!   capacity is a visible constant or const generic.
//! * No panics on any input: failures are values of [`Error`].
//! * Deterministic: the same input gives bit-identical output on every target.
//!
//! Modules, in the order data flows through them:
//!
//! * [`graph`] — procedural graphs: category schemas, 128-bin quantisation and a
//!   fixed-capacity graph container.
//! * [`camera`] — the canonical camera every image is taken with.
//! * [`rng`] — a portable seeded PRNG.
//! * [`model`] — the int8 transformer prior: model file, decoder, KV cache.
//! * [`crc`] — CRC-32 of model files.
//! * [`quant`] — int8 matrix–vector kernels (scalar, AVX2, VNNI).
//! * [`sample`] — greedy / top-k / top-p choice and edge sampling under the grammar.
//! * [`raster`] — silhouettes into bitmasks and the overlap reward.
//! * [`mcts`] — Monte Carlo Tree Search over the prior, rewarded by overlap.
//! * [`family`] — the coarse kind of a graph's shape (a cactus's columnar,
//!   globular or prickly pear), which the neighbour's choice follows.
//! * [`fit`] — a reconstruction's vertices nudged in the picture's plane to
//!   match its silhouette.
//! * [`reconstruct`] — image in, graph out, with or without search.
//! * [`retrieval`] — the training sample with the nearest mask, from a bank
//!   borrowed zero-copy from its file.
//! * [`tokens`] — the paper's edge tokens: vocabulary, DFS/BFS traversal,
//!   the flat stream `S(G) = e1 <&> e2 … EOS`, detokenisation and the per-slot
//!   grammar that keeps every sampled sequence decodable.

#![no_std]
// `unsafe` is allowed only inside the SIMD kernels and CPU detection of
// `quant` (each block documents why it is sound); everywhere else it is an error.
#![deny(unsafe_code)]
#![warn(missing_docs)]

// Unit tests may print and read the environment; the library never does.
#[cfg(test)]
extern crate std;

pub mod camera;
pub mod crc;
pub mod error;
pub mod family;
pub mod fit;
pub mod graph;
pub mod mcts;
pub mod model;
pub mod quant;
pub mod raster;
pub mod reconstruct;
pub mod retrieval;
pub mod rng;
pub mod sample;
pub mod tokens;

pub use error::{Capacity, Error, Result};
