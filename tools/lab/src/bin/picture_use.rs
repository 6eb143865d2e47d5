//! How much a checkpoint's loss depends on the picture it reads:
//! teacher-forced loss of validation pictures (seeds FIRST..FIRST+N, bare
//! variant) with the picture, with an empty picture (all zeros: no mask,
//! no colour) and with another validation picture (the next seed's), the
//! neighbour in every case the nearest bank sample to the true picture
//! (none for a plain model, whose BANK is then ignored). A prior that
//! reads the picture well loses much without it; one that mostly follows
//! its neighbour, little.
//!
//!   cargo run --release --manifest-path tools/lab/Cargo.toml --bin picture_use -- CHECKPOINT BANK FIRST N
use anyhow::{anyhow, Result};
use procgen3d::train::checkpoint;
use procgen3d::train::data::{sequence, Neighbours};
use procgen3d::train::model::{loss_and_grads, zero_grads};
use procgen3d_core::retrieval::Bank;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [ckpt, bank, first, n] = &args[..] else {
        return Err(anyhow!("usage: picture_use CHECKPOINT BANK FIRST N"));
    };
    let (first, n): (u64, u64) = (first.parse()?, n.parse()?);
    let (model, _) = checkpoint::load(std::path::Path::new(ckpt))?;
    let bytes = std::fs::read(bank)?;
    let bank = Bank::parse(&bytes, None).map_err(|e| anyhow!("{e}"))?;
    let names = ["picture", "empty picture", "another picture"];
    let mut sums = [0.0f64; 3];
    for seed in first..first + n {
        let seq = sequence(model.category, seed, 0)?;
        let other = sequence(model.category, seed + 1, 0)?;
        let near = if model.config.retrieves() {
            Neighbours::nearest(&bank, &seq.image, None)
        } else {
            Vec::new()
        };
        let seq = seq.with_neighbour(near);
        let images = [seq.image.clone(), vec![0u8; seq.image.len()], other.image];
        for (k, image) in images.into_iter().enumerate() {
            let mut s = seq.clone();
            s.image = image;
            sums[k] += loss_and_grads(&model, &s, &mut zero_grads(&model)).0 as f64;
        }
    }
    for (name, s) in names.iter().zip(sums) {
        println!("{name}: loss {:.4}", s / n as f64);
    }
    Ok(())
}
