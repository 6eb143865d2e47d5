//! Dataset samples: a seed is a sample (DESIGN §6). Train seeds 0–9499,
//! validation 9500–9599, test 9600–9999, per category. A sample's graph,
//! asset and picture all follow from its category and seed.

use std::ops::Range;
use std::path::Path;

use anyhow::{bail, Result};
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::rng::Rng;
use procgen3d_core::tokens::Vocab;

use crate::graph_io::{write_graph, GraphFile};
use crate::mesh::{decode, DecodeOptions};
use crate::render::{render, Render, RenderOptions};
use crate::token_io::{stream_to_text, tokenize};
use crate::{fsio, imageio};

/// A dataset split.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// Seeds 0–9499.
    Train,
    /// Seeds 9500–9599.
    Val,
    /// Seeds 9600–9999.
    Test,
}

impl Split {
    /// The seeds of the split.
    pub fn seeds(self) -> Range<u64> {
        match self {
            Split::Train => 0..9500,
            Split::Val => 9500..9600,
            Split::Test => 9600..10_000,
        }
    }

    /// Parses `train`, `val` or `test`.
    pub fn from_name(name: &str) -> Option<Split> {
        match name {
            "train" => Some(Split::Train),
            "val" => Some(Split::Val),
            "test" => Some(Split::Test),
            _ => None,
        }
    }
}

/// Sub-stream of a seed that drives its picture (background, light, colour).
const RENDER_STREAM: u64 = 0x5245_4E44;

/// One sample: its graph and its picture.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Category.
    pub category: Category,
    /// Seed.
    pub seed: u64,
    /// Ground-truth graph.
    pub graph: Box<ProcGraph>,
    /// The rendered input picture with its mask.
    pub image: Render,
}

/// Builds the sample of `category` and `seed` at `size`×`size`.
pub fn sample(category: Category, seed: u64, size: u32) -> Result<Sample> {
    let graph = crate::generators::sample(category, seed)?;
    let mesh = decode(&graph, &DecodeOptions::auto());
    let opts = RenderOptions::random(&mut Rng::derive(seed, RENDER_STREAM), size);
    let image = render(&mesh, &opts);
    Ok(Sample {
        category,
        seed,
        graph,
        image,
    })
}

/// Writes `<seed>.png` (image), `<seed>_mask.png`, `<seed>.json` (graph) and
/// `<seed>.tokens` (S(G)) into `dir`.
pub fn write_sample(dir: &Path, s: &Sample) -> Result<()> {
    let stem = format!("{:05}", s.seed);
    let size = s.image.size;
    imageio::write_rgb(&dir.join(format!("{stem}.png")), size, size, &s.image.rgb)?;
    imageio::write_mask(&dir.join(format!("{stem}_mask.png")), size, &s.image.mask())?;
    let mut file = GraphFile::new(s.graph.clone());
    file.meta.insert("seed".into(), s.seed.into());
    file.meta.insert(
        "generator".into(),
        concat!("procgen3d ", env!("CARGO_PKG_VERSION")).into(),
    );
    write_graph(&dir.join(format!("{stem}.json")), &file)?;
    let stream = tokenize(&s.graph, s.category.default_order())?;
    let text = stream_to_text(&Vocab::of_category(s.category), &stream);
    fsio::write_atomic(&dir.join(format!("{stem}.tokens")), text.as_bytes())
}

/// The seeds `generate` uses: `count` seeds of `split` from offset `first`.
pub fn seeds(split: Split, first: u64, count: u64) -> Result<Range<u64>> {
    let r = split.seeds();
    let start = r.start + first;
    if start + count > r.end {
        bail!(
            "the {:?} split has seeds {}..{}: {count} samples from offset {first} do not fit",
            split,
            r.start,
            r.end
        );
    }
    Ok(start..start + count)
}
