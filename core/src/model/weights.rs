//! Tensors of a parsed model file by role (ids are positions in the layout
//! of [`super::config::for_each_tensor`]).

use super::config::{Config, Role};
use super::file::{ModelFile, Tensor};
use crate::quant::{Le32, QMatrix};

/// The tensors of one model by role: a view of its file's table (made on
/// every use; four words).
#[derive(Clone, Copy)]
pub struct Weights<'t, 'a> {
    tensors: &'t [Tensor<'a>],
    p: usize,
    config: &'t Config,
}

/// The layout id of `role` for `p` tokens per edge in a model of `config`
/// (its blocks, and which of the optional tensors it has).
pub fn role_id(role: Role, p: usize, config: &Config) -> usize {
    let layers = config.layers as usize;
    let layer = |l: u8, k: usize| 8 + p + 12 * l as usize + k;
    let after = 8 + p + 12 * layers;
    let canvas = after + 5 + 3 * p + usize::from(config.retrieves());
    match role {
        Role::PatchW => 0,
        Role::PatchB => 1,
        Role::RowEmb => 2,
        Role::ColEmb => 3,
        Role::TokEmb(j) => 4 + j as usize,
        Role::EdgeW => 4 + p,
        Role::EdgeB => 5 + p,
        Role::PosEmb => 6 + p,
        Role::Bos => 7 + p,
        Role::Ln1G(l) => layer(l, 0),
        Role::Ln1B(l) => layer(l, 1),
        Role::Wqkv(l) => layer(l, 2),
        Role::Bqkv(l) => layer(l, 3),
        Role::Wo(l) => layer(l, 4),
        Role::Bo(l) => layer(l, 5),
        Role::Ln2G(l) => layer(l, 6),
        Role::Ln2B(l) => layer(l, 7),
        Role::W1(l) => layer(l, 8),
        Role::B1(l) => layer(l, 9),
        Role::W2(l) => layer(l, 10),
        Role::B2(l) => layer(l, 11),
        Role::LnfG => after,
        Role::LnfB => after + 1,
        Role::HeadEmb(j) => after + 2 + j as usize,
        Role::HeadPos => after + 2 + p,
        Role::HeadW => after + 3 + p,
        Role::HeadB => after + 4 + p,
        Role::OutW(j) => after + 5 + p + 2 * j as usize,
        Role::OutB(j) => after + 6 + p + 2 * j as usize,
        Role::SegEmb => after + 5 + 3 * p,
        Role::CanvasW => canvas,
        Role::AlignW => canvas + usize::from(config.canvas),
        Role::CopyW => canvas + usize::from(config.canvas) + 1,
        Role::CopyB => canvas + usize::from(config.canvas) + 2,
    }
}

impl<'t, 'a> Weights<'t, 'a> {
    /// Indexes a checked file.
    pub fn new(file: &'t ModelFile<'a>) -> Weights<'t, 'a> {
        Weights {
            tensors: &file.tensors,
            p: file.category.schema().tokens_per_edge(),
            config: &file.config,
        }
    }

    fn get(&self, role: Role) -> Option<&'t Tensor<'a>> {
        self.tensors.get(role_id(role, self.p, self.config))
    }

    /// An int8 matrix (empty if the role is missing or its bytes do not fit
    /// its shape; the loader checked both, so neither happens for a parsed file).
    pub fn q(&self, role: Role) -> QMatrix<'a> {
        self.get(role).and_then(Tensor::matrix).unwrap_or(QMatrix::empty())
    }

    /// An f32 tensor.
    pub fn f(&self, role: Role) -> Le32<'a> {
        Le32(self.get(role).map_or(&[][..], |t| t.data))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Category;
    use crate::model::config::{for_each_tensor, Config};

    #[test]
    fn role_ids_follow_the_layout() {
        let c = Config {
            d: 32,
            layers: 3,
            heads: 2,
            ffn: 64,
            slot_dim: 8,
            head_hidden: 16,
            max_edges: 10,
            patch: 16,
            neighbours: 0,
            canvas: false,
            aligned: false,
        };
        let both = Config { canvas: true, ..c };
        let aligned = Config {
            neighbours: 10,
            aligned: true,
            ..c
        };
        for c in [
            c,
            Config { neighbours: 10, ..c },
            both,
            Config { neighbours: 10, ..both },
            aligned,
            Config {
                canvas: true,
                ..aligned
            },
        ] {
            for category in Category::ALL {
                let p = category.schema().tokens_per_edge();
                let (mut seen, mut canvas, mut aligned) = (0, 0, 0);
                for_each_tensor(&c, category, |role, spec| {
                    assert_eq!(role_id(role, p, &c), spec.id as usize, "{role:?}");
                    seen += usize::from(role == Role::SegEmb);
                    canvas += usize::from(role == Role::CanvasW);
                    aligned += usize::from(role == Role::AlignW);
                });
                assert_eq!(aligned, usize::from(c.aligned));
                assert_eq!(seen, usize::from(c.retrieves()));
                assert_eq!(canvas, usize::from(c.canvas));
            }
        }
    }
}
