//! Fuzzes the graph JSON reader (`mesh`, `tokenize`, `silhouette` read it
//! from untrusted files): any text gives a graph or a field error, never a
//! panic; a graph read writes back to JSON that reads as the same graph, and
//! decodes into a mesh.
#![no_main]

use libfuzzer_sys::fuzz_target;
use procgen3d::graph_io::{graph_to_json, parse_graph_json};
use procgen3d::mesh::{decode, DecodeOptions};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(file) = parse_graph_json(text) else { return };
    let again = parse_graph_json(&graph_to_json(&file)).expect("a written graph reads back");
    assert_eq!(again.graph, file.graph, "the JSON round trip changed the graph");
    let _ = decode(&file.graph, &DecodeOptions::auto());
});
