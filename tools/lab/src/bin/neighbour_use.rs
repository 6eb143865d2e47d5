//! How much a retrieval-augmented checkpoint's loss depends on the
//! neighbour it reads: teacher-forced loss of training pictures (seeds
//! FIRST..FIRST+N, bare variant) with no neighbour, with the nearest other
//! bank sample (what training and validation read), with the sequence's
//! own graph disturbed (`train --neighbour-own`) and with its own graph
//! exactly. A model that copies its neighbour has a far lower loss on its
//! own graph.
//!
//!   cargo run --release --manifest-path tools/lab/Cargo.toml --bin neighbour_use -- CHECKPOINT BANK FIRST N

use anyhow::{anyhow, Result};
use procgen3d::train::checkpoint;
use procgen3d::train::data::{disturbed, sequence, Neighbours};
use procgen3d::train::model::{loss_and_grads, zero_grads};
use procgen3d_core::retrieval::Bank;
use procgen3d_core::rng::Rng;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [ckpt, bank, first, n] = &args[..] else {
        return Err(anyhow!("usage: neighbour_use CHECKPOINT BANK FIRST N"));
    };
    let (first, n): (u64, u64) = (first.parse()?, n.parse()?);
    let (model, _) = checkpoint::load(std::path::Path::new(ckpt))?;
    let bytes = std::fs::read(bank)?;
    let bank = Bank::parse(&bytes, None).map_err(|e| anyhow!("{e}"))?;
    let names = ["none", "nearest other", "own disturbed", "own exact"];
    let mut sums = [0.0f64; 4];
    for seed in first..first + n {
        let seq = sequence(model.category, seed, 0)?;
        let near = Neighbours::nearest(&bank, &seq.image, Some(seed));
        let own = disturbed(model.category, &seq.edges, 0.0, &mut Rng::new(seed));
        let cases = [Vec::new(), near, own, seq.edges.clone()];
        for (k, nb) in cases.into_iter().enumerate() {
            let s = seq.clone().with_neighbour(nb);
            sums[k] += loss_and_grads(&model, &s, &mut zero_grads(&model)).0 as f64;
        }
    }
    for (name, s) in names.iter().zip(sums) {
        println!("{name}: loss {:.4}", s / n as f64);
    }
    Ok(())
}
