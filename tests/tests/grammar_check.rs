//! The direct grammar check of a whole edge (`builder::edge_allowed`, what
//! the copy-and-edit search runs on every copied edge) agrees with the
//! slot-by-slot definition (`edge_allowed_by_slots`) on true next edges,
//! other samples' edges, repeated edges and edges with a token moved, in
//! every category, and on graphs filled to capacity; and the search's
//! check-and-append (`append_if_allowed`, and `append_if_allowed_in` with
//! the endpoints looked up in a key table) does what the check and
//! `append_edge` do.

use procgen3d_core::graph::{Category, Graph};
use procgen3d_core::rng::Rng;
use procgen3d_core::tokens::builder::{
    append_edge, append_if_allowed, append_if_allowed_in, edge_allowed, edge_allowed_by_slots,
};
use procgen3d_core::tokens::grammar::slot_range;
use procgen3d_core::tokens::table::KeyTable;
use procgen3d_core::tokens::Token;

fn edges(category: Category, seed: u64) -> Vec<Vec<Token>> {
    let g = procgen3d::generators::sample(category, seed).unwrap();
    let stream = procgen3d::token_io::tokenize(&g, category.default_order()).unwrap();
    let p = category.schema().tokens_per_edge();
    stream.chunks(p + 1).map(|c| c[..p].to_vec()).collect()
}

/// The direct check equals the slot-by-slot one, and the copying search's
/// check-and-append (`append_if_allowed`, one look-up) leaves the graph as
/// `edge_allowed` then `append_edge` do.
fn agree<const N: usize, const M: usize>(g: &Graph<N, M>, e: &[Token], what: &str, allowed: &mut usize) {
    let (fast, slow) = (edge_allowed(g, e), edge_allowed_by_slots(g, e));
    assert_eq!(fast, slow, "{what}: {e:?} on a graph of {} edges", g.edges().len());
    *allowed += usize::from(fast);
    let (mut one, mut two) = (Box::new(g.clone()), Box::new(g.clone()));
    let appended = append_if_allowed(&mut *one, e);
    let expected = if fast {
        append_edge(&mut *two, e).map(|()| true)
    } else {
        Ok(false)
    };
    assert_eq!(appended, expected, "{what}: {e:?}");
    assert_eq!(one, two, "{what}: {e:?}");
    // Through a key table of the graph: the same answer and graph, and the
    // table then holds the new vertices too (the next look-ups agree).
    let mut three = Box::new(g.clone());
    let mut slots = vec![0u16; 2 * N.next_power_of_two()];
    let mut table = KeyTable::new(&mut slots).unwrap();
    assert!(table.build(&*three));
    assert_eq!(
        append_if_allowed_in(&mut *three, &mut table, e),
        expected,
        "{what} (table): {e:?}"
    );
    assert_eq!(three, two, "{what} (table): {e:?}");
    let schema = three.category().schema();
    for v in three.nodes() {
        let key = v.key(schema);
        let first = three.nodes().iter().position(|n| n.has_key(schema, &key));
        assert_eq!(table.find(&*three, &key), first, "{what} (table): vertex {key:?}");
    }
}

fn check<const N: usize, const M: usize>(category: Category, seed: u64) -> (usize, usize) {
    let truth = edges(category, seed);
    let other = edges(category, seed + 101);
    let schema = category.schema();
    let p = schema.tokens_per_edge();
    let mut rng = Rng::new(seed);
    let mut g: Box<Graph<N, M>> = Box::new(Graph::new(category));
    let (mut checked, mut allowed) = (0, 0);
    for (t, e) in truth.iter().enumerate() {
        agree(&*g, e, "true next edge", &mut allowed);
        if let Some(o) = other.get(t) {
            agree(&*g, o, "another sample's edge", &mut allowed);
        }
        if t > 0 {
            agree(
                &*g,
                &truth[rng.range(0, t as u32) as usize],
                "an earlier edge again",
                &mut allowed,
            );
        }
        for _ in 0..4 {
            let mut moved = e.clone();
            let j = rng.range(0, p as u32) as usize;
            let r = slot_range(schema, j).unwrap();
            moved[j] = r.start + rng.range(0, (r.end - r.start) as u32) as Token;
            agree(&*g, &moved, "a token moved", &mut allowed);
        }
        checked += 6;
        if append_edge(&mut *g, e).is_err() {
            break;
        }
    }
    (checked, allowed)
}

#[test]
fn the_direct_check_agrees_with_the_slot_by_slot_grammar() {
    for category in Category::ALL {
        let (mut checked, mut allowed) = (0, 0);
        for seed in 0..4 {
            let (c, a) =
                check::<{ procgen3d_core::graph::MAX_NODES }, { procgen3d_core::graph::MAX_EDGES }>(category, seed);
            checked += c;
            allowed += a;
            // Small capacities: the graph fills up (closed bridges, plants
            // with no room for a vertex).
            let (c, a) = check::<12, 16>(category, seed);
            checked += c;
            allowed += a;
        }
        assert!(
            allowed > 0 && allowed < checked,
            "{}: {allowed} of {checked}",
            category.name()
        );
    }
}
