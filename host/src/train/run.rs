//! The training loop: batches drawn deterministically from the step number
//! (so a resumed run sees the same data), gradients over both cores with
//! rayon, AdamW, a CSV log, periodic validation and checkpoints, and the
//! int8 export at the end.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use procgen3d_core::graph::Category;
use procgen3d_core::model::config::{Config, Role};
use procgen3d_core::model::file::Provenance;
use procgen3d_core::rng::Rng;
use rayon::prelude::*;

use super::checkpoint;
use super::data::{sequence_as, Form, Neighbours, Picture};
use super::model::{loss_and_grads, zero_grads, Grads, Sequence};
use super::optim::AdamW;
use crate::dataset::Split;
use crate::nn::FloatModel;

/// What to train. Every checkpoint stores the run's batch, validation
/// interval, input noise, rollouts and banks ([`checkpoint::RunOptions`]); `procgen3d train --resume` takes them
/// over wherever its command line is silent.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Category.
    pub category: Category,
    /// Output folder (checkpoint, log, model).
    pub out: PathBuf,
    /// Total optimiser steps of the schedule (when resuming, a larger value
    /// extends the checkpoint's schedule).
    pub steps: u64,
    /// Sequences per step.
    pub batch: usize,
    /// Peak learning rate.
    pub lr: f32,
    /// Continue from `out/checkpoint.safetensors`.
    pub resume: bool,
    /// Model sizes (ignored when resuming).
    pub config: Config,
    /// Steps between checkpoints and validations.
    pub every: u64,
    /// Stop (with a checkpoint) once this many steps are done, to continue
    /// later with `resume` (a session-sized slice of a longer schedule).
    pub stop_after: Option<u64>,
    /// Quantisation-aware training from this run on (kept by the
    /// checkpoint): each step's gradients are taken at the int8 rounding of
    /// the weights, so the exported model is the network that was trained.
    pub qat: bool,
    /// Input noise (0: none): the share of edges whose backbone input has
    /// one vertex coordinate moved a bin, the targets kept
    /// ([`Sequence::jitter_inputs`]). Drawn from the step's seed, so a
    /// resume with the same rate repeats the steps.
    pub input_noise: f64,
    /// Rollouts per step (0: none), beside the batch: training pictures
    /// decoded greedily by the model as it stands; each decode that runs
    /// away becomes a stop sequence ([`super::rollout`]). Their seeds
    /// continue the batch's draw.
    pub rollouts: usize,
    /// The bank a retrieval-augmented model (`config.neighbours > 0`)
    /// trains with, and how often a sequence goes without its neighbour;
    /// required for such a model, refused for a plain one.
    pub neighbours: Option<Neighbours>,
    /// A checkpoint whose weights start a fresh run (its optimiser state is
    /// not used): every tensor the new layout shares with it by role and
    /// shape is copied, the rest keep their initialisation — the segment
    /// vector starts at zero, so a plain prior fine-tuned into a
    /// retrieval-augmented one begins as the plain prior.
    pub init: Option<PathBuf>,
    /// The sequences' edge order and picture channels ([`Form::shipped`]
    /// for the shipped models; kept by the checkpoint). A mask-only model
    /// starts with its patch projection's colour columns at zero, and since
    /// its pictures carry no colour their gradients stay zero with them.
    pub form: Form,
}

impl TrainOptions {
    /// What the checkpoint stores for a resume ([`checkpoint::RunOptions`]).
    pub fn run_options(&self) -> checkpoint::RunOptions {
        checkpoint::RunOptions {
            batch: self.batch,
            every: self.every,
            input_noise: self.input_noise,
            rollouts: self.rollouts,
            banks: self.neighbours.as_ref().map_or(Vec::new(), |n| {
                n.banks.iter().map(|b| PathBuf::from(&b.source)).collect()
            }),
            neighbour_drop: self
                .neighbours
                .as_ref()
                .map_or(checkpoint::RunOptions::DEFAULT.neighbour_drop, |n| n.drop),
            neighbour_own: self.neighbours.as_ref().map_or(0.0, |n| n.own),
            neighbour_warp: self.neighbours.as_ref().map_or(0.0, |n| n.warp),
            order: Some(self.form.order.name().to_string()),
            picture: Some(self.form.picture.name().to_string()),
        }
    }
}

/// The size `train` gives a category's model unless told otherwise: the
/// shipped models' ([`Config::for_category`]).
pub fn default_config(category: Category) -> Config {
    Config::for_category(category)
}

/// Training seeds (and picture variants) of the batch at `step`.
pub fn batch_seeds(step: u64, batch: usize) -> Vec<(u64, u64)> {
    let mut rng = Rng::derive(0x7EA1_5EED, step);
    let train = Split::Train.seeds();
    (0..batch)
        .map(|_| {
            (
                rng.range(train.start as u32, train.end as u32) as u64,
                rng.range(0, 8) as u64,
            )
        })
        .collect()
}

/// Sequences whose gradients one task accumulates before the tasks' sums
/// are added (fixed, so a step's arithmetic does not depend on the thread
/// count: exact resume needs bit-identical steps).
pub const GRAD_CHUNK: usize = 4;

/// Sub-stream of the rollouts' neighbour draws (apart from the batch's).
const NEIGHBOUR_ROLLOUT: u64 = 0x524F_4C4C;

/// Sub-stream of the input-noise draws.
const INPUT_NOISE: u64 = 0x4E01_5E5E;

/// `seqs` with input noise at `rate` (unchanged at 0), the draws fixed by
/// the step and each sequence's place in the batch.
fn with_input_noise(mut seqs: Vec<Sequence>, category: Category, rate: f64, step: u64) -> Vec<Sequence> {
    if rate > 0.0 {
        for (i, s) in seqs.iter_mut().enumerate() {
            let mut rng = Rng::derive(INPUT_NOISE ^ step, i as u64);
            s.jitter_inputs(category, rate, &mut rng);
        }
    }
    seqs
}

/// The stop sequences of those pictures `seeds` (seed, variant) whose
/// greedy decode runs away, decoded by the int8 export of `model` — the
/// network the evaluation decodes.
fn stop_sequences(
    model: &FloatModel,
    category: Category,
    seeds: &[(u64, u64)],
    step: u64,
    neighbours: Option<&Neighbours>,
    form: Form,
) -> Result<Vec<Sequence>> {
    let bytes = crate::nn::export::export(
        model,
        Provenance {
            seed_lo: 0,
            seed_hi: 0,
            steps: step,
            commit: "training",
        },
    )?;
    let int8 = procgen3d_core::model::Model::load(&bytes, Some(category))
        .map_err(|e| anyhow::anyhow!("the training model's own export: {e}"))?;
    seeds
        .par_iter()
        .map(|&(s, v)| {
            let mut truth = vec![sequence_as(category, s, v, form)?];
            if let Some(nb) = neighbours {
                nb.attach(category, &mut truth, &[s], step ^ NEIGHBOUR_ROLLOUT)?;
            }
            let truth = truth.remove(0);
            let m = truth.edges.len();
            super::rollout::stop_sequence(&int8, truth.image, truth.neighbour, category, m)
        })
        .filter_map(Result::transpose)
        .collect()
}

/// Mean loss and gradients of a batch: [`batch_losses_and_grads`], its
/// losses averaged.
pub fn batch_grads(model: &FloatModel, seqs: &[Sequence]) -> (f32, Grads) {
    let (losses, grads) = batch_losses_and_grads(model, seqs);
    (losses.iter().sum::<f32>() / seqs.len().max(1) as f32, grads)
}

/// Each sequence's loss and the gradients of their mean: fixed chunks of
/// [`GRAD_CHUNK`] sequences in parallel over all cores, each accumulated in
/// order into its own buffer, then the chunks summed in batch order.
pub fn batch_losses_and_grads(model: &FloatModel, seqs: &[Sequence]) -> (Vec<f32>, Grads) {
    let parts: Vec<(Vec<f32>, Grads)> = seqs
        .par_chunks(GRAD_CHUNK)
        .map(|chunk| {
            let mut g = zero_grads(model);
            let losses = chunk.iter().map(|s| loss_and_grads(model, s, &mut g).0).collect();
            (losses, g)
        })
        .collect();
    let n = seqs.len().max(1) as f32;
    let mut parts = parts.into_iter();
    let (mut losses, mut grads) = parts.next().unwrap_or_else(|| (Vec::new(), zero_grads(model)));
    for (l, g) in parts {
        losses.extend(l);
        for (a, b) in grads.iter_mut().zip(g) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
    }
    for g in grads.iter_mut().flatten() {
        *g /= n;
    }
    (losses, grads)
}

/// Validation loss on the first `n` validation seeds (their own pictures in
/// `form`, each with its bank neighbour when `neighbours` is given: never
/// dropped).
pub fn validation_loss(model: &FloatModel, n: u64, neighbours: Option<&Neighbours>, form: Form) -> Result<f32> {
    let seeds: Vec<u64> = Split::Val.seeds().take(n as usize).collect();
    let mut seqs: Vec<Sequence> = seeds
        .par_iter()
        .map(|&s| sequence_as(model.category, s, 0, form))
        .collect::<Result<_>>()?;
    if let Some(nb) = neighbours {
        nb.attach_all(model.category, &mut seqs, &seeds)?;
    }
    let losses: Vec<f32> = seqs
        .par_iter()
        .map(|s| loss_and_grads(model, s, &mut zero_grads(model)).0)
        .collect();
    Ok(losses.iter().sum::<f32>() / losses.len().max(1) as f32)
}

/// Runs (or resumes) training.
pub fn train(o: &TrainOptions) -> Result<()> {
    std::fs::create_dir_all(&o.out).with_context(|| format!("cannot create {}", o.out.display()))?;
    let ckpt = o.out.join("checkpoint.safetensors");
    let (mut model, mut opt) = if o.resume && ckpt.exists() {
        let (model, mut opt) = checkpoint::load(&ckpt)?;
        // A longer schedule extends the run: the cosine continues from the
        // new schedule's position (a warm restart of the learning rate).
        if o.steps > opt.total {
            opt.total = o.steps;
        }
        (model, opt)
    } else {
        let mut m = FloatModel::random(o.category, o.config, 0);
        if let Some(init) = &o.init {
            warm_start(&mut m, init)?;
        }
        if o.form.picture == Picture::Mask {
            m.blind_to_colour();
        }
        let opt = AdamW::new(&m, o.lr, (o.steps / 20).clamp(1, 300), o.steps);
        (m, opt)
    };
    match (model.config.retrieves(), &o.neighbours) {
        (true, None) => anyhow::bail!(
            "{}: the model reads a retrieved neighbour ({} edges): pass --bank",
            ckpt.display(),
            model.config.neighbours
        ),
        (false, Some(_)) => anyhow::bail!(
            "{}: the model reads no neighbour (neighbours 0): --bank applies to --neighbours N models",
            ckpt.display()
        ),
        _ => {}
    }
    let log_path = o.out.join("train.csv");
    let new_log = !log_path.exists() || !o.resume;
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(o.resume)
        .write(true)
        .truncate(!o.resume)
        .open(&log_path)?;
    if new_log {
        writeln!(log, "step,loss,val_loss,lr,grad_norm,seq_per_s,elapsed_s")?;
    }
    let bar = crate::progress::bar(o.steps, "train");
    bar.set_position(opt.step);
    opt.quant_aware |= o.qat;
    let start = Instant::now();
    let stop = o.stop_after.unwrap_or(o.steps).min(o.steps);
    while opt.step < stop {
        let t0 = Instant::now();
        let seeds = batch_seeds(opt.step, o.batch);
        let mut seqs: Vec<Sequence> = seeds
            .par_iter()
            .map(|&(s, v)| sequence_as(o.category, s, v, o.form))
            .collect::<Result<_>>()?;
        if let Some(nb) = &o.neighbours {
            let own: Vec<u64> = seeds.iter().map(|s| s.0).collect();
            nb.attach(o.category, &mut seqs, &own, opt.step)?;
        }
        let mut seqs = with_input_noise(seqs, o.category, o.input_noise, opt.step);
        if o.rollouts > 0 {
            let extra = &batch_seeds(opt.step, o.batch + o.rollouts)[o.batch..];
            seqs.extend(stop_sequences(
                &model,
                o.category,
                extra,
                opt.step,
                o.neighbours.as_ref(),
                o.form,
            )?);
        }
        let (losses, grads) = batch_losses_and_grads(&checkpoint::reference(&model, &opt), &seqs);
        // The log's loss is the batch's own (teacher-forced), comparable
        // from step to step whatever the rollouts added.
        let loss = losses[..o.batch.min(losses.len())].iter().sum::<f32>() / o.batch.max(1) as f32;
        let (lr, norm) = opt.update(&mut model, &grads);
        let rate = o.batch as f64 / t0.elapsed().as_secs_f64();
        let done = opt.step == stop || opt.step.is_multiple_of(o.every);
        let val = if done {
            validation_loss(&checkpoint::reference(&model, &opt), 16, o.neighbours.as_ref(), o.form)?
        } else {
            f32::NAN
        };
        writeln!(
            log,
            "{},{loss:.5},{val:.5},{lr:.6},{norm:.4},{rate:.2},{:.1}",
            opt.step,
            start.elapsed().as_secs_f64()
        )?;
        bar.set_message(format!("loss {loss:.3} val {val:.3} {rate:.1} seq/s"));
        bar.set_position(opt.step);
        if done {
            checkpoint::save(&ckpt, &model, &opt, &o.run_options())?;
            log.flush()?;
            crate::plot::loss_curve(&log_path, &o.out.join("loss.png"))?;
        }
    }
    bar.finish();
    export_checkpoint(&ckpt, &o.out.join("model.pg3d"))
}

/// Copies into `model` every tensor of the checkpoint at `path` that has a
/// role of the same name and size (a plain prior's weights into a
/// retrieval-augmented layout, say); the segment vector and the canvas
/// projection, where new, start at zero, so the fine-tune starts as the
/// checkpoint's model. Fails if the categories differ or nothing matches.
pub fn warm_start(model: &mut FloatModel, path: &Path) -> Result<()> {
    let (from, _) = checkpoint::load(path)?;
    if from.category != model.category {
        anyhow::bail!(
            "{}: a {} checkpoint cannot start a {} model",
            path.display(),
            from.category.name(),
            model.category.name()
        );
    }
    let mut copied = 0;
    for (i, (role, _)) in model.specs.clone().iter().enumerate() {
        let src = from.get(*role);
        if !src.is_empty() && src.len() == model.tensors[i].len() {
            model.tensors[i].copy_from_slice(src);
            copied += 1;
        } else if matches!(
            role,
            Role::SegEmb | Role::CanvasW | Role::AlignW | Role::CopyW | Role::CopyB
        ) {
            model.tensors[i].fill(0.0);
        }
    }
    if copied == 0 {
        anyhow::bail!("{}: no tensor of the checkpoint fits the model", path.display());
    }
    if from.config.patch != model.config.patch && from.config.d == model.config.d {
        resample_patches(model, &from);
    }
    Ok(())
}

/// A warm start across patch sizes (issue 20's lever 3), so that the
/// transformer starts from the embeddings it was trained on instead of
/// random ones: each new grid row's and column's embedding is that of the
/// checkpoint's cell holding its centre, and the patch projection is
/// folded so that a picture made of one small tile repeated embeds every
/// new patch as the checkpoint embedded its patches — for a finer grid a
/// new pixel's weight is the sum of the old weights at its offset in
/// every sub-patch of an old patch; for a coarser one the old weight at
/// its offset in the old patch, divided by the old patches a new one
/// holds.
fn resample_patches(model: &mut FloatModel, from: &FloatModel) {
    let (d, ch) = (model.config.d as usize, procgen3d_core::model::config::CHANNELS);
    let (np, op) = (model.config.patch as usize, from.config.patch as usize);
    let (ng, og) = (model.config.grid(), from.config.grid());
    for role in [Role::RowEmb, Role::ColEmb] {
        let old = from.get(role).to_vec();
        let new = model.get_mut(role);
        for r in 0..ng {
            let o = ((r * np + np / 2) / op).min(og - 1);
            new[r * d..(r + 1) * d].copy_from_slice(&old[o * d..(o + 1) * d]);
        }
    }
    let old = from.get(Role::PatchW).to_vec();
    let (oin, nin) = (op * op * ch, np * np * ch);
    let new = model.get_mut(Role::PatchW);
    for k in 0..d {
        for ny in 0..np {
            for nx in 0..np {
                let mut sum = [0.0f32; procgen3d_core::model::config::CHANNELS];
                let n = if np <= op {
                    for oy in (ny..op).step_by(np) {
                        for ox in (nx..op).step_by(np) {
                            for (c, v) in sum.iter_mut().enumerate() {
                                *v += old[k * oin + (oy * op + ox) * ch + c];
                            }
                        }
                    }
                    1
                } else {
                    let (oy, ox) = (ny % op, nx % op);
                    for (c, v) in sum.iter_mut().enumerate() {
                        *v += old[k * oin + (oy * op + ox) * ch + c];
                    }
                    (np / op) * (np / op)
                };
                for (c, v) in sum.iter().enumerate() {
                    new[k * nin + (ny * np + nx) * ch + c] = v / n as f32;
                }
            }
        }
    }
    model.get_mut(Role::PatchB).copy_from_slice(from.get(Role::PatchB));
}

/// Exports a checkpoint to an int8 model file.
pub fn export_checkpoint(checkpoint_path: &Path, out: &Path) -> Result<()> {
    let (model, opt) = checkpoint::load(checkpoint_path)?;
    let commit = option_env!("PROCGEN3D_GIT_COMMIT").unwrap_or("unknown");
    let train = Split::Train.seeds();
    let bytes = crate::nn::export::export(
        &model,
        Provenance {
            seed_lo: train.start,
            seed_hi: train.end,
            steps: opt.step,
            commit,
        },
    )?;
    crate::fsio::write_atomic(out, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use procgen3d_core::model::config::{patch_input, CHANNELS, IMAGE_SIDE};

    /// The token of patch (`gx`, `gy`): its projection plus bias.
    fn token(m: &FloatModel, image: &[u8], gx: usize, gy: usize) -> Vec<f32> {
        let (d, patch, pin) = (m.config.d as usize, m.config.patch as usize, m.config.patch_inputs());
        let mut x = vec![0.0; pin];
        patch_input(image, patch, gx, gy, &mut x);
        let (w, b) = (m.get(Role::PatchW), m.get(Role::PatchB));
        (0..d)
            .map(|k| b[k] + (0..pin).map(|i| w[k * pin + i] * x[i]).sum::<f32>())
            .collect()
    }

    /// A picture made of one `tile`-sided tile repeated.
    fn tiled(tile: usize) -> Vec<u8> {
        let mut image = vec![0u8; IMAGE_SIDE * IMAGE_SIDE * CHANNELS];
        for y in 0..IMAGE_SIDE {
            for x in 0..IMAGE_SIDE {
                for c in 0..CHANNELS {
                    let (ty, tx) = (y % tile, x % tile);
                    image[(y * IMAGE_SIDE + x) * CHANNELS + c] = ((ty * 37 + tx * 11 + c * 53) % 251) as u8;
                }
            }
        }
        image
    }

    fn close(a: &[f32], b: &[f32]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-3 * (1.0 + x.abs()))
    }

    #[test]
    fn resampled_patches_embed_a_tiled_picture_as_before() {
        let base = Config::for_category(Category::Bridge);
        let coarse = FloatModel::random(Category::Bridge, base, 1);
        let mut fine = FloatModel::random(Category::Bridge, Config { patch: 8, ..base }, 2);
        resample_patches(&mut fine, &coarse);
        let image = tiled(8);
        assert!(close(&token(&coarse, &image, 3, 5), &token(&fine, &image, 6, 11)));
        let d = base.d as usize;
        assert_eq!(
            fine.get(Role::RowEmb)[13 * d..14 * d],
            coarse.get(Role::RowEmb)[6 * d..7 * d]
        );
        assert_eq!(fine.get(Role::ColEmb)[0..d], coarse.get(Role::ColEmb)[0..d]);
        // And back to the coarse grid: a picture of one 16-pixel tile.
        let mut back = FloatModel::random(Category::Bridge, base, 3);
        resample_patches(&mut back, &coarse);
        let image = tiled(16);
        let mut wide = FloatModel::random(Category::Bridge, Config { patch: 32, ..base }, 4);
        resample_patches(&mut wide, &coarse);
        assert!(close(&token(&coarse, &image, 1, 1), &token(&wide, &image, 0, 0)));
        assert!(close(&token(&back, &image, 2, 7), &token(&coarse, &image, 2, 7)));
    }
}
