//! The bridge decoder: members as tubes by semantic type (girders,
//! crossbeams and truss members as square sections; pylons, piers and arch
//! ribs round; cables and hangers thin), deck slabs between girders and
//! crossbeams, and piers with footings from supports down to the ground.

use std::collections::BTreeSet;

use glam::Vec3;
use procgen3d_core::graph::{EdgeType, NodeType, ProcGraph};
use procgen3d_core::raster::{bridge_radius, FOOTING_HALF, PIER_RADIUS};

use super::shapes::{cuboid, hexahedron, sweep, Tube};
use super::{Material, Mesh};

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

/// Decodes a bridge graph.
pub fn bridge(graph: &ProcGraph) -> Mesh {
    let pos: Vec<Vec3> = graph.nodes().iter().map(|n| Vec3::from(n.pos)).collect();
    let kinds: Vec<Option<NodeType>> = graph.nodes().iter().map(|n| NodeType::from_index(n.kind)).collect();
    let mut mesh = Mesh::default();
    let radial = |_: usize, _: usize| 1.0;
    for e in graph.edges() {
        let Some(kind) = EdgeType::from_index(e.kind) else {
            continue;
        };
        let (material, r, sides) = member_style(kind);
        let tube = Tube {
            sides,
            radial: &radial,
            flatten: None,
            cap_bulge: 0.0,
        };
        let (a, b) = (pos[e.a as usize], pos[e.b as usize]);
        sweep(mesh.part(material), &[a, b], &[r, r], &tube);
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
    let slab = mesh.part(Material::Concrete);
    let t = 0.006;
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
        let down = quad.map(|p| p - Vec3::Y * t);
        let up = quad.map(|p| p + Vec3::Y * t);
        hexahedron(slab, down, up);
    }
    // Piers and footings under supports.
    let ground = pos.iter().map(|p| p.y).fold(f32::INFINITY, f32::min) - 0.01;
    let radial = |_: usize, _: usize| 1.0;
    let pier = Tube {
        sides: 8,
        radial: &radial,
        flatten: None,
        cap_bulge: 0.0,
    };
    let part = mesh.part(Material::Concrete);
    for (p, kind) in pos.iter().zip(&kinds) {
        let support = kind.is_some_and(|k| k.is_support() || k == NodeType::Pier);
        if !support {
            continue;
        }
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
