//! Topological similarity (DESIGN §10): `Topo-Sim = 1 − TED / (|V_pred| +
//! |V_gt|)` with the Zhang–Shasha tree edit distance between the rooted
//! skeletons of two plants; for bridges (graphs with cycles) an upper bound
//! of the graph edit distance from a position-guided vertex matching,
//! normalised by `|V| + |V'| + |E| + |E'|`.
//!
//! Costs are unit insertions and deletions; vertices carry no labels, so
//! relabelling is free and only the shape of the skeleton counts.

use procgen3d_core::graph::ProcGraph;

/// A rooted ordered tree in postorder (1-based, as Zhang & Shasha write it).
#[derive(Clone, Debug)]
pub struct Tree {
    /// `l[i]`: the leftmost leaf of node i's subtree (index 0 unused).
    l: Vec<usize>,
    /// Key roots in increasing order.
    keyroots: Vec<usize>,
}

impl Tree {
    /// A tree from child lists (`children[v]` in order, forming a tree)
    /// rooted at `root`.
    pub fn from_children(children: &[Vec<usize>], root: usize) -> Tree {
        let mut l = vec![0];
        // Iterative postorder: (vertex, next child, leftmost leaf so far).
        let mut stack = vec![(root, 0usize, 0usize)];
        while let Some(top) = stack.last_mut() {
            let (v, next) = (top.0, top.1);
            if let Some(&c) = children.get(v).and_then(|cs| cs.get(next)) {
                top.1 += 1;
                stack.push((c, 0, 0));
                continue;
            }
            let lm = stack.pop().map_or(0, |t| t.2);
            let index = l.len();
            let lm = if lm == 0 { index } else { lm };
            l.push(lm);
            if let Some(parent) = stack.last_mut() {
                if parent.2 == 0 {
                    parent.2 = lm;
                }
            }
        }
        // Key roots: the last node with each leftmost leaf.
        let n = l.len() - 1;
        let mut seen = vec![false; n + 1];
        let mut keyroots = Vec::new();
        for i in (1..=n).rev() {
            if !seen[l[i]] {
                seen[l[i]] = true;
                keyroots.push(i);
            }
        }
        keyroots.reverse();
        Tree { l, keyroots }
    }

    /// The rooted skeleton of a plant graph: rooted at its lowest vertex,
    /// spanning its component breadth-first, children ordered by azimuth
    /// around their parent (then index).
    pub fn of_graph(graph: &ProcGraph) -> Tree {
        let nodes = graph.nodes();
        if nodes.is_empty() {
            return Tree::from_children(&[Vec::new()], 0);
        }
        let mut adj = vec![Vec::new(); nodes.len()];
        for e in graph.edges() {
            let (a, b) = (e.a as usize, e.b as usize);
            if a < nodes.len() && b < nodes.len() && a != b {
                adj[a].push(b);
                adj[b].push(a);
            }
        }
        let root = (0..nodes.len())
            .min_by(|&a, &b| nodes[a].pos[1].total_cmp(&nodes[b].pos[1]).then(a.cmp(&b)))
            .unwrap_or(0);
        let mut children = vec![Vec::new(); nodes.len()];
        let mut seen = vec![false; nodes.len()];
        seen[root] = true;
        let mut queue = std::collections::VecDeque::from([root]);
        while let Some(v) = queue.pop_front() {
            let mut next: Vec<usize> = adj[v].iter().copied().filter(|&c| !seen[c]).collect();
            next.sort_unstable();
            next.dedup();
            let azimuth = |c: usize| {
                let (p, q) = (nodes[v].pos, nodes[c].pos);
                (q[2] - p[2]).atan2(q[0] - p[0])
            };
            next.sort_by(|&a, &b| azimuth(a).total_cmp(&azimuth(b)).then(a.cmp(&b)));
            for &c in &next {
                seen[c] = true;
                queue.push_back(c);
            }
            children[v] = next;
        }
        Tree::from_children(&children, root)
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.l.len() - 1
    }

    /// Whether the tree is empty (never: a tree has its root).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Zhang–Shasha tree edit distance with unit insert / delete costs and free
/// relabelling.
pub fn tree_edit_distance(a: &Tree, b: &Tree) -> usize {
    let (n, m) = (a.len(), b.len());
    let w = m + 1;
    let mut td = vec![0u32; (n + 1) * w];
    let mut fd = vec![0u32; (n + 1) * w];
    for &i in &a.keyroots {
        for &j in &b.keyroots {
            let (li, lj) = (a.l[i], b.l[j]);
            fd[(li - 1) * w + lj - 1] = 0;
            for x in li..=i {
                fd[x * w + lj - 1] = fd[(x - 1) * w + lj - 1] + 1;
            }
            for y in lj..=j {
                fd[(li - 1) * w + y] = fd[(li - 1) * w + y - 1] + 1;
            }
            for x in li..=i {
                for y in lj..=j {
                    let del = fd[(x - 1) * w + y] + 1;
                    let ins = fd[x * w + y - 1] + 1;
                    if a.l[x] == li && b.l[y] == lj {
                        let v = del.min(ins).min(fd[(x - 1) * w + y - 1]);
                        fd[x * w + y] = v;
                        td[x * w + y] = v;
                    } else {
                        let sub = fd[(a.l[x] - 1) * w + b.l[y] - 1] + td[x * w + y];
                        fd[x * w + y] = del.min(ins).min(sub);
                    }
                }
            }
        }
    }
    td[n * w + m] as usize
}

/// An upper bound of the unit-cost graph edit distance: vertices matched
/// greedily by distance (closest pairs first), the rest inserted or
/// deleted, and every edge not preserved by the matching inserted or
/// deleted. Any matching bounds the distance from above; this one follows
/// geometry, which is what makes it tight for similar bridges.
pub fn graph_edit_bound(a: &ProcGraph, b: &ProcGraph) -> usize {
    let (na, nb) = (a.nodes(), b.nodes());
    let mut pairs: Vec<(f32, usize, usize)> = Vec::with_capacity(na.len() * nb.len());
    for (i, p) in na.iter().enumerate() {
        for (j, q) in nb.iter().enumerate() {
            let d: f32 = (0..3).map(|k| (p.pos[k] - q.pos[k]).powi(2)).sum();
            pairs.push((d, i, j));
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    let mut to_b = vec![usize::MAX; na.len()];
    let mut taken = vec![false; nb.len()];
    let mut matched = 0;
    for (_, i, j) in pairs {
        if to_b[i] == usize::MAX && !taken[j] {
            to_b[i] = j;
            taken[j] = true;
            matched += 1;
        }
    }
    let key = |x: usize, y: usize| (x.min(y), x.max(y));
    let eb: std::collections::HashSet<(usize, usize)> =
        b.edges().iter().map(|e| key(e.a as usize, e.b as usize)).collect();
    let ea: std::collections::HashSet<(usize, usize)> = a
        .edges()
        .iter()
        .filter_map(|e| {
            let (x, y) = (*to_b.get(e.a as usize)?, *to_b.get(e.b as usize)?);
            (x != usize::MAX && y != usize::MAX).then(|| key(x, y))
        })
        .collect();
    let kept = ea.intersection(&eb).count();
    let vertex_ops = (na.len() - matched) + (nb.len() - matched);
    let edge_ops = (a.edges().len() - kept) + (b.edges().len() - kept);
    vertex_ops + edge_ops
}

/// Topo-Sim of a prediction against the ground truth, in [0, 1].
pub fn topo_sim(pred: &ProcGraph, gt: &ProcGraph) -> f64 {
    if gt.category().is_plant() {
        let (a, b) = (Tree::of_graph(pred), Tree::of_graph(gt));
        1.0 - tree_edit_distance(&a, &b) as f64 / (a.len() + b.len()) as f64
    } else {
        let total = pred.nodes().len() + gt.nodes().len() + pred.edges().len() + gt.edges().len();
        if total == 0 {
            return 1.0;
        }
        1.0 - graph_edit_bound(pred, gt) as f64 / total as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use procgen3d_core::graph::{Category, Edge, Node};

    fn tree(children: &[&[usize]]) -> Tree {
        let c: Vec<Vec<usize>> = children.iter().map(|c| c.to_vec()).collect();
        Tree::from_children(&c, 0)
    }

    #[test]
    fn postorder_leftmost_leaves_and_keyroots() {
        // Zhang & Shasha's shape: f(d(a, c(b)), e) → postorder a b c d e f.
        let t = tree(&[&[1, 5], &[2, 3], &[], &[4], &[], &[]]);
        assert_eq!(t.l, vec![0, 1, 2, 2, 1, 5, 1]);
        assert_eq!(t.keyroots, vec![3, 5, 6]);
    }

    #[test]
    fn known_edit_distances() {
        let single = tree(&[&[]]);
        let path3 = tree(&[&[1], &[2], &[]]);
        let star3 = tree(&[&[1, 2], &[], &[]]);
        let path4 = tree(&[&[1], &[2], &[3], &[]]);
        assert_eq!(tree_edit_distance(&path3, &path3), 0);
        // Same size, other shape: one deletion and one insertion.
        assert_eq!(tree_edit_distance(&path3, &star3), 2);
        assert_eq!(tree_edit_distance(&star3, &path3), 2);
        // Growing a node into a chain: three insertions.
        assert_eq!(tree_edit_distance(&single, &path4), 3);
        // A star of 3 leaves vs a path of 4: delete two leaves (path of 2),
        // insert two nodes: 4 — or re-hang: the optimum is 4.
        let star4 = tree(&[&[1, 2, 3], &[], &[], &[]]);
        assert_eq!(tree_edit_distance(&star4, &path4), 4);
        // Deleting an inner node lifts its children: root(a(b, c)) → root(b, c).
        let lifted = tree(&[&[1, 2], &[], &[]]);
        let nested = tree(&[&[1], &[2, 3], &[], &[]]);
        assert_eq!(tree_edit_distance(&nested, &lifted), 1);
    }

    fn graph(category: Category, pos: &[[f32; 3]], edges: &[(u16, u16)]) -> ProcGraph {
        let mut g = ProcGraph::new(category);
        for &p in pos {
            g.push_node(Node {
                pos: p,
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
    fn topo_sim_of_plants_and_bridges() {
        let y = |v: f32| [0.0, v, 0.0];
        let trunk = graph(Category::Tree, &[y(0.0), y(1.0), y(2.0)], &[(0, 1), (1, 2)]);
        let forked = graph(
            Category::Tree,
            &[y(0.0), y(1.0), [1.0, 2.0, 0.0], [-1.0, 2.0, 0.0]],
            &[(0, 1), (1, 2), (1, 3)],
        );
        assert_eq!(topo_sim(&trunk, &trunk), 1.0);
        // One insertion over 3 + 4 vertices.
        assert!((topo_sim(&trunk, &forked) - (1.0 - 1.0 / 7.0)).abs() < 1e-12);
        // Bridges: a square vs the square with a diagonal: one edge more.
        let sq = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let ring = graph(Category::Bridge, &sq, &[(0, 1), (1, 2), (2, 3), (3, 0)]);
        let braced = graph(Category::Bridge, &sq, &[(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)]);
        assert_eq!(graph_edit_bound(&ring, &ring), 0);
        assert_eq!(graph_edit_bound(&ring, &braced), 1);
        assert!((topo_sim(&ring, &braced) - (1.0 - 1.0 / 17.0)).abs() < 1e-12);
        // A vertex fewer: one vertex and its two edges, plus the closing edge.
        let open = graph(Category::Bridge, &sq[..3], &[(0, 1), (1, 2)]);
        assert_eq!(graph_edit_bound(&open, &ring), 1 + 2);
    }
}
