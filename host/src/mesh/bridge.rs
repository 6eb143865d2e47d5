//! The bridge decoder: members as tubes by semantic type (girders,
//! crossbeams and truss members as square sections; pylons, piers and arch
//! ribs round; cables and hangers thin), deck slabs between girders and
//! crossbeams, and piers with footings from supports down to the ground.

use std::collections::{BTreeMap, BTreeSet};

use glam::Vec3;
use procgen3d_core::graph::{EdgeType, NodeType, ProcGraph};
use procgen3d_core::raster::{bridge_radius, FOOTING_HALF, PIER_RADIUS};

use super::shapes::{cuboid, sweep, Tube};
use super::{Material, Mesh, Part};

/// Material, radius (normalised units; the core rasterizer's table, so
/// silhouettes and assets agree) and sides of a member type.
pub fn member_style(kind: EdgeType) -> (Material, f32, usize) {
    let r = bridge_radius(kind);
    match kind {
        EdgeType::DeckGirder | EdgeType::Crossbeam => (Material::Concrete, r, 4),
        EdgeType::PierColumn | EdgeType::PylonLeg => (Material::Concrete, r, 8),
        EdgeType::PylonBeam | EdgeType::Strut => (Material::Concrete, r, 6),
        EdgeType::ArchRib => (Material::Steel, r, 8),
        EdgeType::MainCable => (Material::Cable, r, 6),
        EdgeType::Hanger | EdgeType::Stay => (Material::Cable, r, 4),
        EdgeType::TrussChord | EdgeType::TrussDiagonal | EdgeType::TrussVertical | EdgeType::Bracing => {
            (Material::Steel, r, 4)
        }
    }
}

/// Runs of members: sequences of nodes joined by edges of one type that
/// pass straight through each inner node (the two edges leave it in
/// opposite directions and no third edge of the type meets it there).
/// Sweeping a run as one tube shares the ring at each inner node; two tubes
/// would each cap it, leaving two coincident, opposite caps inside the solid.
fn straight_runs(graph: &ProcGraph, pos: &[Vec3]) -> Vec<(EdgeType, Vec<usize>)> {
    let edges = graph.edges();
    let mut at: BTreeMap<(u8, u16), Vec<usize>> = BTreeMap::new();
    for (i, e) in edges.iter().enumerate() {
        at.entry((e.kind, e.a)).or_default().push(i);
        at.entry((e.kind, e.b)).or_default().push(i);
    }
    let other = |i: usize, n: u16| if edges[i].a == n { edges[i].b } else { edges[i].a };
    // The edge continuing `i` straight through node `n`, if any.
    let through = |i: usize, n: u16| -> Option<usize> {
        let list = &at[&(edges[i].kind, n)];
        if list.len() != 2 {
            return None;
        }
        let j = if list[0] == i { list[1] } else { list[0] };
        let p = pos[n as usize];
        let u = (pos[other(i, n) as usize] - p).normalize_or_zero();
        let v = (pos[other(j, n) as usize] - p).normalize_or_zero();
        (j != i && u.dot(v) < -1.0 + 1e-6).then_some(j)
    };
    let mut used = vec![false; edges.len()];
    let mut runs = Vec::new();
    // Each run is walked from an end: an edge with an end it does not
    // continue through. (A closed straight loop cannot exist.)
    for start in 0..edges.len() {
        if used[start] {
            continue;
        }
        let Some(kind) = EdgeType::from_index(edges[start].kind) else {
            used[start] = true;
            continue;
        };
        let (a, b) = (edges[start].a, edges[start].b);
        let from = if through(start, a).is_none() {
            a
        } else if through(start, b).is_none() {
            b
        } else {
            continue;
        };
        let mut nodes = vec![from as usize];
        let (mut edge, mut node) = (start, from);
        loop {
            used[edge] = true;
            node = other(edge, node);
            nodes.push(node as usize);
            match through(edge, node) {
                Some(next) if !used[next] => edge = next,
                _ => break,
            }
        }
        runs.push((kind, nodes));
    }
    runs
}

/// The deck as one closed slab of half-thickness `t` over `quads` (corner
/// rings between girders and crossbeams). Neighbouring quads share the
/// crossbeam between them, so one solid with walls only along its rim is
/// built; a box per quad would put two opposite walls in one place at every
/// crossbeam.
fn deck_slab(part: &mut Part, quads: &[[Vec3; 4]], t: f32) {
    // Each quad wound counter-clockwise seen from above (+Y).
    let up: Vec<[Vec3; 4]> = quads
        .iter()
        .map(|q| {
            let n = (q[1] - q[0]).cross(q[3] - q[0]);
            if n.y < 0.0 {
                [q[0], q[3], q[2], q[1]]
            } else {
                *q
            }
        })
        .collect();
    // A quad that would run along an edge in the direction an earlier one
    // already does overlaps it (both on one side of a shared edge): it is
    // left out, so every directed edge is used at most once on top.
    let mut used: BTreeSet<([u32; 3], [u32; 3])> = BTreeSet::new();
    let up: Vec<[Vec3; 4]> = up
        .into_iter()
        .filter(|q| {
            let edges: Vec<_> = (0..4).map(|k| (bits(q[k]), bits(q[(k + 1) % 4]))).collect();
            let fits = edges.iter().all(|e| !used.contains(e)) && edges.iter().all(|(u, v)| u != v);
            if fits {
                used.extend(edges);
            }
            fits
        })
        .collect();
    // One top and one bottom vertex per corner position.
    let mut corner: BTreeMap<[u32; 3], (u32, u32)> = BTreeMap::new();
    let mut ids = |part: &mut Part, p: Vec3| -> (u32, u32) {
        *corner
            .entry(bits(p))
            .or_insert_with(|| (part.vertex(p + Vec3::Y * t), part.vertex(p - Vec3::Y * t)))
    };
    for q in &up {
        let v = q.map(|p| ids(part, p));
        part.triangles.push([v[0].0, v[1].0, v[2].0]);
        part.triangles.push([v[0].0, v[2].0, v[3].0]);
        part.triangles.push([v[0].1, v[2].1, v[1].1]);
        part.triangles.push([v[0].1, v[3].1, v[2].1]);
        for k in 0..4 {
            let (i, j) = (k, (k + 1) % 4);
            // A wall where no quad runs back along the edge: the slab's rim.
            if !used.contains(&(bits(q[j]), bits(q[i]))) {
                let ((ti, bi), (tj, bj)) = (v[i], v[j]);
                part.triangles.push([bi, bj, tj]);
                part.triangles.push([bi, tj, ti]);
            }
        }
    }
}

/// A point's exact bits, for finding solids that would coincide.
fn bits(p: Vec3) -> [u32; 3] {
    p.to_array().map(f32::to_bits)
}

/// Decodes a bridge graph.
///
/// Members are swept as straight runs (`straight_runs`). Two nodes can
/// quantise to one position, so two runs (or two supports) can describe the
/// very same solid; each is built once, keyed by its exact end positions and
/// type, since two copies of every face in one place make no closed surface.
pub fn bridge(graph: &ProcGraph) -> Mesh {
    let pos: Vec<Vec3> = graph.nodes().iter().map(|n| Vec3::from(n.pos)).collect();
    let kinds: Vec<Option<NodeType>> = graph.nodes().iter().map(|n| NodeType::from_index(n.kind)).collect();
    let mut mesh = Mesh::default();
    let radial = |_: usize, _: usize| 1.0;
    let mut built: BTreeSet<(u8, [u32; 3], [u32; 3])> = BTreeSet::new();
    // Each run turned by its own phase (see [`Tube::phase`]): golden-ratio
    // steps within 0.05 rad, enough to keep vertices apart, too little to
    // change a member's look.
    let phase = |i: usize| (i as f32 * 0.618_034).fract() * 0.05;
    for (run, (kind, nodes)) in straight_runs(graph, &pos).into_iter().enumerate() {
        let (material, r, sides) = member_style(kind);
        let points: Vec<Vec3> = nodes.iter().map(|&n| pos[n]).collect();
        let ends = (bits(points[0]), bits(points[points.len() - 1]));
        if !built.insert((kind as u8, ends.0.min(ends.1), ends.0.max(ends.1))) {
            continue;
        }
        let tube = Tube {
            sides,
            radial: &radial,
            flatten: None,
            cap_bulge: 0.0,
            phase: phase(run),
        };
        sweep(mesh.part(material), &points, &vec![r; points.len()], &tube);
    }
    // Deck slabs: girder a–b, crossbeams a–a' and b–b', girder a'–b'.
    let of_kind = |k: EdgeType| -> BTreeSet<(u16, u16)> {
        graph
            .edges()
            .iter()
            .filter(|e| e.kind == k as u8)
            .flat_map(|e| [(e.a, e.b), (e.b, e.a)])
            .collect()
    };
    let girders = of_kind(EdgeType::DeckGirder);
    let cross = of_kind(EdgeType::Crossbeam);
    let partner = |a: u16| cross.iter().find(|(x, _)| *x == a).map(|(_, y)| *y);
    let mut quads: Vec<[Vec3; 4]> = Vec::new();
    let mut seen: BTreeSet<[[u32; 3]; 4]> = BTreeSet::new();
    for &(a, b) in &girders {
        if a > b {
            continue;
        }
        let (Some(a2), Some(b2)) = (partner(a), partner(b)) else {
            continue;
        };
        if !girders.contains(&(a2, b2)) || a2 < a {
            continue;
        }
        let quad = [pos[a as usize], pos[b as usize], pos[b2 as usize], pos[a2 as usize]];
        let mut corners = quad.map(bits);
        corners.sort();
        if seen.insert(corners) {
            quads.push(quad);
        }
    }
    deck_slab(mesh.part(Material::Concrete), &quads, 0.006);
    // Piers and footings under supports.
    let ground = pos.iter().map(|p| p.y).fold(f32::INFINITY, f32::min) - 0.01;
    let radial = |_: usize, _: usize| 1.0;
    let pier = Tube {
        sides: 8,
        radial: &radial,
        flatten: None,
        cap_bulge: 0.0,
        phase: 0.025,
    };
    let part = mesh.part(Material::Concrete);
    // One footing per ground position, its pier up to the highest support
    // above it: supports stacked on one plumb line share them.
    let mut footings: BTreeMap<[u32; 2], Vec3> = BTreeMap::new();
    for (p, kind) in pos.iter().zip(&kinds) {
        if kind.is_some_and(|k| k.is_support() || k == NodeType::Pier) {
            let top = footings.entry([p.x.to_bits(), p.z.to_bits()]).or_insert(*p);
            if p.y > top.y {
                *top = *p;
            }
        }
    }
    for p in footings.values() {
        let foot = Vec3::new(p.x, ground, p.z);
        if p.y - ground > 0.03 {
            sweep(part, &[foot, *p], &[PIER_RADIUS, PIER_RADIUS], &pier);
        }
        cuboid(part, foot + Vec3::Y * FOOTING_HALF[1], Vec3::from(FOOTING_HALF));
    }
    mesh
}

#[cfg(test)]
mod tests {
    use procgen3d_core::graph::Category;

    use crate::mesh::{decode, DecodeOptions};

    /// The same graph decodes to the same mesh, vertex for vertex: the deck
    /// slabs are walked in a fixed order (std's hashed sets are seeded per
    /// instance, so a hashed walk changed the slabs from call to call).
    #[test]
    fn a_bridge_decodes_to_the_same_mesh_every_time() {
        for seed in 9600..9606 {
            let g = crate::generators::sample(Category::Bridge, seed).unwrap();
            let first = decode(&g, &DecodeOptions::auto());
            for _ in 0..3 {
                let again = decode(&g, &DecodeOptions::auto());
                assert_eq!(first.parts.len(), again.parts.len());
                for (a, b) in first.parts.iter().zip(&again.parts) {
                    assert!(a.positions == b.positions && a.triangles == b.triangles, "seed {seed}");
                }
            }
        }
    }
}
