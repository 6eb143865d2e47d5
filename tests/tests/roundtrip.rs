//! Property tests: for random valid graphs of every category, in both orders,
//! tokenise → detokenise is the identity up to quantisation, and the stream
//! is canonical (a decoded graph tokenises to the same stream).

use std::collections::BTreeMap;

use procgen3d_core::graph::{dequantize, dequantize_coord, Category, Edge, Key, Node, ProcGraph};
use procgen3d_core::tokens::{Order, ProcCodec, Token, Vocab};
use proptest::prelude::*;
use proptest::test_runner::{RngSeed, TestCaseError, TestRunner};

/// A random connected graph: distinct quantised vertices, each a jittered
/// point inside its bin; a random spanning tree, plus extra edges (cycles)
/// for bridges.
#[derive(Debug, Clone)]
struct Case {
    category: Category,
    order: Order,
    graph: Box<ProcGraph>,
}

fn case() -> impl Strategy<Value = Case> {
    let category = prop::sample::select(Category::ALL.to_vec());
    let order = prop::sample::select(vec![Order::Dfs, Order::Bfs]);
    (category, order, 2usize..160, any::<u64>()).prop_map(|(category, order, n, seed)| {
        let mut rng = Rng(seed | 1);
        let schema = category.schema();
        let mut graph = Box::new(ProcGraph::new(category));
        let mut keys: Vec<Key> = Vec::new();
        while keys.len() < n {
            let extra = if schema.has_radius() {
                rng.below(128) as u8
            } else if schema.has_node_type() {
                rng.below(10) as u8
            } else {
                0
            };
            let key = [rng.below(128) as u8, rng.below(128) as u8, rng.below(128) as u8, extra];
            if !keys.contains(&key) {
                keys.push(key);
            }
        }
        let jitter = |rng: &mut Rng, b: u8| dequantize_coord(b) + (rng.unit() - 0.5) * 0.9 / 64.0;
        for k in &keys {
            let mut node = Node {
                pos: [jitter(&mut rng, k[0]), jitter(&mut rng, k[1]), jitter(&mut rng, k[2])],
                ..Node::default()
            };
            if schema.has_radius() {
                let w = schema.radius_max / 128.0;
                node.radius = dequantize(k[3], 0.0, schema.radius_max) + (rng.unit() - 0.5) * 0.9 * w;
            } else if schema.has_node_type() {
                node.kind = k[3];
            }
            graph.push_node(node).unwrap();
        }
        let mut pairs = Vec::new();
        let attrs = |rng: &mut Rng, a: u16, b: u16| {
            let mut e = Edge {
                a,
                b,
                ..Edge::default()
            };
            if schema.has_edge_attrs() {
                e.force = rng.below(2) as u8;
                e.kind = rng.below(14) as u8;
                e.cem = rng.below(2) as u8;
            }
            e
        };
        for i in 1..n {
            let parent = rng.below(i as u64) as u16;
            let (a, b) = if rng.below(2) == 0 {
                (parent, i as u16)
            } else {
                (i as u16, parent)
            };
            pairs.push((a.min(b), a.max(b)));
            let e = attrs(&mut rng, a, b);
            graph.push_edge(e).unwrap();
        }
        if category == Category::Bridge {
            for _ in 0..rng.below(n as u64 + 1) {
                let (a, b) = (rng.below(n as u64) as u16, rng.below(n as u64) as u16);
                if a != b && !pairs.contains(&(a.min(b), a.max(b))) {
                    pairs.push((a.min(b), a.max(b)));
                    let e = attrs(&mut rng, a, b);
                    graph.push_edge(e).unwrap();
                }
            }
        }
        // Shuffle the edge list: the order of the input must not matter.
        let mut edges: Vec<Edge> = graph.edges().to_vec();
        for i in (1..edges.len()).rev() {
            edges.swap(i, rng.below(i as u64 + 1) as usize);
        }
        let nodes = graph.nodes().to_vec();
        graph.clear();
        for n in nodes {
            graph.push_node(n).unwrap();
        }
        for e in edges {
            graph.push_edge(e).unwrap();
        }
        Case { category, order, graph }
    })
}

/// SplitMix64: a tiny deterministic generator for building cases.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn encode(g: &ProcGraph, order: Order) -> Vec<Token> {
    let mut codec = Box::new(ProcCodec::new());
    let mut out = vec![0; g.edges().len() * 12 + 1];
    let n = codec.encode(g, order, &mut out).expect("valid graphs encode");
    out.truncate(n);
    out
}

/// The edges as a multiset over quantised endpoints (unordered) and attributes.
fn edge_set(g: &ProcGraph) -> BTreeMap<(Key, Key, u8, u8, u8), usize> {
    let schema = g.schema();
    let mut set = BTreeMap::new();
    for e in g.edges() {
        let (ka, kb) = (g.nodes()[e.a as usize].key(schema), g.nodes()[e.b as usize].key(schema));
        *set.entry((ka.min(kb), ka.max(kb), e.force, e.kind, e.cem)).or_insert(0) += 1;
    }
    set
}

/// Tokenise then detokenise: the same graph up to quantisation, a
/// canonical stream, and every edge after the first starting at a vertex an
/// earlier edge reached.
fn round_trip_holds(case: Case) -> Result<(), TestCaseError> {
    let Case { category, order, graph } = case;
    let stream = encode(&graph, order);
    let vocab = Vocab::of_category(category);
    let p = vocab.tokens_per_edge;
    prop_assert_eq!(stream.len(), graph.edges().len() * (p + 1));
    prop_assert_eq!(*stream.last().unwrap(), vocab.eos());

    let mut codec = Box::new(ProcCodec::new());
    let mut back = Box::new(ProcGraph::new(category));
    codec
        .decode(category, &stream, &mut back)
        .expect("encoded streams decode");

    prop_assert_eq!(back.nodes().len(), graph.nodes().len());
    prop_assert_eq!(edge_set(&back), edge_set(&graph));
    let schema = category.schema();
    for n in back.nodes() {
        let original = graph.nodes().iter().find(|m| m.key(schema) == n.key(schema));
        prop_assert!(original.is_some(), "decoded vertex {:?} has no original", n);
        let original = original.unwrap();
        for axis in 0..3 {
            prop_assert!((n.pos[axis] - original.pos[axis]).abs() <= 1.0 / 128.0 + 1e-6);
        }
        if schema.has_radius() {
            prop_assert!((n.radius - original.radius).abs() <= schema.radius_max / 256.0 + 1e-6);
        }
    }
    // Canonical: the decoded graph gives the same stream.
    prop_assert_eq!(encode(&back, order), stream.clone());

    let n_attrs = schema.node_attrs.len();
    let mut seen: Vec<&[Token]> = Vec::new();
    for (i, edge) in stream.chunks(p + 1).enumerate() {
        let (a, b) = (&edge[..n_attrs], &edge[n_attrs..2 * n_attrs]);
        prop_assert!(i == 0 || seen.contains(&a), "edge {} starts at an unreached vertex", i);
        seen.push(a);
        seen.push(b);
    }
    Ok(())
}

/// Arbitrary graphs (vertices may collide after quantisation): encoding is
/// a projection, `encode(decode(encode(G))) == encode(G)`.
fn encoding_projects(case: Case, squash: u32) -> Result<(), TestCaseError> {
    let Case {
        category,
        order,
        mut graph,
    } = case;
    // Squash coordinates so that many vertices share a bin.
    for n in graph.nodes_mut() {
        for v in &mut n.pos {
            *v = (*v * squash as f32).round() / squash as f32;
        }
    }
    let mut codec = Box::new(ProcCodec::new());
    let mut out = vec![0; graph.edges().len() * 12 + 1];
    match codec.encode(&graph, order, &mut out) {
        Ok(n) => {
            let stream = out[..n].to_vec();
            let mut back = Box::new(ProcGraph::new(category));
            codec
                .decode(category, &stream, &mut back)
                .expect("encoded streams decode");
            prop_assert_eq!(encode(&back, order), stream);
        }
        // Every edge may collapse into a self-loop.
        Err(e) => prop_assert_eq!(e, procgen3d_core::Error::EmptyGraph),
    }
    Ok(())
}

/// Fixed seeds: the same 400 cases on every run and machine.
fn fixed(seed: u64) -> ProptestConfig {
    ProptestConfig {
        cases: 400,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(fixed(0x5eed_0001))]

    #[test]
    fn tokenise_detokenise_is_identity_up_to_quantisation(case in case()) {
        round_trip_holds(case)?;
    }

    #[test]
    fn encoding_is_a_projection(case in case(), squash in 1u32..40) {
        encoding_projects(case, squash)?;
    }
}

/// Both properties on 100 cases from a seed drawn afresh each run, printed
/// so that a failure can be replayed with `fixed(seed)`.
#[test]
fn both_properties_hold_on_a_fresh_seed() {
    let seed = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_nanos() as u64);
    eprintln!("round-trip properties on fresh seed {seed:#x}");
    let config = ProptestConfig {
        cases: 100,
        ..fixed(seed)
    };
    TestRunner::new(config.clone())
        .run(&case(), round_trip_holds)
        .unwrap_or_else(|e| panic!("seed {seed:#x}: {e}"));
    TestRunner::new(config)
        .run(&(case(), 1u32..40), |(c, squash)| encoding_projects(c, squash))
        .unwrap_or_else(|e| panic!("seed {seed:#x}: {e}"));
}
