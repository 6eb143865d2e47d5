//! What several test files share: the small random-model shape, a
//! provenance for test exports, a random model's int8 file, a sample's
//! model input, and a small retrieval bank.
//!
//! Each integration test is its own crate and uses only part of this
//! module, hence the `dead_code` allowance.
#![allow(dead_code)]

use procgen3d::dataset;
use procgen3d::nn::export::export;
use procgen3d::nn::FloatModel;
use procgen3d_core::graph::Category;
use procgen3d_core::model::config::Config;
use procgen3d_core::model::file::Provenance;

/// A small model shape (d 64, 2 layers): fast to build and run, every
/// layer kind present; `max_edges` sizes the position table per test.
pub fn small(max_edges: u16) -> Config {
    Config {
        d: 64,
        layers: 2,
        heads: 4,
        ffn: 128,
        slot_dim: 16,
        head_hidden: 64,
        max_edges,
        patch: 16,
        neighbours: 0,
        canvas: false,
        aligned: false,
    }
}

/// Provenance written into test exports.
pub const PROVENANCE: Provenance<'static> = Provenance {
    seed_lo: 0,
    seed_hi: 0,
    steps: 0,
    commit: "test",
};

/// The int8 model file of a random float model of `category` and shape
/// `config` (weights seeded by `seed`): what most model tests load.
pub fn random_model_bytes(category: Category, config: Config, seed: u64) -> Vec<u8> {
    export(&FloatModel::random(category, config, seed), PROVENANCE).unwrap()
}

/// A bank of the first 24 training samples of `category`, masks 32².
pub fn bank_bytes(category: Category) -> Vec<u8> {
    procgen3d::bank::build(category, 24, 32).unwrap()
}

/// The model input of a dataset sample: its picture and mask, 128×128×4.
pub fn image(category: Category, seed: u64) -> Vec<u8> {
    dataset::sample(category, seed, 128)
        .unwrap()
        .image
        .model_input()
        .into_iter()
        .flatten()
        .collect()
}
