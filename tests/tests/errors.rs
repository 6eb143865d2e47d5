//! Every variant of the core's `Error` is reachable through the public API,
//! and each is reached here. `variant` has no wildcard arm, so a new variant
//! fails to compile until a case for it is added.

use procgen3d_core::graph::{Category, Edge, Graph, Node, ProcGraph};
use procgen3d_core::raster::Bitmask;
use procgen3d_core::tokens::{Codec, Order, ProcCodec, Token, Vocab};
use procgen3d_core::{Capacity, Error};

fn variant(e: &Error) -> usize {
    match e {
        Error::CapacityExceeded { .. } => 0,
        Error::IllegalToken { .. } => 1,
        Error::TruncatedEdge { .. } => 2,
        Error::MissingEos => 3,
        Error::TrailingTokens { .. } => 4,
        Error::EmptyGraph => 5,
        Error::Disconnected { .. } => 6,
        Error::NonFinite { .. } => 7,
        Error::NodeOutOfRange { .. } => 8,
        Error::SelfLoop { .. } => 9,
        Error::DuplicateEdge { .. } => 10,
        Error::AttributeOutOfRange { .. } => 11,
        Error::Malformed => 12,
        Error::MaskBuffer { .. } => 13,
        Error::MaskMismatch { .. } => 14,
    }
}
const VARIANTS: usize = 15;

fn node(x: f32, y: f32) -> Node {
    Node {
        pos: [x, y, 0.0],
        radius: 0.1,
        kind: 0,
    }
}

fn edge(a: u16, b: u16) -> Edge {
    Edge {
        a,
        b,
        ..Edge::default()
    }
}

fn graph(category: Category, nodes: &[Node], edges: &[Edge]) -> Box<ProcGraph> {
    let mut g = Box::new(ProcGraph::new(category));
    for &n in nodes {
        g.push_node(n).unwrap();
    }
    for &e in edges {
        g.push_edge(e).unwrap();
    }
    g
}

fn encode(g: &ProcGraph) -> Result<Vec<Token>, Error> {
    let mut codec = Box::new(ProcCodec::new());
    let mut out = vec![0; 4096];
    let n = codec.encode(g, Order::Dfs, &mut out)?;
    out.truncate(n);
    Ok(out)
}

fn decode(category: Category, stream: &[Token]) -> Result<Box<ProcGraph>, Error> {
    let mut codec = Box::new(ProcCodec::new());
    let mut g = Box::new(ProcGraph::new(category));
    codec.decode(category, stream, &mut g)?;
    Ok(g)
}

#[test]
fn every_error_variant_is_reached() {
    let v = Vocab::of_category(Category::Tree);
    let (sep, eos) = (v.sep(), v.eos());
    let e1 = [64, 10, 64, 64, 20, 64];
    let e2 = [64, 20, 64, 64, 30, 64];
    let far = [10, 10, 10, 12, 12, 12];
    let cat = |parts: &[&[Token]]| parts.concat();
    let mut reached = [false; VARIANTS];
    let mut expect = |r: Result<(), Error>, want: Error| {
        let e = r.expect_err("an error was expected");
        assert_eq!(e, want);
        assert!(!e.to_string().is_empty());
        reached[variant(&e)] = true;
    };

    // Postcard bytes that are not a graph.
    let mut read: Box<ProcGraph> = Box::new(ProcGraph::new(Category::Tree));
    expect(read.read_postcard(&[9, 200, 1]), Error::Malformed);

    // Mask buffers: too short, a side out of range, sides that differ.
    let mut words = [0u64; 256];
    expect(
        Bitmask::new(&mut words[..100], 128).map(|_| ()),
        Error::MaskBuffer { side: 128, words: 100 },
    );
    expect(
        Bitmask::new(&mut words, 0).map(|_| ()),
        Error::MaskBuffer { side: 0, words: 256 },
    );
    let mut other = [0u64; 64];
    let small = Bitmask::new(&mut other, 64).unwrap();
    let mut big = Bitmask::new(&mut words, 128).unwrap();
    expect(big.copy_from(&small), Error::MaskMismatch { side: 128, other: 64 });
    assert_eq!(
        Error::MaskBuffer { side: 128, words: 100 }.to_string(),
        "a 128×128 mask needs 256 words; its buffer has 100"
    );

    // Capacity: vertices, edges and output tokens.
    let mut tiny: Graph<2, 1> = Graph::new(Category::Tree);
    tiny.push_node(node(0.0, 0.0)).unwrap();
    tiny.push_node(node(0.0, 0.5)).unwrap();
    expect(
        tiny.push_node(node(0.1, 0.1)).map(|_| ()),
        Error::CapacityExceeded {
            what: Capacity::Nodes,
            limit: 2,
        },
    );
    tiny.push_edge(edge(0, 1)).unwrap();
    expect(
        tiny.push_edge(edge(1, 0)),
        Error::CapacityExceeded {
            what: Capacity::Edges,
            limit: 1,
        },
    );
    let mut small_out = [0 as Token; 6];
    expect(
        Codec::<2, 1>::new()
            .encode(&tiny, Order::Dfs, &mut small_out)
            .map(|_| ()),
        Error::CapacityExceeded {
            what: Capacity::Tokens,
            limit: 6,
        },
    );
    let mut decoded: Graph<2, 4> = Graph::new(Category::Tree);
    expect(
        Codec::<2, 4>::new().decode(Category::Tree, &cat(&[&e1, &[sep], &e2, &[eos]]), &mut decoded),
        Error::CapacityExceeded {
            what: Capacity::Nodes,
            limit: 2,
        },
    );

    // Stream grammar.
    expect(
        decode(Category::Tree, &[64, 10, 200]).map(|_| ()),
        Error::IllegalToken {
            at: 2,
            slot: 2,
            token: 200,
        },
    );
    let bridge_edge_with_bin_type: [Token; 11] = [10, 10, 10, 5, 20, 20, 20, 128, 128, 128, 128];
    expect(
        decode(Category::Bridge, &bridge_edge_with_bin_type).map(|_| ()),
        Error::IllegalToken {
            at: 3,
            slot: 3,
            token: 5,
        },
    );
    expect(
        decode(Category::Tree, &cat(&[&e1, &[v.bos()]])).map(|_| ()),
        Error::IllegalToken {
            at: 6,
            slot: 6,
            token: v.bos(),
        },
    );
    expect(
        decode(Category::Tree, &[64, 10, 64, eos]).map(|_| ()),
        Error::TruncatedEdge { at: 3 },
    );
    expect(
        decode(Category::Tree, &[64, 10, 64, sep, 1, 2]).map(|_| ()),
        Error::TruncatedEdge { at: 3 },
    );
    expect(
        decode(Category::Tree, &cat(&[&e1, &[sep]])).map(|_| ()),
        Error::TruncatedEdge { at: 7 },
    );
    expect(decode(Category::Tree, &e1).map(|_| ()), Error::MissingEos);
    expect(decode(Category::Tree, &[]).map(|_| ()), Error::MissingEos);
    expect(
        decode(Category::Tree, &cat(&[&e1, &[eos, 5]])).map(|_| ()),
        Error::TrailingTokens { at: 7 },
    );
    expect(decode(Category::Tree, &[eos]).map(|_| ()), Error::EmptyGraph);
    expect(
        decode(Category::Tree, &cat(&[&e1, &[sep], &far, &[eos]])).map(|_| ()),
        Error::Disconnected { node: 2 },
    );
    expect(
        decode(Category::Tree, &[64, 10, 64, 64, 10, 64, eos]).map(|_| ()),
        Error::SelfLoop { edge: 0 },
    );
    expect(
        decode(Category::Tree, &cat(&[&e1, &[sep], &e1, &[eos]])).map(|_| ()),
        Error::DuplicateEdge { edge: 1 },
    );

    // Graph validation.
    let pair = [node(0.0, 0.0), node(0.0, 0.5)];
    expect(
        encode(&graph(Category::Tree, &pair, &[])).map(|_| ()),
        Error::EmptyGraph,
    );
    expect(
        encode(&graph(Category::Tree, &[node(f32::NAN, 0.0), pair[1]], &[edge(0, 1)])).map(|_| ()),
        Error::NonFinite { node: 0 },
    );
    expect(
        encode(&graph(Category::Tree, &pair, &[edge(0, 5)])).map(|_| ()),
        Error::NodeOutOfRange { edge: 0, node: 5 },
    );
    expect(
        encode(&graph(Category::Tree, &pair, &[edge(1, 1)])).map(|_| ()),
        Error::SelfLoop { edge: 0 },
    );
    let four = [node(0.0, 0.0), node(0.0, 0.5), node(0.5, 0.0), node(0.5, 0.5)];
    expect(
        encode(&graph(Category::Tree, &four, &[edge(0, 1), edge(2, 3)])).map(|_| ()),
        Error::Disconnected { node: 2 },
    );
    let typed = Node { kind: 99, ..pair[0] };
    expect(
        encode(&graph(Category::Bridge, &[typed, pair[1]], &[edge(0, 1)])).map(|_| ()),
        Error::AttributeOutOfRange {
            index: 0,
            on_edge: false,
            value: 99,
            classes: 10,
        },
    );
    let bad_edge = Edge { kind: 14, ..edge(0, 1) };
    expect(
        encode(&graph(Category::Bridge, &pair, &[bad_edge])).map(|_| ()),
        Error::AttributeOutOfRange {
            index: 0,
            on_edge: true,
            value: 14,
            classes: 14,
        },
    );

    let missing: Vec<usize> = (0..VARIANTS).filter(|&i| !reached[i]).collect();
    assert!(missing.is_empty(), "error variants never reached: {missing:?}");
}
