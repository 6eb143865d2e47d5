//! Tubes as the decoder sweeps them, and cactus pads: the silhouette of a
//! tapered tube segment (the hull of its end sections, caps included), the
//! chain tangents that orient the sections, and the prickly-pear pads found
//! from their marker vertices and drawn flattened.

use glam::Vec3;

use super::{convex_hull, Silhouette};
use crate::graph::Graph;
use crate::raster::bitmask::Bitmask;
use crate::raster::fill::{fill_convex, Point};

/// Thickness of a prickly-pear pad relative to its width (the decoder
/// flattens pad tubes by this ratio in the plane its marker gives).
pub const PAD_THICKNESS: f32 = 0.28;
/// A pad marker lies at most this many host radii from its host vertex...
const PAD_MARKER_MAX_DIST: f32 = 1.2;
/// ...and is at most this fraction of the host's radius.
const PAD_MARKER_MAX_RADIUS: f32 = 0.3;
/// Whether a tip `distance` from its host vertex, of radius
/// `marker_radius` beside a host of radius `host_radius`, is close and thin
/// enough to mark a pad's plane (the rasterizer, the mesh decoder and
/// [`crate::family`] share the rule; the slack absorbs quantisation).
pub fn is_pad_marker(distance: f32, host_radius: f32, marker_radius: f32) -> bool {
    distance <= PAD_MARKER_MAX_DIST * host_radius + 1e-3 && marker_radius <= PAD_MARKER_MAX_RADIUS * host_radius + 4e-3
}

/// Pad vertices on each side of the marker's host along the pad axis.
const PAD_REACH: usize = 4;

/// (cos, sin) of the 12 section points of [`Silhouette::tube_segment`].
#[allow(clippy::excessive_precision)]
const RING: [(f32, f32); 12] = [
    (1.000000000, 0.000000000),
    (0.866025404, 0.500000000),
    (0.500000000, 0.866025404),
    (0.000000000, 1.000000000),
    (-0.500000000, 0.866025404),
    (-0.866025404, 0.500000000),
    (-1.000000000, 0.000000000),
    (-0.866025404, -0.500000000),
    (-0.500000000, -0.866025404),
    (-0.000000000, -1.000000000),
    (0.500000000, -0.866025404),
    (0.866025404, -0.500000000),
];

impl<const N: usize> Silhouette<N> {
    /// Finds prickly-pear pads: a marker is a tip beside an interior vertex
    /// `c` with at least three neighbours, close to it and much thinner; the
    /// pad's plane holds the axis at `c` and the direction to the marker, and
    /// the pad runs [`PAD_REACH`] vertices up and down the axis from `c`.
    pub(super) fn find_pads<const M: usize>(&mut self, graph: &Graph<N, M>) {
        let nodes = graph.nodes();
        let n = nodes.len().min(N);
        self.pad[..n].fill([0.0; 3]);
        self.marker[..n].fill(false);
        self.degree[..n].fill(0);
        for e in graph.edges() {
            for v in [e.a as usize, e.b as usize] {
                if v < n {
                    self.degree[v] = self.degree[v].saturating_add(1);
                }
            }
        }
        for m in 0..n {
            let c = self.parent[m] as usize;
            if self.degree[m] != 1 || c >= n || self.degree[c] < 3 {
                continue;
            }
            let pc = self.parent[c] as usize;
            if pc >= n {
                continue;
            }
            let (pm, pcv, ppc) = (
                Vec3::from(nodes[m].pos),
                Vec3::from(nodes[c].pos),
                Vec3::from(nodes[pc].pos),
            );
            if !is_pad_marker(pm.distance(pcv), nodes[c].radius, nodes[m].radius) {
                continue;
            }
            let axis = (pcv - ppc).normalize_or_zero();
            let Some(normal) = axis.cross(pm - pcv).try_normalize() else {
                continue;
            };
            self.marker[m] = true;
            let nv = normal.to_array();
            // Up the axis towards the pad's anchor...
            let mut u = c;
            for _ in 0..=PAD_REACH {
                self.pad[u] = nv;
                let p = self.parent[u] as usize;
                if p >= n {
                    break;
                }
                u = p;
            }
            // ...and down it, along the straightest child.
            let mut u = c;
            let mut dir = axis;
            for _ in 0..PAD_REACH {
                let here = Vec3::from(nodes[u].pos);
                let mut best: Option<(usize, f32)> = None;
                for e in graph.edges() {
                    let (a, b) = (e.a as usize, e.b as usize);
                    let w = if a == u {
                        b
                    } else if b == u {
                        a
                    } else {
                        continue;
                    };
                    if w >= n || self.parent[w] as usize != u || w == m {
                        continue;
                    }
                    let d = (Vec3::from(nodes[w].pos) - here).normalize_or_zero().dot(dir);
                    if best.is_none_or(|(_, bd)| d > bd) {
                        best = Some((w, d));
                    }
                }
                let Some((w, _)) = best else { break };
                dir = (Vec3::from(nodes[w].pos) - here).normalize_or(dir);
                self.pad[w] = nv;
                u = w;
            }
        }
    }

    /// The silhouette of one tube segment, as the decoder sweeps it: the
    /// convex hull of its two projected cross-section ellipses (flattened by
    /// `thickness` in the plane with `normal`, round when `normal` is zero),
    /// plus the apex of the end cap where an end is a tip (`caps`: start and
    /// end bulge in radii, 0 for none).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn tube_segment(
        &self,
        mask: &mut Bitmask<'_>,
        (a, ra, ta): ([f32; 3], f32, Vec3),
        (b, rb, tb): ([f32; 3], f32, Vec3),
        normal: [f32; 3],
        thickness: f32,
        caps: (f32, f32),
    ) {
        const K: usize = 12;
        let (pa, pb) = (Vec3::from(a), Vec3::from(b));
        let t = (pb - pa).normalize_or(Vec3::Y);
        let n = Vec3::from(normal);
        let size = mask.size();
        let mut pts = [Point::new(0.0, 0.0); 2 * K + 2];
        for (end, (c, r, tc)) in [(pa, ra, ta), (pb, rb, tb)].into_iter().enumerate() {
            // The cross-section at a vertex is perpendicular to the tube's
            // tangent there, as the decoder's rings are.
            let side = if n == Vec3::ZERO {
                tc.any_orthonormal_vector()
            } else {
                n.cross(tc).normalize_or(tc.any_orthonormal_vector())
            };
            let thick = tc.cross(side);
            for (k, &(co, s)) in RING.iter().enumerate() {
                let p = c + (side * co + thick * (s * thickness)) * r;
                match self.project(p.to_array(), 0.0, size) {
                    Some((q, _)) => pts[end * K + k] = q,
                    None => return,
                }
            }
        }
        let apexes = [pa - t * (ra * caps.0), pb + t * (rb * caps.1)];
        for (i, apex) in apexes.into_iter().enumerate() {
            match self.project(apex.to_array(), 0.0, size) {
                Some((q, _)) => pts[2 * K + i] = q,
                None => return,
            }
        }
        let mut hull = [Point::new(0.0, 0.0); 2 * K + 3];
        let h = convex_hull(&mut pts, &mut hull);
        fill_convex(mask, &hull[..h]);
    }

    /// At a vertex `v` with exactly two neighbours, `other` and `w`, the
    /// chain tangent from `w` through `v` towards `other`.
    pub(super) fn chain_tangent<const M: usize>(&self, graph: &Graph<N, M>, v: usize, other: usize) -> Option<Vec3> {
        if self.degree.get(v).copied() != Some(2) {
            return None;
        }
        let w = graph.edges().iter().find_map(|e| {
            let (a, b) = (e.a as usize, e.b as usize);
            if a == v && b != other {
                Some(b)
            } else if b == v && a != other {
                Some(a)
            } else {
                None
            }
        })?;
        let nodes = graph.nodes();
        (Vec3::from(nodes.get(other)?.pos) - Vec3::from(nodes.get(w)?.pos)).try_normalize()
    }
}
