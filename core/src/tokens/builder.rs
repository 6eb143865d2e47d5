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
//! * `<EOS>` may end the stream once it has an edge.
//!
//! [`fill_mask`] marks the legal tokens of one slot in O(vertices + range).

use super::grammar::slot_range;
use super::Token;
use crate::error::Result;
use crate::graph::{Attr, Edge, Graph, Key, Node, Schema};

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

/// Whether `<EOS>` may come now.
pub fn eos_legal<const N: usize, const M: usize>(graph: &Graph<N, M>) -> bool {
    !graph.edges().is_empty()
}

/// Whether another edge may start: edge capacity left, and for a plant
/// (whose every edge adds a vertex) vertex capacity too.
pub fn edge_legal<const N: usize, const M: usize>(graph: &Graph<N, M>) -> bool {
    graph.edges().len() < M && (!graph.category().is_plant() || graph.nodes().len() < N)
}

/// Marks in `mask` (indexed from the slot range's start; at least the range
/// size long) the tokens legal in slot `j` of the next edge, whose earlier
/// slots hold `prev`. Returns how many are legal.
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
    let nodes_full = graph.nodes().len() >= N;
    let must_exist = (j < n && !graph.edges().is_empty()) || (j >= n && j < 2 * n && nodes_full);
    if must_exist {
        // Only values that extend the prefix of some existing vertex.
        mask.fill(false);
        let first = if j < n { 0 } else { n };
        let prefix = &prev[first..j];
        for node in graph.nodes() {
            let key = node.key(schema);
            if prefix_matches(schema, &key, first, prefix) {
                // The slot's token for this vertex: its key component,
                // offset into the slot range.
                let (comp, _) = key_part(schema, j, range.start).unwrap_or((0, 0));
                let idx = key[comp] as usize;
                if idx < mask.len() {
                    mask[idx] = true;
                }
            }
        }
    } else {
        mask.fill(true);
    }
    if j == 2 * n - 1 && graph.category().is_plant() {
        // The second endpoint completes here and must be a new vertex: clear
        // the last component of every vertex that matches the prefix (this
        // also rules out self-loops and repeated pairs).
        let prefix = &prev[n..j];
        let (comp, _) = key_part(schema, j, range.start).unwrap_or((0, 0));
        for node in graph.nodes() {
            let key = node.key(schema);
            if prefix_matches(schema, &key, n, prefix) {
                if let Some(m) = mask.get_mut(key[comp] as usize) {
                    *m = false;
                }
            }
        }
    } else if j == 2 * n - 1 {
        // The second endpoint completes here: no self-loop, no repeated pair.
        let ka = key_of(schema, 0, &prev[..n]);
        let a = graph.nodes().iter().position(|v| v.key(schema) == ka);
        for (idx, m) in mask.iter_mut().enumerate() {
            if !*m {
                continue;
            }
            let mut toks = [0 as Token; 4];
            toks[..n - 1].copy_from_slice(&prev[n..2 * n - 1]);
            toks[n - 1] = range.start + idx as Token;
            let kb = key_of(schema, n, &toks[..n]);
            if kb == ka {
                *m = false;
                continue;
            }
            if let (Some(a), Some(b)) = (a, graph.nodes().iter().position(|v| v.key(schema) == kb)) {
                let (a, b) = (a as u16, b as u16);
                if graph
                    .edges()
                    .iter()
                    .any(|e| (e.a, e.b) == (a, b) || (e.a, e.b) == (b, a))
                {
                    *m = false;
                }
            }
        }
    }
    mask.iter().filter(|&&m| m).count()
}

/// Appends the edge spelt by `tokens` (p tokens) to `graph`, merging
/// endpoints with existing vertices of equal key.
pub fn append_edge<const N: usize, const M: usize>(graph: &mut Graph<N, M>, tokens: &[Token]) -> Result<()> {
    let schema = graph.schema();
    let n = schema.node_attrs.len();
    let mut ends = [0u16; 2];
    for (side, e) in ends.iter_mut().enumerate() {
        let key = key_of(schema, side * n, &tokens[side * n..(side + 1) * n]);
        *e = match graph.nodes().iter().position(|v| v.key(schema) == key) {
            Some(i) => i as u16,
            None => graph.push_node(Node::from_key(key, schema))?,
        };
    }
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
}
