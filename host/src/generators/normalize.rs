//! Image-aligned normalisation (DESIGN §2): scale and translate a graph so
//! that the silhouette of its decoded asset under the canonical camera is
//! centred and its bounding square spans 90% of the image, then snap it to
//! the token grid.
//!
//! Perspective makes the fit non-linear (an object seen end-on grows faster
//! than its scale as it nears the camera), so each round decodes the asset
//! once and then, on its vertices, bisects the scale about the view axis —
//! the silhouette's size grows monotonically with it — and recentres the
//! silhouette by a lateral shift. Decoded radii depend on the scale (tree
//! radii are in normalised units), so a few rounds re-decode until it settles.

use glam::Vec3;
use procgen3d_core::camera::{Camera, FILL};
use procgen3d_core::graph::ProcGraph;

use crate::mesh::{self, DecodeOptions};
use crate::token_io::{detokenize, tokenize};

/// Decode-and-fit rounds.
const ROUNDS: usize = 3;
/// Bisection steps on the scale, within a factor of 4 either side of the
/// first guess: a relative precision of 2⁻¹⁵ or better.
const STEPS: usize = 16;

fn vertices(graph: &ProcGraph) -> Vec<Vec3> {
    let mesh = mesh::decode(graph, &DecodeOptions::bare());
    mesh.parts.iter().flat_map(|p| p.positions.iter().copied()).collect()
}

/// The NDC box `(min_x, min_y, max_x, max_y)` of `points` moved by
/// `p·scale + shift`; `None` if any point is behind the near plane.
fn box_of(points: &[Vec3], scale: f32, shift: Vec3, cam: &Camera) -> Option<[f32; 4]> {
    let mut b = [f32::INFINITY, f32::INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY];
    for p in points {
        let q = cam.project(*p * scale + shift)?;
        b = [b[0].min(q.x), b[1].min(q.y), b[2].max(q.x), b[3].max(q.y)];
    }
    b[0].is_finite().then_some(b)
}

/// The silhouette's bounding box in NDC of the bare decoded asset; `None`
/// if nothing projects.
pub fn silhouette_box(graph: &ProcGraph, cam: &Camera) -> Option<[f32; 4]> {
    box_of(&vertices(graph), 1.0, Vec3::ZERO, cam)
}

/// Normalises `graph` and snaps it to its canonical quantised form (vertices
/// at bin centres, in traversal order). `None` when the graph cannot be
/// fitted (nothing visible, degenerate, reaching outside [-1, 1], or
/// collapsing when quantised).
pub fn normalize(mut graph: Box<ProcGraph>) -> Option<Box<ProcGraph>> {
    let cam = Camera::canonical();
    let target = 2.0 * FILL;
    for _ in 0..ROUNDS {
        let pts = vertices(&graph);
        if pts.is_empty() {
            return None;
        }
        let size = |s: f32, t: Vec3| box_of(&pts, s, t, &cam).map(|b| (b[2] - b[0]).max(b[3] - b[1]));
        // Scale about the origin (on the view axis): bisect for the target size,
        // starting around the guess that ignores perspective.
        let guess = match size(1.0, Vec3::ZERO) {
            Some(s) if s > 1e-6 => target / s,
            _ => 1.0,
        };
        let (mut lo, mut hi) = (guess / 4.0, guess * 4.0);
        while size(lo, Vec3::ZERO).is_none_or(|s| s >= target) && lo > 1e-6 {
            lo /= 4.0;
        }
        for _ in 0..STEPS {
            let mid = (lo * hi).sqrt();
            match size(mid, Vec3::ZERO) {
                Some(s) if s < target => lo = mid,
                _ => hi = mid,
            }
        }
        let scale = lo;
        // Recentre laterally, at the depth of the object's centre.
        let b = box_of(&pts, scale, Vec3::ZERO, &cam)?;
        let (cx, cy) = ((b[0] + b[2]) * 0.5, (b[1] + b[3]) * 0.5);
        let depth = cam.distance();
        let shift = -(cam.right * cx + cam.up * cy) * (depth / cam.focal);
        for n in graph.nodes_mut() {
            n.pos = (Vec3::from(n.pos) * scale + shift).to_array();
            n.radius *= scale;
        }
    }
    // Quantisation clamps to [-1, 1]: a graph reaching past it would move.
    if graph.nodes().iter().any(|n| n.pos.iter().any(|c| c.abs() > 1.0)) {
        return None;
    }
    let category = graph.category();
    let stream = tokenize(&graph, category.default_order()).ok()?;
    detokenize(category, &stream).ok()
}
