//! Procedural generators: `sample(category, seed)` grows a plant skeleton,
//! turns it by a random yaw, normalises it to the canonical camera and snaps
//! it to the token grid, so the graph a sample stores is exactly the graph
//! its tokens describe.
//!
//! Every number comes from [`procgen3d_core::rng::Rng`] and `libm`, so a seed
//! gives the same graph on every machine. A draw whose vertex count falls
//! outside the paper's range (cactus 30–100, tree 50–400, pine 300–600) or
//! whose normalised coordinates leave [-1.05, 1.05] is redrawn from the next
//! sub-stream of the same seed.

pub mod bridge;
pub mod cactus;
pub mod normalize;
pub mod pine;
pub mod skeleton;
pub mod tree;

use std::f64::consts::TAU;

use anyhow::{bail, Result};
use glam::DVec3;
use procgen3d_core::graph::{Category, Edge, Node, ProcGraph};
use procgen3d_core::rng::Rng;

use skeleton::{rotate, Skeleton};

/// Redraws allowed before giving up on a seed (never reached in practice:
/// over 1,000 seeds per category the most any seed needed is reported in
/// the generator tests).
pub const MAX_ATTEMPTS: u64 = 64;

/// The vertex-count range of a category (inclusive).
pub fn vertex_range(category: Category) -> (usize, usize) {
    match category {
        Category::Cactus => (30, 100),
        Category::Tree | Category::LeafyTree => (50, 400),
        Category::Pine => (300, 600),
        Category::Bridge => (20, 140),
    }
}

/// A sample and how many draws it took.
#[derive(Clone, Debug)]
pub struct Sampled {
    /// The normalised, snapped graph.
    pub graph: Box<ProcGraph>,
    /// Draws used (1 = the first draw was accepted).
    pub attempts: u64,
}

/// The graph of `category` for `seed`.
pub fn sample(category: Category, seed: u64) -> Result<Box<ProcGraph>> {
    Ok(sample_with_attempts(category, seed)?.graph)
}

/// [`sample`], also saying how many draws it took.
pub fn sample_with_attempts(category: Category, seed: u64) -> Result<Sampled> {
    let (lo, hi) = vertex_range(category);
    // A bridge seed keeps its family through redraws, so rejection does not
    // bias the family mix.
    let family = bridge::Family::ALL[Rng::derive(seed, u64::MAX).range(0, bridge::Family::ALL.len() as u32) as usize];
    for attempt in 0..MAX_ATTEMPTS {
        let mut rng = Rng::derive(seed, attempt);
        if category == Category::Bridge {
            let Some(b) = bridge::grow_family(&mut rng, family) else {
                continue;
            };
            if b.pos.len() < lo || b.pos.len() > hi {
                continue;
            }
            let yaw = rng.uniform(0.0, TAU);
            let Some(graph) = bridge_graph(&b, yaw).and_then(normalize::normalize) else {
                continue;
            };
            if (lo..=hi).contains(&graph.nodes().len()) {
                return Ok(Sampled {
                    graph,
                    attempts: attempt + 1,
                });
            }
            continue;
        }
        let mut skeleton = match category {
            Category::Cactus => cactus::grow(&mut rng),
            Category::Tree | Category::LeafyTree => tree::grow(&mut rng),
            _ => pine::grow(&mut rng),
        };
        if skeleton.len() < lo || skeleton.len() > hi * 2 {
            continue;
        }
        let yaw = rng.uniform(0.0, TAU);
        for p in &mut skeleton.pos {
            *p = rotate(*p, DVec3::Y, yaw);
        }
        let Some(graph) = to_graph(category, &skeleton) else {
            continue;
        };
        let Some(graph) = normalize::normalize(graph) else {
            continue;
        };
        let n = graph.nodes().len();
        let inside = graph.nodes().iter().all(|v| v.pos.iter().all(|c| c.abs() <= 1.05));
        if (lo..=hi).contains(&n) && inside {
            return Ok(Sampled {
                graph,
                attempts: attempt + 1,
            });
        }
    }
    bail!(
        "{}: seed {seed} gave no acceptable graph in {MAX_ATTEMPTS} draws",
        category.name()
    )
}

/// A solved bridge as a graph, turned by `yaw` and scaled so its largest
/// extent is 2.
fn bridge_graph(b: &bridge::Bridge, yaw: f64) -> Option<Box<ProcGraph>> {
    let skeleton = Skeleton {
        pos: b.pos.iter().map(|p| rotate(*p, DVec3::Y, yaw)).collect(),
        radius: vec![0.0; b.pos.len()],
        parent: vec![None; b.pos.len()],
    };
    let mut g = to_graph(Category::Bridge, &skeleton)?;
    for (node, kind) in g.nodes_mut().iter_mut().zip(&b.kinds) {
        node.kind = *kind as u8;
    }
    for &(u, v, force, kind, cem) in &b.edges {
        g.push_edge(Edge {
            a: u as u16,
            b: v as u16,
            force: force as u8,
            kind: kind as u8,
            cem: cem as u8,
        })
        .ok()?;
    }
    Some(g)
}

/// The skeleton as a graph, centred and scaled so its largest extent is 2
/// (the camera fit refines this).
fn to_graph(category: Category, s: &Skeleton) -> Option<Box<ProcGraph>> {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in &s.pos {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let centre = (lo + hi) * 0.5;
    let extent = (hi - lo).max_element();
    if !extent.is_finite() || extent <= 0.0 {
        return None;
    }
    let scale = 2.0 / extent;
    let mut g = Box::new(ProcGraph::new(category));
    for (p, r) in s.pos.iter().zip(&s.radius) {
        let q = (*p - centre) * scale;
        let node = Node {
            pos: [q.x as f32, q.y as f32, q.z as f32],
            radius: (*r * scale) as f32,
            kind: 0,
        };
        g.push_node(node).ok()?;
    }
    for (child, parent) in s.parent.iter().enumerate() {
        if let Some(p) = parent {
            g.push_edge(Edge {
                a: *p as u16,
                b: child as u16,
                ..Edge::default()
            })
            .ok()?;
        }
    }
    Some(g)
}
