//! The family of a graph: the coarse kind of shape its generator drew —
//! a cactus is columnar (a trunk with arms), globular (one barrel) or a
//! prickly pear (chained flat pads) — read from the structure alone.
//!
//! Why it exists: the nearest mask often belongs to another family than the
//! picture's (a blob of pads and a barrel have alike silhouettes, and a 3D
//! shape of the wrong family is the costliest miss there is), while the
//! prior, which reads the picture's colours and shading, tells the family
//! apart almost always. So the neighbour the search copies is the nearest
//! mask *of the family the prior decodes* (DESIGN §8,
//! [`crate::reconstruct::retrieve_fitted`]).
//!
//! The rules follow the cactus generator's conventions, which the decoders
//! share: a pad carries a marker, a thin tip beside a vertex of three or
//! more neighbours ([`crate::raster::is_pad_marker`]); a trunk with arms has
//! a fork; a barrel is a single chain. Other categories have one family.

use crate::graph::{Category, Graph};
use crate::raster::is_pad_marker;

/// The coarse kind of a graph's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// A cactus trunk with arms: a fork, no pad marker.
    Columnar,
    /// A single-chain cactus (a barrel), or an empty one.
    Globular,
    /// A cactus of pads: at least one pad marker.
    PricklyPear,
    /// A category without families (trees, pines, bridges).
    Single,
}

impl Family {
    /// The family of `graph`. Linear in vertices times edges (no scratch).
    pub fn of<const N: usize, const M: usize>(graph: &Graph<N, M>) -> Family {
        if graph.category() != Category::Cactus {
            return Family::Single;
        }
        let nodes = graph.nodes();
        let degree = |v: usize| {
            graph
                .edges()
                .iter()
                .filter(|e| e.a as usize == v || e.b as usize == v)
                .count()
        };
        let mut fork = false;
        for (m, marker) in nodes.iter().enumerate() {
            let d = degree(m);
            fork |= d >= 3;
            if d != 1 {
                continue;
            }
            // A tip: its one neighbour is the marker's host if it forks.
            let Some(e) = graph.edges().iter().find(|e| e.a as usize == m || e.b as usize == m) else {
                continue;
            };
            let c = if e.a as usize == m { e.b } else { e.a } as usize;
            let Some(host) = nodes.get(c) else { continue };
            let distance = {
                let [dx, dy, dz] = [0, 1, 2].map(|i| marker.pos[i] - host.pos[i]);
                libm::sqrtf(dx * dx + dy * dy + dz * dz)
            };
            if degree(c) >= 3 && is_pad_marker(distance, host.radius, marker.radius) {
                return Family::PricklyPear;
            }
        }
        if fork {
            Family::Columnar
        } else {
            Family::Globular
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::{Edge, Node};

    type G = Graph<32, 32>;

    fn cactus(nodes: &[([f32; 3], f32)], edges: &[(u16, u16)]) -> G {
        let mut g = G::new(Category::Cactus);
        for &(pos, radius) in nodes {
            g.push_node(Node {
                pos,
                radius,
                ..Node::default()
            })
            .unwrap();
        }
        for &(a, b) in edges {
            g.push_edge(Edge {
                a,
                b,
                ..Edge::default()
            })
            .unwrap();
        }
        g
    }

    #[test]
    fn chains_forks_and_pads_are_told_apart() {
        let chain = [([0.0, 0.0, 0.0], 0.3), ([0.0, 0.3, 0.0], 0.3), ([0.0, 0.6, 0.0], 0.3)];
        assert_eq!(Family::of(&cactus(&chain, &[(0, 1), (1, 2)])), Family::Globular);
        // An arm leaving the middle vertex: a fork.
        let mut arms = chain.to_vec();
        arms.push(([0.5, 0.3, 0.0], 0.2));
        assert_eq!(Family::of(&cactus(&arms, &[(0, 1), (1, 2), (1, 3)])), Family::Columnar);
        // A thin tip 0.9 radii beside the middle vertex: a pad's marker.
        let mut pad = chain.to_vec();
        pad.push(([0.27, 0.3, 0.0], 0.03));
        assert_eq!(
            Family::of(&cactus(&pad, &[(0, 1), (1, 2), (1, 3)])),
            Family::PricklyPear
        );
        // The same tip, too thick or too far, is an arm.
        pad[3].1 = 0.2;
        assert_eq!(Family::of(&cactus(&pad, &[(0, 1), (1, 2), (1, 3)])), Family::Columnar);
        assert_eq!(Family::of(&G::new(Category::Cactus)), Family::Globular);
        assert_eq!(Family::of(&G::new(Category::Bridge)), Family::Single);
    }
}
