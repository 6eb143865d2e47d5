//! Rooting a graph and splitting it into stems (chains), the skinning
//! structure of the plant decoders.
//!
//! The root is the lowest vertex (as in the tokens). A breadth-first
//! spanning tree gives parents and children; edges outside it (a predicted
//! plant graph may have cycles) become two-vertex chains of their own. At a
//! vertex with several children one child continues the current chain and
//! every other starts a new chain at that vertex, so tubes overlap at forks.

use glam::Vec3;
use procgen3d_core::graph::ProcGraph;

/// A graph as a rooted tree.
#[derive(Clone, Debug)]
pub struct Rooted {
    /// The root vertex.
    pub root: usize,
    /// Parent in the spanning tree.
    pub parent: Vec<Option<usize>>,
    /// Children in the spanning tree, in edge order.
    pub children: Vec<Vec<usize>>,
    /// Hops to the farthest tip below (0 at tips).
    pub rev_depth: Vec<u32>,
    /// Edges not in the spanning tree.
    pub extra: Vec<(usize, usize)>,
    /// Vertices in breadth-first order from the root.
    pub order: Vec<usize>,
}

/// Which child continues a chain at a fork.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Continue {
    /// The child with the largest reverse depth (trees: the longest stem).
    Deepest,
    /// The child that turns least from the incoming direction (cacti: the
    /// trunk goes on past an arm, an axis past a side pad).
    Straightest,
}

impl Rooted {
    /// Roots `graph` at its lowest vertex.
    pub fn new(graph: &ProcGraph) -> Rooted {
        let n = graph.nodes().len();
        let root = (0..n)
            .min_by(|&a, &b| {
                let (pa, pb) = (graph.nodes()[a].pos, graph.nodes()[b].pos);
                pa[1].total_cmp(&pb[1]).then(a.cmp(&b))
            })
            .unwrap_or(0);
        let mut adj = vec![Vec::new(); n];
        for e in graph.edges() {
            let (a, b) = (e.a as usize, e.b as usize);
            if a < n && b < n && a != b {
                adj[a].push(b);
                adj[b].push(a);
            }
        }
        let mut parent = vec![None; n];
        let mut children = vec![Vec::new(); n];
        let mut seen = vec![false; n];
        let mut order = Vec::with_capacity(n);
        if n > 0 {
            seen[root] = true;
            order.push(root);
        }
        let mut head = 0;
        while head < order.len() {
            let u = order[head];
            head += 1;
            for &v in &adj[u] {
                if !seen[v] {
                    seen[v] = true;
                    parent[v] = Some(u);
                    children[u].push(v);
                    order.push(v);
                }
            }
        }
        let mut extra = Vec::new();
        for e in graph.edges() {
            let (a, b) = (e.a as usize, e.b as usize);
            if a < n && b < n && a != b && parent[a] != Some(b) && parent[b] != Some(a) {
                extra.push((a, b));
            }
        }
        let mut rev_depth = vec![0u32; n];
        for &u in order.iter().rev() {
            if let Some(p) = parent[u] {
                rev_depth[p] = rev_depth[p].max(rev_depth[u] + 1);
            }
        }
        Rooted {
            root,
            parent,
            children,
            rev_depth,
            extra,
            order,
        }
    }

    /// Splits the tree into chains (vertex lists), the root's chain first.
    pub fn chains(&self, positions: &[Vec3], rule: Continue) -> Vec<Vec<usize>> {
        let mut chains = Vec::new();
        if self.order.is_empty() {
            return chains;
        }
        let mut starts: Vec<Vec<usize>> = vec![vec![self.root]];
        while let Some(mut chain) = starts.pop() {
            loop {
                let u = *chain.last().unwrap_or(&self.root);
                let kids = &self.children[u];
                if kids.is_empty() {
                    break;
                }
                let incoming = match chain.len() {
                    1 => Vec3::Y,
                    k => (positions[u] - positions[chain[k - 2]]).normalize_or(Vec3::Y),
                };
                let best = match rule {
                    Continue::Deepest => *kids
                        .iter()
                        .max_by(|&&a, &&b| self.rev_depth[a].cmp(&self.rev_depth[b]).then(b.cmp(&a)))
                        .unwrap_or(&kids[0]),
                    Continue::Straightest => *kids
                        .iter()
                        .max_by(|&&a, &&b| {
                            let da = (positions[a] - positions[u]).normalize_or(Vec3::Y).dot(incoming);
                            let db = (positions[b] - positions[u]).normalize_or(Vec3::Y).dot(incoming);
                            da.total_cmp(&db).then(b.cmp(&a))
                        })
                        .unwrap_or(&kids[0]),
                };
                for &k in kids.iter().rev() {
                    if k != best {
                        starts.push(vec![u, k]);
                    }
                }
                chain.push(best);
            }
            chains.push(chain);
        }
        for &(a, b) in &self.extra {
            chains.push(vec![a, b]);
        }
        chains
    }
}
