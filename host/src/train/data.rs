//! Training data on the fly from the generators: a seed is a sample, and a
//! *variant* of it re-renders the same graph with another background, light
//! and colour jitter (and, for trees, bare or leafy), so image and graph stay
//! aligned while the pictures vary. A retrieval-augmented prior's
//! sequences also read their nearest other bank sample ([`Neighbours`]).

use procgen3d_core::graph::Category;
use procgen3d_core::retrieval::{reduce_input, words_for, Bank};
use procgen3d_core::rng::Rng;
use procgen3d_core::tokens::Token;

use super::model::Sequence;
use crate::dataset::Split;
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

/// Sub-stream of the neighbour-drop draws.
const NEIGHBOUR_DROP: u64 = 0x4E31_6842;

/// The retrieval bank a retrieval-augmented prior trains with (see `procgen3d_core::model::decoder`):
/// each sequence reads the bank sample whose reduced mask best matches its
/// picture — never its own entry — so training sees what a reconstruction
/// sees, a near but different graph.
#[derive(Clone)]
pub struct Neighbours {
    /// The bank file's bytes.
    pub bank: crate::bank::BankBytes,
    /// Share of sequences (0–1) trained with no neighbour, so the model also
    /// decodes without a bank.
    pub drop: f64,
}

impl std::fmt::Debug for Neighbours {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Neighbours {{ bank: {}, drop: {} }}", self.bank.source, self.drop)
    }
}

impl Neighbours {
    /// The edges (p tokens each) of the bank sample nearest to `image` (a
    /// model input), leaving out training seed `own`'s entry (the bank holds
    /// the first training samples, entry i being seed i).
    pub fn nearest(bank: &Bank<'_>, image: &[u8], own: Option<u64>) -> Vec<Vec<Token>> {
        let mut query = vec![0u64; words_for(bank.side())];
        if reduce_input(image, bank.side(), &mut query).is_none() {
            return Vec::new();
        }
        let train = Split::Train.seeds();
        let exclude = own
            .filter(|s| train.contains(s))
            .map(|s| (s - train.start) as usize)
            .filter(|&i| i < bank.len());
        let Some(m) = bank.nearest(&query, exclude) else {
            return Vec::new();
        };
        let p = bank.category().schema().tokens_per_edge();
        bank.tokens(m.index)
            .chunks(p + 1)
            .filter(|e| e.len() >= p)
            .map(|e| e[..p].iter().map(|&t| t as Token).collect())
            .collect()
    }

    /// Gives each of `seqs` (of training seeds `seeds`) its neighbour, but
    /// for a `drop` share drawn from the step and the sequence's place.
    pub fn attach(&self, category: Category, seqs: &mut [Sequence], seeds: &[u64], step: u64) -> anyhow::Result<()> {
        let bank = self.bank.parse(category)?;
        for (i, (s, &seed)) in seqs.iter_mut().zip(seeds).enumerate() {
            let mut rng = Rng::derive(NEIGHBOUR_DROP ^ step, i as u64);
            if !rng.chance(self.drop) {
                s.neighbour = Neighbours::nearest(&bank, &s.image, Some(seed));
            }
        }
        Ok(())
    }
}
