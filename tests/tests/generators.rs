//! The procedural generators: determinism (golden hashes of graph and
//! picture), vertex-count ranges, normalised coordinates, and the snapped
//! graph being exactly what its tokens describe.

use procgen3d::dataset;
use procgen3d::generators::{sample, vertex_range};
use procgen3d::graph_io::{graph_to_json, GraphFile};
use procgen3d::mesh::Fnv;
use procgen3d::token_io::{detokenize, tokenize};
use procgen3d_core::graph::Category;
use procgen3d_tests::check_golden;

const ALL: [Category; 5] = Category::ALL;

fn fnv(bytes: &[u8]) -> u64 {
    let mut h = Fnv::new();
    h.write(bytes);
    h.finish()
}

#[test]
fn golden_hashes_of_graph_and_image() {
    let mut table = String::from("# category seed graph-json-fnv image-rgb-fnv (128x128)\n");
    for category in ALL {
        for seed in [0, 1, 9600] {
            let s = dataset::sample(category, seed, 128).unwrap();
            let json = graph_to_json(&GraphFile::new(s.graph.clone()));
            let rgb: Vec<u8> = s.image.rgb.iter().flatten().copied().collect();
            table.push_str(&format!(
                "{} {seed} {:016x} {:016x}\n",
                category.name(),
                fnv(json.as_bytes()),
                fnv(&rgb)
            ));
        }
    }
    check_golden("tests/golden/samples.txt", table.as_bytes());
}

#[test]
fn vertex_counts_and_coordinates_over_200_seeds() {
    for category in [Category::Cactus, Category::Tree, Category::Pine, Category::Bridge] {
        let (lo, hi) = vertex_range(category);
        for seed in 0..200 {
            let g = sample(category, seed).unwrap();
            let n = g.nodes().len();
            assert!((lo..=hi).contains(&n), "{} seed {seed}: {n} vertices", category.name());
            for v in g.nodes() {
                assert!(
                    v.pos.iter().all(|c| c.abs() <= 1.05),
                    "{} seed {seed}: {:?}",
                    category.name(),
                    v.pos
                );
            }
            // The stored graph is the canonical quantised graph of its tokens.
            let stream = tokenize(&g, category.default_order()).unwrap();
            assert_eq!(
                detokenize(category, &stream).unwrap(),
                g,
                "{} seed {seed}",
                category.name()
            );
        }
    }
}

#[test]
fn leafy_trees_share_the_tree_graph() {
    for seed in [3, 4, 9700] {
        let tree = sample(Category::Tree, seed).unwrap();
        let leafy = sample(Category::LeafyTree, seed).unwrap();
        assert_eq!(tree.nodes(), leafy.nodes());
        assert_eq!(tree.edges(), leafy.edges());
        assert_eq!(leafy.category(), Category::LeafyTree);
    }
}

#[test]
fn same_seed_same_sample_and_seeds_differ() {
    let a = dataset::sample(Category::Cactus, 42, 64).unwrap();
    let b = dataset::sample(Category::Cactus, 42, 64).unwrap();
    assert_eq!(a.graph, b.graph);
    assert_eq!(a.image, b.image);
    let c = dataset::sample(Category::Cactus, 43, 64).unwrap();
    assert_ne!(a.graph, c.graph);
}

#[test]
fn bridges_carry_types_forces_and_cem_roles() {
    use procgen3d_core::graph::{CemType, EdgeType, NodeType};
    let mut kinds = std::collections::BTreeSet::new();
    for seed in 0..40 {
        let g = sample(Category::Bridge, seed).unwrap();
        let mut trails = 0;
        for e in g.edges() {
            assert!(EdgeType::from_index(e.kind).is_some());
            trails += (e.cem == CemType::Trail as u8) as usize;
            kinds.insert(e.kind);
        }
        assert!(
            trails > 0 && trails < g.edges().len(),
            "seed {seed}: trail and deviation edges expected"
        );
        assert!(g
            .nodes()
            .iter()
            .any(|n| NodeType::from_index(n.kind).is_some_and(NodeType::is_support)));
        // Bridges have cycles: more edges than a tree.
        assert!(g.edges().len() >= g.nodes().len(), "seed {seed}");
    }
    // Over 40 seeds every family shows up: arch ribs, cables, stays, truss members.
    for k in [
        EdgeType::ArchRib,
        EdgeType::MainCable,
        EdgeType::Stay,
        EdgeType::TrussDiagonal,
        EdgeType::Hanger,
    ] {
        assert!(kinds.contains(&(k as u8)), "no {k:?} in 40 bridges");
    }
}

/// The generator's bridges are what the grammar lets the model decode: one
/// connected structure on at least two supports, every member a force and
/// CEM role its type admits (`EdgeType::admits` is read off the generator;
/// this keeps the two in step), over 300 training and 100 test seeds.
#[test]
fn every_generated_bridge_is_a_valid_structure() {
    use procgen3d_core::graph::BridgeStructure;
    for seed in (0..300).chain(9600..9700) {
        let g = sample(Category::Bridge, seed).unwrap();
        let s = BridgeStructure::of(&g);
        assert!(s.is_valid(), "bridge seed {seed}: {s:?}");
    }
}
