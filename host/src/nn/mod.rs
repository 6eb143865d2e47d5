//! The float side of the model: parameters by layout role, a float
//! reference forward pass of exactly the core's architecture (the trainer
//! builds on it), and the exporter to the int8 model file.
//!
//! * [`FloatModel`] — parameters, random initialisation.
//! * [`mod@reference`] — the f32 decoder (same layout, same order of operations
//!   as `procgen3d_core::model::decoder`, without quantisation).
//! * [`export`] — float → int8 model file.

pub mod export;
pub mod reference;

use procgen3d_core::graph::Category;
use procgen3d_core::model::config::{for_each_tensor, Config, Role, Spec, TensorKind, CHANNELS};
use procgen3d_core::model::weights::role_id;
use procgen3d_core::rng::Rng;

/// A model's float parameters, one `Vec<f32>` per layout tensor.
#[derive(Clone, Debug)]
pub struct FloatModel {
    /// Category.
    pub category: Category,
    /// Sizes.
    pub config: Config,
    /// Layout of every tensor.
    pub specs: Vec<(Role, Spec)>,
    /// Values, row-major, by layout id.
    pub tensors: Vec<Vec<f32>>,
}

impl FloatModel {
    /// Random initialisation for `seed`: weight matrices N(0, 1/cols),
    /// embeddings N(0, 0.1²), LayerNorm gains 1, output biases N(0, 1) (a
    /// random prior per slot, so an untrained model is not a field of near
    /// ties), other biases 0.
    pub fn random(category: Category, config: Config, seed: u64) -> FloatModel {
        let mut rng = Rng::new(seed);
        let mut specs = Vec::new();
        for_each_tensor(&config, category, |role, spec| specs.push((role, spec)));
        let tensors = specs
            .iter()
            .map(|(role, spec)| {
                let n = spec.rows * spec.cols;
                match (role, spec.kind) {
                    (_, TensorKind::Int8) => {
                        let s = 1.0 / (spec.cols as f64).sqrt();
                        (0..n).map(|_| (rng.normal() * s) as f32).collect()
                    }
                    (Role::Ln1G(_) | Role::Ln2G(_) | Role::LnfG, _) => vec![1.0; n],
                    (
                        Role::PatchB
                        | Role::EdgeB
                        | Role::Bqkv(_)
                        | Role::Bo(_)
                        | Role::B1(_)
                        | Role::B2(_)
                        | Role::HeadB,
                        _,
                    ) => vec![0.0; n],
                    // Output biases N(0, 1): a random prior over each slot's
                    // tokens, as training gives every model.
                    (Role::OutB(_), _) => (0..n).map(|_| rng.normal() as f32).collect(),
                    (Role::Ln1B(_) | Role::Ln2B(_) | Role::LnfB, _) => vec![0.0; n],
                    _ => (0..n).map(|_| (rng.normal() * 0.1) as f32).collect(),
                }
            })
            .collect();
        FloatModel {
            category,
            config,
            specs,
            tensors,
        }
    }

    /// The values of `role`.
    pub fn get(&self, role: Role) -> &[f32] {
        let id = role_id(role, self.category.schema().tokens_per_edge(), &self.config);
        self.tensors.get(id).map_or(&[][..], |t| t.as_slice())
    }

    /// The values of `role`, to change (a test pinning one bias, say).
    pub fn get_mut(&mut self, role: Role) -> &mut [f32] {
        let id = role_id(role, self.category.schema().tokens_per_edge(), &self.config);
        self.tensors.get_mut(id).map_or(&mut [][..], |t| t.as_mut_slice())
    }

    /// Zeroes the patch projection's colour columns (each pixel's R, G and
    /// B; its mask column is kept), so that the model reads the mask
    /// channel alone: a mask-only prior (`train --picture mask`) starts so,
    /// and since its pictures carry no colour those weights get no
    /// gradient and stay zero, in the float model and in its int8 export.
    pub fn blind_to_colour(&mut self) {
        for w in self.get_mut(Role::PatchW).chunks_exact_mut(CHANNELS) {
            w[..CHANNELS - 1].fill(0.0);
        }
    }

    /// Whether every colour column of the patch projection is zero
    /// ([`FloatModel::blind_to_colour`]).
    pub fn is_blind_to_colour(&self) -> bool {
        self.get(Role::PatchW)
            .chunks_exact(CHANNELS)
            .all(|w| w[..CHANNELS - 1].iter().all(|&v| v == 0.0))
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.tensors.iter().map(Vec::len).sum()
    }
}

/// Heap buffers for a core [`procgen3d_core::model::Workspace`] (the host
/// allocates once; the decoder never does).
pub struct OwnedWorkspace {
    f32s: Vec<f32>,
    i8s: Vec<i8>,
    kv: Vec<i8>,
    kv_scales: Vec<f32>,
}

impl OwnedWorkspace {
    /// Buffers sized for `config` and `category`.
    pub fn new(config: &Config, category: Category) -> OwnedWorkspace {
        let s = procgen3d_core::model::WorkspaceSizes::of(config, category);
        OwnedWorkspace {
            f32s: vec![0.0; s.f32s],
            i8s: vec![0; s.i8s],
            kv: vec![0; s.kv],
            kv_scales: vec![0.0; s.kv_scales],
        }
    }

    /// The borrowed view the core takes.
    pub fn view(&mut self) -> procgen3d_core::model::Workspace<'_> {
        procgen3d_core::model::Workspace {
            f32s: &mut self.f32s,
            i8s: &mut self.i8s,
            kv: &mut self.kv,
            kv_scales: &mut self.kv_scales,
        }
    }
}
