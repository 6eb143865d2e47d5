//! The skeleton every plant generator grows: points with a radius and a
//! parent, and the random-walk path that makes its branches (after the
//! Infinigen tree engine's `path`, in our own words and Y up).

use glam::DVec3;
use procgen3d_core::rng::Rng;

/// A rooted tree of points in metres (or generator units). Node 0 is the root.
#[derive(Clone, Debug, Default)]
pub struct Skeleton {
    /// Positions.
    pub pos: Vec<DVec3>,
    /// Radii (cacti; 0 where the decoder derives them).
    pub radius: Vec<f64>,
    /// Parent of each node (`None` for the root).
    pub parent: Vec<Option<usize>>,
}

impl Skeleton {
    /// Appends a node and returns its index.
    pub fn add(&mut self, pos: DVec3, radius: f64, parent: Option<usize>) -> usize {
        self.pos.push(pos);
        self.radius.push(radius);
        self.parent.push(parent);
        self.pos.len() - 1
    }

    /// Appends a path's points after its first (the attachment point, which
    /// is `attach`); returns the new nodes' indices.
    pub fn add_path(&mut self, attach: usize, points: &[DVec3], radius: impl Fn(usize) -> f64) -> Vec<usize> {
        let mut prev = attach;
        let mut out = Vec::with_capacity(points.len().saturating_sub(1));
        for (i, p) in points.iter().enumerate().skip(1) {
            prev = self.add(*p, radius(i), Some(prev));
            out.push(prev);
        }
        out
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there is no node.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Unit tangent at node `i` of a path given by `nodes` (central difference).
    pub fn tangent(&self, nodes: &[usize], k: usize) -> DVec3 {
        let a = self.pos[nodes[k.saturating_sub(1)]];
        let b = self.pos[nodes[(k + 1).min(nodes.len() - 1)]];
        (b - a).try_normalize().unwrap_or(DVec3::Y)
    }
}

/// Parameters of one random-walk branch.
#[derive(Clone, Copy, Debug)]
pub struct Walk {
    /// Points including the attachment point.
    pub n_pts: usize,
    /// Step length.
    pub step: f64,
    /// Standard deviation of the per-step perturbation.
    pub std: f64,
    /// Momentum: how much of the previous step survives (0–1).
    pub momentum: f64,
    /// Initial direction (normalised inside).
    pub init_dir: DVec3,
    /// Pull (tropism) direction.
    pub pull_dir: DVec3,
    /// Weight of the pull in the initial direction.
    pub pull_init: f64,
    /// Weight of the pull at each step.
    pub pull_factor: f64,
    /// Step length multiplier per step.
    pub step_decay: f64,
    /// Whether momentum decays along the branch (straight base, wiggly tip).
    pub decay_momentum: bool,
}

impl Walk {
    /// A straight-ish walk with no pull.
    pub fn new(n_pts: usize, step: f64, std: f64, momentum: f64, init_dir: DVec3) -> Walk {
        Walk {
            n_pts,
            step,
            std,
            momentum,
            init_dir,
            pull_dir: DVec3::ZERO,
            pull_init: 0.0,
            pull_factor: 0.0,
            step_decay: 1.0,
            decay_momentum: true,
        }
    }

    /// Sets the pull direction and weights.
    pub fn pull(mut self, dir: DVec3, init: f64, factor: f64) -> Walk {
        self.pull_dir = dir;
        self.pull_init = init;
        self.pull_factor = factor;
        self
    }

    /// The walk's points from `start` (the first point is `start`).
    ///
    /// Each step blends the previous step (weight `m_i`) with a candidate:
    /// the previous step plus Gaussian noise and the pull, rescaled to the
    /// previous length; the blend is rescaled to `step · decay^i`. With
    /// `decay_momentum`, `m_i = 1 − (1 − momentum)(i + 1)/n`.
    pub fn points(&self, rng: &mut Rng, start: DVec3) -> Vec<DVec3> {
        let mut pts = Vec::with_capacity(self.n_pts);
        pts.push(start);
        let dir = (self.init_dir + self.pull_dir * self.pull_init)
            .try_normalize()
            .unwrap_or(DVec3::Y);
        let mut prev = dir * self.step;
        let n = self.n_pts.max(1) as f64;
        for i in 1..self.n_pts {
            let noise = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * self.std;
            let len = prev.length().max(1e-12);
            let cand = (prev + noise + self.pull_dir * self.pull_factor)
                .try_normalize()
                .unwrap_or(prev / len)
                * len;
            let m = if self.decay_momentum {
                1.0 - (1.0 - self.momentum) * (i as f64 + 1.0) / n
            } else {
                self.momentum
            };
            let target = self.step * libm::pow(self.step_decay, i as f64);
            let blended = prev * m + cand * (1.0 - m);
            let step = blended.try_normalize().unwrap_or(prev / len) * target;
            let last = *pts.last().unwrap_or(&start);
            pts.push(last + step);
            prev = step;
        }
        pts
    }
}

/// Rotates `v` about the unit `axis` by `angle` radians (Rodrigues).
pub fn rotate(v: DVec3, axis: DVec3, angle: f64) -> DVec3 {
    let k = axis.try_normalize().unwrap_or(DVec3::Y);
    let (s, c) = (libm::sin(angle), libm::cos(angle));
    v * c + k.cross(v) * s + k * k.dot(v) * (1.0 - c)
}

/// A unit vector perpendicular to `t` and horizontal where possible.
pub fn horizontal_perp(t: DVec3) -> DVec3 {
    t.cross(DVec3::Y).try_normalize().unwrap_or(DVec3::X)
}

/// The direction of a child branch leaving a parent with tangent `t`:
/// `t` tilted by `angle` towards azimuth `azimuth` around `t`.
pub fn spawn_dir(t: DVec3, azimuth: f64, angle: f64) -> DVec3 {
    let a1 = horizontal_perp(t);
    let axis = rotate(a1, t, azimuth);
    rotate(t, axis, angle)
}
