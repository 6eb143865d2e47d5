//! The trainer (work in progress): hand-written forward and backward for
//! exactly the model's layers ([`ops`]), each checked against finite
//! differences. The optimiser, data pipeline, checkpoints and the `train`
//! command build on these.

pub mod model;
pub mod ops;
