//! Graph silhouettes under the canonical camera: every edge a tapered
//! capsule between its projected end discs, with a radius per category:
//!
//! * cacti — the vertex radius (×[`CACTUS_RIB_SCALE`] for the rib crests);
//! * trees and pines — a rule of the vertex's depth (hops from the root),
//!   which a partial graph knows as soon as the vertex appears: the asset
//!   decoder's pipe rule needs whole subtrees, this one does not; its
//!   constants were fitted to the decoder on training seeds
//!   (`cargo run --release --manifest-path tools/lab/Cargo.toml --bin
//!   fit_silhouette`);
//! * bridges — by member type ([`bridge_radius`], shared with the decoder),
//!   plus deck slabs where two girders and two crossbeams close a panel and
//!   piers from supports down to the lowest vertex.
//!
//! This module holds the drawer, its radius rules and the capsules of
//! plain edges; the families of shapes with more to them are drawn in
//! their own: [`pads`] (tubes as the decoder sweeps them, and prickly-pear
//! pads) and [`bridge`] (member radii, slabs, piers and footings).

use glam::Vec3;

mod bridge;
mod pads;

use bridge::BRIDGE_SCALE;
pub use bridge::{bridge_radius, FOOTING_HALF, PIER_RADIUS};
pub use pads::{is_pad_marker, PAD_THICKNESS};

use super::bitmask::Bitmask;
use super::fill::{fill_capsule, Point};
use crate::camera::Camera;
use crate::graph::{Category, EdgeType, Graph};

/// Radius multiplier of cactus silhouettes: the decoder's rib crests stand
/// 13% proud of the vertex radius, and spines beyond them (fitted on
/// training seeds).
const CACTUS_RIB_SCALE: f32 = 1.16;

/// The pipe rule (da Vinci / Murray): a tip has radius `tip`, a fork
/// `(Σ r_child^γ)^(1/γ)`, capped at `max`. The asset decoder skins trees and
/// pines with it; the rasterizer applies it to whatever part of the graph
/// exists, so on a complete graph the two agree and on a prefix the
/// silhouette is that of the prefix's own tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PipeRule {
    /// Radius of a tip.
    pub tip: f32,
    /// Exponent γ.
    pub gamma: f32,
    /// Largest radius.
    pub max: f32,
}

/// The pipe rule of bare and leafy trees.
pub const TREE_PIPE: PipeRule = PipeRule {
    tip: 0.007,
    gamma: 2.3,
    max: 0.08,
};
/// The pipe rule of pines.
pub const PINE_PIPE: PipeRule = PipeRule {
    tip: 0.004,
    gamma: 2.3,
    max: 0.05,
};

/// Half-width of the band of needles around pine branches.
const PINE_NEEDLE_BAND: f32 = 0.02;
/// Half-width of the band of leaves around the tip chains of leafy trees.
const LEAF_BAND: f32 = 0.06;

/// Tip chains: vertices at most this many hops above a tip carry leaves.
const LEAF_REV_DEPTH: u8 = 3;

/// Unknown depth.
const UNKNOWN: u8 = u8::MAX;

/// The radius rules a [`Silhouette`] draws with; [`RadiusRules::default`]
/// holds the constants above (the decoder's own, plus the foliage bands
/// fitted on training seeds with `cargo run --release --manifest-path
/// tools/lab/Cargo.toml --bin fit_silhouette`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadiusRules {
    /// Cactus radius multiplier.
    pub cactus_scale: f32,
    /// Tree pipe rule.
    pub tree: PipeRule,
    /// Pine pipe rule.
    pub pine: PipeRule,
    /// Pine needle band (every vertex off the trunk is at least this wide).
    pub needle_band: f32,
    /// Leaf band of leafy trees (vertices near tips).
    pub leaf_band: f32,
    /// Bridge member radius multiplier.
    pub bridge_scale: f32,
}

impl Default for RadiusRules {
    fn default() -> Self {
        RadiusRules {
            cactus_scale: CACTUS_RIB_SCALE,
            tree: TREE_PIPE,
            pine: PINE_PIPE,
            needle_band: PINE_NEEDLE_BAND,
            leaf_band: LEAF_BAND,
            bridge_scale: BRIDGE_SCALE,
        }
    }
}

/// Draws graph silhouettes into bitmasks; keeps the vertex depths of the
/// graph it draws (for the tree and pine radius rule) in a fixed array.
pub struct Silhouette<const N: usize> {
    cam: Camera,
    depth: [u8; N],
    parent: [u16; N],
    rev_depth: [u8; N],
    radius: [f32; N],
    /// Σ r^γ of the children (pipe rule).
    acc: [f32; N],
    /// Whether the vertex is on the trunk (trees and pines).
    trunk: [bool; N],
    /// Cactus vertices' edge counts (tips get caps, chains follow their
    /// tangent; [`u16::MAX`] for vertices not yet prepared).
    degree: [u16; N],
    /// Cactus pads: the plane normal of each pad vertex (zero elsewhere), and
    /// which vertices are plane markers (not drawn).
    pad: [[f32; 3]; N],
    marker: [bool; N],
    /// Radius rules in use.
    pub rules: RadiusRules,
}

impl<const N: usize> Default for Silhouette<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Silhouette<N> {
    /// A drawer with every depth unknown.
    pub fn new() -> Self {
        Silhouette {
            cam: Camera::canonical(),
            depth: [UNKNOWN; N],
            parent: [u16::MAX; N],
            rev_depth: [0; N],
            radius: [0.0; N],
            acc: [0.0; N],
            trunk: [false; N],
            degree: [u16::MAX; N],
            pad: [[0.0; 3]; N],
            marker: [false; N],
            rules: RadiusRules::default(),
        }
    }

    /// Forgets what was derived for vertices `from..` (after a rollback), so
    /// they are drawn exactly as a fresh drawer would draw them.
    pub fn forget_from(&mut self, from: usize) {
        if from < N {
            self.depth[from..].fill(UNKNOWN);
            self.parent[from..].fill(u16::MAX);
            self.degree[from..].fill(u16::MAX);
            self.pad[from..].fill([0.0; 3]);
            self.marker[from..].fill(false);
        }
    }

    /// Forgets everything derived from earlier graphs (keeps the rules).
    pub fn reset(&mut self) {
        self.forget_from(0);
    }

    /// The parent of vertex `v` in the tree from the root (as last
    /// prepared; `None` for the root and unreached vertices).
    pub fn parent(&self, v: usize) -> Option<usize> {
        self.parent.get(v).filter(|&&p| p != u16::MAX).map(|&p| p as usize)
    }

    /// The radius the rules give vertex `v` of a plant (as last prepared).
    pub fn plant_radius(&self, category: Category, v: usize) -> f32 {
        let Some(&r) = self.radius.get(v) else { return 0.0 };
        let pipe = if category == Category::Pine {
            self.rules.pine
        } else {
            self.rules.tree
        };
        let r = if r > 0.0 { r } else { pipe.tip };
        match category {
            Category::Pine if !self.trunk[v] => r.max(self.rules.needle_band),
            Category::LeafyTree if self.rev_depth[v] <= LEAF_REV_DEPTH && self.depth[v] != 0 => {
                r.max(self.rules.leaf_band)
            }
            _ => r,
        }
    }

    /// Projects a point with world radius `r` into `mask`'s pixels.
    fn project(&self, p: [f32; 3], r: f32, size: u32) -> Option<(Point, f32)> {
        let q = self.cam.project(Vec3::from(p))?;
        let (x, y) = Camera::ndc_to_pixel(q.x, q.y, size);
        let r_px = self.cam.ndc_radius(r, q.depth) * size as f32 * 0.5;
        Some((Point::new(x, y), r_px))
    }

    fn capsule(&self, mask: &mut Bitmask<'_>, a: [f32; 3], ra: f32, b: [f32; 3], rb: f32) {
        let size = mask.size();
        if let (Some((pa, qa)), Some((pb, qb))) = (self.project(a, ra, size), self.project(b, rb, size)) {
            fill_capsule(mask, pa, qa, pb, qb);
        }
    }

    /// Draws every edge of `graph` (and, for bridges, slabs and piers) into
    /// `mask`, after [`Silhouette::prepare`].
    pub fn draw_graph<const M: usize>(&mut self, graph: &Graph<N, M>, mask: &mut Bitmask<'_>) {
        self.prepare(graph);
        for i in 0..graph.edges().len() {
            self.draw_edge(graph, i, mask);
        }
    }

    /// Derives, for the graph as it stands, each vertex's depth from the root
    /// (the lowest vertex), parent, reverse depth and pipe-rule radius. Call
    /// it when the committed prefix changes; simulations then draw their own
    /// edges with [`Silhouette::draw_edge`] and new vertices take tip radii.
    pub fn prepare<const M: usize>(&mut self, graph: &Graph<N, M>) {
        self.compute_depths(graph);
        let n = graph.nodes().len().min(N);
        self.rev_depth[..n].fill(0);
        self.radius[..n].fill(0.0);
        self.trunk[..n].fill(false);
        let category = graph.category();
        if category == Category::Cactus {
            self.find_pads(graph);
            return;
        }
        if !category.is_plant() {
            return;
        }
        let pipe = if category == Category::Pine {
            self.rules.pine
        } else {
            self.rules.tree
        };
        let max_depth = self.depth[..n]
            .iter()
            .filter(|&&d| d != UNKNOWN)
            .max()
            .copied()
            .unwrap_or(0);
        // Accumulate Σ r^γ into parents, deepest vertices first.
        self.acc[..n].fill(0.0);
        for d in (0..=max_depth).rev() {
            for v in 0..n {
                if self.depth[v] != d {
                    continue;
                }
                let acc = self.acc[v];
                let r = if acc > 0.0 {
                    libm::powf(acc, 1.0 / pipe.gamma).clamp(pipe.tip, pipe.max)
                } else {
                    pipe.tip
                };
                self.radius[v] = r;
                let p = self.parent[v] as usize;
                if p < n {
                    self.acc[p] += libm::powf(r, pipe.gamma);
                    self.rev_depth[p] = self.rev_depth[p].max(self.rev_depth[v].saturating_add(1));
                }
            }
        }
        // The trunk: from the root, always the first child with the largest
        // reverse depth (`deepest`, per parent).
        let mut deepest = [u16::MAX; N];
        for v in 0..n {
            let p = self.parent[v] as usize;
            if p < n && self.rev_depth[v].saturating_add(1) == self.rev_depth[p] && deepest[p] == u16::MAX {
                deepest[p] = v as u16;
            }
        }
        for d in 0..=max_depth {
            for v in 0..n {
                if self.depth[v] != d {
                    continue;
                }
                let p = self.parent[v] as usize;
                self.trunk[v] = if p < n {
                    self.trunk[p] && deepest[p] as usize == v
                } else {
                    d == 0
                };
            }
        }
    }

    /// Depths by relaxation from the root (no queue needed; at most 255
    /// passes, deeper vertices saturate).
    fn compute_depths<const M: usize>(&mut self, graph: &Graph<N, M>) {
        self.depth.fill(UNKNOWN);
        self.parent.fill(u16::MAX);
        let nodes = graph.nodes();
        let Some(root) = (0..nodes.len()).min_by(|&a, &b| nodes[a].pos[1].total_cmp(&nodes[b].pos[1]).then(a.cmp(&b)))
        else {
            return;
        };
        self.depth[root] = 0;
        for _ in 0..u8::MAX {
            let mut changed = false;
            for e in graph.edges() {
                let (a, b) = (e.a as usize, e.b as usize);
                if a >= N || b >= N {
                    continue;
                }
                let (da, db) = (self.depth[a], self.depth[b]);
                if da != UNKNOWN && da.saturating_add(1) < db {
                    self.depth[b] = da + 1;
                    self.parent[b] = a as u16;
                    changed = true;
                } else if db != UNKNOWN && db.saturating_add(1) < da {
                    self.depth[a] = db + 1;
                    self.parent[a] = b as u16;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
    }

    /// Draws edge `index` of `graph` into `mask`: the incremental step. The
    /// edge's second vertex, if new, gets depth one more than the first's.
    pub fn draw_edge<const M: usize>(&mut self, graph: &Graph<N, M>, index: usize, mask: &mut Bitmask<'_>) {
        let Some(e) = graph.edges().get(index) else { return };
        let nodes = graph.nodes();
        let (a, b) = (e.a as usize, e.b as usize);
        let (Some(na), Some(nb)) = (nodes.get(a), nodes.get(b)) else {
            return;
        };
        match graph.category() {
            Category::Cactus => {
                if a < N && b < N && (self.marker[a] || self.marker[b]) {
                    return; // plane markers are not part of the asset
                }
                let k = self.rules.cactus_scale;
                let (ra, rb) = (na.radius * k, nb.radius * k);
                let pad = |v: usize| self.pad.get(v).filter(|p| **p != [0.0; 3]).copied();
                let (normal, thickness) = match (pad(a), pad(b)) {
                    (Some(n), Some(_)) => (n, PAD_THICKNESS),
                    _ => ([0.0; 3], 1.0),
                };
                // Tips get the decoder's domed cap. Where a chain passes
                // through a vertex (two neighbours) the section follows the
                // chain's tangent there, so neighbouring segments meet on the
                // same ellipse and bends close.
                let degree = |v: usize| self.degree.get(v).copied().unwrap_or(0);
                let cap = |v: usize| if degree(v) <= 1 { 0.5 } else { 0.0 };
                let dir = (Vec3::from(nb.pos) - Vec3::from(na.pos)).normalize_or(Vec3::Y);
                let ta = self.chain_tangent(graph, a, b).unwrap_or(dir);
                let tb = self.chain_tangent(graph, b, a).map_or(dir, |t| -t);
                self.tube_segment(
                    mask,
                    (na.pos, ra, ta),
                    (nb.pos, rb, tb),
                    normal,
                    thickness,
                    (cap(a) * 0.4, cap(b)),
                );
            }
            Category::Bridge => {
                let r = EdgeType::from_index(e.kind).map_or(0.005, bridge_radius) * self.rules.bridge_scale;
                self.capsule(mask, na.pos, r, nb.pos, r);
                self.bridge_extras(graph, index, mask);
            }
            category => {
                if a < N && b < N {
                    // A vertex new since `prepare` is a tip hanging off its parent.
                    if self.depth[a] == UNKNOWN {
                        self.depth[a] = if self.depth[b] == UNKNOWN {
                            0
                        } else {
                            self.depth[b].saturating_add(1)
                        };
                        self.radius[a] = 0.0;
                        self.rev_depth[a] = 0;
                        self.trunk[a] = false;
                        self.parent[a] = b as u16;
                    }
                    if self.depth[b] == UNKNOWN {
                        self.depth[b] = self.depth[a].saturating_add(1);
                        self.radius[b] = 0.0;
                        self.rev_depth[b] = 0;
                        self.trunk[b] = false;
                        self.parent[b] = a as u16;
                    }
                }
                let (ra, rb) = (self.plant_radius(category, a), self.plant_radius(category, b));
                self.capsule(mask, na.pos, ra, nb.pos, rb);
            }
        }
    }
}

/// Convex hull of `pts` (sorted in place) into `out` (Andrew's monotone
/// chain); returns the hull's vertex count. `out` needs `pts.len() + 1` slots.
fn convex_hull(pts: &mut [Point], out: &mut [Point]) -> usize {
    // Insertion sort by (x, y): small fixed inputs, no allocation, no panic.
    for i in 1..pts.len() {
        let mut j = i;
        while j > 0 && (pts[j - 1].x, pts[j - 1].y) > (pts[j].x, pts[j].y) {
            pts.swap(j - 1, j);
            j -= 1;
        }
    }
    let cross = |o: Point, a: Point, b: Point| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let mut k = 0usize;
    for &p in pts.iter() {
        while k >= 2 && cross(out[k - 2], out[k - 1], p) <= 0.0 {
            k -= 1;
        }
        out[k] = p;
        k += 1;
    }
    let lower = k + 1;
    for &p in pts.iter().rev().skip(1) {
        while k >= lower && cross(out[k - 2], out[k - 1], p) <= 0.0 {
            k -= 1;
        }
        if k < out.len() {
            out[k] = p;
            k += 1;
        }
    }
    k.saturating_sub(1)
}
