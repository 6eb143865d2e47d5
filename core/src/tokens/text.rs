//! The text form of a token stream: the interchange format of the CLI, the
//! golden files and the firmware's output.
//!
//! Tokens are separated by single spaces; attribute tokens are written as
//! their decimal ids, the specials as `<&>`, `<BOS>` and `<EOS>`. A reader
//! also accepts the specials' decimal ids. Example (a tree edge, then the end):
//! `64 0 64 64 9 66 <EOS>`.

use core::fmt;

use super::{Token, Vocab};

/// The written form of a special token, `None` for attribute tokens.
pub fn special_name(vocab: &Vocab, token: Token) -> Option<&'static str> {
    if token == vocab.sep() {
        Some("<&>")
    } else if token == vocab.bos() {
        Some("<BOS>")
    } else if token == vocab.eos() {
        Some("<EOS>")
    } else {
        None
    }
}

/// Writes `stream` in text form (no trailing newline).
pub fn write_stream<W: fmt::Write>(vocab: &Vocab, stream: &[Token], w: &mut W) -> fmt::Result {
    for (i, &t) in stream.iter().enumerate() {
        if i > 0 {
            w.write_char(' ')?;
        }
        match special_name(vocab, t) {
            Some(name) => w.write_str(name)?,
            None => write!(w, "{t}")?,
        }
    }
    Ok(())
}

/// Reads one word of the text form; `None` when it is neither a special's
/// name nor a decimal id inside the vocabulary.
pub fn parse_word(vocab: &Vocab, word: &str) -> Option<Token> {
    match word {
        "<&>" => Some(vocab.sep()),
        "<BOS>" => Some(vocab.bos()),
        "<EOS>" => Some(vocab.eos()),
        _ => {
            let t: Token = word.parse().ok()?;
            ((t as usize) < vocab.size()).then_some(t)
        }
    }
}
