//! Token streams as text (see [`procgen3d_core::tokens::text`]), read and
//! written with errors that name the file and the word.

use std::path::Path;

use anyhow::{bail, Context, Result};
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::tokens::{text, Codec, Order, Token, Vocab};

/// The text form of `stream`, with a trailing newline.
pub fn stream_to_text(vocab: &Vocab, stream: &[Token]) -> String {
    let mut s = String::with_capacity(stream.len() * 4);
    // Writing into a String cannot fail.
    let _ = text::write_stream(vocab, stream, &mut s);
    s.push('\n');
    s
}

/// Parses the text form; `source` names the input in errors.
pub fn parse_stream(vocab: &Vocab, textual: &str, source: &str) -> Result<Vec<Token>> {
    let mut out = Vec::new();
    for (i, word) in textual.split_whitespace().enumerate() {
        match text::parse_word(vocab, word) {
            Some(t) => out.push(t),
            None => bail!(
                "{source}: word {} (`{word}`) is not a token: expected a number below {} or one of <&> <BOS> <EOS>",
                i + 1,
                vocab.size()
            ),
        }
    }
    Ok(out)
}

/// Reads a token stream file.
pub fn read_stream(vocab: &Vocab, path: &Path) -> Result<Vec<Token>> {
    let textual = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    parse_stream(vocab, &textual, &path.display().to_string())
}

/// `S(G)` of a graph in `order`.
pub fn tokenize(graph: &ProcGraph, order: Order) -> procgen3d_core::Result<Vec<Token>> {
    let mut codec = Box::new(Codec::new());
    let p = graph.schema().tokens_per_edge();
    let mut out = vec![0; graph.edges().len() * (p + 1) + 1];
    let len = codec.encode(graph, order, &mut out)?;
    out.truncate(len);
    Ok(out)
}

/// The graph of a stream.
pub fn detokenize(category: Category, stream: &[Token]) -> procgen3d_core::Result<Box<ProcGraph>> {
    let mut codec = Box::new(Codec::new());
    let mut graph = Box::new(ProcGraph::new(category));
    codec.decode(category, stream, &mut graph)?;
    Ok(graph)
}
