//! `procgen3d model-card DIR`: the figures a model card states, measured on
//! validation seeds — the float checkpoint's validation loss and
//! teacher-forced slot accuracy, the int8 model's loss and its next-slot
//! argmax agreement with the float one (and that of the float network on
//! the int8 file's rounded weights alone; for a quantisation-aware
//! checkpoint the float reference *is* the rounded network, and the
//! agreement with its float weights is printed as well), and the share of
//! greedy int8 decodes that end in `<EOS>` and detokenise, with their
//! silhouette IoU (each decode that does not end is named on standard
//! error with its edge count). A retrieval-augmented model reads, for each
//! picture, its nearest sample of the bank beside the model
//! (`DIR/<category>.pgbk`), as `eval` gives its greedy decode one.

use std::path::Path;

use anyhow::{Context, Result};
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::decode_graph;
use procgen3d_core::sample::{SamplerConfig, Stop};

use crate::nn::reference::FloatDecoder;
use crate::nn::OwnedWorkspace;
use crate::silhouette::{iou, silhouette};
use crate::train::checkpoint;
use crate::train::data::{sequence, Neighbours};
use crate::train::model::{loss_and_grads, zero_grads};
use crate::train::rollout::stream_of;

/// Measures and prints the card's figures for the model in `dir`
/// (`checkpoint.safetensors` and `model.pg3d`) on the first `n` validation
/// seeds, on pictures of `category` (default: the model's; `leafy_tree`
/// runs the tree model on leafy pictures).
pub fn model_card(dir: &Path, n: u64, category: Option<Category>) -> Result<()> {
    if n == 0 {
        anyhow::bail!("--seeds 0: measure on at least one validation seed");
    }
    let (fm, opt) = checkpoint::load(&dir.join("checkpoint.safetensors"))?;
    let model_path = dir.join("model.pg3d");
    let bytes =
        std::fs::read(&model_path).with_context(|| format!("{}: cannot read the model", model_path.display()))?;
    let model = Model::load(&bytes, Some(fm.category)).map_err(|e| anyhow::anyhow!("{}: {e}", model_path.display()))?;
    let category = category.unwrap_or(fm.category);
    let p = category.schema().tokens_per_edge();
    // The bank a retrieval-augmented model reads its neighbour from.
    let bank_bytes = if model.config().retrieves() {
        Some(crate::bank::BankBytes::read(
            &dir.join(format!("{}.pgbk", category.name())),
        )?)
    } else {
        None
    };
    let bank = bank_bytes.as_ref().map(|b| b.parse(category)).transpose()?;
    let (mut loss, mut slots, mut correct, mut agree) = (0.0f64, 0usize, 0usize, 0usize);
    // Teacher-forced cross-entropy over every slot and the final `<EOS>`,
    // from the float decoder and from the int8 one, mean per sequence.
    let (mut ce_float, mut ce_int8) = (0.0f64, 0.0f64);
    let ce = |v: &[f32], target: usize| {
        let max = v.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b)) as f64;
        let sum: f64 = v.iter().map(|&x| (x as f64 - max).exp()).sum();
        max + sum.ln() - v[target] as f64
    };
    let (mut ended, mut iou_sum) = (0usize, 0.0f64);
    // The float network on the int8 file's rounded weights: against the
    // float weights, the part of the disagreement the weight format alone
    // causes; for a quantisation-aware checkpoint, the reference itself.
    let fm_w = crate::nn::export::rounded_weights(&fm);
    // What `checkpoint::reference` gives, without rounding a second time.
    let reference = if opt.quant_aware { &fm_w } else { &fm };
    // agree_w: rounded vs float weights; agree_s: int8 vs float weights.
    let (mut agree_w, mut agree_s) = (0usize, 0usize);
    for seed in crate::dataset::Split::Val.seeds().take(n as usize) {
        let mut seq = sequence(category, seed, 0)?;
        if let Some(bank) = &bank {
            let near = Neighbours::nearest(bank, &seq.image, None);
            seq = seq.with_neighbour(near);
        }
        let stream = stream_of(&seq.neighbour, category);
        loss += loss_and_grads(reference, &seq, &mut zero_grads(&fm)).0 as f64;
        let mut sdec = FloatDecoder::new(&fm);
        sdec.encode(&seq.image, &stream);
        let mut wdec = FloatDecoder::new(&fm_w);
        wdec.encode(&seq.image, &stream);
        let mut ws = OwnedWorkspace::new(model.config(), category);
        let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(|e| anyhow::anyhow!("{e}"))?;
        dec.encode(&seq.image, &stream).map_err(|e| anyhow::anyhow!("{e}"))?;
        let argmax = |v: &[f32]| v.iter().enumerate().fold(0, |b, (i, x)| if *x > v[b] { i } else { b });
        let mut logits = [0.0f32; 160];
        let (mut seq_f, mut seq_q, mut rows) = (0.0f64, 0.0f64, 0usize);
        for e in seq.edges.iter().take(model.config().max_edges as usize) {
            for j in 0..p {
                let (s, w) = (sdec.slot_logits(j, &e[..j]), wdec.slot_logits(j, &e[..j]));
                let f = if opt.quant_aware { &w } else { &s };
                let k = dec
                    .slot_logits(j, &e[..j], &mut logits)
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                let start = procgen3d_core::tokens::grammar::slot_range(category.schema(), j).map_or(0, |r| r.start);
                let target = (e[j] - start) as usize;
                let q = argmax(&logits[..k]);
                correct += (argmax(f) == target) as usize;
                agree += (argmax(f) == q) as usize;
                agree_w += (argmax(&s) == argmax(&w)) as usize;
                agree_s += (argmax(&s) == q) as usize;
                seq_f += ce(f, target);
                seq_q += ce(&logits[..k], target);
                rows += 1;
                slots += 1;
            }
            sdec.push_edge(e);
            wdec.push_edge(e);
            dec.push_edge(e).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        if seq.edges.len() <= model.config().max_edges as usize {
            let f = if opt.quant_aware {
                wdec.slot_logits(0, &[])
            } else {
                sdec.slot_logits(0, &[])
            };
            let k = dec
                .slot_logits(0, &[], &mut logits)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            seq_f += ce(&f, f.len() - 1);
            seq_q += ce(&logits[..k], k - 1);
            rows += 1;
        }
        ce_float += seq_f / rows.max(1) as f64;
        ce_int8 += seq_q / rows.max(1) as f64;
        // Greedy int8 decode from the image alone (the core's own prior
        // decode): it ended in `<EOS>` unless it ran to the edge limit.
        let mut g = Box::new(ProcGraph::new(category));
        let stop = decode_graph(&mut dec, &seq.image, &stream, &mut *g, &SamplerConfig::GREEDY, seed)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        if stop != Stop::Eos {
            eprintln!("seed {seed}: {stop:?}, no <EOS> after {} edges", g.edges().len());
        } else {
            ended += 1;
            let target: Vec<bool> = seq.image.chunks(4).map(|px| px[3] > 0).collect();
            iou_sum += iou(&silhouette(&g, 128)?, &target) as f64;
        }
    }
    println!(
        "category {} steps {} params {} weights {} bytes",
        category.name(),
        opt.step,
        fm.parameter_count(),
        model.weight_bytes()
    );
    if let Some(b) = &bank_bytes {
        println!("neighbours: each picture's nearest sample of {}", b.source);
    }
    println!("val loss {:.4} over {n} seeds ({})", loss / n as f64, category.name());
    let (lf, lq) = (ce_float / n as f64, ce_int8 / n as f64);
    println!(
        "teacher-forced val loss from the decoders: float {lf:.4}, int8 {lq:.4} ({:+.2}%)",
        100.0 * (lq - lf) / lf
    );
    println!(
        "teacher-forced slot accuracy {:.4} ({correct}/{slots})",
        correct as f64 / slots as f64
    );
    let share = |k: usize| k as f64 / slots as f64;
    if opt.quant_aware {
        println!(
            "quantisation-aware: the float reference is the rounded network; int8 vs it, next-slot argmax \
             agreement {:.4}; int8 vs the float weights {:.4}; rounded vs float weights {:.4}",
            share(agree),
            share(agree_s),
            share(agree_w)
        );
    } else {
        println!(
            "int8 vs float next-slot argmax agreement {:.4}; float on the rounded int8 weights alone {:.4}",
            share(agree),
            share(agree_w)
        );
    }
    println!(
        "greedy int8 decodes ending in EOS and detokenising {ended}/{n}; mean silhouette IoU of those {:.3}",
        if ended > 0 { iou_sum / ended as f64 } else { 0.0 }
    );
    Ok(())
}
