//! Whether a bridge is a bridge: one connected structure standing on at
//! least two supports, every member's force sign and CEM role one its type
//! admits ([`EdgeType::admits`]). The grammar makes every decoded bridge so
//! (`tokens::builder`); this is the independent count the evaluation and
//! the tests read.

use super::{EdgeType, Graph};

/// How a bridge graph hangs together.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BridgeStructure {
    /// Connected components over the vertices (0 for an empty graph).
    pub components: usize,
    /// Vertices of a support type ([`crate::graph::NodeType::is_support`]).
    pub supports: usize,
    /// Members whose force sign or CEM role their type does not admit (or
    /// whose classes are out of range).
    pub inconsistent_members: usize,
}

impl BridgeStructure {
    /// Measures `graph` (any category; only bridges have supports).
    pub fn of<const N: usize, const M: usize>(graph: &Graph<N, M>) -> BridgeStructure {
        let n = graph.nodes().len().min(N);
        let mut up = [0u16; N];
        for (i, u) in up.iter_mut().enumerate().take(n) {
            *u = i as u16;
        }
        fn root<const N: usize>(up: &mut [u16; N], mut x: usize) -> usize {
            while up[x] as usize != x {
                up[x] = up[up[x] as usize];
                x = up[x] as usize;
            }
            x
        }
        let mut inconsistent = 0;
        for e in graph.edges() {
            let (a, b) = (e.a as usize, e.b as usize);
            if a < n && b < n {
                let (ra, rb) = (root(&mut up, a), root(&mut up, b));
                up[ra] = rb as u16;
            }
            inconsistent += usize::from(!EdgeType::admits_classes(e.kind, e.force, e.cem));
        }
        let components = (0..n).filter(|&i| root(&mut up, i) == i).count();
        let supports = graph.nodes().iter().filter(|v| v.is_support()).count();
        BridgeStructure {
            components,
            supports,
            inconsistent_members: inconsistent,
        }
    }

    /// One connected structure on at least two supports with consistent members.
    pub fn is_valid(&self) -> bool {
        self.components == 1 && self.supports >= 2 && self.inconsistent_members == 0
    }
}
