//! Fuzzes detokenisation: any token stream of any category decodes to a
//! graph or a typed error, and a decoded graph re-encodes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::tokens::{ProcCodec, Token};

fuzz_target!(|data: &[u8]| {
    if data.is_empty() {
        return;
    }
    let category = Category::ALL[data[0] as usize % Category::ALL.len()];
    let stream: Vec<Token> = data[1..].chunks(2).map(|c| u16::from_le_bytes([c[0], *c.get(1).unwrap_or(&0)]) % 200).collect();
    let mut codec = Box::new(ProcCodec::new());
    let mut graph = Box::new(ProcGraph::new(category));
    if codec.decode(category, &stream, &mut graph).is_ok() {
        let mut out = vec![0; stream.len() + 16];
        let n = codec.encode(&graph, category.default_order(), &mut out).expect("a decoded graph encodes");
        assert!(n > 0);
    }
});
