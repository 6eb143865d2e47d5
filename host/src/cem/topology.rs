//! The CEM topology: nodes, trail and deviation edges, trails, sequences and
//! auxiliary trails.

use std::collections::HashMap;

use glam::DVec3;

/// A node of the topology.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// The caller's key (node ids in files).
    pub key: i64,
    /// Position (only origins' positions are read).
    pub xyz: DVec3,
    /// Applied load.
    pub load: DVec3,
    /// Whether the node ends a trail.
    pub is_support: bool,
}

/// A plane a trail edge's far node must land on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// A point on the plane.
    pub origin: DVec3,
    /// Its normal.
    pub normal: DVec3,
}

/// A trail edge between node indices `u` and `v`.
#[derive(Clone, Debug, PartialEq)]
pub struct TrailEdge {
    /// One end (index into [`Topology::nodes`]).
    pub u: usize,
    /// The other end.
    pub v: usize,
    /// Signed length: < 0 compression, > 0 tension.
    pub length: f64,
    /// Optional landing plane.
    pub plane: Option<Plane>,
}

/// A deviation edge between node indices `u` and `v`.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviationEdge {
    /// One end.
    pub u: usize,
    /// The other end.
    pub v: usize,
    /// Signed force: < 0 compression, > 0 tension.
    pub force: f64,
}

/// Why a topology cannot be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TopologyError {
    /// An edge names a node key that does not exist.
    #[error("edge {u}-{v} names a node that does not exist")]
    UnknownNode {
        /// First key.
        u: i64,
        /// Second key.
        v: i64,
    },
    /// Two nodes share a key.
    #[error("node key {0} appears twice")]
    DuplicateKey(i64),
    /// An edge joins a node to itself.
    #[error("edge {0}-{0} joins a node to itself")]
    SelfLoop(i64),
    /// A node has more than two trail edges, so trails are not paths.
    #[error("node {0} has more than two trail edges")]
    Branching(i64),
    /// A trail has no support, or reaches a second support.
    #[error("the trail through node {0} does not end at exactly one support")]
    BadTrail(i64),
    /// A node is on no trail and auxiliary trails are off.
    #[error("node {0} is on no trail (enable auxiliary trails or add a trail edge)")]
    NotOnTrail(i64),
    /// A shift names a node that is not an origin.
    #[error("shift_trail: node {0} is not the origin of a trail")]
    NotAnOrigin(i64),
    /// A value is NaN or infinite.
    #[error("node {0} has a non-finite position or load")]
    NonFinite(i64),
    /// A trail length or deviation force is NaN or infinite.
    #[error("edge {u}-{v} has a non-finite length or force")]
    NonFiniteEdge {
        /// First key.
        u: i64,
        /// Second key.
        v: i64,
    },
    /// Two edges (trail or deviation) join the same two nodes.
    #[error("edge {u}-{v} appears twice (as trail or deviation edges)")]
    DuplicateEdge {
        /// First key.
        u: i64,
        /// Second key.
        v: i64,
    },
    /// A support has two trail edges: it would sit inside a trail (or close
    /// a cycle of trail edges) instead of ending one.
    #[error("support {0} has two trail edges; a support must end its trail")]
    SupportInsideTrail(i64),
    /// A trail edge is on no trail: it closes a cycle of trail edges.
    #[error("trail edge {u}-{v} closes a cycle of trail edges")]
    TrailCycle {
        /// First key.
        u: i64,
        /// Second key.
        v: i64,
    },
    /// An auxiliary support needs a key above the largest, which would
    /// overflow `i64`.
    #[error("no key is left for an auxiliary support (the largest node key is {0})")]
    KeyOverflow(i64),
    /// A shift so large that the trail's sequences overflow.
    #[error("shift_trail: shift {shift} of the trail from node {key} is too large")]
    ShiftTooLarge {
        /// The origin's key.
        key: i64,
        /// The shift asked for.
        shift: u64,
    },
}

/// Nodes and edges, with the trails and sequences derived from them.
#[derive(Clone, Debug, PartialEq)]
pub struct Topology {
    /// Nodes in insertion order (auxiliary supports appended).
    pub nodes: Vec<Node>,
    /// Trail edges in insertion order (auxiliary trail edges appended).
    pub trail_edges: Vec<TrailEdge>,
    /// Deviation edges in insertion order.
    pub deviation_edges: Vec<DeviationEdge>,
    /// Trails as node indices, origin first, support last, in processing order.
    pub trails: Vec<Vec<usize>>,
    /// Sequence shift of each trail.
    pub shifts: Vec<usize>,
    /// Indices of nodes added by auxiliary trails.
    pub auxiliary_nodes: Vec<usize>,
}

/// Length and direction of an auxiliary trail (compas_cem defaults).
pub const AUX_LENGTH: f64 = -1.0;
/// Direction of an auxiliary trail before normalisation.
pub const AUX_DIRECTION: DVec3 = DVec3::new(1.0, 1.0, 1.0);

impl Topology {
    /// Builds the topology from keyed nodes and key-pair edges, then its
    /// trails (with auxiliary trails when `auxiliary_trails`).
    pub fn new(
        nodes: Vec<Node>,
        trail_edges: Vec<(i64, i64, f64, Option<Plane>)>,
        deviation_edges: Vec<(i64, i64, f64)>,
        auxiliary_trails: bool,
    ) -> Result<Topology, TopologyError> {
        let mut index = HashMap::new();
        for (i, n) in nodes.iter().enumerate() {
            if index.insert(n.key, i).is_some() {
                return Err(TopologyError::DuplicateKey(n.key));
            }
            if !(n.xyz.is_finite() && n.load.is_finite()) {
                return Err(TopologyError::NonFinite(n.key));
            }
        }
        let lookup = |u: i64, v: i64| -> Result<(usize, usize), TopologyError> {
            if u == v {
                return Err(TopologyError::SelfLoop(u));
            }
            match (index.get(&u), index.get(&v)) {
                (Some(&a), Some(&b)) => Ok((a, b)),
                _ => Err(TopologyError::UnknownNode { u, v }),
            }
        };
        // compas keeps one edge per node pair; a second one would silently
        // replace the first there and double-count here, so it is refused.
        let mut pairs = std::collections::HashSet::new();
        let mut check = |u: i64, v: i64, value: f64, finite_plane: bool| -> Result<(usize, usize), TopologyError> {
            let (a, b) = lookup(u, v)?;
            if !(value.is_finite() && finite_plane) {
                return Err(TopologyError::NonFiniteEdge { u, v });
            }
            if !pairs.insert((a.min(b), a.max(b))) {
                return Err(TopologyError::DuplicateEdge { u, v });
            }
            Ok((a, b))
        };
        let mut trails = Vec::new();
        for (u, v, length, plane) in trail_edges {
            let finite = plane.is_none_or(|p| p.origin.is_finite() && p.normal.is_finite());
            let (u, v) = check(u, v, length, finite)?;
            trails.push(TrailEdge { u, v, length, plane });
        }
        let mut devs = Vec::new();
        for (u, v, force) in deviation_edges {
            let (u, v) = check(u, v, force, true)?;
            devs.push(DeviationEdge { u, v, force });
        }
        let mut t = Topology {
            nodes,
            trail_edges: trails,
            deviation_edges: devs,
            trails: Vec::new(),
            shifts: Vec::new(),
            auxiliary_nodes: Vec::new(),
        };
        t.build_trails(auxiliary_trails)?;
        Ok(t)
    }

    /// Trail neighbours of every node, in trail-edge order.
    fn trail_neighbours(&self) -> Vec<Vec<usize>> {
        let mut nb = vec![Vec::new(); self.nodes.len()];
        for e in &self.trail_edges {
            nb[e.u].push(e.v);
            nb[e.v].push(e.u);
        }
        nb
    }

    /// (Re)builds the trails; see the module docs.
    fn build_trails(&mut self, auxiliary: bool) -> Result<(), TopologyError> {
        if auxiliary {
            let nb = self.trail_neighbours();
            let orphans: Vec<usize> = (0..self.nodes.len()).filter(|&i| nb[i].is_empty()).collect();
            let step = AUX_DIRECTION / AUX_DIRECTION.length() * AUX_LENGTH;
            for n in orphans {
                let largest = self.nodes.iter().map(|n| n.key).max().unwrap_or(-1);
                let key = largest.checked_add(1).ok_or(TopologyError::KeyOverflow(largest))?;
                let xyz = self.nodes[n].xyz + step;
                self.nodes.push(Node {
                    key,
                    xyz,
                    load: DVec3::ZERO,
                    is_support: true,
                });
                let a = self.nodes.len() - 1;
                self.auxiliary_nodes.push(a);
                self.trail_edges.push(TrailEdge {
                    u: n,
                    v: a,
                    length: AUX_LENGTH,
                    plane: None,
                });
            }
        }
        let nb = self.trail_neighbours();
        for (i, list) in nb.iter().enumerate() {
            if list.len() > 2 {
                return Err(TopologyError::Branching(self.nodes[i].key));
            }
            if list.len() == 2 && self.nodes[i].is_support {
                return Err(TopologyError::SupportInsideTrail(self.nodes[i].key));
            }
        }
        let mut on_trail = vec![false; self.nodes.len()];
        self.trails.clear();
        for s in 0..self.nodes.len() {
            if !self.nodes[s].is_support || on_trail[s] {
                continue;
            }
            let mut path = vec![s];
            on_trail[s] = true;
            let mut cur = s;
            while let Some(&next) = nb[cur].iter().find(|&&x| !on_trail[x]) {
                if self.nodes[next].is_support {
                    return Err(TopologyError::BadTrail(self.nodes[next].key));
                }
                on_trail[next] = true;
                path.push(next);
                cur = next;
            }
            path.reverse();
            self.trails.push(path);
        }
        self.shifts = vec![0; self.trails.len()];
        for (i, done) in on_trail.iter().enumerate() {
            if !done {
                return Err(if nb[i].is_empty() {
                    TopologyError::NotOnTrail(self.nodes[i].key)
                } else {
                    TopologyError::BadTrail(self.nodes[i].key)
                });
            }
        }
        // Every trail edge must link two consecutive nodes of one trail; one
        // that does not closes a cycle and would carry no force.
        let mut used = std::collections::HashSet::new();
        for trail in &self.trails {
            for w in trail.windows(2) {
                used.insert((w[0].min(w[1]), w[0].max(w[1])));
            }
        }
        if let Some(e) = self
            .trail_edges
            .iter()
            .find(|e| !used.contains(&(e.u.min(e.v), e.u.max(e.v))))
        {
            return Err(TopologyError::TrailCycle {
                u: self.nodes[e.u].key,
                v: self.nodes[e.v].key,
            });
        }
        Ok(())
    }

    /// Shifts the trail whose origin has `key` so its nodes' sequences start
    /// at `shift` (any shift whose sequences fit `usize`: nothing iterates
    /// over empty sequences, so a large one costs nothing).
    pub fn shift_trail(&mut self, key: i64, shift: u64) -> Result<(), TopologyError> {
        let t = self
            .trails
            .iter()
            .position(|t| self.nodes[t[0]].key == key)
            .ok_or(TopologyError::NotAnOrigin(key))?;
        let start = usize::try_from(shift).ok();
        match start.filter(|s| s.checked_add(self.trails[t].len()).is_some()) {
            Some(start) => self.shifts[t] = start,
            None => return Err(TopologyError::ShiftTooLarge { key, shift }),
        }
        Ok(())
    }

    /// Sequence of every node.
    pub fn sequences(&self) -> Vec<usize> {
        let mut seq = vec![0; self.nodes.len()];
        for (t, trail) in self.trails.iter().enumerate() {
            for (i, &n) in trail.iter().enumerate() {
                seq[n] = self.shifts[t] + i;
            }
        }
        seq
    }

    /// Number of sequences.
    pub fn sequence_count(&self) -> usize {
        self.trails
            .iter()
            .zip(&self.shifts)
            .map(|(t, s)| s + t.len())
            .max()
            .unwrap_or(0)
    }

    /// Whether deviation edge `e` is direct (both ends at one sequence).
    pub fn is_direct(&self, e: &DeviationEdge, seq: &[usize]) -> bool {
        seq[e.u] == seq[e.v]
    }

    /// Index of a node key.
    pub fn index_of(&self, key: i64) -> Option<usize> {
        self.nodes.iter().position(|n| n.key == key)
    }
}
