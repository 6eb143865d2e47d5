//! Where the int8 decoder's error comes from, on a trained model and its
//! validation sequences: next-slot argmax agreement with the float
//! reference (`checkpoint::reference`) for the whole int8 model, and for the float head applied to
//! the int8 backbone's hidden state (the backbone's share of the flips).
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin quant_error -- models/bridge [seeds]`

use std::path::Path;

use procgen3d::nn::reference::FloatDecoder;
use procgen3d::nn::OwnedWorkspace;
use procgen3d::train::checkpoint;
use procgen3d::train::data::sequence;
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = Path::new(args.first().map_or("models/cactus", String::as_str));
    let n: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let (weights, opt) = checkpoint::load(&dir.join("checkpoint.safetensors"))?;
    // The float network the checkpoint stands for (its rounding, if it was
    // trained quantisation-aware).
    let fm = checkpoint::reference(&weights, &opt);
    let bytes = std::fs::read(dir.join("model.pg3d"))?;
    let model = Model::load(&bytes, Some(fm.category)).map_err(|e| anyhow::anyhow!("{e}"))?;
    let category = fm.category;
    let p = category.schema().tokens_per_edge();
    let argmax = |v: &[f32]| v.iter().enumerate().fold(0, |b, (i, x)| if *x > v[b] { i } else { b });
    let rel = |a: &[f32], b: &[f32]| {
        let e: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt();
        e / b.iter().map(|y| y * y).sum::<f32>().sqrt().max(1e-12)
    };
    let (mut slots, mut whole, mut backbone) = (0usize, 0usize, 0usize);
    let (mut hidden_err, mut positions) = (0.0f64, 0usize);
    for seed in 9500..9500 + n {
        let seq = sequence(category, seed, 0)?;
        let mut f = FloatDecoder::new(&fm);
        f.encode_image(&seq.image);
        let mut ws = OwnedWorkspace::new(model.config(), category);
        let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(|e| anyhow::anyhow!("{e}"))?;
        dec.encode_image(&seq.image).map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut logits = [0.0f32; 160];
        for e in seq.edges.iter().take(model.config().max_edges as usize) {
            hidden_err += rel(dec.hidden(), f.hidden()) as f64;
            positions += 1;
            let h8 = dec.hidden().to_vec();
            for j in 0..p {
                let reference = argmax(&f.slot_logits(j, &e[..j]));
                let k = dec
                    .slot_logits(j, &e[..j], &mut logits)
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                whole += (argmax(&logits[..k]) == reference) as usize;
                backbone += (argmax(&f.slot_logits_from(&h8, j, &e[..j])) == reference) as usize;
                slots += 1;
            }
            f.push_edge(e);
            dec.push_edge(e).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
    }
    println!("{} model, {n} validation seeds, {slots} slots", category.name());
    println!(
        "int8 model vs float: argmax agreement {:.4}",
        whole as f64 / slots as f64
    );
    println!(
        "float head on the int8 hidden vs float: {:.4}",
        backbone as f64 / slots as f64
    );
    println!(
        "final hidden relative error {:.4} (mean over {positions} positions)",
        hidden_err / positions as f64
    );
    Ok(())
}
