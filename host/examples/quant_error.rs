//! Relative error of the int8 decoder's hidden state against the float
//! reference after the image prefix and a few edges (a diagnostic).
//!
//! `cargo run --release -p procgen3d --example quant_error`

use procgen3d::dataset;
use procgen3d::nn::export::export;
use procgen3d::nn::reference::FloatDecoder;
use procgen3d::nn::{FloatModel, OwnedWorkspace};
use procgen3d_core::graph::Category;
use procgen3d_core::model::config::Config;
use procgen3d_core::model::file::Provenance;
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;

fn main() -> anyhow::Result<()> {
    let config = Config {
        d: 64,
        layers: 2,
        heads: 4,
        ffn: 128,
        slot_dim: 16,
        head_hidden: 64,
        max_edges: 96,
        patch: 16,
    };
    let fm = FloatModel::random(Category::Cactus, config, 10);
    let bytes = export(
        &fm,
        Provenance {
            seed_lo: 0,
            seed_hi: 0,
            steps: 0,
            commit: "x",
        },
    )?;
    let model = Model::load(&bytes, None).map_err(|e| anyhow::anyhow!("{e}"))?;
    let img: Vec<u8> = dataset::sample(Category::Cactus, 0, 128)?
        .image
        .model_input()
        .into_iter()
        .flatten()
        .collect();
    let mut ws = OwnedWorkspace::new(&config, Category::Cactus);
    let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(|e| anyhow::anyhow!("{e}"))?;
    dec.encode_image(&img).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut f = FloatDecoder::new(&fm);
    f.encode_image(&img);
    let rel = |a: &[f32], b: &[f32]| {
        let n: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt();
        n / b.iter().map(|y| y * y).sum::<f32>().sqrt()
    };
    println!("BOS hidden relative error {:.4}", rel(dec.hidden(), f.hidden()));
    let mut logits = [0.0f32; 160];
    let n = dec
        .slot_logits(0, &[], &mut logits)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let fl = f.slot_logits(0, &[]);
    println!("slot-0 logits relative error {:.4}", rel(&logits[..n], &fl));
    Ok(())
}
