//! The plant decoders: cactus, tree (bare or leafy) and pine.

use std::f32::consts::TAU;

use glam::Vec3;
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::raster::{is_pad_marker, PipeRule, PAD_THICKNESS, PINE_PIPE, TREE_PIPE};
use procgen3d_core::rng::Rng;

use super::chains::{Continue, Rooted};
use super::shapes::{octahedron, spike, sweep, Tube};
use super::{Material, Mesh};
use crate::noise;

/// Smallest tube radius drawn (normalised units).
const MIN_RADIUS: f32 = 0.002;

fn positions(graph: &ProcGraph) -> Vec<Vec3> {
    graph.nodes().iter().map(|n| Vec3::from(n.pos)).collect()
}

/// Catmull–Rom resampling of a polyline: `sub` points per segment.
fn smooth(points: &[Vec3], radii: &[f32], sub: usize) -> (Vec<Vec3>, Vec<f32>) {
    let m = points.len();
    if m < 3 || sub <= 1 {
        return (points.to_vec(), radii.to_vec());
    }
    let (mut p, mut r) = (Vec::with_capacity(m * sub), Vec::with_capacity(m * sub));
    for i in 0..m - 1 {
        let p0 = points[i.saturating_sub(1)];
        let (p1, p2) = (points[i], points[i + 1]);
        let p3 = points[(i + 2).min(m - 1)];
        for s in 0..sub {
            let t = s as f32 / sub as f32;
            let (t2, t3) = (t * t, t * t * t);
            let q = 0.5
                * ((2.0 * p1)
                    + (p2 - p0) * t
                    + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2
                    + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t3);
            p.push(q);
            r.push(radii[i] + (radii[i + 1] - radii[i]) * t);
        }
    }
    p.push(points[m - 1]);
    r.push(radii[m - 1]);
    (p, r)
}

/// Cactus: star-profile tubes with ribs, flat pads where a pad marker gives
/// the plane (see [`crate::generators::cactus`]), domed caps and spines on
/// the rib crests.
pub fn cactus(graph: &ProcGraph, rng: &mut Rng) -> Mesh {
    let pos = positions(graph);
    let radius: Vec<f32> = graph.nodes().iter().map(|n| n.radius.max(MIN_RADIUS)).collect();
    let rooted = Rooted::new(graph);
    // Pad markers: a tip hanging beside an interior vertex, small and close.
    let mut pad_normal: Vec<Option<Vec3>> = vec![None; pos.len()];
    let mut marker = vec![false; pos.len()];
    for m in 0..pos.len() {
        let Some(c) = rooted.parent[m] else { continue };
        let Some(pc) = rooted.parent[c] else { continue };
        if !rooted.children[m].is_empty() || rooted.children[c].len() < 2 {
            continue;
        }
        if is_pad_marker(pos[m].distance(pos[c]), radius[c], radius[m]) {
            let axis = (pos[c] - pos[pc]).normalize_or(Vec3::Y);
            if let Some(n) = axis.cross(pos[m] - pos[c]).try_normalize() {
                pad_normal[c] = Some(n);
                marker[m] = true;
            }
        }
    }
    let ribs = rng.range(8, 14) as usize;
    let mut mesh = Mesh::default();
    let mut crests = Vec::new();
    for chain in rooted.chains(&pos, Continue::Straightest) {
        if chain.len() == 2 && marker[chain[1]] {
            continue;
        }
        let flatten = chain.iter().find_map(|&v| pad_normal[v]).map(|n| (n, PAD_THICKNESS));
        let pts: Vec<Vec3> = chain.iter().map(|&v| pos[v]).collect();
        // A side chain starts inside its parent: use the child's radius there.
        let mut rad: Vec<f32> = chain.iter().map(|&v| radius[v]).collect();
        if chain.len() > 1 && chain[0] != rooted.root {
            rad[0] = rad[1];
        }
        let (pts, rad) = smooth(&pts, &rad, 3);
        let depth = if flatten.is_some() { 0.03 } else { 0.13 };
        let radial = move |_: usize, k: usize| {
            if k.is_multiple_of(2) {
                1.0 + depth
            } else {
                1.0 - depth * 0.4
            }
        };
        let tube = Tube {
            sides: ribs * 2,
            radial: &radial,
            flatten,
            cap_bulge: 0.5,
            phase: 0.0,
        };
        let part = mesh.part(Material::CactusSkin);
        let rings = sweep(part, &pts, &rad, &tube);
        for (i, ring) in rings.iter().enumerate() {
            if i % 2 == 1 || i + 1 == rings.len() {
                continue;
            }
            for k in (0..ribs * 2).step_by(2) {
                let p = part.positions[(ring.first + k as u32) as usize];
                crests.push((p, (p - ring.centre).normalize_or(Vec3::Y), ring.radius));
            }
        }
    }
    let spines = mesh.part(Material::Spine);
    for (p, out, r) in crests {
        if !rng.chance(0.6) {
            continue;
        }
        let len = (r * 0.35).clamp(0.006, 0.03);
        let jitter = Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5) * 0.6;
        let dir = (out + Vec3::Y * 0.25 + jitter).normalize_or(out);
        spike(spines, p - out * len * 0.2, p + dir * len, len * 0.12);
    }
    mesh
}

/// Pipe-rule radii ([`PipeRule`], shared with the core rasterizer): tips get
/// `tip`, a fork `(Σ r_child^γ)^(1/γ)`, so radius grows with reverse depth and
/// the number of tips it carries; capped at `max`.
pub fn pipe_radii(rooted: &Rooted, pipe: PipeRule) -> Vec<f32> {
    let PipeRule { tip, gamma, max } = pipe;
    let mut r = vec![tip; rooted.parent.len()];
    let mut acc = vec![0.0f32; rooted.parent.len()];
    for &u in rooted.order.iter().rev() {
        if !rooted.children[u].is_empty() {
            r[u] = acc[u].powf(1.0 / gamma).clamp(tip, max);
        }
        if let Some(p) = rooted.parent[u] {
            acc[p] += r[u].powf(gamma);
        }
    }
    r
}

/// Bark tubes for a tree-like graph; returns the mesh, the rooted tree and
/// the radii for the foliage pass.
fn bark(graph: &ProcGraph, pipe: PipeRule, seed: u32) -> (Mesh, Rooted, Vec<f32>) {
    let tip = pipe.tip;
    let pos = positions(graph);
    let rooted = Rooted::new(graph);
    let radius = pipe_radii(&rooted, pipe);
    let mut mesh = Mesh::default();
    let part = mesh.part(Material::Bark);
    for (ci, chain) in rooted.chains(&pos, Continue::Deepest).iter().enumerate() {
        let pts: Vec<Vec3> = chain.iter().map(|&v| pos[v]).collect();
        let mut rad: Vec<f32> = chain.iter().map(|&v| radius[v]).collect();
        if chain.len() > 1 && chain[0] != rooted.root {
            rad[0] = rad[1];
        }
        // No resampling: tubes follow the graph's edges exactly, as the core
        // silhouette rasterizer draws them.
        let thick = rad.first().copied().unwrap_or(tip) > 0.012;
        let sides = if thick { 12 } else { 6 };
        let chain_seed = seed ^ (ci as u32).wrapping_mul(0x9E37_79B9);
        let radial = move |i: usize, k: usize| {
            let a = k as f32 / sides as f32;
            // Furrows run along the stem: stretched noise in (angle, ring).
            1.0 + 0.14 * (noise::value3([a * 6.0, i as f32 * 0.35, 0.0], chain_seed) - 0.5)
        };
        let tube = Tube {
            sides,
            radial: &radial,
            flatten: None,
            cap_bulge: 0.3,
            phase: 0.0,
        };
        sweep(part, &pts, &rad, &tube);
    }
    (mesh, rooted, radius)
}

/// Tree: bark tubes, and with `leaves` clusters of leaves on the tip chains
/// (vertices within two hops of a tip).
pub fn tree(graph: &ProcGraph, leaves: bool, rng: &mut Rng) -> Mesh {
    let (mut mesh, rooted, _) = bark(graph, TREE_PIPE, rng.next_u32());
    if leaves {
        let pos = positions(graph);
        let part = mesh.part(Material::Leaf);
        for v in 0..pos.len() {
            if rooted.rev_depth[v] > 3 || rooted.parent[v].is_none() {
                continue;
            }
            let parent = rooted.parent[v].map_or(pos[v], |p| pos[p]);
            let out = (pos[v] - parent).normalize_or(Vec3::Y);
            for _ in 0..10 {
                let jitter = Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5);
                let c = pos[v] + jitter * 0.08;
                let a = (out + jitter * 1.6).normalize_or(out);
                let w = a.any_orthonormal_vector();
                let w = rotate_about(w, a, rng.f32() * TAU);
                let n = a.cross(w);
                let size = 0.026 + 0.016 * rng.f32();
                octahedron(part, c + a * size, a * size, w * size * 0.55, n * 0.002);
            }
        }
    }
    mesh
}

/// Pine: bark tubes and needle clusters on every branch vertex.
pub fn pine(graph: &ProcGraph, rng: &mut Rng) -> Mesh {
    let (mut mesh, rooted, _) = bark(graph, PINE_PIPE, rng.next_u32());
    let pos = positions(graph);
    // The trunk is the root's deepest chain; needles go on everything else.
    let mut on_trunk = vec![false; pos.len()];
    let mut v = rooted.root;
    loop {
        on_trunk[v] = true;
        match rooted.children[v].iter().max_by_key(|&&c| rooted.rev_depth[c]) {
            Some(&c) => v = c,
            None => break,
        }
    }
    let part = mesh.part(Material::Needle);
    // Bottle-brush twigs: at three points along every branch edge, a whorl of
    // five needles around the edge, leaning 55–65° forward. The band they
    // sweep is what the core rasterizer's needle band stands for.
    for v in 0..pos.len() {
        if on_trunk[v] {
            continue;
        }
        let parent = rooted.parent[v].map_or(pos[v], |p| pos[p]);
        let axis = (pos[v] - parent).normalize_or(Vec3::X);
        let side = axis.any_orthonormal_vector();
        for k in 0..3 {
            let base = parent.lerp(pos[v], (k as f32 + 0.5 + 0.3 * (rng.f32() - 0.5)) / 3.0);
            let phase = rng.f32() * TAU;
            for j in 0..5 {
                let around = rotate_about(side, axis, phase + TAU * j as f32 / 5.0);
                let lean = (55.0 + 10.0 * rng.f32()).to_radians();
                let dir = (axis * lean.cos() + around * lean.sin()).normalize_or(axis);
                let len = 0.03 + 0.01 * rng.f32();
                spike(part, base, base + dir * len, 0.008);
            }
        }
    }
    mesh
}

fn rotate_about(v: Vec3, axis: Vec3, angle: f32) -> Vec3 {
    glam::Quat::from_axis_angle(axis.normalize_or(Vec3::Y), angle) * v
}
