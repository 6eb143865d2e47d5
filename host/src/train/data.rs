//! Training data on the fly from the generators: a seed is a sample, and a
//! *variant* of it re-renders the same graph with another background, light
//! and colour jitter (and, for trees, bare or leafy), so image and graph stay
//! aligned while the pictures vary. A retrieval-augmented prior's
//! sequences also read their nearest other bank sample ([`Neighbours`]).

use procgen3d_core::graph::Category;
use procgen3d_core::retrieval::Bank;
use procgen3d_core::rng::Rng;
use procgen3d_core::tokens::{Order, Token};

use super::model::Sequence;
use crate::dataset::Split;
use crate::mesh::{decode, DecodeOptions};
use crate::render::{render, RenderOptions};
use crate::token_io::tokenize;

/// Sub-stream for augmentation renders.
const AUGMENT: u64 = 0x4155_4745;

/// Which of the picture's channels a model reads: the shipped models read
/// the masked colour picture; the mask alone is the paper's ablation of the
/// input (issue 24).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Picture {
    /// Colour inside the mask, and the mask (the model input's four channels).
    Rgbm,
    /// The mask channel only: colour zeroed in every sequence, and the patch
    /// projection's colour columns held at zero ([`FloatModel::blind_to_colour`]),
    /// so the exported model ignores colour whatever picture it is given.
    ///
    /// [`FloatModel::blind_to_colour`]: crate::nn::FloatModel::blind_to_colour
    Mask,
}

impl Picture {
    /// The name `train --picture` takes and checkpoints store.
    pub const fn name(self) -> &'static str {
        match self {
            Picture::Rgbm => "rgbm",
            Picture::Mask => "mask",
        }
    }

    /// Parses [`Picture::name`].
    pub fn from_name(name: &str) -> Option<Picture> {
        match name {
            "rgbm" => Some(Picture::Rgbm),
            "mask" => Some(Picture::Mask),
            _ => None,
        }
    }
}

/// What a training sequence is made of besides its seed: the order its
/// edges are listed in and the picture channels it shows. The shipped
/// models train on [`Form::shipped`]; the others are the paper's
/// ablations (DFS against BFS, colour against the mask alone).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Form {
    /// Edge order of the token stream.
    pub order: Order,
    /// Picture channels.
    pub picture: Picture,
}

impl Form {
    /// The category's own order ([`Category::default_order`]) and the
    /// colour picture.
    pub const fn shipped(category: Category) -> Form {
        Form {
            order: category.default_order(),
            picture: Picture::Rgbm,
        }
    }
}

/// The training sequence of `seed`, rendered as `variant` (0 = the dataset's
/// own picture), in the shipped form.
pub fn sequence(category: Category, seed: u64, variant: u64) -> anyhow::Result<Sequence> {
    sequence_as(category, seed, variant, Form::shipped(category))
}

/// The training sequence of `seed`, rendered as `variant`, in `form`.
pub fn sequence_as(category: Category, seed: u64, variant: u64, form: Form) -> anyhow::Result<Sequence> {
    let graph = crate::generators::sample(category, seed)?;
    let stream = tokenize(&graph, form.order)?;
    let p = category.schema().tokens_per_edge();
    let edges = stream.chunks(p + 1).map(|c| c[..p].to_vec()).collect();
    let tree = matches!(category, Category::Tree | Category::LeafyTree);
    // What draws the picture: the dataset's own, or for a variant a random
    // render — for the tree model bare or leafy, the variant stream's first
    // draw (the kind also picks the bank a neighbour comes from).
    let (image, rendered) = if variant == 0 {
        (crate::dataset::sample(category, seed, 128)?.image, category)
    } else {
        let mut rng = Rng::derive(seed ^ AUGMENT, variant);
        let leafy = tree && rng.chance(0.5);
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
        let rendered = match (tree, leafy) {
            (true, true) => Category::LeafyTree,
            (true, false) => Category::Tree,
            _ => category,
        };
        (render(&mesh, &RenderOptions::random(&mut rng, 128)), rendered)
    };
    let mut input = image.model_input();
    if form.picture == Picture::Mask {
        for px in &mut input {
            px[..3].fill(0);
        }
    }
    let mut seq = Sequence::new(input.into_iter().flatten().collect(), edges);
    seq.rendered = Some(rendered);
    Ok(seq)
}

/// Sub-stream of the neighbour-drop draws.
const NEIGHBOUR_DROP: u64 = 0x4E31_6842;

/// The retrieval banks a retrieval-augmented prior trains with (see
/// `procgen3d_core::model::decoder`): each sequence reads the bank sample whose reduced mask best matches its
/// picture — never its own entry — so training sees what a reconstruction
/// sees, a near but different graph.
#[derive(Clone)]
pub struct Neighbours {
    /// The bank files' bytes: one per category the model's pictures come
    /// in (the tree model: `tree` and `leafy_tree`, the same graphs with
    /// bare and leafy masks); a picture reads the bank of its own kind, or
    /// the first where none is.
    pub banks: Vec<crate::bank::BankBytes>,
    /// Share of sequences (0–1) trained with no neighbour, so the model also
    /// decodes without a bank.
    pub drop: f64,
    /// Share of the sequences with a neighbour (0–1) whose neighbour is
    /// their own graph, disturbed ([`disturbed`]) instead of the nearest
    /// other bank sample: the model then sees neighbours that fit the
    /// picture closely and learns to copy them, correcting what the
    /// picture contradicts.
    pub own: f64,
    /// How far an own neighbour is also warped as a whole ([`disturbed`]:
    /// each axis scaled by up to this share and shifted), so that it
    /// differs from the picture's graph as retrieved neighbours do — in
    /// span, height and place — rather than by a few bins here and there.
    pub warp: f64,
}

impl std::fmt::Debug for Neighbours {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sources: Vec<&str> = self.banks.iter().map(|b| b.source.as_str()).collect();
        write!(
            f,
            "Neighbours {{ banks: {sources:?}, drop: {}, own: {}, warp: {} }}",
            self.drop, self.own, self.warp
        )
    }
}

impl Neighbours {
    /// The edges (p tokens each) of the bank sample nearest to `image` (a
    /// model input), leaving out training seed `own`'s entry (the bank holds
    /// the first training samples, entry i being seed i).
    pub fn nearest(bank: &Bank<'_>, image: &[u8], own: Option<u64>) -> Vec<Vec<Token>> {
        let train = Split::Train.seeds();
        let exclude = own
            .filter(|s| train.contains(s))
            .map(|s| (s - train.start) as usize)
            .filter(|&i| i < bank.len());
        let Some(m) = crate::bank::nearest(bank, image, exclude) else {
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
        self.attach_dropping(category, seqs, seeds, step, self.drop, self.own)
    }

    /// [`Neighbours::attach`] with no sequence left without its neighbour
    /// (validation).
    pub fn attach_all(&self, category: Category, seqs: &mut [Sequence], seeds: &[u64]) -> anyhow::Result<()> {
        self.attach_dropping(category, seqs, seeds, 0, 0.0, 0.0)
    }

    fn attach_dropping(
        &self,
        category: Category,
        seqs: &mut [Sequence],
        seeds: &[u64],
        step: u64,
        drop: f64,
        own: f64,
    ) -> anyhow::Result<()> {
        let banks = self.parsed(category)?;
        for (i, (s, &seed)) in seqs.iter_mut().zip(seeds).enumerate() {
            let mut rng = Rng::derive(NEIGHBOUR_DROP ^ step, i as u64);
            if rng.chance(drop) {
                continue;
            }
            // Drawn only where asked, so that runs without it draw as before.
            if own > 0.0 && rng.chance(own) {
                s.neighbour = disturbed(category, &s.edges, self.warp, &mut rng);
                continue;
            }
            let kind = s.rendered.unwrap_or(category);
            let bank = banks.iter().find(|b| b.category() == kind).or(banks.first());
            if let Some(bank) = bank {
                s.neighbour = Neighbours::nearest(bank, &s.image, Some(seed));
            }
        }
        Ok(())
    }

    /// Every bank, checked to be of the model's family (`category`'s).
    pub fn parsed(&self, category: Category) -> anyhow::Result<Vec<Bank<'_>>> {
        self.banks
            .iter()
            .map(|b| {
                let bank = Bank::parse(&b.bytes, None).map_err(|e| anyhow::anyhow!("{}: {e}", b.source))?;
                if bank.category().model_family() != category.model_family() {
                    anyhow::bail!(
                        "{}: a {} bank cannot train a {} model",
                        b.source,
                        bank.category().name(),
                        category.name()
                    );
                }
                Ok(bank)
            })
            .collect()
    }
}

/// A graph's edges (p tokens each) disturbed as a near neighbour: with
/// `warp` > 0 first warped as a whole — each coordinate axis scaled about
/// the grid's centre by a factor drawn from [1 − warp, 1 + warp] and
/// shifted by up to `warp` · BINS / 4 bins — then half of the vertices
/// moved, each coordinate by up to [`OWN_SHIFT`] bins (clamped to the
/// grid), every edge kept in its place (so that edge t of the neighbour is
/// the graph's edge t, as an aligned input reads it). A vertex moves the
/// same in every edge it ends, so the neighbour's vertices still meet.
/// With `warp` 0 nothing is drawn for it (runs without it draw as before).
pub fn disturbed(category: Category, edges: &[Vec<Token>], warp: f64, rng: &mut Rng) -> Vec<Vec<Token>> {
    use procgen3d_core::graph::{Attr, BINS};
    use std::collections::HashMap;
    let schema = category.schema();
    let n = schema.node_attrs.len();
    let axis = |j: usize| match schema.node_attrs[j % n] {
        Attr::X => Some(0),
        Attr::Y => Some(1),
        Attr::Z => Some(2),
        _ => None,
    };
    let is_coord = |j: usize| axis(j).is_some();
    // Per axis: (scale, shift in bins); the identity without a warp.
    let mut affine = [(1.0f64, 0.0f64); 3];
    if warp > 0.0 {
        for a in &mut affine {
            *a = (
                rng.uniform(1.0 - warp, 1.0 + warp),
                rng.uniform(-warp, warp) * BINS as f64 / 4.0,
            );
        }
    }
    let centre = (BINS as f64 - 1.0) / 2.0;
    let warped = |j: usize, t: Token| -> i32 {
        match axis(j) {
            Some(a) if warp > 0.0 => {
                let (s, sh) = affine[a];
                ((f64::from(t) - centre) * s + centre + sh).round() as i32
            }
            _ => i32::from(t),
        }
    };
    let mut shifts: HashMap<Vec<Token>, Vec<i32>> = HashMap::new();
    let mut out = Vec::with_capacity(edges.len());
    for e in edges {
        if e.len() < 2 * n {
            continue;
        }
        let mut d = e.clone();
        for end in 0..2 {
            let key = e[end * n..(end + 1) * n].to_vec();
            let shift = shifts
                .entry(key)
                .or_insert_with(|| {
                    let moves = rng.chance(0.5);
                    (0..n)
                        .map(|_| {
                            let k = rng.range(0, 2 * OWN_SHIFT + 1) as i32 - OWN_SHIFT as i32;
                            if moves {
                                k
                            } else {
                                0
                            }
                        })
                        .collect()
                })
                .clone();
            for (k, &sh) in shift.iter().enumerate() {
                let j = end * n + k;
                if is_coord(j) {
                    d[j] = (warped(j, d[j]) + sh).clamp(0, BINS as i32 - 1) as Token;
                }
            }
        }
        out.push(d);
    }
    out
}

/// Most bins a disturbed neighbour's vertex coordinate moves ([`disturbed`]).
pub const OWN_SHIFT: u32 = 4;

#[cfg(test)]
mod tests {
    use super::*;

    /// A sequence's form is its token order and its picture's channels:
    /// the BFS stream is the tokenizer's BFS stream, the mask-only picture
    /// the colour picture with its colour zeroed, and the shipped form is
    /// what `sequence` gives.
    #[test]
    fn a_sequence_takes_its_form() {
        let (c, seed) = (Category::Tree, 7);
        let shipped = sequence(c, seed, 0).unwrap();
        let same = sequence_as(c, seed, 0, Form::shipped(c)).unwrap();
        assert_eq!((&shipped.image, &shipped.edges), (&same.image, &same.edges));
        let bfs = sequence_as(
            c,
            seed,
            0,
            Form {
                order: Order::Bfs,
                ..Form::shipped(c)
            },
        )
        .unwrap();
        let p = c.schema().tokens_per_edge();
        let stream = tokenize(&crate::generators::sample(c, seed).unwrap(), Order::Bfs).unwrap();
        let edges: Vec<Vec<Token>> = stream.chunks(p + 1).map(|e| e[..p].to_vec()).collect();
        assert_eq!(bfs.edges, edges);
        assert_ne!(bfs.edges, shipped.edges);
        assert_eq!(bfs.image, shipped.image);
        let mask = sequence_as(
            c,
            seed,
            3,
            Form {
                picture: Picture::Mask,
                ..Form::shipped(c)
            },
        )
        .unwrap();
        let colour = sequence(c, seed, 3).unwrap();
        assert_eq!(mask.edges, colour.edges);
        for (m, px) in mask.image.chunks_exact(4).zip(colour.image.chunks_exact(4)) {
            assert_eq!(m, [0, 0, 0, px[3]]);
        }
        assert!(colour.image.chunks_exact(4).any(|px| px[..3] != [0, 0, 0]));
    }

    /// A tree picture reads the bank of its kind: bare pictures the tree
    /// bank, leafy ones the leafy bank (the same graphs, other masks); the
    /// neighbour is never the sequence's own entry; a bank of another family
    /// is refused.
    #[test]
    fn a_tree_picture_reads_the_bank_of_its_kind() {
        let build = |c: Category| crate::bank::BankBytes {
            bytes: crate::bank::build(c, 12, 32).unwrap(),
            source: c.name().to_string(),
        };
        let nb = Neighbours {
            banks: vec![build(Category::Tree), build(Category::LeafyTree)],
            drop: 0.0,
            own: 0.0,
            warp: 0.0,
        };
        let banks = nb.parsed(Category::Tree).unwrap();
        let (mut bare, mut leafy) = (0, 0);
        for (seed, variant) in [(3u64, 0u64), (3, 1), (3, 2), (3, 3), (3, 4), (3, 5)] {
            let mut seqs = vec![sequence(Category::Tree, seed, variant).unwrap()];
            nb.attach(Category::Tree, &mut seqs, &[seed], 0).unwrap();
            let kind = seqs[0].rendered.unwrap();
            let bank = banks.iter().find(|b| b.category() == kind).unwrap();
            assert_eq!(seqs[0].neighbour, Neighbours::nearest(bank, &seqs[0].image, Some(seed)));
            assert!(!seqs[0].neighbour.is_empty());
            let own: Vec<Token> = bank.tokens(seed as usize).iter().map(|&t| t as Token).collect();
            let p = Category::Tree.schema().tokens_per_edge();
            let first: Vec<Token> = own[..p].to_vec();
            assert!(seqs[0].neighbour.len() != own.len() / (p + 1) || seqs[0].neighbour[0] != first);
            match kind {
                Category::Tree => bare += 1,
                _ => leafy += 1,
            }
        }
        assert!(bare > 0 && leafy > 0, "bare {bare}, leafy {leafy}");
        let cactus = Neighbours {
            banks: vec![build(Category::Cactus)],
            drop: 0.0,
            own: 0.0,
            warp: 0.0,
        };
        assert!(cactus.parsed(Category::Tree).is_err());
    }

    /// A disturbed neighbour keeps every edge in place and every slot but
    /// vertex coordinates; it moves a vertex the same wherever it ends an
    /// edge, by at most OWN_SHIFT bins, and moves some; warped, it moves
    /// vertices alike too, and some farther than the local moves reach.
    #[test]
    fn a_disturbed_neighbour_moves_vertices_and_keeps_edges() {
        use procgen3d_core::graph::Attr;
        for (category, warp) in Category::ALL.into_iter().flat_map(|c| [(c, 0.0), (c, 0.15)]) {
            let seq = sequence(category, 11, 0).unwrap();
            let d = disturbed(category, &seq.edges, warp, &mut Rng::new(3));
            let mut far = 0;
            assert_eq!(d.len(), seq.edges.len());
            let schema = category.schema();
            let n = schema.node_attrs.len();
            let mut moved = std::collections::HashMap::new();
            let mut changed = 0;
            for (e, f) in seq.edges.iter().zip(&d) {
                for j in 0..e.len() {
                    let coord = j < 2 * n && matches!(schema.node_attrs[j % n], Attr::X | Attr::Y | Attr::Z);
                    let delta = i32::from(f[j]) - i32::from(e[j]);
                    if !coord {
                        assert_eq!(delta, 0, "{} slot {j}", category.name());
                        continue;
                    }
                    if warp == 0.0 {
                        assert!(delta.unsigned_abs() <= OWN_SHIFT);
                    }
                    far += usize::from(delta.unsigned_abs() > OWN_SHIFT);
                    changed += usize::from(delta != 0);
                    let key = (e[(j / n) * n..(j / n + 1) * n].to_vec(), j % n);
                    let new = f[j];
                    assert_eq!(
                        *moved.entry(key).or_insert(new),
                        new,
                        "a vertex moves alike in every edge"
                    );
                }
            }
            assert!(changed > 0, "{}", category.name());
            assert_eq!(far > 0, warp > 0.0, "{} warp {warp}", category.name());
        }
    }
}
