//! Why a prior's decodes do or do not end: on validation seeds, the
//! teacher-forced probability of `<EOS>` at the true end of each stream, and
//! decodes from the picture alone (greedy, or sampled with the search's
//! setting) under a sweep of `<EOS>` logit offsets. An offset `b` stands in
//! for training with the `<EOS>` rows weighted by `e^b` (for a calibrated
//! model the two move the stop decision alike), so the sweep tells what such
//! a weighting would buy before paying for a training run.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin eos_probe -- models/tree 50 leafy_tree 0,1,2 [sample]`
//!
//! Per offset it prints how many decodes end in `<EOS>`, their mean
//! silhouette IoU and edge count, and for those that run to the edge limit
//! the largest `<EOS>` probability met on the way (near 0: no offset stops
//! them; the prior is sure it is not done).

use std::path::Path;

use procgen3d::silhouette::{iou, silhouette};
use procgen3d::train::data::sequence;
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::rng::Rng;
use procgen3d_core::sample::{sample_edge, Drawn, SamplerConfig, Stop};
use procgen3d_core::tokens::builder::{append_edge, fill_mask};

/// The `<EOS>` logit minus the best legal first-slot logit (the stop's
/// greedy margin), and the `<EOS>` probability, after the decoder's edges.
fn stop_odds(dec: &mut Decoder<'_, '_>, g: &ProcGraph) -> anyhow::Result<(f32, f32)> {
    let mut logits = [0.0f32; 160];
    let k = dec
        .slot_logits(0, &[], &mut logits)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut legal = [false; 160];
    fill_mask(g, &[], 0, &mut legal[..k - 1]);
    let best = (0..k - 1)
        .filter(|&i| legal[i])
        .map(|i| logits[i])
        .fold(f32::NEG_INFINITY, f32::max);
    let max = logits[..k].iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let sum: f32 = logits[..k].iter().map(|&x| (x - max).exp()).sum();
    Ok((logits[k - 1] - best, (logits[k - 1] - max).exp() / sum))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = Path::new(args.first().map_or("models/tree", String::as_str));
    let n: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(50);
    let bytes = std::fs::read(dir.join("model.pg3d"))?;
    let model = Model::load(&bytes, None).map_err(|e| anyhow::anyhow!("{e}"))?;
    let category = match args.get(2) {
        Some(name) => Category::from_name(name).ok_or_else(|| anyhow::anyhow!("unknown category {name}"))?,
        None => model.category(),
    };
    let offsets: Vec<f32> = args
        .get(3)
        .map_or("0", String::as_str)
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let sampled = args.get(4).is_some_and(|a| a == "sample");
    let cfg = if sampled {
        SamplerConfig::SEARCH
    } else {
        SamplerConfig::GREEDY
    };
    let p = category.schema().tokens_per_edge();
    let limit = model.config().max_edges as usize;
    let mut ws = procgen3d::nn::OwnedWorkspace::new(model.config(), category);
    let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let seqs: Vec<_> = (9500..9500 + n)
        .map(|s| sequence(category, s, 0))
        .collect::<Result<_, _>>()?;

    // Teacher-forced: the stop at each stream's true end.
    let (mut p_end, mut argmax_end, mut counted) = (0.0f64, 0usize, 0usize);
    for seq in seqs.iter().filter(|s| s.edges.len() < limit) {
        dec.encode_image(&seq.image).map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut g = Box::new(ProcGraph::new(category));
        for e in &seq.edges {
            append_edge(&mut g, e)?;
            dec.push_edge(e).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        let (margin, prob) = stop_odds(&mut dec, &g)?;
        p_end += prob as f64;
        argmax_end += (margin > 0.0) as usize;
        counted += 1;
    }
    println!(
        "{} ({}): teacher-forced at the true end, mean P(<EOS>) {:.3}, <EOS> the argmax {argmax_end}/{counted}",
        category.name(),
        if sampled {
            "sampled, top-k 50, top-p 0.95"
        } else {
            "greedy"
        },
        p_end / counted.max(1) as f64
    );

    // Sampling draws `<EOS>` as the prior gives it: one pass, no offsets.
    let offsets = if sampled { vec![0.0] } else { offsets };
    for &offset in &offsets {
        let (mut ended, mut iou_sum, mut edges_sum) = (0usize, 0.0f64, 0usize);
        let mut runaway_peaks = Vec::new();
        for (seed, seq) in (9500..).zip(&seqs) {
            dec.encode_image(&seq.image).map_err(|e| anyhow::anyhow!("{e}"))?;
            let mut g = Box::new(ProcGraph::new(category));
            let mut rng = Rng::new(seed);
            let (mut end, mut peak) = (false, 0.0f32);
            while dec.edges() < limit {
                if dec.edges() > 0 {
                    let (margin, prob) = stop_odds(&mut dec, &g)?;
                    peak = peak.max(prob);
                    // Greedy with the offset stops where the offset lifts
                    // `<EOS>` over the best legal bin; sampling draws as is.
                    if !sampled && margin + offset > 0.0 {
                        end = true;
                        break;
                    }
                }
                match sample_edge(&mut dec, &g, &cfg, &mut rng).map_err(|e| anyhow::anyhow!("{e}"))? {
                    Drawn::Edge(t) => {
                        if append_edge(&mut g, &t[..p]).is_err() {
                            break;
                        }
                        dec.push_edge(&t[..p]).map_err(|e| anyhow::anyhow!("{e}"))?;
                    }
                    Drawn::End(stop) => {
                        // By choice, not because the positions or a plant's
                        // vertices ran out.
                        end = stop == Stop::Eos;
                        break;
                    }
                }
            }
            if end {
                ended += 1;
                edges_sum += g.edges().len();
                let target: Vec<bool> = seq.image.chunks(4).map(|px| px[3] > 0).collect();
                iou_sum += iou(&silhouette(&g, 128)?, &target) as f64;
            } else {
                runaway_peaks.push(format!("{seed}: {peak:.2}"));
            }
        }
        println!(
            "offset {offset:+.1}: {ended}/{n} end in <EOS>, mean IoU {:.3}, mean edges {:.0}; to the limit (seed: peak P(<EOS>)) [{}]",
            iou_sum / ended.max(1) as f64,
            edges_sum as f64 / ended.max(1) as f64,
            runaway_peaks.join(", ")
        );
    }
    Ok(())
}
