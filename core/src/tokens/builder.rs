//! Growing a graph edge by edge from sampled tokens, with the grammar that
//! keeps every sampled sequence decodable: beyond each slot's token range,
//!
//! * the first endpoint of every edge after the first is a vertex the graph
//!   already has (the stream stays connected, as traversal order makes it);
//! * the second endpoint differs from the first, and the pair is not joined
//!   yet (no self-loops, no repeated edges);
//! * for plants the second endpoint is a new vertex: a skeleton is a tree,
//!   and in the traversal of a tree every edge reaches a vertex not yet
//!   seen. Quantisation can merge two branch vertices of a generated plant
//!   into one key and close a cycle (43 of 59,766 edges of 300 training
//!   trees, 4 of 148,353 pine edges, none of 12,022 cactus edges), so a few
//!   true streams are not sampleable exactly; without the rule, decodes
//!   leave the training distribution instead (greedy pine decodes closed
//!   387 cycles in 11,545 edges of 20 validation pictures). Measured with
//!   `examples/plant_cycles.rs`;
//! * when the vertex capacity is full, the second endpoint must exist too —
//!   so a plant can then grow no further edge ([`edge_legal`]);
//! * a bridge member's force sign, type and CEM role form a combination its
//!   type admits ([`EdgeType::admits`]: a cable pulls, a pier is a trail);
//! * `<EOS>` may end the stream once it has an edge — for a bridge, once it
//!   also stands on two supports, so that with the prefix connectivity
//!   every decoded bridge is one structure on at least two supports
//!   ([`crate::graph::BridgeStructure`]).
//!
//! [`fill_mask`] marks the legal tokens of one slot in O(vertices + range).

use super::grammar::slot_range;
use super::table::KeyTable;
use super::Token;
use crate::error::Result;
use crate::graph::{coord_in_bin, Attr, CemType, Edge, EdgeType, ForceSign, Graph, Key, Node, Schema, BINS};

/// Key component and value that token `t` in slot `j` sets (vertex slots).
fn key_part(schema: &Schema, j: usize, t: Token) -> Option<(usize, u8)> {
    let n = schema.node_attrs.len();
    let attr = schema.node_attrs.get(j % n).filter(|_| j < 2 * n)?;
    let comp = match attr {
        Attr::X => 0,
        Attr::Y => 1,
        Attr::Z => 2,
        _ => 3,
    };
    let value = match attr.classes() {
        None => t as u8,
        Some(_) => t.saturating_sub(super::CATEGORICAL_BASE) as u8,
    };
    Some((comp, value))
}

/// The key spelt by an endpoint's tokens (`toks` = that endpoint's slots).
fn key_of(schema: &Schema, first_slot: usize, toks: &[Token]) -> Key {
    let mut k: Key = [0; 4];
    for (i, &t) in toks.iter().enumerate() {
        if let Some((c, v)) = key_part(schema, first_slot + i, t) {
            k[c] = v;
        }
    }
    k
}

/// Whether `key` matches `prefix` on the first `count` vertex slots.
fn prefix_matches(schema: &Schema, key: &Key, first_slot: usize, prefix: &[Token]) -> bool {
    prefix
        .iter()
        .enumerate()
        .all(|(i, &t)| key_part(schema, first_slot + i, t).is_some_and(|(c, v)| key[c] == v))
}

/// Supports a bridge needs before it may end.
pub const MIN_SUPPORTS: usize = 2;

/// Whether `<EOS>` may come now: after an edge, and for a bridge once it
/// has [`MIN_SUPPORTS`] support vertices. (Where no edge may follow either,
/// the sampler stops on a full graph instead, so this never leaves a
/// decode without a way to end.)
pub fn eos_legal<const N: usize, const M: usize>(graph: &Graph<N, M>) -> bool {
    if graph.edges().is_empty() {
        return false;
    }
    if graph.category().is_plant() {
        return true;
    }
    let supports = graph
        .nodes()
        .iter()
        .filter(|v| v.is_support())
        .take(MIN_SUPPORTS)
        .count();
    supports >= MIN_SUPPORTS
}

/// Marks the legal classes of edge-attribute slot `j` (`k = j − 2n`-th
/// attribute) given the earlier ones in `prev`: for a bridge, those that
/// leave a combination [`EdgeType::admits`] (force sign, then type, then
/// CEM role, each with some completion left); any class otherwise.
fn edge_attribute(schema: &Schema, prev: &[Token], j: usize, mask: &mut [bool]) {
    let n = schema.node_attrs.len();
    let class = |slot: usize| prev.get(slot).map(|t| t.saturating_sub(super::CATEGORICAL_BASE) as u8);
    let attrs = schema.edge_attrs;
    if attrs != [Attr::ForceSign, Attr::EdgeType, Attr::CemType] {
        mask.fill(true);
        return;
    }
    let admitted = |force: ForceSign, kind: EdgeType| CemType::ALL.iter().any(|&c| kind.admits(force, c));
    for (i, m) in mask.iter_mut().enumerate() {
        *m = match j - 2 * n {
            0 => ForceSign::from_index(i as u8).is_some_and(|f| EdgeType::ALL.iter().any(|&k| admitted(f, k))),
            1 => match (
                class(2 * n).and_then(ForceSign::from_index),
                EdgeType::from_index(i as u8),
            ) {
                (Some(f), Some(k)) => admitted(f, k),
                _ => false,
            },
            _ => match (
                class(2 * n).and_then(ForceSign::from_index),
                class(2 * n + 1).and_then(EdgeType::from_index),
                CemType::from_index(i as u8),
            ) {
                (Some(f), Some(k), Some(c)) => k.admits(f, c),
                _ => false,
            },
        };
    }
}

/// Whether another edge may start: edge capacity left; for a plant (whose
/// every edge adds a vertex) vertex capacity too; for a bridge whose vertex
/// capacity is used up, two vertices not joined yet (a simple graph of `V`
/// vertices has one unless it has all `V·(V−1)/2` edges).
pub fn edge_legal<const N: usize, const M: usize>(graph: &Graph<N, M>) -> bool {
    let (v, e) = (graph.nodes().len(), graph.edges().len());
    let room = if graph.category().is_plant() {
        v < N
    } else {
        v < N || e < v * v.saturating_sub(1) / 2
    };
    e < M && room
}

/// Marks in `mask` (indexed from the slot range's start; at least the range
/// size long) the tokens legal in slot `j` of the next edge, whose earlier
/// slots hold `prev`. Returns how many are legal.
///
/// A token is legal only if the edge can still be completed after it (a
/// lookahead over the endpoint's remaining slots), so a sampler that takes
/// legal tokens never reaches a slot with none: for example a bridge vertex
/// joined already to every vertex type at its own position cannot be
/// followed by that position as the second endpoint.
pub fn fill_mask<const N: usize, const M: usize>(
    graph: &Graph<N, M>,
    prev: &[Token],
    j: usize,
    mask: &mut [bool],
) -> usize {
    let schema = graph.schema();
    let Some(range) = slot_range(schema, j) else {
        return 0;
    };
    let size = (range.end - range.start) as usize;
    let len = size.min(mask.len());
    let mask = &mut mask[..len];
    let n = schema.node_attrs.len();
    let nodes = graph.nodes();
    // A bridge with its vertex capacity used up can only join two existing
    // vertices not joined yet (a plant then grows no edge at all).
    let closed = nodes.len() >= N && !graph.category().is_plant();
    // The slot's token for a vertex: its key component, offset into the range.
    let (comp, _) = key_part(schema, j, range.start).unwrap_or((0, 0));
    if j < n {
        if graph.edges().is_empty() {
            mask.fill(true);
        } else {
            // The first endpoint is an existing vertex (the stream stays
            // connected); when closed, one that still has a vertex to join.
            mask.fill(false);
            let mut degree = [0u16; N];
            if closed {
                for e in graph.edges() {
                    for end in [e.a, e.b] {
                        if let Some(d) = degree.get_mut(end as usize) {
                            *d = d.saturating_add(1);
                        }
                    }
                }
            }
            for (i, node) in nodes.iter().enumerate() {
                let key = node.key(schema);
                let free = !closed || (degree[i] as usize) + 1 < nodes.len();
                if free && prefix_matches(schema, &key, 0, &prev[..j]) {
                    if let Some(m) = mask.get_mut(key[comp] as usize) {
                        *m = true;
                    }
                }
            }
        }
    } else if j < 2 * n {
        second_endpoint(graph, prev, j, comp, closed, mask);
    } else {
        edge_attribute(schema, prev, j, mask);
    }
    mask.iter().filter(|&&m| m).count()
}

/// [`fill_mask`] for slot `j` of the second endpoint `b`, which must differ
/// from the first, `a` (spelt by `prev[..n]`), and not be joined to it yet;
/// for a plant it must be new; when `closed` it must exist. A value is legal
/// when some completion of `b`'s remaining slots is allowed.
fn second_endpoint<const N: usize, const M: usize>(
    graph: &Graph<N, M>,
    prev: &[Token],
    j: usize,
    comp: usize,
    closed: bool,
    mask: &mut [bool],
) {
    let schema = graph.schema();
    let n = schema.node_attrs.len();
    let nodes = graph.nodes();
    let plant = graph.category().is_plant();
    let ka = key_of(schema, 0, &prev[..n.min(prev.len())]);
    let a = nodes.iter().position(|v| v.has_key(schema, &ka));
    // The vertices joined to `a`.
    let mut joined = [false; N];
    if let Some(a) = a {
        for e in graph.edges() {
            let other = if e.a as usize == a {
                e.b
            } else if e.b as usize == a {
                e.a
            } else {
                continue;
            };
            if let Some(f) = joined.get_mut(other as usize) {
                *f = true;
            }
        }
    }
    let prefix = &prev[n..j];
    let slot_value = |key: &Key| key[comp] as usize;
    if plant && nodes.len() >= N {
        // No room for the new vertex a plant's edge needs.
        mask.fill(false);
        return;
    }
    if closed {
        // Only an existing vertex other than `a`, not joined to it.
        mask.fill(false);
        for (i, node) in nodes.iter().enumerate() {
            let key = node.key(schema);
            if Some(i) != a && !joined[i] && prefix_matches(schema, &key, n, prefix) {
                if let Some(m) = mask.get_mut(slot_value(&key)) {
                    *m = true;
                }
            }
        }
        return;
    }
    // Any key but the forbidden ones: `a`'s own, and those of the vertices
    // joined to it (for a plant, every existing vertex). A value is legal
    // while the keys it can still complete to outnumber the forbidden ones
    // that extend it.
    let completions = ((j + 1)..2 * n)
        .map(|k| slot_range(schema, k).map_or(1, |r| (r.end - r.start) as u32))
        .fold(1u32, u32::saturating_mul);
    let mut forbidden = [0u32; BINS as usize];
    if prefix_matches(schema, &ka, n, prefix) {
        if let Some(f) = forbidden.get_mut(slot_value(&ka)) {
            *f += 1;
        }
    }
    for (i, node) in nodes.iter().enumerate() {
        if Some(i) == a || !(plant || joined[i]) {
            continue;
        }
        let key = node.key(schema);
        if prefix_matches(schema, &key, n, prefix) {
            if let Some(f) = forbidden.get_mut(slot_value(&key)) {
                *f += 1;
            }
        }
    }
    // A node slot holds at most `BINS` values (DESIGN §2); past the table
    // no vertex has the value, so nothing is forbidden there.
    for (i, m) in mask.iter_mut().enumerate() {
        *m = forbidden.get(i).is_none_or(|f| *f < completions);
    }
}

/// Whether the edge spelt by `tokens` (p tokens) may come next in `graph`
/// under the full grammar — every slot legal given the earlier ones, as
/// [`fill_mask`] marks them (the slot-by-slot form, [`edge_allowed_by_slots`],
/// gives the same answer; a test checks it): how a search checks an edge it
/// did not sample (a retrieved neighbour's, [`crate::mcts`]). For a whole
/// edge the lookahead reduces to direct rules, checked in one pass over the
/// vertices and one over the edges: every token in its slot's range; the
/// first endpoint an existing vertex (any, for the first edge; with a
/// vertex left to join when the graph is closed); the second not the first,
/// not joined to it, new for a plant, existing when closed; a bridge
/// member's force, type and CEM role admitted together.
pub fn edge_allowed<const N: usize, const M: usize>(graph: &Graph<N, M>, tokens: &[Token]) -> bool {
    allowed_ends(graph, tokens).is_some()
}

/// An edge's endpoint keys and the existing vertices that hold them.
#[derive(Clone, Copy)]
struct Ends {
    keys: [Key; 2],
    found: [Option<usize>; 2],
}

/// The endpoints of the edge spelt by `tokens` if [`edge_allowed`] holds:
/// both vertices looked up in one pass ([`scan_ends`]), the edges scanned
/// only where the rules need a degree or a join.
fn allowed_ends<const N: usize, const M: usize>(graph: &Graph<N, M>, tokens: &[Token]) -> Option<Ends> {
    allowed_ends_by(graph, tokens, |ka, kb| scan_ends(graph, ka, kb))
}

/// The first vertices holding `ka` and `kb`, in one pass over the
/// vertices: a vertex's x tested against each key's bin
/// ([`coord_in_bin`]), [`Node::has_key`] only where one holds.
fn scan_ends<const N: usize, const M: usize>(graph: &Graph<N, M>, ka: &Key, kb: &Key) -> [Option<usize>; 2] {
    let schema = graph.schema();
    let (mut a, mut b) = (None, None);
    for (i, v) in graph.nodes().iter().enumerate() {
        // A vertex in neither key's x bin is passed over with one branch.
        let x = v.pos[0];
        if !(coord_in_bin(x, ka[0]) || coord_in_bin(x, kb[0])) {
            continue;
        }
        if a.is_none() && v.has_key(schema, ka) {
            a = Some(i);
        } else if b.is_none() && v.has_key(schema, kb) {
            b = Some(i);
        }
        if a.is_some() && b.is_some() {
            break;
        }
    }
    [a, b]
}

/// [`allowed_ends`] with the endpoints' vertices found by `find` (the
/// first vertex of each key, or none).
fn allowed_ends_by<const N: usize, const M: usize>(
    graph: &Graph<N, M>,
    tokens: &[Token],
    find: impl FnOnce(&Key, &Key) -> [Option<usize>; 2],
) -> Option<Ends> {
    let schema = graph.schema();
    let n = schema.node_attrs.len();
    let p = schema.tokens_per_edge();
    if tokens.len() < p || !edge_legal(graph) {
        return None;
    }
    let in_range = (0..p).all(|j| slot_range(schema, j).is_some_and(|r| r.contains(&tokens[j])));
    if !in_range {
        return None;
    }
    let (ka, kb) = (key_of(schema, 0, &tokens[..n]), key_of(schema, n, &tokens[n..2 * n]));
    let nodes = graph.nodes();
    let plant = graph.category().is_plant();
    let closed = nodes.len() >= N && !plant;
    let [a, b] = find(&ka, &kb);
    // The degree of `a` counts only in a closed graph, and a join only
    // when both endpoints exist.
    let (mut degree_a, mut joined) = (0usize, false);
    if a.is_some() && (closed || b.is_some()) {
        for e in graph.edges() {
            let (x, y) = (e.a as usize, e.b as usize);
            if Some(x) == a || Some(y) == a {
                degree_a += 1;
                let other = if Some(x) == a { y } else { x };
                joined |= Some(other) == b;
            }
        }
    }
    let first_ok = match a {
        None => graph.edges().is_empty(),
        Some(_) => !closed || degree_a + 1 < nodes.len(),
    };
    let second_ok = ka != kb
        && !joined
        && match (plant, closed) {
            (true, _) => b.is_none() && nodes.len() < N,
            (false, true) => b.is_some(),
            (false, false) => true,
        };
    let class = |t: Token| t.saturating_sub(super::CATEGORICAL_BASE) as u8;
    let attrs_ok = schema.edge_attrs != [Attr::ForceSign, Attr::EdgeType, Attr::CemType]
        || EdgeType::admits_classes(class(tokens[2 * n + 1]), class(tokens[2 * n]), class(tokens[2 * n + 2]));
    (first_ok && second_ok && attrs_ok).then_some(Ends {
        keys: [ka, kb],
        found: [a, b],
    })
}

/// Appends the edge spelt by `tokens` if [`edge_allowed`] holds — `Ok(true)`;
/// `Ok(false)` (graph unchanged) if not: the check and
/// [`append_edge`] with one look-up of the endpoints, for a search that
/// copies a neighbour edge by edge. An error (a full graph) leaves the
/// graph as `append_edge`'s would.
pub fn append_if_allowed<const N: usize, const M: usize>(graph: &mut Graph<N, M>, tokens: &[Token]) -> Result<bool> {
    let Some(ends) = allowed_ends(graph, tokens) else {
        return Ok(false);
    };
    append_ends(graph, &ends, tokens)?;
    Ok(true)
}

/// [`append_if_allowed`] with the endpoints looked up in `table`, which
/// holds every vertex of `graph`, and the vertices it adds entered in it:
/// the same answer and graph, without a scan per edge. A table no longer
/// valid ([`KeyTable::is_valid`]: too full) is not used, and the scan
/// answers instead.
pub fn append_if_allowed_in<const N: usize, const M: usize>(
    graph: &mut Graph<N, M>,
    table: &mut KeyTable<'_>,
    tokens: &[Token],
) -> Result<bool> {
    if !table.is_valid() {
        return append_if_allowed(graph, tokens);
    }
    let Some(ends) = allowed_ends_by(graph, tokens, |ka, kb| [table.find(graph, ka), table.find(graph, kb)]) else {
        return Ok(false);
    };
    let added = append_ends(graph, &ends, tokens)?;
    for v in added.into_iter().flatten() {
        table.insert(graph, v as usize);
    }
    Ok(true)
}

/// Appends the edge spelt by `tokens` between `ends`, pushing the
/// endpoints not found as new vertices (returned).
fn append_ends<const N: usize, const M: usize>(
    graph: &mut Graph<N, M>,
    ends: &Ends,
    tokens: &[Token],
) -> Result<[Option<u16>; 2]> {
    let schema = graph.schema();
    let (mut at, mut added) = ([0u16; 2], [None; 2]);
    for side in 0..2 {
        at[side] = match ends.found[side] {
            Some(i) => i as u16,
            None => {
                let v = graph.push_node(Node::from_key(ends.keys[side], schema))?;
                added[side] = Some(v);
                v
            }
        };
    }
    push_edge_between(graph, at, tokens)?;
    Ok(added)
}

/// [`edge_allowed`] by definition: each slot's token marked legal by
/// [`fill_mask`] given the earlier ones (a slot per vertex scan; the
/// reference the direct rules are tested against).
pub fn edge_allowed_by_slots<const N: usize, const M: usize>(graph: &Graph<N, M>, tokens: &[Token]) -> bool {
    let schema = graph.schema();
    let p = schema.tokens_per_edge();
    if tokens.len() < p || !edge_legal(graph) {
        return false;
    }
    let mut mask = [false; BINS as usize + 32];
    (0..p).all(|j| {
        let Some(range) = slot_range(schema, j) else {
            return false;
        };
        let size = (range.end - range.start) as usize;
        let Some(mask) = mask.get_mut(..size) else {
            return false;
        };
        fill_mask(graph, &tokens[..j], j, mask);
        range.contains(&tokens[j]) && mask[(tokens[j] - range.start) as usize]
    })
}

/// Appends the edge spelt by `tokens` (p tokens) to `graph`, merging
/// endpoints with existing vertices of equal key.
pub fn append_edge<const N: usize, const M: usize>(graph: &mut Graph<N, M>, tokens: &[Token]) -> Result<()> {
    let schema = graph.schema();
    let n = schema.node_attrs.len();
    let mut ends = [0u16; 2];
    for (side, e) in ends.iter_mut().enumerate() {
        let key = key_of(schema, side * n, &tokens[side * n..(side + 1) * n]);
        *e = match graph.nodes().iter().position(|v| v.has_key(schema, &key)) {
            Some(i) => i as u16,
            None => graph.push_node(Node::from_key(key, schema))?,
        };
    }
    push_edge_between(graph, ends, tokens)
}

/// Pushes the edge between vertices `ends` with the categorical attributes
/// `tokens` spell.
fn push_edge_between<const N: usize, const M: usize>(
    graph: &mut Graph<N, M>,
    ends: [u16; 2],
    tokens: &[Token],
) -> Result<()> {
    let schema = graph.schema();
    let n = schema.node_attrs.len();
    let mut edge = Edge {
        a: ends[0],
        b: ends[1],
        ..Edge::default()
    };
    for (i, attr) in schema.edge_attrs.iter().enumerate() {
        let class = tokens
            .get(2 * n + i)
            .map_or(0, |t| t.saturating_sub(super::CATEGORICAL_BASE) as u8);
        match attr {
            Attr::ForceSign => edge.force = class,
            Attr::EdgeType => edge.kind = class,
            _ => edge.cem = class,
        }
    }
    graph.push_edge(edge)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Category;
    use crate::tokens::{CATEGORICAL_BASE, MAX_TOKENS_PER_EDGE};

    /// The tokens of a vertex whose continuous attributes all hold bin `v`
    /// (categorical ones class 0).
    fn vertex(schema: &Schema, v: u8, out: &mut [Token]) {
        for (t, attr) in out.iter_mut().zip(schema.node_attrs) {
            *t = match attr.classes() {
                None => v as Token,
                Some(_) => CATEGORICAL_BASE,
            };
        }
    }

    /// The tokens of an edge from vertex `a` to vertex `b` (edge classes 0).
    fn edge(schema: &Schema, a: u8, b: u8) -> [Token; MAX_TOKENS_PER_EDGE] {
        let n = schema.node_attrs.len();
        let mut t = [CATEGORICAL_BASE; MAX_TOKENS_PER_EDGE];
        vertex(schema, a, &mut t[..n]);
        vertex(schema, b, &mut t[n..2 * n]);
        t
    }

    /// Legal tokens of the last slot of an edge from `a` whose second
    /// endpoint spells vertex `b` up to that slot.
    fn last_slot(graph: &Graph<8, 8>, a: u8, b: u8) -> [bool; 160] {
        let schema = graph.schema();
        let n = schema.node_attrs.len();
        let mut mask = [false; 160];
        fill_mask(graph, &edge(schema, a, b)[..2 * n - 1], 2 * n - 1, &mut mask);
        mask
    }

    /// Where vertex bin `v` sits in the range of an edge's last slot.
    fn index(schema: &Schema, v: u8) -> usize {
        match schema.node_attrs[schema.node_attrs.len() - 1].classes() {
            None => v as usize,
            Some(_) => 0,
        }
    }

    /// The path 10 - 20 - 30 of `category` in a graph of `N` vertices.
    fn path<const N: usize>(category: Category) -> Graph<N, 8> {
        let mut g = Graph::new(category);
        let schema = category.schema();
        let p = schema.tokens_per_edge();
        append_edge(&mut g, &edge(schema, 10, 20)[..p]).unwrap();
        append_edge(&mut g, &edge(schema, 20, 30)[..p]).unwrap();
        g
    }

    #[test]
    fn a_plant_edge_reaches_a_new_vertex_and_a_bridge_edge_may_close_a_cycle() {
        for category in Category::ALL {
            let schema = category.schema();
            // The next edge starts at 30.
            let g = path::<8>(category);
            let to_10 = last_slot(&g, 30, 10)[index(schema, 10)];
            let to_20 = last_slot(&g, 30, 20)[index(schema, 20)];
            let to_30 = last_slot(&g, 30, 30)[index(schema, 30)];
            assert_eq!(
                to_10,
                !category.is_plant(),
                "{}: closing the cycle 30 - 10",
                category.name()
            );
            assert!(!to_20 && !to_30, "{}: a repeated pair or a self-loop", category.name());
            if category.is_plant() {
                // A vertex that is not there yet stays legal.
                assert!(last_slot(&g, 30, 10)[11], "{}: a new vertex", category.name());
            }
        }
    }

    #[test]
    fn a_plant_stops_growing_when_its_vertices_run_out() {
        for category in Category::ALL {
            let mut g = path::<4>(category);
            assert!(edge_legal(&g), "{}: a fourth vertex fits", category.name());
            let p = category.schema().tokens_per_edge();
            append_edge(&mut g, &edge(category.schema(), 30, 40)[..p]).unwrap();
            // Four vertices of four: a bridge may still join two of them.
            assert_eq!(edge_legal(&g), !category.is_plant(), "{}", category.name());
        }
    }

    #[test]
    fn a_bridge_vertex_joined_to_every_type_at_its_position_is_not_offered_again() {
        // The greedy bridge decode of validation seed 9501 joined one vertex
        // to all nine other node types at its own position; the next edge
        // from it spelt that position again and its last slot had no legal
        // type. Now the position's last coordinate is ruled out one slot
        // earlier, and every other value stays legal.
        let category = Category::Bridge;
        let schema = category.schema();
        let n = schema.node_attrs.len();
        let p = schema.tokens_per_edge();
        let classes = schema.node_attrs[n - 1].classes().unwrap() as Token;
        let mut g: Graph<64, 64> = Graph::new(category);
        let a = [60, 78, 54, CATEGORICAL_BASE];
        for t in 1..classes {
            let mut e = [CATEGORICAL_BASE; MAX_TOKENS_PER_EDGE];
            e[..n].copy_from_slice(&a);
            e[n..2 * n].copy_from_slice(&[60, 78, 54, CATEGORICAL_BASE + t]);
            append_edge(&mut g, &e[..p]).unwrap();
        }
        let mut prev = [0 as Token; 8];
        prev[..n].copy_from_slice(&a);
        prev[n..n + 2].copy_from_slice(&[60, 78]);
        let mut mask = [false; 160];
        assert_eq!(fill_mask(&g, &prev[..n + 2], n + 2, &mut mask), 127);
        assert!(!mask[54] && mask[53] && mask[55]);
        // Spelt anyway, the position leaves no type (the old dead end).
        prev[n + 2] = 54;
        assert_eq!(fill_mask(&g, &prev[..n + 3], n + 3, &mut mask), 0);
        // With one type left unjoined, the position is offered again.
        let mut h: Graph<64, 64> = Graph::new(category);
        for e in g.edges().iter().take(classes as usize - 2) {
            let (ka, kb) = (g.nodes()[e.a as usize].key(schema), g.nodes()[e.b as usize].key(schema));
            let mut t = [CATEGORICAL_BASE; MAX_TOKENS_PER_EDGE];
            for (side, k) in [ka, kb].iter().enumerate() {
                t[side * n..side * n + 3].copy_from_slice(&[k[0] as Token, k[1] as Token, k[2] as Token]);
                t[side * n + 3] = CATEGORICAL_BASE + k[3] as Token;
            }
            append_edge(&mut h, &t[..p]).unwrap();
        }
        assert_eq!(fill_mask(&h, &prev[..n + 2], n + 2, &mut mask), 128);
        assert_eq!(fill_mask(&h, &prev[..n + 3], n + 3, &mut mask), 1);
    }

    /// Walks of random legal tokens, drawn to collide (the smallest legal
    /// value half the time, as a degenerate prior might), in graphs small
    /// enough to fill their vertex capacity: wherever an edge may start,
    /// every slot offers a legal token, and every edge appends.
    #[test]
    fn legal_tokens_never_lead_to_a_slot_without_one() {
        let mut rng = crate::rng::Rng::new(11);
        for category in Category::ALL {
            let schema = category.schema();
            let p = schema.tokens_per_edge();
            for _ in 0..60 {
                let mut g: Graph<6, 24> = Graph::new(category);
                while edge_legal(&g) {
                    let mut toks = [0 as Token; MAX_TOKENS_PER_EDGE];
                    for j in 0..p {
                        let range = slot_range(schema, j).unwrap();
                        let mut mask = [false; 160];
                        let count = fill_mask(&g, &toks[..j], j, &mut mask);
                        assert!(count > 0, "{}: slot {j} after {:?}", category.name(), &toks[..j]);
                        let legal = |i: &usize| mask[*i];
                        let pick = if rng.next_u32().is_multiple_of(2) {
                            (0..160).find(legal).unwrap()
                        } else {
                            let k = rng.next_u32() as usize % count;
                            (0..160).filter(legal).nth(k).unwrap()
                        };
                        toks[j] = range.start + pick as Token;
                    }
                    let before = g.nodes().len();
                    append_edge(&mut g, &toks[..p]).unwrap();
                    let e = g.edges()[g.edges().len() - 1];
                    assert_ne!(e.a, e.b, "{}: a self-loop", category.name());
                    let repeats = g
                        .edges()
                        .iter()
                        .filter(|f| (f.a, f.b) == (e.a, e.b) || (f.a, f.b) == (e.b, e.a));
                    assert_eq!(repeats.count(), 1, "{}: a repeated pair", category.name());
                    if category.is_plant() {
                        assert!(
                            g.nodes().len() > before,
                            "{}: a plant edge reaches a new vertex",
                            category.name()
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_bridge_ends_only_on_two_supports_and_its_members_are_consistent() {
        let category = Category::Bridge;
        let schema = category.schema();
        let (n, p) = (schema.node_attrs.len(), schema.tokens_per_edge());
        let support = CATEGORICAL_BASE + crate::graph::NodeType::Abutment as Token;
        // A compressed deck girder, a trail: an admitted member.
        let member = |a: u8, b: u8, a_support: bool, b_support: bool| {
            let mut t = edge(schema, a, b);
            if a_support {
                t[n - 1] = support;
            }
            if b_support {
                t[2 * n - 1] = support;
            }
            t[2 * n] = CATEGORICAL_BASE + ForceSign::Compression as Token;
            t[2 * n + 1] = CATEGORICAL_BASE + EdgeType::DeckGirder as Token;
            t[2 * n + 2] = CATEGORICAL_BASE + CemType::Trail as Token;
            t
        };
        let mut g: Graph<8, 8> = Graph::new(category);
        assert!(!eos_legal(&g));
        append_edge(&mut g, &member(10, 20, true, false)[..p]).unwrap();
        assert!(!eos_legal(&g), "one support is not enough");
        append_edge(&mut g, &member(20, 30, false, false)[..p]).unwrap();
        assert!(!eos_legal(&g));
        append_edge(&mut g, &member(30, 40, false, true)[..p]).unwrap();
        assert!(eos_legal(&g), "two supports");
        assert!(crate::graph::BridgeStructure::of(&g).is_valid());
        // Attribute slots: a tension force rules out girders; a girder in
        // compression may be a trail or a deviation edge; a stay only a
        // deviation edge.
        let mut t = member(40, 50, false, false);
        let mut mask = [false; 16];
        t[2 * n] = CATEGORICAL_BASE + ForceSign::Tension as Token;
        fill_mask(&g, &t[..2 * n + 1], 2 * n + 1, &mut mask);
        assert!(!mask[EdgeType::DeckGirder as usize] && mask[EdgeType::Stay as usize]);
        assert_eq!(
            mask.iter().filter(|&&m| m).count(),
            EdgeType::ALL
                .iter()
                .filter(|k| CemType::ALL.iter().any(|&c| k.admits(ForceSign::Tension, c)))
                .count()
        );
        t[2 * n] = CATEGORICAL_BASE + ForceSign::Compression as Token;
        t[2 * n + 1] = CATEGORICAL_BASE + EdgeType::DeckGirder as Token;
        assert_eq!(fill_mask(&g, &t[..2 * n + 2], 2 * n + 2, &mut mask), 2);
        t[2 * n] = CATEGORICAL_BASE + ForceSign::Tension as Token;
        t[2 * n + 1] = CATEGORICAL_BASE + EdgeType::Stay as Token;
        fill_mask(&g, &t[..2 * n + 2], 2 * n + 2, &mut mask);
        assert_eq!(mask[..2], [false, true]);
        // Plants end after any edge.
        let plant = path::<8>(Category::Tree);
        assert!(eos_legal(&plant));
    }
}
