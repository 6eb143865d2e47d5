//! Bridges: member radii by type (shared with the decoder), and what the
//! decoder adds around the members — deck slabs where two girders and two
//! crossbeams close a panel, piers from supports down to the lowest vertex,
//! and footing boxes.

use super::{convex_hull, Silhouette};
use crate::graph::{EdgeType, Graph, NodeType};
use crate::raster::bitmask::Bitmask;
use crate::raster::fill::{fill_convex, Point};

/// Bridge member radius multiplier of the silhouette (fitted on training
/// seeds: thin members cover more of the renderer's supersampled pixels than
/// their centre-sampled width).
pub(super) const BRIDGE_SCALE: f32 = 1.2;

/// The radius (normalised units) of a bridge member type, as the decoder
/// draws it.
pub const fn bridge_radius(kind: EdgeType) -> f32 {
    match kind {
        EdgeType::DeckGirder => 0.013,
        EdgeType::Crossbeam => 0.007,
        EdgeType::PierColumn => 0.02,
        EdgeType::PylonLeg => 0.018,
        EdgeType::PylonBeam => 0.011,
        EdgeType::ArchRib => 0.015,
        // Cables and light members stay about 1 px wide at 128²: thinner
        // ones alias into dotted lines in any rasterizer.
        EdgeType::MainCable => 0.009,
        EdgeType::Hanger | EdgeType::Stay => 0.0075,
        EdgeType::Strut => 0.009,
        EdgeType::TrussChord => 0.011,
        EdgeType::TrussDiagonal | EdgeType::TrussVertical => 0.008,
        EdgeType::Bracing => 0.007,
    }
}

/// Radius of the piers the decoder stands under bridge supports.
pub const PIER_RADIUS: f32 = 0.016;
/// Half-sizes of the footing box under every bridge support.
pub const FOOTING_HALF: [f32; 3] = [0.03, 0.008, 0.03];

impl<const N: usize> Silhouette<N> {
    /// The decoder's footing box at `c`: the hull of its projected corners.
    pub(super) fn footing(&self, mask: &mut Bitmask<'_>, c: [f32; 3]) {
        let size = mask.size();
        let mut pts = [Point::new(0.0, 0.0); 8];
        for (i, p) in pts.iter_mut().enumerate() {
            let sx = if i & 1 == 0 { -1.0 } else { 1.0 };
            let sy = if i & 2 == 0 { -1.0 } else { 1.0 };
            let sz = if i & 4 == 0 { -1.0 } else { 1.0 };
            let q = [
                c[0] + sx * FOOTING_HALF[0],
                c[1] + sy * FOOTING_HALF[1],
                c[2] + sz * FOOTING_HALF[2],
            ];
            match self.project(q, 0.0, size) {
                Some((pt, _)) => *p = pt,
                None => return,
            }
        }
        let mut hull = [Point::new(0.0, 0.0); 9];
        let h = convex_hull(&mut pts, &mut hull);
        fill_convex(mask, &hull[..h]);
    }

    /// Deck slabs completed by edge `index`, and piers under its supports.
    pub(super) fn bridge_extras<const M: usize>(&self, graph: &Graph<N, M>, index: usize, mask: &mut Bitmask<'_>) {
        let edges = graph.edges();
        let nodes = graph.nodes();
        let e = edges[index];
        let has = |kind: EdgeType, u: u16, v: u16| {
            edges[..=index]
                .iter()
                .any(|x| x.kind == kind as u8 && ((x.a, x.b) == (u, v) || (x.a, x.b) == (v, u)))
        };
        let partners = |u: u16| {
            edges[..=index].iter().filter_map(move |x| {
                if x.kind != EdgeType::Crossbeam as u8 {
                    None
                } else if x.a == u {
                    Some(x.b)
                } else if x.b == u {
                    Some(x.a)
                } else {
                    None
                }
            })
        };
        let mut quad = |p: [u16; 4]| {
            let size = mask.size();
            let mut pts = [Point::new(0.0, 0.0); 4];
            for (k, &v) in p.iter().enumerate() {
                match nodes.get(v as usize).and_then(|n| self.project(n.pos, 0.0, size)) {
                    Some((pt, _)) => pts[k] = pt,
                    None => return,
                }
            }
            fill_convex(mask, &pts);
        };
        if e.kind == EdgeType::DeckGirder as u8 {
            for a2 in partners(e.a) {
                for b2 in partners(e.b) {
                    if has(EdgeType::DeckGirder, a2, b2) {
                        quad([e.a, e.b, b2, a2]);
                    }
                }
            }
        } else if e.kind == EdgeType::Crossbeam as u8 {
            for x in edges[..=index].iter().filter(|x| x.kind == EdgeType::DeckGirder as u8) {
                let (p, q) = if x.a == e.a || x.b == e.a {
                    (e.a, e.b)
                } else if x.a == e.b || x.b == e.b {
                    (e.b, e.a)
                } else {
                    continue;
                };
                let far = if x.a == p { x.b } else { x.a };
                for far2 in partners(far) {
                    if far2 != p && has(EdgeType::DeckGirder, q, far2) {
                        quad([p, far, far2, q]);
                    }
                }
            }
        }
        // Piers: from each support endpoint down to the lowest vertex.
        let ground = nodes.iter().map(|n| n.pos[1]).fold(f32::INFINITY, f32::min) - 0.01;
        for v in [e.a, e.b] {
            let Some(n) = nodes.get(v as usize) else { continue };
            let support = NodeType::from_index(n.kind).is_some_and(|k| k.is_support() || k == NodeType::Pier);
            if !support {
                continue;
            }
            if n.pos[1] - ground > 0.03 {
                let foot = [n.pos[0], ground, n.pos[2]];
                self.capsule(mask, n.pos, PIER_RADIUS, foot, PIER_RADIUS);
            }
            self.footing(mask, [n.pos[0], ground + FOOTING_HALF[1], n.pos[2]]);
        }
    }
}
