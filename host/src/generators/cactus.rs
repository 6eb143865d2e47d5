//! Cacti: columnar (saguaro), globular (barrel) and prickly pear, in metres,
//! Y up, with a radius per node. Parameters follow the Infinigen cactus
//! factories as summarised in `shared/notes/plants.md` §2.

use std::f64::consts::{PI, TAU};

use glam::DVec3;
use procgen3d_core::rng::Rng;

use super::skeleton::{rotate, spawn_dir, Skeleton, Walk};

/// The cactus sub-types, drawn uniformly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CactusKind {
    /// A trunk with 2–3 arms that leave sideways and turn up.
    Columnar,
    /// A single ribbed barrel.
    Globular,
    /// Chained flat pads.
    PricklyPear,
}

// Marker convention (shared with the decoder and the rasterizer, see
// `procgen3d_core::raster::is_pad_marker`): a pad's plane is given by a leaf
// node beside its widest axis node, 0.9 radii away and 0.1 of its radius.

/// Grows one cactus.
pub fn grow(rng: &mut Rng) -> Skeleton {
    match rng.range(0, 3) {
        0 => columnar(rng),
        1 => globular(rng),
        _ => prickly_pear(rng),
    }
}

/// Radius multiplier of a rounded tip: the last two nodes shrink.
fn tip(i: usize, n: usize) -> f64 {
    match n - 1 - i.min(n - 1) {
        0 => 0.4,
        1 => 0.85,
        _ => 1.0,
    }
}

fn columnar(rng: &mut Rng) -> Skeleton {
    let mut s = Skeleton::default();
    let r_trunk = 0.25 * rng.uniform(0.5, 0.8);
    let n_trunk = 16;
    let trunk_pts = Walk::new(n_trunk, 0.3, 0.4, 0.99, DVec3::Y).points(rng, DVec3::ZERO);
    let root = s.add(DVec3::ZERO, r_trunk, None);
    let mut trunk = vec![root];
    trunk.extend(s.add_path(root, &trunk_pts, |i| r_trunk * tip(i, n_trunk)));

    let n_arms = rng.range(2, 4) as usize;
    let azimuths = spread_azimuths(rng, n_arms, PI / 3.0);
    let n_minor = rng.range(10, 14) as usize;
    for az in azimuths {
        let k = rng.range(3, 10) as usize;
        let t = s.tangent(&trunk, k);
        let dir = spawn_dir(t, az, rng.uniform(72f64.to_radians(), 90f64.to_radians()));
        let pts = Walk::new(n_minor, 0.2, 0.4, 0.1, dir)
            .pull(DVec3::Y, 0.0, 4.0)
            .points(rng, s.pos[trunk[k]]);
        let r_arm = r_trunk * rng.uniform(0.5, 0.8);
        let pinch = rng.uniform(0.7, 0.9);
        s.add_path(trunk[k], &pts, |i| {
            let base = if i == 1 { pinch } else { 1.0 };
            r_arm * base * tip(i, n_minor)
        });
    }
    s
}

/// `n` azimuths whose circular gaps all exceed `min_gap` (evenly spread
/// with jitter if rejection fails).
fn spread_azimuths(rng: &mut Rng, n: usize, min_gap: f64) -> Vec<f64> {
    for _ in 0..100 {
        let mut a: Vec<f64> = (0..n).map(|_| rng.uniform(0.0, TAU)).collect();
        a.sort_by(f64::total_cmp);
        let ok = (0..n).all(|i| {
            let next = if i + 1 < n { a[i + 1] } else { a[0] + TAU };
            next - a[i] > min_gap
        });
        if ok {
            return a;
        }
    }
    let base = rng.uniform(0.0, TAU);
    (0..n).map(|i| base + TAU * i as f64 / n as f64).collect()
}

/// Piecewise smooth interpolation through `(t, value)` control points.
fn profile(points: &[(f64, f64)], t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    for w in points.windows(2) {
        let ((t0, v0), (t1, v1)) = (w[0], w[1]);
        if t <= t1 {
            let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
            let u = u * u * (3.0 - 2.0 * u);
            return v0 + (v1 - v0) * u;
        }
    }
    points.last().map_or(0.0, |p| p.1)
}

fn globular(rng: &mut Rng) -> Skeleton {
    let mut s = Skeleton::default();
    let n = rng.range(30, 46) as usize;
    let height = rng.uniform(0.8, 1.5);
    let width = rng.log_uniform(0.5, 1.0) * rng.uniform(0.8, 1.5);
    let ctrl = [
        (0.0, rng.uniform(0.2, 0.4)),
        (rng.uniform(0.4, 0.6), rng.log_uniform(0.5, 0.8)),
        (rng.uniform(0.8, 0.85), rng.uniform(0.4, 0.6)),
        (1.0, 0.05),
    ];
    let lean = DVec3::new(rng.normal(), 0.0, rng.normal()) * 0.05;
    let mut prev = None;
    for i in 0..n {
        let t = i as f64 / (n - 1) as f64;
        let p = DVec3::new(0.0, t * height, 0.0) + lean * t * t;
        prev = Some(s.add(p, profile(&ctrl, t) * width, prev));
    }
    s
}

fn prickly_pear(rng: &mut Rng) -> Skeleton {
    let mut s = Skeleton::default();
    let axis = rotate(DVec3::Y, DVec3::X, rng.uniform(-0.15, 0.15));
    let normal = rotate(DVec3::Z, DVec3::Y, rng.uniform(0.0, TAU));
    let normal = (normal - axis * normal.dot(axis)).normalize();
    let root = s.add(DVec3::ZERO, 0.0, None);
    pads(rng, &mut s, 2, root, axis, normal, 1.0);
    s
}

/// One pad from `anchor` along `axis` in the plane with `normal`, then its
/// sub-assemblies (`level` more levels of 1–2 children each).
fn pads(rng: &mut Rng, s: &mut Skeleton, level: u32, anchor: usize, axis: DVec3, normal: DVec3, scale: f64) {
    const NODES: usize = 8;
    let length = rng.uniform(0.3, 0.45) * scale;
    let mul = rng.log_uniform(0.6, 1.3);
    let ctrl = [
        (0.0, rng.uniform(0.15, 0.2)),
        (rng.uniform(0.4, 0.6), rng.log_uniform(0.4, 0.5)),
        (1.0, 0.05),
    ];
    let half_width = |t: f64| (profile(&ctrl, t) * mul).min(0.6) * length;
    let side = normal.cross(axis).normalize();
    let origin = s.pos[anchor];
    s.radius[anchor] = s.radius[anchor].max(half_width(0.0));
    let mut chain = vec![anchor];
    for i in 1..NODES {
        let t = i as f64 / (NODES - 1) as f64;
        let p = origin + axis * length * t;
        let prev = *chain.last().unwrap_or(&anchor);
        chain.push(s.add(p, half_width(t), Some(prev)));
    }
    // The plane marker (see `is_pad_marker`): beside the widest node, in-plane.
    let mid = chain[NODES / 2];
    let r_mid = s.radius[mid];
    s.add(s.pos[mid] + side * r_mid * 0.9, r_mid * 0.1, Some(mid));
    if level == 0 {
        return;
    }
    let n_children = rng.range(1, 3) as usize;
    let mut signs = [1.0, -1.0];
    if rng.chance(0.5) {
        signs.swap(0, 1);
    }
    for &sign in signs.iter().take(n_children) {
        let tilt = sign * rng.uniform(35f64.to_radians(), 80f64.to_radians());
        let j = rng.range(4, NODES as u32 - 1) as usize;
        let host = chain[j];
        let rim = s.pos[host] + side * sign * s.radius[host] * 0.8;
        let child_axis = rotate(axis, normal, tilt).normalize();
        let child_normal = rotate(normal, child_axis, rng.uniform(-1.0, 1.0));
        let child_normal = (child_normal - child_axis * child_normal.dot(child_axis)).normalize();
        let a = s.add(rim, 0.0, Some(host));
        let child_scale = scale * rng.uniform(0.6, 0.85);
        pads(rng, s, level - 1, a, child_axis, child_normal, child_scale);
    }
}
