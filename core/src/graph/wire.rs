//! Reading a graph's postcard bytes *in place*: into a [`Graph`] the caller
//! already holds, one vertex and one edge at a time. `postcard::from_bytes`
//! builds the whole graph by value and moves it (a `ProcGraph` is 21 KB)
//! through several stack frames, which a microcontroller's stack cannot
//! spare; this reader needs a few hundred bytes of stack whatever the
//! capacity. The bytes are those `postcard::to_slice` writes for a graph
//! (the derived `Serialize`): category, then the vertex and the edge
//! sequences.

use core::fmt;

use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};

use super::{Category, Edge, Graph, Node};
use crate::error::{Error, Result};

impl<const N: usize, const M: usize> Graph<N, M> {
    /// Replaces the graph with the one encoded in `bytes` (postcard, as the
    /// derived `Serialize` writes it). Bytes that are not a graph are
    /// [`Error::Malformed`]; more vertices or edges than the capacities are
    /// [`Error::CapacityExceeded`]. On an error the graph is left empty.
    /// Nothing is checked beyond the encoding: see [`Graph::validate`].
    pub fn read_postcard(&mut self, bytes: &[u8]) -> Result<()> {
        let mut full = None;
        let mut de = postcard::Deserializer::from_bytes(bytes);
        let read = GraphSeed {
            graph: self,
            full: &mut full,
        }
        .deserialize(&mut de);
        match (read, full) {
            (Ok(()), _) => Ok(()),
            (Err(_), error) => {
                self.clear();
                Err(error.unwrap_or(Error::Malformed))
            }
        }
    }
}

/// The graph's three fields, read into `graph`; a capacity error is kept in
/// `full` (serde's errors carry no value of ours).
struct GraphSeed<'g, const N: usize, const M: usize> {
    graph: &'g mut Graph<N, M>,
    full: &'g mut Option<Error>,
}

impl<'de, const N: usize, const M: usize> DeserializeSeed<'de> for GraphSeed<'_, N, M> {
    type Value = ();

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> core::result::Result<(), D::Error> {
        d.deserialize_tuple(3, self)
    }
}

impl<'de, const N: usize, const M: usize> Visitor<'de> for GraphSeed<'_, N, M> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a procgen3d graph")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> core::result::Result<(), A::Error> {
        let category: Category = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(0, &self))?;
        self.graph.reset(category);
        let nodes = Items::<'_, N, M, Node> {
            graph: &mut *self.graph,
            full: &mut *self.full,
            push: |g, n| g.push_node(n).map(|_| ()),
        };
        seq.next_element_seed(nodes)?
            .ok_or_else(|| de::Error::invalid_length(1, &"vertices"))?;
        let edges = Items::<'_, N, M, Edge> {
            graph: &mut *self.graph,
            full: &mut *self.full,
            push: |g, e| g.push_edge(e),
        };
        seq.next_element_seed(edges)?
            .ok_or_else(|| de::Error::invalid_length(2, &"edges"))?;
        Ok(())
    }
}

/// One sequence (vertices or edges), each item appended with `push`.
struct Items<'g, const N: usize, const M: usize, T> {
    graph: &'g mut Graph<N, M>,
    full: &'g mut Option<Error>,
    push: fn(&mut Graph<N, M>, T) -> Result<()>,
}

impl<'de, const N: usize, const M: usize, T: de::Deserialize<'de>> DeserializeSeed<'de> for Items<'_, N, M, T> {
    type Value = ();

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> core::result::Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de, const N: usize, const M: usize, T: de::Deserialize<'de>> Visitor<'de> for Items<'_, N, M, T> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a sequence of graph items")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> core::result::Result<(), A::Error> {
        while let Some(item) = seq.next_element::<T>()? {
            if let Err(e) = (self.push)(self.graph, item) {
                *self.full = Some(e);
                return Err(de::Error::custom("capacity exceeded"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::ProcGraph;

    fn sample() -> Graph<8, 8> {
        let mut g = Graph::new(Category::Bridge);
        for i in 0..4 {
            let node = Node {
                pos: [i as f32 * 0.25, 0.5, -0.125],
                radius: 0.01 * i as f32,
                kind: i as u8 % 3,
            };
            g.push_node(node).unwrap();
        }
        for i in 0..3u16 {
            let edge = Edge {
                a: i,
                b: i + 1,
                force: 1,
                kind: (i % 2) as u8,
                cem: 2,
            };
            g.push_edge(edge).unwrap();
        }
        g
    }

    #[test]
    fn reads_what_postcard_writes() {
        let g = sample();
        let mut buf = [0u8; 256];
        let bytes = postcard::to_slice(&g, &mut buf).unwrap();
        let mut back: ProcGraph = Graph::new(Category::Cactus);
        back.read_postcard(bytes).unwrap();
        assert_eq!(back.category(), Category::Bridge);
        assert_eq!(back.nodes(), g.nodes());
        assert_eq!(back.edges(), g.edges());
        // The by-value decoder agrees.
        let by_value: ProcGraph = postcard::from_bytes(bytes).unwrap();
        assert_eq!(by_value, back);
    }

    #[test]
    fn bad_bytes_and_small_capacities_are_errors() {
        let g = sample();
        let mut buf = [0u8; 256];
        let bytes = postcard::to_slice(&g, &mut buf).unwrap();
        let mut small: Graph<3, 8> = Graph::new(Category::Cactus);
        assert_eq!(
            small.read_postcard(bytes),
            Err(Error::CapacityExceeded {
                what: crate::error::Capacity::Nodes,
                limit: 3
            })
        );
        assert!(small.nodes().is_empty() && small.edges().is_empty());
        let mut few_edges: Graph<8, 2> = Graph::new(Category::Cactus);
        assert!(matches!(
            few_edges.read_postcard(bytes),
            Err(Error::CapacityExceeded { limit: 2, .. })
        ));
        let mut g2: ProcGraph = Graph::new(Category::Cactus);
        for cut in 0..bytes.len() {
            assert_eq!(g2.read_postcard(&bytes[..cut]), Err(Error::Malformed), "cut at {cut}");
        }
        assert_eq!(g2.read_postcard(&[200, 1, 2]), Err(Error::Malformed));
    }
}
