//! Broadleaf trees: one to three trunks, whorled primary branches and
//! secondary branches, each a random walk with momentum and upward pull
//! (gravitropism) whose length decays with level. After the Infinigen
//! generic-tree genome (`shared/notes/plants.md` §3.1–3.2), without space
//! colonisation. Units are arbitrary (normalisation rescales).

use std::f64::consts::TAU;

use glam::DVec3;
use procgen3d_core::rng::Rng;

use super::skeleton::{spawn_dir, Skeleton, Walk};

/// Grows one tree.
pub fn grow(rng: &mut Rng) -> Skeleton {
    let mut s = Skeleton::default();
    let root = s.add(DVec3::ZERO, 0.0, None);
    // Height: 12–30 nodes with a bias to the middle (tan-shaped map).
    let g = rng.f64();
    let x = libm::tan((g - 0.55) * 0.6 * std::f64::consts::PI);
    let lo = libm::tan(-0.55 * 0.6 * std::f64::consts::PI);
    let hi = libm::tan(0.45 * 0.6 * std::f64::consts::PI);
    let height = 12.0 + 18.0 * (x - lo) / (hi - lo);
    let n_trunk = height as usize;
    let n_trunks = if rng.chance(0.75) { 1 } else { rng.range(2, 4) as usize };
    let e = libm::exp(if n_trunks > 1 { 1.0 } else { 6.0 } * (rng.f64() - 0.1));
    let trunk_std = (4.0 * (1.0 - e / (1.0 + e))).powi(2) * 0.25;
    let momentum = (1.0 / (trunk_std + 1.0) + rng.normal() * 0.2).clamp(0.3, 0.95);
    let start_frac = rng.uniform(0.1, 0.45);
    let stride = rng.range(1, (n_trunk as f64).sqrt().ceil() as u32 + 1) as usize;
    let whorl = libm::pow(5.0, libm::pow(rng.f64(), 1.6)).floor().clamp(1.0, 4.0) as usize;
    let branch_frac = rng.uniform(0.5, 0.8);
    let pull_up = rng.uniform(-0.25, 0.8);
    let secondary = rng.range(2, 6) as usize;

    for t in 0..n_trunks {
        let lean = if n_trunks > 1 {
            spawn_dir(
                DVec3::Y,
                TAU * t as f64 / n_trunks as f64 + rng.uniform(0.0, 1.0),
                rng.uniform(0.2, 0.5),
            )
        } else {
            DVec3::Y
        };
        let pts = Walk::new(n_trunk, 1.0, trunk_std, momentum, lean).points(rng, DVec3::ZERO);
        let mut trunk = vec![root];
        trunk.extend(s.add_path(root, &pts, |_| 0.0));
        let first = 1 + (n_trunk as f64 * start_frac) as usize;
        let mut k = first;
        while k < n_trunk - 1 {
            for _ in 0..whorl {
                let t_dir = s.tangent(&trunk, k);
                let n_pts = ((n_trunk as f64 * branch_frac) as usize).max(3);
                // Branches higher up are shorter (length decay towards the top).
                let decay = 1.0 - 0.5 * (k - first) as f64 / (n_trunk - first).max(1) as f64;
                let n_pts = ((n_pts as f64 * decay) as usize).max(3);
                let dir = spawn_dir(
                    t_dir,
                    rng.uniform(0.0, TAU),
                    rng.uniform(35f64.to_radians(), 80f64.to_radians()),
                );
                let walk = Walk::new(n_pts, 1.0, 1.0, 0.5, dir).pull(DVec3::Y, pull_up, pull_up * 0.5);
                let pts = walk.points(rng, s.pos[trunk[k]]);
                let mut branch = vec![trunk[k]];
                branch.extend(s.add_path(trunk[k], &pts, |_| 0.0));
                grow_secondary(rng, &mut s, &branch, secondary, pull_up);
            }
            k += stride;
        }
    }
    s
}

/// Up to `count` secondary branches on the outer two thirds of `parent`.
fn grow_secondary(rng: &mut Rng, s: &mut Skeleton, parent: &[usize], count: usize, pull_up: f64) {
    let n = parent.len();
    if n < 5 {
        return;
    }
    for _ in 0..count {
        let k = rng.range((n / 3) as u32, (n - 1) as u32) as usize;
        let n_pts = ((n - k) as f64 * rng.uniform(0.5, 0.9)) as usize + 1;
        if n_pts < 2 {
            continue;
        }
        let t = s.tangent(parent, k);
        let dir = spawn_dir(
            t,
            rng.uniform(0.0, TAU),
            rng.uniform(30f64.to_radians(), 60f64.to_radians()),
        );
        let pts = Walk::new(n_pts, 0.75, 0.8, 0.5, dir)
            .pull(DVec3::Y, pull_up * 0.5, pull_up * 0.3)
            .points(rng, s.pos[parent[k]]);
        s.add_path(parent[k], &pts, |_| 0.0);
    }
}
