//! The image-conditioned edge-level transformer in int8 (DESIGN §5).
//!
//! * [`config`] — sizes and the tensor layout shared by every producer and
//!   consumer of a model.
//! * [`mod@file`] — the postcard model file, zero-copy, CRC-checked.
//! * [`decoder`] — the int8 forward pass with its KV cache.
//! * [`canvas`] — the canvas feedback a model may read at each decision.

pub mod canvas;
pub mod config;
pub mod decoder;
pub mod file;
mod region;
pub mod weights;

pub use config::Config;
pub use decoder::{Decoder, LaneSizes, Lanes, Model, StateSizes, Workspace, WorkspaceSizes, MAX_LANES};
pub use file::{ModelError, ModelFile};
