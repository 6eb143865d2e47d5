//! The trainer: hand-written forward and backward for exactly the model's
//! layers ([`ops`], [`model`]), each checked against finite differences;
//! AdamW with warmup and cosine decay ([`optim`]); data on the fly from the
//! generators ([`data`]); the stop trained on the model's own greedy
//! decodes ([`rollout`]); safetensors checkpoints with exact resume
//! ([`checkpoint`]); the training loop ([`run`]); the loss curve ([`crate::plot`]);
//! reused temporaries ([`scratch`]).

pub mod checkpoint;
pub mod command;
pub mod data;
pub mod model;
pub mod ops;
pub mod optim;
pub mod rollout;
pub mod run;
pub mod scratch;
