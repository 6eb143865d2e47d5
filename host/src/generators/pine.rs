//! Pines: a straight trunk with a whorl of four near-horizontal branches at
//! every trunk node above the crown base, shrinking with height into a cone,
//! with short sub-branches. After Infinigen's pine config
//! (`shared/notes/plants.md` §4.1), without space colonisation.

use std::f64::consts::TAU;

use glam::DVec3;
use procgen3d_core::rng::Rng;

use super::skeleton::{rotate, spawn_dir, Skeleton, Walk};

/// Grows one pine.
pub fn grow(rng: &mut Rng) -> Skeleton {
    let mut s = Skeleton::default();
    let root = s.add(DVec3::ZERO, 0.0, None);
    let h = rng.range(20, 30) as usize;
    let pts = Walk::new(h + 1, 0.8, 0.1, 0.7, DVec3::Y).points(rng, DVec3::ZERO);
    let mut trunk = vec![root];
    trunk.extend(s.add_path(root, &pts, |_| 0.0));
    let start = ((h as f64) * rng.uniform(0.1, 0.3)) as usize;
    let layers = h - start;
    let per_layer = 4;
    let sub_chance = rng.uniform(0.1, 0.3);
    for layer in 0..layers {
        let k = start + layer;
        let f = (layers - layer) as f64 / layers as f64;
        let step = (0.8 - 0.8 * layer as f64 / h as f64).max(0.25);
        let t = s.tangent(&trunk, k);
        let phase = rng.uniform(0.0, TAU);
        for b in 0..per_layer {
            let lo = (6.0 * f).floor() as u32;
            let hi = (8.0 * f).ceil() as u32;
            let n_pts = rng.range(lo, hi.max(lo + 1)) as usize + 3;
            // Near-horizontal: the trunk tangent turned 90–101° outwards,
            // at evenly spread azimuths with jitter.
            let az = phase + TAU * b as f64 / per_layer as f64 + rng.uniform(-0.3, 0.3);
            let dir = spawn_dir(t, az, rng.uniform(90f64.to_radians(), 101f64.to_radians()));
            let pts = Walk::new(n_pts, step, 0.3 * step, 0.9, dir).points(rng, s.pos[trunk[k]]);
            let mut branch = vec![trunk[k]];
            branch.extend(s.add_path(trunk[k], &pts, |_| 0.0));
            // Sub-branches: one-node side shoots at interior branch nodes.
            for j in 1..branch.len().saturating_sub(1) {
                if !rng.chance(sub_chance) {
                    continue;
                }
                let bt = s.tangent(&branch, j);
                let side = rotate(bt.cross(DVec3::Y).normalize_or(DVec3::X), bt, rng.uniform(-0.4, 0.4));
                let sign = if rng.chance(0.5) { 1.0 } else { -1.0 };
                let d = (bt * 0.6 + side * sign).normalize();
                let p = s.pos[branch[j]] + d * step * 0.7;
                s.add(p, 0.0, Some(branch[j]));
            }
        }
    }
    s
}
