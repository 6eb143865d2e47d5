//! Closed solids: swept tubes with caps, spikes (tetrahedra) and leaves
//! (flat octahedra). Each call appends one closed, outward-wound piece to a
//! [`Part`].

use glam::Vec3;

use super::Part;

/// One swept tube's shape.
pub struct Tube<'a> {
    /// Vertices per ring.
    pub sides: usize,
    /// Radial multiplier of vertex `k` of ring `i` (ribs, bark).
    pub radial: &'a dyn Fn(usize, usize) -> f32,
    /// Flatten the cross-section: `(plane normal, thickness ratio)`.
    pub flatten: Option<(Vec3, f32)>,
    /// How far the end caps bulge, in radii (0 = flat).
    pub cap_bulge: f32,
    /// Angle of each ring's vertex 0 about the axis, in radians. Tubes that
    /// meet at a node with the same radius and a shared perpendicular would
    /// otherwise put ring vertices at the very same point there, joining
    /// two closed solids at an edge; distinct phases keep them apart.
    pub phase: f32,
}

/// A ring of a swept tube: its centre, radius and first vertex index.
#[derive(Clone, Copy, Debug)]
pub struct Ring {
    /// Centre on the axis.
    pub centre: Vec3,
    /// Radius.
    pub radius: f32,
    /// Index of the ring's vertex 0 in the part.
    pub first: u32,
}

/// Sweeps `shape` along `points` with `radii` and closes both ends. Points
/// closer than 1e-6 to their predecessor are skipped; fewer than two
/// distinct points give nothing. Frames are parallel-transported so the
/// tube does not twist.
pub fn sweep(part: &mut Part, points: &[Vec3], radii: &[f32], shape: &Tube<'_>) -> Vec<Ring> {
    let mut pts: Vec<(Vec3, f32)> = Vec::with_capacity(points.len());
    for (p, r) in points.iter().zip(radii) {
        if pts.last().is_none_or(|(q, _)| q.distance(*p) > 1e-6) {
            pts.push((*p, r.max(1e-4)));
        }
    }
    let m = pts.len();
    let sides = shape.sides.max(3);
    if m < 2 {
        return Vec::new();
    }
    let tangent = |i: usize| (pts[(i + 1).min(m - 1)].0 - pts[i.saturating_sub(1)].0).normalize_or(Vec3::Y);
    let mut t = tangent(0);
    let mut n = t.any_orthonormal_vector();
    let mut rings = Vec::with_capacity(m);
    for (i, &(c, r)) in pts.iter().enumerate() {
        let ti = tangent(i);
        // Parallel transport: remove the new tangent's component and renormalise.
        n = (n - ti * n.dot(ti)).normalize_or(ti.any_orthonormal_vector());
        t = ti;
        let (u, v) = match shape.flatten {
            Some((normal, ratio)) => {
                let side = normal.cross(t).normalize_or(n);
                let nn = t.cross(side);
                (side, nn * ratio)
            }
            None => (n, t.cross(n)),
        };
        let first = part.positions.len() as u32;
        for k in 0..sides {
            let a = std::f32::consts::TAU * k as f32 / sides as f32 + shape.phase;
            let rr = r * (shape.radial)(i, k);
            part.vertex(c + (u * a.cos() + v * a.sin()) * rr);
        }
        rings.push(Ring {
            centre: c,
            radius: r,
            first,
        });
    }
    for w in rings.windows(2) {
        let (a, b) = (w[0].first, w[1].first);
        for k in 0..sides as u32 {
            let k1 = (k + 1) % sides as u32;
            part.triangles.push([a + k, a + k1, b + k1]);
            part.triangles.push([a + k, b + k1, b + k]);
        }
    }
    let t0 = (pts[1].0 - pts[0].0).normalize_or(Vec3::Y);
    let t1 = (pts[m - 1].0 - pts[m - 2].0).normalize_or(Vec3::Y);
    let start = part.vertex(pts[0].0 - t0 * pts[0].1 * shape.cap_bulge * 0.4);
    let end = part.vertex(pts[m - 1].0 + t1 * pts[m - 1].1 * shape.cap_bulge);
    let (a, b) = (rings[0].first, rings[m - 1].first);
    for k in 0..sides as u32 {
        let k1 = (k + 1) % sides as u32;
        part.triangles.push([start, a + k1, a + k]);
        part.triangles.push([end, b + k, b + k1]);
    }
    rings
}

/// A three-sided spike from `base` (centre, radius `r`) to `apex`.
pub fn spike(part: &mut Part, base: Vec3, apex: Vec3, r: f32) {
    let d = (apex - base).normalize_or(Vec3::Y);
    let u = d.any_orthonormal_vector();
    let v = d.cross(u);
    let b: Vec<u32> = (0..3)
        .map(|k| {
            let a = std::f32::consts::TAU * k as f32 / 3.0;
            part.vertex(base + (u * a.cos() + v * a.sin()) * r)
        })
        .collect();
    let tip = part.vertex(apex);
    for k in 0..3 {
        part.triangles.push([b[k], b[(k + 1) % 3], tip]);
    }
    part.triangles.push([b[0], b[2], b[1]]);
}

/// A flat octahedron at `c` with half-axes `a` (length), `w` (width) and
/// `n` (thickness); `a`, `w`, `n` should form a right-handed frame.
pub fn octahedron(part: &mut Part, c: Vec3, a: Vec3, w: Vec3, n: Vec3) {
    let axes = [a, w, n];
    let mut idx = [[0u32; 2]; 3];
    for (i, ax) in axes.iter().enumerate() {
        idx[i][0] = part.vertex(c + *ax);
        idx[i][1] = part.vertex(c - *ax);
    }
    for sa in 0..2 {
        for sw in 0..2 {
            for sn in 0..2 {
                let (x, y, z) = (idx[0][sa], idx[1][sw], idx[2][sn]);
                // An odd number of flipped axes mirrors the face.
                if (sa + sw + sn) % 2 == 0 {
                    part.triangles.push([x, y, z]);
                } else {
                    part.triangles.push([x, z, y]);
                }
            }
        }
    }
}

/// A hexahedron from its bottom face `b` and top face `t` (same vertex
/// order); faces are wound outward whichever way the faces are ordered.
pub fn hexahedron(part: &mut Part, b: [Vec3; 4], t: [Vec3; 4]) {
    let base = part.positions.len() as u32;
    for p in b.iter().chain(t.iter()) {
        part.vertex(*p);
    }
    let quads: [[u32; 4]; 6] = [
        [0, 3, 2, 1],
        [4, 5, 6, 7],
        [0, 1, 5, 4],
        [1, 2, 6, 5],
        [2, 3, 7, 6],
        [3, 0, 4, 7],
    ];
    let first = part.triangles.len();
    for q in quads {
        part.triangles.push([base + q[0], base + q[1], base + q[2]]);
        part.triangles.push([base + q[0], base + q[2], base + q[3]]);
    }
    let volume: f32 = part.triangles[first..]
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| part.positions[i as usize]);
            a.dot(b.cross(c))
        })
        .sum();
    if volume < 0.0 {
        for t in &mut part.triangles[first..] {
            t.swap(1, 2);
        }
    }
}

/// An axis-aligned box centred at `c` with half-sizes `h`.
pub fn cuboid(part: &mut Part, c: Vec3, h: Vec3) {
    let corner = |x: f32, z: f32, y: f32| c + Vec3::new(x * h.x, y * h.y, z * h.z);
    let b = [
        corner(-1.0, -1.0, -1.0),
        corner(1.0, -1.0, -1.0),
        corner(1.0, 1.0, -1.0),
        corner(-1.0, 1.0, -1.0),
    ];
    let t = [
        corner(-1.0, -1.0, 1.0),
        corner(1.0, -1.0, 1.0),
        corner(1.0, 1.0, 1.0),
        corner(-1.0, 1.0, 1.0),
    ];
    hexahedron(part, b, t);
}
