//! Training data on the fly from the generators: a seed is a sample, and a
//! *variant* of it re-renders the same graph with another background, light
//! and colour jitter (and, for trees, bare or leafy), so image and graph stay
//! aligned while the pictures vary.

use procgen3d_core::graph::Category;
use procgen3d_core::rng::Rng;

use super::model::Sequence;
use crate::mesh::{decode, DecodeOptions};
use crate::render::{render, RenderOptions};
use crate::token_io::tokenize;

/// Sub-stream for augmentation renders.
const AUGMENT: u64 = 0x4155_4745;

/// The training sequence of `seed`, rendered as `variant` (0 = the dataset's
/// own picture).
pub fn sequence(category: Category, seed: u64, variant: u64) -> anyhow::Result<Sequence> {
    let graph = crate::generators::sample(category, seed)?;
    let stream = tokenize(&graph, category.default_order())?;
    let p = category.schema().tokens_per_edge();
    let edges = stream.chunks(p + 1).map(|c| c[..p].to_vec()).collect();
    let image = if variant == 0 {
        crate::dataset::sample(category, seed, 128)?.image
    } else {
        let mut rng = Rng::derive(seed ^ AUGMENT, variant);
        let leafy = matches!(category, Category::Tree | Category::LeafyTree) && rng.chance(0.5);
        let mesh = decode(
            &graph,
            &DecodeOptions {
                leaves: if category.is_plant() && category != Category::Cactus && category != Category::Pine {
                    Some(leafy)
                } else {
                    None
                },
            },
        );
        render(&mesh, &RenderOptions::random(&mut rng, 128))
    };
    Ok(Sequence::new(
        image.model_input().into_iter().flatten().collect(),
        edges,
    ))
}
