//! Decoding graphs into assets (DESIGN §9): the geometry stage of the
//! procedural generators. A [`Mesh`] is a list of [`Part`]s, one per
//! material; every connected piece of a part is a closed, consistently wound
//! (outward) triangle mesh, checked by [`check`].
//!
//! * [`chains`] — rooting a graph and splitting it into stems.
//! * [`shapes`] — tube sweeps and small closed solids (spikes, leaves).
//! * [`plants`] — the cactus, tree and pine decoders.
//! * [`bridge`] — the bridge decoder.
//! * [`export`] — GLB, OBJ and PLY writers.

pub mod bridge;
pub mod chains;
pub mod check;
pub mod export;
pub mod plants;
pub mod shapes;

use glam::Vec3;
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::rng::Rng;

/// Surface materials, each with a base colour (linear RGB) for export and
/// rendering.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Material {
    /// Cactus body.
    CactusSkin,
    /// Cactus spines.
    Spine,
    /// Tree and pine bark.
    Bark,
    /// Broad leaves.
    Leaf,
    /// Pine needles.
    Needle,
    /// Concrete (piers, abutments, decks).
    Concrete,
    /// Structural steel (girders, arches, pylons).
    Steel,
    /// Cables and hangers.
    Cable,
}

impl Material {
    /// Name used in exported files.
    pub fn name(self) -> &'static str {
        match self {
            Material::CactusSkin => "cactus_skin",
            Material::Spine => "spine",
            Material::Bark => "bark",
            Material::Leaf => "leaf",
            Material::Needle => "needle",
            Material::Concrete => "concrete",
            Material::Steel => "steel",
            Material::Cable => "cable",
        }
    }

    /// Base colour, linear RGB in [0, 1].
    pub fn base_color(self) -> [f32; 3] {
        match self {
            Material::CactusSkin => [0.16, 0.38, 0.12],
            Material::Spine => [0.85, 0.80, 0.62],
            Material::Bark => [0.30, 0.20, 0.12],
            Material::Leaf => [0.20, 0.45, 0.10],
            Material::Needle => [0.07, 0.25, 0.09],
            Material::Concrete => [0.62, 0.60, 0.57],
            Material::Steel => [0.45, 0.22, 0.18],
            Material::Cable => [0.12, 0.12, 0.13],
        }
    }
}

/// Triangles of one material. Indices are into `positions`.
#[derive(Clone, Debug)]
pub struct Part {
    /// Material of every triangle.
    pub material: Material,
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Counter-clockwise (outward) triangles.
    pub triangles: Vec<[u32; 3]>,
}

impl Part {
    /// An empty part.
    pub fn new(material: Material) -> Part {
        Part {
            material,
            positions: Vec::new(),
            triangles: Vec::new(),
        }
    }

    /// Appends a vertex and returns its index.
    pub fn vertex(&mut self, p: Vec3) -> u32 {
        self.positions.push(p);
        (self.positions.len() - 1) as u32
    }

    /// Area-weighted vertex normals (unit; +Y where a vertex has no area).
    pub fn normals(&self) -> Vec<Vec3> {
        let mut n = vec![Vec3::ZERO; self.positions.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            let f = (b - a).cross(c - a);
            for &i in t {
                n[i as usize] += f;
            }
        }
        n.into_iter().map(|v| v.try_normalize().unwrap_or(Vec3::Y)).collect()
    }
}

/// A decoded asset.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Parts, at most one per material, in material order.
    pub parts: Vec<Part>,
}

impl Mesh {
    /// The part of `material`, created if missing.
    pub fn part(&mut self, material: Material) -> &mut Part {
        let i = match self.parts.iter().position(|p| p.material == material) {
            Some(i) => i,
            None => {
                self.parts.push(Part::new(material));
                self.parts.sort_by_key(|p| p.material);
                self.parts.iter().position(|p| p.material == material).unwrap_or(0)
            }
        };
        &mut self.parts[i]
    }

    /// Total triangles.
    pub fn triangle_count(&self) -> usize {
        self.parts.iter().map(|p| p.triangles.len()).sum()
    }

    /// Rotates every vertex about +Y by `angle` radians (for second views).
    pub fn rotate_y(&mut self, angle: f32) {
        let q = glam::Quat::from_rotation_y(angle);
        for part in &mut self.parts {
            for p in &mut part.positions {
                *p = q * *p;
            }
        }
    }
}

/// What to decode beyond the bare structure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DecodeOptions {
    /// Leaves on tip chains: `None` follows the category (leafy trees only).
    pub leaves: Option<bool>,
}

impl DecodeOptions {
    /// Whatever the category implies.
    pub fn auto() -> DecodeOptions {
        DecodeOptions { leaves: None }
    }

    /// Never leaves (normalisation fits the bare asset, which leafy and bare
    /// trees share).
    pub fn bare() -> DecodeOptions {
        DecodeOptions { leaves: Some(false) }
    }
}

/// Decodes `graph` into an asset. Decoration randomness (rib count, spine
/// and leaf placement) is seeded by the graph itself, so a graph always
/// decodes to the same asset.
pub fn decode(graph: &ProcGraph, options: &DecodeOptions) -> Mesh {
    let mut rng = Rng::new(graph_hash(graph));
    let leaves = options.leaves.unwrap_or(graph.category() == Category::LeafyTree);
    match graph.category() {
        Category::Cactus => plants::cactus(graph, &mut rng),
        Category::Tree | Category::LeafyTree => plants::tree(graph, leaves, &mut rng),
        Category::Pine => plants::pine(graph, &mut rng),
        Category::Bridge => bridge::bridge(graph),
    }
}

/// FNV-1a over a graph's quantised vertices and edges (and its schema: bare
/// and leafy trees hash alike, so they decode to the same wood): a stable
/// identity for seeding decoration.
pub fn graph_hash(graph: &ProcGraph) -> u64 {
    let mut h = Fnv::new();
    let family = match graph.category() {
        Category::LeafyTree => Category::Tree,
        c => c,
    };
    h.write(family.name().as_bytes());
    let schema = graph.schema();
    for n in graph.nodes() {
        h.write(&n.key(schema));
    }
    for e in graph.edges() {
        h.write(&e.a.to_le_bytes());
        h.write(&e.b.to_le_bytes());
        h.write(&[e.force, e.kind, e.cem]);
    }
    h.finish()
}

/// 64-bit FNV-1a.
#[derive(Clone, Copy, Debug)]
pub struct Fnv(u64);

impl Fnv {
    /// Fresh hasher.
    pub fn new() -> Fnv {
        Fnv(0xCBF2_9CE4_8422_2325)
    }

    /// Feeds bytes.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01B3);
        }
    }

    /// The hash.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

impl Default for Fnv {
    fn default() -> Self {
        Fnv::new()
    }
}
