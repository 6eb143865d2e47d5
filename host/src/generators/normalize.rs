//! Image-aligned normalisation (DESIGN §2): scale and translate a graph so
//! that the silhouette of its decoded asset under the canonical camera is
//! centred and its bounding square spans 90% of the image, then snap it to
//! the token grid.

use glam::Vec3;
use procgen3d_core::camera::{Camera, FILL};
use procgen3d_core::graph::ProcGraph;

use crate::mesh::{self, DecodeOptions};
use crate::token_io::{detokenize, tokenize};

/// Fit iterations: decoded radii depend on the scale (tree radii are in
/// normalised units), so the fit is repeated until it settles.
const ITERATIONS: usize = 6;

/// The silhouette's bounding box in NDC, `(min_x, min_y, max_x, max_y)`, of
/// the bare decoded asset; `None` if nothing projects.
pub fn silhouette_box(graph: &ProcGraph, cam: &Camera) -> Option<[f32; 4]> {
    let mesh = mesh::decode(graph, &DecodeOptions::bare());
    let mut b = [f32::INFINITY, f32::INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY];
    for part in &mesh.parts {
        for p in &part.positions {
            let q = cam.project(*p)?;
            b = [b[0].min(q.x), b[1].min(q.y), b[2].max(q.x), b[3].max(q.y)];
        }
    }
    b[0].is_finite().then_some(b)
}

/// Normalises `graph` and snaps it to its canonical quantised form (vertices
/// at bin centres, in traversal order). `None` when the graph cannot be fitted
/// (nothing visible, degenerate, or it collapses when quantised).
pub fn normalize(mut graph: Box<ProcGraph>) -> Option<Box<ProcGraph>> {
    let cam = Camera::canonical();
    let d = cam.distance();
    for _ in 0..ITERATIONS {
        let b = silhouette_box(&graph, &cam)?;
        let (cx, cy) = ((b[0] + b[2]) * 0.5, (b[1] + b[3]) * 0.5);
        let size = (b[2] - b[0]).max(b[3] - b[1]);
        if size.is_nan() || size <= 1e-6 {
            return None;
        }
        // Move the centre onto the view axis (at the origin's depth), then
        // scale about the origin.
        let shift = -(cam.right * cx + cam.up * cy) * (d / cam.focal);
        let k = 2.0 * FILL / size;
        for n in graph.nodes_mut() {
            let p = (Vec3::from(n.pos) + shift) * k;
            n.pos = p.to_array();
            n.radius *= k;
        }
    }
    // Quantisation clamps to [-1, 1]: a graph reaching past it would move.
    if graph.nodes().iter().any(|n| n.pos.iter().any(|c| c.abs() > 1.0)) {
        return None;
    }
    let category = graph.category();
    let stream = tokenize(&graph, category.default_order()).ok()?;
    let snapped = detokenize(category, &stream).ok()?;
    Some(snapped)
}
