//! Retrieval banks: building and reading the files that
//! [`procgen3d_core::retrieval::Bank`] borrows (`procgen3d bank` writes one;
//! `eval --bank-file` reads it).
//!
//! A bank holds the first `count` training samples of a category: each
//! sample's rendered model input reduced to a `side × side` mask with
//! [`reduce_input`], and its token stream in the category's default order
//! (or, for a model trained in the other order, that one: [`build_in`]).

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::retrieval::{bank_crc, reduce_input, side_ok, words_for, Bank, BankFile, BANK_MAGIC, BANK_VERSION};
use procgen3d_core::tokens::{Order, Token};
use rayon::prelude::*;

use crate::dataset::{self, Split};
use crate::eval::RENDER_SIDE;

/// The reduced-mask side banks are built with unless told otherwise: the
/// full model input, so retrieval compares the very masks it always did
/// (see BENCHMARKS.md for what smaller sides cost in retrieval quality).
pub const DEFAULT_SIDE: usize = 128;

/// One sample's bank entry: reduced mask words and tokens.
fn entry(category: Category, seed: u64, side: usize, order: Order) -> Result<(Vec<u64>, Vec<u8>)> {
    let s = dataset::sample(category, seed, RENDER_SIDE)?;
    let input: Vec<u8> = s.image.model_input().into_iter().flatten().collect();
    let mut mask = vec![0u64; words_for(side)];
    reduce_input(&input, side, &mut mask)
        .ok_or_else(|| anyhow!("mask side {side} is not a power of two from 8 to 128"))?;
    let stream = crate::token_io::tokenize(&s.graph, order).map_err(|e| anyhow!("training seed {seed}: {e}"))?;
    let tokens = stream
        .iter()
        .map(|&t| u8::try_from(t).map_err(|_| anyhow!("training seed {seed}: token {t} does not fit a byte")))
        .collect::<Result<Vec<u8>>>()?;
    Ok((mask, tokens))
}

/// The bank file of the first `count` training samples of `category`, masks
/// reduced to `side × side`, streams in the category's default order.
pub fn build(category: Category, count: usize, side: usize) -> Result<Vec<u8>> {
    build_in(category, count, side, category.default_order())
}

/// [`build`] with the streams in `order`: the bank of a model trained in
/// another order than its category's (`train --order`), whose search copies
/// its neighbour edge by edge and so must read it in the model's order.
pub fn build_in(category: Category, count: usize, side: usize, order: Order) -> Result<Vec<u8>> {
    if !side_ok(side) {
        bail!("--side {side}: must be 8, 16, 32, 64 or 128");
    }
    let seeds: Vec<u64> = Split::Train.seeds().take(count).collect();
    let bar = crate::progress::bar(seeds.len() as u64, &format!("bank {}", category.name()));
    let entries = seeds
        .par_iter()
        .map(|&s| {
            let e = entry(category, s, side, order);
            bar.inc(1);
            e
        })
        .collect::<Result<Vec<_>>>()?;
    bar.finish_and_clear();
    let (mut masks, mut offsets, mut tokens) = (Vec::new(), Vec::new(), Vec::new());
    offsets.extend_from_slice(&0u32.to_le_bytes());
    for (mask, stream) in &entries {
        masks.extend(mask.iter().flat_map(|w| w.to_le_bytes()));
        tokens.extend_from_slice(stream);
        offsets.extend_from_slice(&(tokens.len() as u32).to_le_bytes());
    }
    let file = BankFile {
        magic: BANK_MAGIC,
        version: BANK_VERSION,
        category,
        side: side as u16,
        count: entries.len() as u32,
        masks: &masks,
        offsets: &offsets,
        tokens: &tokens,
        crc: bank_crc(&masks, &offsets, &tokens),
    };
    Ok(postcard::to_stdvec(&file)?)
}

/// A bank's bytes and what to call them in messages: a file's, or one
/// built in memory; [`Bank::parse`] them once with [`BankBytes::parse`].
#[derive(Clone)]
pub struct BankBytes {
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// Its path, or "the built retrieval bank".
    pub source: String,
}

impl BankBytes {
    /// Reads a bank file (checked when parsed).
    pub fn read(path: &Path) -> Result<BankBytes> {
        let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read the bank", path.display()))?;
        Ok(BankBytes {
            bytes,
            source: path.display().to_string(),
        })
    }

    /// The bank of `category` in these bytes; the error names their source.
    pub fn parse(&self, category: Category) -> Result<Bank<'_>> {
        Bank::parse(&self.bytes, Some(category)).map_err(|e| anyhow!("{}: {e}", self.source))
    }
}

/// The graph of bank sample `index`.
pub fn graph(bank: &Bank<'_>, index: usize) -> Result<Box<ProcGraph>> {
    crate::token_io::detokenize(bank.category(), &stream(bank, index)).map_err(|e| anyhow!("bank sample {index}: {e}"))
}

/// The token stream of bank sample `index` (empty past the end).
pub fn stream(bank: &Bank<'_>, index: usize) -> Vec<Token> {
    bank.tokens(index).iter().map(|&t| t as Token).collect()
}

/// The bank sample nearest to a model input (128×128×4 bytes), and its IoU;
/// `exclude` leaves one entry out (a training sample's own).
pub fn nearest(bank: &Bank<'_>, input: &[u8], exclude: Option<usize>) -> Option<procgen3d_core::retrieval::Match> {
    let mut query = vec![0u64; words_for(bank.side())];
    reduce_input(input, bank.side(), &mut query)?;
    bank.nearest(&query, exclude)
}
