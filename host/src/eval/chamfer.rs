//! Chamfer distances: area-weighted surface samples of an asset, unit-cube
//! normalisation, and nearest neighbours through a small k-d tree.
//!
//! `CD² = ½ (mean_a min_b |a−b|² + mean_b min_a |b−a|²)` and
//! `CD = ½ (mean_a min_b |a−b| + mean_b min_a |b−a|)`: symmetric, in the
//! units of the (normalised) points.

use glam::Vec3;
use procgen3d_core::rng::Rng;

use crate::mesh::Mesh;

/// `n` points on the surface of `mesh`, each triangle chosen with
/// probability proportional to its area, uniform inside it; seeded, so the
/// same mesh always gives the same points. Empty for a mesh without area.
pub fn surface_samples(mesh: &Mesh, n: usize, seed: u64) -> Vec<Vec3> {
    let mut tris = Vec::new();
    let mut cumulative = Vec::new();
    let mut total = 0.0f64;
    for part in &mesh.parts {
        for t in &part.triangles {
            let [a, b, c] = t.map(|i| part.positions[i as usize]);
            let area = 0.5 * (b - a).cross(c - a).length() as f64;
            if area > 0.0 && area.is_finite() {
                total += area;
                tris.push([a, b, c]);
                cumulative.push(total);
            }
        }
    }
    if tris.is_empty() {
        return Vec::new();
    }
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let u = rng.f64() * total;
            let i = cumulative.partition_point(|&c| c <= u).min(tris.len() - 1);
            let [a, b, c] = tris[i];
            // Uniform barycentrics by the square-root construction.
            let (r1, r2) = (rng.f32().sqrt(), rng.f32());
            a * (1.0 - r1) + b * (r1 * (1.0 - r2)) + c * (r1 * r2)
        })
        .collect()
}

/// Scales and shifts `points` into the unit cube: the bounding box centred
/// at ½ and its longest side 1 (proportions kept).
pub fn normalise_unit_cube(points: &mut [Vec3]) {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for p in points.iter() {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let side = (hi - lo).max_element();
    if !side.is_finite() || side <= 0.0 {
        return;
    }
    let centre = (lo + hi) * 0.5;
    for p in points.iter_mut() {
        *p = (*p - centre) / side + Vec3::splat(0.5);
    }
}

/// A static 3D k-d tree over a point set (median splits on the widest axis,
/// stored implicitly in a permuted index array).
pub struct KdTree {
    points: Vec<Vec3>,
    /// Permutation: the subtree over `lo..hi` has its split point at the middle.
    order: Vec<u32>,
    /// Split axis of each middle index.
    axis: Vec<u8>,
}

impl KdTree {
    /// Builds the tree.
    pub fn new(points: &[Vec3]) -> KdTree {
        let mut tree = KdTree {
            points: points.to_vec(),
            order: (0..points.len() as u32).collect(),
            axis: vec![0; points.len()],
        };
        tree.build(0, points.len());
        tree
    }

    fn build(&mut self, lo: usize, hi: usize) {
        if hi - lo <= 1 {
            return;
        }
        let (mut min, mut max) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for &i in &self.order[lo..hi] {
            min = min.min(self.points[i as usize]);
            max = max.max(self.points[i as usize]);
        }
        let ext = max - min;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let mid = (lo + hi) / 2;
        let pts = &self.points;
        self.order[lo..hi].select_nth_unstable_by(mid - lo, |&a, &b| {
            pts[a as usize][axis].total_cmp(&pts[b as usize][axis])
        });
        self.axis[mid] = axis as u8;
        self.build(lo, mid);
        self.build(mid + 1, hi);
    }

    /// Squared distance from `q` to its nearest point (∞ for an empty tree).
    pub fn nearest_sq(&self, q: Vec3) -> f32 {
        let mut best = f32::INFINITY;
        self.search(q, 0, self.order.len(), &mut best);
        best
    }

    fn search(&self, q: Vec3, lo: usize, hi: usize, best: &mut f32) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        let p = self.points[self.order[mid] as usize];
        *best = best.min(p.distance_squared(q));
        if hi - lo == 1 {
            return;
        }
        let axis = self.axis[mid] as usize;
        let delta = q[axis] - p[axis];
        let (near, far) = if delta < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.search(q, near.0, near.1, best);
        if delta * delta < *best {
            self.search(q, far.0, far.1, best);
        }
    }
}

/// Both Chamfer forms between two point sets: `(CD², CD)`. `None` when
/// either set is empty.
pub fn chamfer(a: &[Vec3], b: &[Vec3]) -> Option<(f64, f64)> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let one_way = |from: &[Vec3], to: &[Vec3]| {
        let tree = KdTree::new(to);
        let (mut sq, mut plain) = (0.0f64, 0.0f64);
        for &p in from {
            let d = tree.nearest_sq(p) as f64;
            sq += d;
            plain += d.sqrt();
        }
        (sq / from.len() as f64, plain / from.len() as f64)
    };
    let (ab, ba) = (one_way(a, b), one_way(b, a));
    Some((0.5 * (ab.0 + ba.0), 0.5 * (ab.1 + ba.1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kd_tree_matches_brute_force() {
        let mut rng = Rng::new(4);
        let mut pt = || Vec3::new(rng.f32(), rng.f32(), rng.f32());
        let points: Vec<Vec3> = (0..500).map(|_| pt()).collect();
        let tree = KdTree::new(&points);
        for _ in 0..200 {
            let q = pt() * 1.4 - Vec3::splat(0.2);
            let brute = points
                .iter()
                .map(|p| p.distance_squared(q))
                .fold(f32::INFINITY, f32::min);
            assert_eq!(tree.nearest_sq(q), brute);
        }
        assert_eq!(KdTree::new(&[]).nearest_sq(Vec3::ZERO), f32::INFINITY);
    }

    #[test]
    fn chamfer_of_known_sets() {
        // {0} vs {0, 1} on a line: a→b distances {0}; b→a distances {0, 1}.
        let a = [Vec3::ZERO];
        let b = [Vec3::ZERO, Vec3::X];
        let (sq, plain) = chamfer(&a, &b).unwrap();
        assert!((sq - 0.5 * (0.0 + 0.5)).abs() < 1e-12);
        assert!((plain - 0.5 * (0.0 + 0.5)).abs() < 1e-12);
        // A set shifted by (0, 3, 4): every distance 5.
        let c: Vec<Vec3> = (0..10).map(|i| Vec3::new(i as f32 * 100.0, 0.0, 0.0)).collect();
        let d: Vec<Vec3> = c.iter().map(|p| *p + Vec3::new(0.0, 3.0, 4.0)).collect();
        let (sq, plain) = chamfer(&c, &d).unwrap();
        assert!((sq - 25.0).abs() < 1e-6 && (plain - 5.0).abs() < 1e-6);
        assert_eq!(chamfer(&[], &d), None);
    }

    #[test]
    fn unit_cube_keeps_proportions() {
        let mut p = vec![Vec3::new(-1.0, 0.0, 0.0), Vec3::new(3.0, 2.0, 1.0)];
        normalise_unit_cube(&mut p);
        assert_eq!(p[0], Vec3::new(0.0, 0.25, 0.375));
        assert_eq!(p[1], Vec3::new(1.0, 0.75, 0.625));
    }

    #[test]
    fn surface_samples_are_area_weighted() {
        // Two triangles of the unit square (area ½ each) and a tiny one far
        // away: almost nothing lands on the tiny one.
        let mut mesh = Mesh::default();
        let part = mesh.part(crate::mesh::Material::Bark);
        for p in [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y] {
            part.vertex(p);
        }
        for p in [
            Vec3::splat(10.0),
            Vec3::new(10.01, 10.0, 10.0),
            Vec3::new(10.0, 10.01, 10.0),
        ] {
            part.vertex(p);
        }
        part.triangles = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6]];
        let s = surface_samples(&mesh, 20_000, 1);
        let far = s.iter().filter(|p| p.x > 5.0).count();
        assert!(far < 5, "{far} samples on a triangle of area 5e-5");
        let lower = s.iter().filter(|p| p.x < 5.0 && p.y < p.x).count();
        assert!((lower as f64 / 20_000.0 - 0.5).abs() < 0.02);
        assert!(s.iter().all(|p| p.z == 0.0 || p.x > 5.0));
        assert_eq!(surface_samples(&mesh, 10, 1), surface_samples(&mesh, 10, 1));
    }
}
