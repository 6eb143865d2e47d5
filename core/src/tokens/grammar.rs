//! The per-slot grammar: which tokens each position of an edge may hold.
//!
//! Slot `j < p` holds one attribute: a continuous one takes a bin in
//! `[0, 128)`, an n-class categorical one takes `[128, 128 + n)`. Slot `p`,
//! after the edge, takes `<&>` or `<EOS>`. A sampler that draws only from
//! these ranges, with the connectivity rule of [`crate::tokens::Codec`] on the
//! first endpoint, always produces a stream that detokenises.

use core::ops::Range;

use super::{class_token, Token, Vocab, BIN_RANGE};
use crate::graph::Schema;

/// What slot `slot` of an edge may hold under `schema`; `None` for the
/// separator slot `p` (see [`separator_legal`]) and beyond.
pub fn slot_range(schema: &Schema, slot: usize) -> Option<Range<Token>> {
    let attr = schema.slot_attr(slot)?;
    Some(match attr.classes() {
        None => BIN_RANGE,
        Some(n) => class_token(0)..class_token(n),
    })
}

/// Whether `token` is legal in slot `slot` (`slot == p` is the separator).
pub fn is_legal(schema: &Schema, slot: usize, token: Token) -> bool {
    let vocab = Vocab::of(schema);
    if slot == vocab.tokens_per_edge {
        return separator_legal(&vocab, token);
    }
    slot_range(schema, slot).is_some_and(|r| r.contains(&token))
}

/// Whether `token` may follow a complete edge: `<&>` or `<EOS>`.
pub fn separator_legal(vocab: &Vocab, token: Token) -> bool {
    token == vocab.sep() || token == vocab.eos()
}

/// Writes the legality of every token id in slot `slot` into `mask`
/// (`mask.len()` should be the vocabulary size; extra entries are cleared).
pub fn fill_mask(schema: &Schema, slot: usize, mask: &mut [bool]) {
    for (t, m) in mask.iter_mut().enumerate() {
        *m = t <= Token::MAX as usize && is_legal(schema, slot, t as Token);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Category;

    #[test]
    fn ranges_follow_the_schema() {
        let s = Category::Bridge.schema();
        let v = Vocab::of(s);
        assert_eq!(v.tokens_per_edge, 11);
        assert_eq!(slot_range(s, 0), Some(0..128));
        assert_eq!(slot_range(s, 3), Some(128..138)); // node type, 10 classes
        assert_eq!(slot_range(s, 8), Some(128..130)); // force sign
        assert_eq!(slot_range(s, 9), Some(128..142)); // member type, 14 classes
        assert_eq!(slot_range(s, 11), None);
        assert!(is_legal(s, 11, v.eos()) && is_legal(s, 11, v.sep()));
        assert!(!is_legal(s, 11, v.bos()) && !is_legal(s, 11, 5));
        let mut mask = [false; 160];
        fill_mask(s, 10, &mut mask);
        assert_eq!(mask.iter().filter(|&&m| m).count(), 2);
        assert!(mask[128] && mask[129]);
    }
}
