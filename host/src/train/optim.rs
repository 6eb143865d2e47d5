//! AdamW with linear warmup, cosine decay to 10% and global-norm gradient
//! clipping. Weight decay applies to weight matrices only (not to
//! embeddings, LayerNorm parameters or biases).

use procgen3d_core::model::config::TensorKind;

use super::model::Grads;
use crate::nn::FloatModel;

/// Optimiser settings and state.
#[derive(Clone, Debug)]
pub struct AdamW {
    /// Peak learning rate.
    pub lr: f32,
    /// Warmup steps.
    pub warmup: u64,
    /// Total steps of the schedule.
    pub total: u64,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Decoupled weight decay.
    pub weight_decay: f32,
    /// Largest global gradient norm.
    pub clip: f32,
    /// Steps taken.
    pub step: u64,
    /// First moments.
    pub m: Grads,
    /// Second moments.
    pub v: Grads,
    /// Quantisation-aware: gradients are taken at the int8 format's rounded
    /// weights and applied to the float ones (straight-through), so the
    /// network trained — and the float reference of the export — is the
    /// rounded one ([`super::checkpoint::reference`]). Saved with the
    /// schedule: once on, a resumed run keeps it.
    pub quant_aware: bool,
}

impl AdamW {
    /// Fresh state for `model`.
    pub fn new(model: &FloatModel, lr: f32, warmup: u64, total: u64) -> AdamW {
        let zeros: Grads = model.tensors.iter().map(|t| vec![0.0; t.len()]).collect();
        AdamW {
            lr,
            warmup,
            total,
            beta1: 0.9,
            beta2: 0.95,
            weight_decay: 0.01,
            clip: 1.0,
            step: 0,
            m: zeros.clone(),
            v: zeros,
            quant_aware: false,
        }
    }

    /// The learning rate at `step`.
    pub fn lr_at(&self, step: u64) -> f32 {
        if step < self.warmup {
            return self.lr * (step + 1) as f32 / self.warmup as f32;
        }
        let t = (step - self.warmup) as f32 / (self.total.saturating_sub(self.warmup)).max(1) as f32;
        let t = t.min(1.0);
        self.lr * (0.1 + 0.9 * 0.5 * (1.0 + (std::f32::consts::PI * t).cos()))
    }

    /// One update; returns (learning rate, gradient norm before clipping).
    pub fn update(&mut self, model: &mut FloatModel, grads: &Grads) -> (f32, f32) {
        let norm = grads
            .iter()
            .flat_map(|g| g.iter())
            .map(|g| (*g as f64) * (*g as f64))
            .sum::<f64>()
            .sqrt() as f32;
        let scale = if norm > self.clip && norm.is_finite() {
            self.clip / norm
        } else {
            1.0
        };
        let lr = self.lr_at(self.step);
        self.step += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let c1 = 1.0 - b1.powi(self.step as i32);
        let c2 = 1.0 - b2.powi(self.step as i32);
        for (t, ((p, g), (m, v))) in model
            .tensors
            .iter_mut()
            .zip(grads)
            .zip(self.m.iter_mut().zip(self.v.iter_mut()))
            .enumerate()
        {
            let decay = if model.specs[t].1.kind == TensorKind::Int8 {
                self.weight_decay
            } else {
                0.0
            };
            for i in 0..p.len() {
                let gi = g[i] * scale;
                m[i] = b1 * m[i] + (1.0 - b1) * gi;
                v[i] = b2 * v[i] + (1.0 - b2) * gi * gi;
                let update = (m[i] / c1) / ((v[i] / c2).sqrt() + 1e-8);
                p[i] -= lr * (update + decay * p[i]);
            }
        }
        (lr, norm)
    }
}
