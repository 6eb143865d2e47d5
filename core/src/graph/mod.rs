//! Procedural graphs `G = (V, E, A_V, A_E)` in fixed-capacity storage.
//!
//! A [`Graph`] holds its vertices and edges in `heapless::Vec`s whose
//! capacities are const generics; [`ProcGraph`] fixes them to sizes that hold
//! every category of the paper (pines reach 600 vertices, bridges 140 with
//! cycles). Attributes are stored at full precision; [`Key`] is their 128-bin
//! quantisation, which is what tokens carry and what identifies a vertex when
//! a stream is decoded.

mod quant;
mod schema;
mod structure;
mod wire;

pub use quant::{coord_in_bin, dequantize, dequantize_coord, quantize, quantize_coord, BINS, COORD_BIN_BOUNDS};
pub use schema::{Attr, Category, CemType, EdgeType, ForceSign, NodeType, Schema};
pub use structure::BridgeStructure;

use heapless::Vec;
use serde::{Deserialize, Serialize};

use crate::error::{Capacity, Error, Result};

/// Vertex capacity of [`ProcGraph`]: above the paper's largest graphs (pines,
/// 600 vertices).
pub const MAX_NODES: usize = 640;
/// Edge capacity of [`ProcGraph`]: trees need `V - 1`, bridges with bracing
/// about `2.5 V`.
pub const MAX_EDGES: usize = 1024;

/// A graph with capacities that hold every category.
pub type ProcGraph = Graph<MAX_NODES, MAX_EDGES>;

/// A vertex. Which attributes are meaningful depends on the category's
/// [`Schema`]: `radius` for cacti (and as a decoding hint elsewhere), `kind`
/// (a [`NodeType`] index) for bridges.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Position, normalised coordinates, Y up.
    pub pos: [f32; 3],
    /// Radius in normalised units (0 when the category stores none).
    pub radius: f32,
    /// Semantic type class ([`NodeType`] index; 0 when unused).
    pub kind: u8,
}

/// An edge between vertices `a` and `b`. The categorical attributes are used
/// by bridges and are 0 elsewhere.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Edge {
    /// First endpoint (vertex index).
    pub a: u16,
    /// Second endpoint (vertex index).
    pub b: u16,
    /// [`ForceSign`] index.
    pub force: u8,
    /// [`EdgeType`] index.
    pub kind: u8,
    /// [`CemType`] index.
    pub cem: u8,
}

/// The quantised attributes of a vertex in schema order (x, y, z, then radius
/// or type bin; unused entries are 0). Two vertices with equal keys are the
/// same vertex once tokenised.
pub type Key = [u8; 4];

impl Node {
    /// Whether the vertex's type is a support ([`NodeType::is_support`];
    /// meaningful for bridges, whose vertices carry a type).
    pub fn is_support(&self) -> bool {
        NodeType::from_index(self.kind).is_some_and(NodeType::is_support)
    }

    /// Whether every attribute is finite.
    pub fn is_finite(&self) -> bool {
        self.pos.iter().all(|v| v.is_finite()) && self.radius.is_finite()
    }

    /// The quantised key of this vertex under `schema`. Callers check
    /// finiteness first ([`Graph::validate`]); non-finite values clamp.
    pub fn key(&self, schema: &Schema) -> Key {
        [
            quantize_coord(self.pos[0]),
            quantize_coord(self.pos[1]),
            quantize_coord(self.pos[2]),
            self.key_extra(schema),
        ]
    }

    /// Whether this vertex's key is `key`: `self.key(schema) == *key`, but
    /// one attribute at a time, stopping at the first that differs, and each
    /// coordinate tested against its bin's bounds ([`coord_in_bin`]) instead
    /// of quantised — most vertices differ in x, so a scan for a key costs
    /// two float comparisons per vertex (the copying search looks up every
    /// copied endpoint this way).
    #[inline]
    pub fn has_key(&self, schema: &Schema, key: &Key) -> bool {
        coord_in_bin(self.pos[0], key[0])
            && coord_in_bin(self.pos[1], key[1])
            && coord_in_bin(self.pos[2], key[2])
            && self.key_extra(schema) == key[3]
    }

    /// The fourth key entry: radius bin, type, or 0.
    #[inline]
    fn key_extra(&self, schema: &Schema) -> u8 {
        if schema.has_radius() {
            quantize(self.radius, 0.0, schema.radius_max)
        } else if schema.has_node_type() {
            self.kind
        } else {
            0
        }
    }

    /// The vertex a key stands for: bin centres, radius and type as the schema says.
    pub fn from_key(key: Key, schema: &Schema) -> Node {
        let mut node = Node {
            pos: [
                dequantize_coord(key[0]),
                dequantize_coord(key[1]),
                dequantize_coord(key[2]),
            ],
            radius: 0.0,
            kind: 0,
        };
        if schema.has_radius() {
            node.radius = dequantize(key[3], 0.0, schema.radius_max);
        } else if schema.has_node_type() {
            node.kind = key[3];
        }
        node
    }
}

/// A procedural graph of one [`Category`] with at most `N` vertices and `M`
/// edges.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Graph<const N: usize, const M: usize> {
    category: Category,
    nodes: Vec<Node, N>,
    edges: Vec<Edge, M>,
}

impl<const N: usize, const M: usize> Graph<N, M> {
    /// An empty graph of `category`.
    pub const fn new(category: Category) -> Self {
        Graph {
            category,
            nodes: Vec::new(),
            edges: Vec::new(),
        }
    }

    /// The category.
    pub fn category(&self) -> Category {
        self.category
    }

    /// The category's schema.
    pub fn schema(&self) -> &'static Schema {
        self.category.schema()
    }

    /// Vertices in index order.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Mutable vertices, for transforms such as normalisation.
    pub fn nodes_mut(&mut self) -> &mut [Node] {
        &mut self.nodes
    }

    /// Edges in insertion order.
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    /// Removes every vertex and edge, keeping the category.
    pub fn clear(&mut self) {
        self.nodes.clear();
        self.edges.clear();
    }

    /// Shortens the graph to its first `nodes` vertices and `edges` edges
    /// (no-op where it is already shorter): how a search undoes a rollout,
    /// since vertices and edges are only ever appended.
    pub fn truncate(&mut self, nodes: usize, edges: usize) {
        self.nodes.truncate(nodes);
        self.edges.truncate(edges);
    }

    /// Empties the graph and sets its category.
    pub fn reset(&mut self, category: Category) {
        self.clear();
        self.category = category;
    }

    /// Appends a vertex and returns its index.
    pub fn push_node(&mut self, node: Node) -> Result<u16> {
        let index = self.nodes.len() as u16;
        self.nodes.push(node).map_err(|_| Error::CapacityExceeded {
            what: Capacity::Nodes,
            limit: N as u32,
        })?;
        Ok(index)
    }

    /// Appends an edge. Endpoints are checked by [`Graph::validate`], not here,
    /// so a graph can be assembled in any order.
    pub fn push_edge(&mut self, edge: Edge) -> Result<()> {
        self.edges.push(edge).map_err(|_| Error::CapacityExceeded {
            what: Capacity::Edges,
            limit: M as u32,
        })
    }

    /// Checks everything that can be checked edge by edge: at least one edge,
    /// finite attributes, endpoints that exist and differ, categorical classes
    /// in range. Connectivity needs a traversal and is checked by
    /// [`crate::tokens::Codec`].
    pub fn validate(&self) -> Result<()> {
        let schema = self.schema();
        if self.edges.is_empty() {
            return Err(Error::EmptyGraph);
        }
        for (i, node) in self.nodes.iter().enumerate() {
            if !node.is_finite() {
                return Err(Error::NonFinite { node: i as u16 });
            }
            if schema.has_node_type() {
                check_class(i, false, node.kind, Attr::NodeType)?;
            }
        }
        let n = self.nodes.len() as u16;
        for (i, e) in self.edges.iter().enumerate() {
            for v in [e.a, e.b] {
                if v >= n {
                    return Err(Error::NodeOutOfRange {
                        edge: i as u16,
                        node: v,
                    });
                }
            }
            if e.a == e.b {
                return Err(Error::SelfLoop { edge: i as u16 });
            }
            if schema.has_edge_attrs() {
                check_class(i, true, e.force, Attr::ForceSign)?;
                check_class(i, true, e.kind, Attr::EdgeType)?;
                check_class(i, true, e.cem, Attr::CemType)?;
            }
        }
        Ok(())
    }
}

fn check_class(index: usize, on_edge: bool, value: u8, attr: Attr) -> Result<()> {
    let classes = attr.classes().unwrap_or(0);
    if value < classes {
        Ok(())
    } else {
        Err(Error::AttributeOutOfRange {
            index: index as u16,
            on_edge,
            value,
            classes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// `has_key` is `key() ==` for vertices inside, on and outside the
    /// quantisation range, in every category's schema.
    #[test]
    fn has_key_is_key_equality() {
        let mut rng = Rng::new(11);
        for category in Category::ALL {
            let schema = category.schema();
            for _ in 0..20_000 {
                let mut v = || rng.f32() * 2.4 - 1.2;
                let node = Node {
                    pos: [v(), v(), v()],
                    radius: v().abs() * schema.radius_max,
                    kind: (rng.next_u32() % 4) as u8,
                };
                let own = node.key(schema);
                assert!(node.has_key(schema, &own));
                for probe in 0..4 {
                    let mut other = own;
                    other[probe] = other[probe].wrapping_add(1 + (rng.next_u32() % 2) as u8);
                    assert_eq!(node.has_key(schema, &other), node.key(schema) == other);
                }
            }
        }
    }
}
