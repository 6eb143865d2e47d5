//! Form finding: the sweeps of CEM over a [`Topology`] (see the module docs
//! of [`crate::cem`]).

use glam::DVec3;

use super::topology::Topology;

/// Solver settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveOptions {
    /// Most sweeps.
    pub tmax: usize,
    /// Convergence threshold on the sum of node displacements.
    pub eta: f64,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions { tmax: 100, eta: 1e-6 }
    }
}

/// A solved form.
#[derive(Clone, Debug, PartialEq)]
pub struct Form {
    /// Node positions, by node index.
    pub xyz: Vec<DVec3>,
    /// Reaction at each support (zero elsewhere).
    pub reactions: Vec<DVec3>,
    /// Force of each trail edge (index into `Topology::trail_edges`).
    pub trail_forces: Vec<f64>,
    /// The sweep at which the form converged (`compas_cem`'s `iterations`).
    pub iterations: usize,
    /// Sum of node displacements in the last sweep.
    pub residual: f64,
    /// Whether the convergence test passed (always true for `tmax == 1`).
    pub converged: bool,
    /// Nodes whose residual was zero in the final sweep (their next node
    /// landed on them): a degenerate form.
    pub zero_residual_nodes: Vec<usize>,
}

/// Why a solve failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// The form still moved after `tmax` sweeps.
    #[error("no convergence after {tmax} sweeps (displacement {residual:e} > eta {eta:e})")]
    NotConverged {
        /// Sweeps run.
        tmax: usize,
        /// Last displacement sum.
        residual: f64,
        /// Threshold.
        eta: f64,
    },
    /// A position or force became NaN or infinite.
    #[error("the form became non-finite at sweep {0}")]
    NonFinite(usize),
    /// `tmax` outside 1..=[`MAX_TMAX`], or `eta` negative or not finite.
    #[error("solver settings out of range: tmax {tmax} (1 to {MAX_TMAX}), eta {eta:e} (finite, ≥ 0)")]
    BadOptions {
        /// Sweeps asked for.
        tmax: usize,
        /// Threshold asked for.
        eta: f64,
    },
}

/// Most sweeps a solve may run: compas_cem's cases need tens to hundreds;
/// the cap keeps a typo from running for hours.
pub const MAX_TMAX: usize = 1_000_000;

fn unit(v: DVec3) -> DVec3 {
    let l = v.length();
    if l == 0.0 {
        DVec3::ZERO
    } else {
        v / l
    }
}

/// Solves `topology`. Converging after more than one sweep is required when
/// `tmax > 1`.
pub fn solve(topology: &Topology, opts: &SolveOptions) -> Result<Form, SolveError> {
    if !((1..=MAX_TMAX).contains(&opts.tmax) && opts.eta.is_finite() && opts.eta >= 0.0) {
        return Err(SolveError::BadOptions {
            tmax: opts.tmax,
            eta: opts.eta,
        });
    }
    let n = topology.nodes.len();
    let seq = topology.sequences();
    // Per node: next node on its trail and the trail edge leading there.
    let mut next: Vec<Option<(usize, usize)>> = vec![None; n];
    let mut edge_of = std::collections::HashMap::new();
    for (i, e) in topology.trail_edges.iter().enumerate() {
        edge_of.insert((e.u.min(e.v), e.u.max(e.v)), i);
    }
    for trail in &topology.trails {
        for w in trail.windows(2) {
            let e = edge_of[&(w[0].min(w[1]), w[0].max(w[1]))];
            next[w[0]] = Some((w[1], e));
        }
    }
    // Deviation edges per node, in edge order, with their direct flag.
    let mut devs: Vec<Vec<(usize, f64, bool)>> = vec![Vec::new(); n];
    for e in &topology.deviation_edges {
        let direct = topology.is_direct(e, &seq);
        devs[e.u].push((e.v, e.force, direct));
        devs[e.v].push((e.u, e.force, direct));
    }
    // The visiting order of one sweep: by sequence, then by trail — sorted
    // rather than counted through, so a shift's empty sequences cost nothing.
    let mut order: Vec<(usize, usize, usize)> = Vec::with_capacity(n);
    for (t, trail) in topology.trails.iter().enumerate() {
        for (i, &node) in trail.iter().enumerate() {
            order.push((topology.shifts[t] + i, t, node));
        }
    }
    order.sort_unstable();
    let order: Vec<usize> = order.into_iter().map(|(_, _, node)| node).collect();
    let origin: Vec<bool> = {
        let mut o = vec![false; n];
        for t in &topology.trails {
            o[t[0]] = true;
        }
        o
    };

    let mut x: Vec<DVec3> = topology.nodes.iter().map(|nd| nd.xyz).collect();
    let mut reactions = vec![DVec3::ZERO; n];
    let mut trail_forces = vec![0.0; topology.trail_edges.len()];
    let mut r_in = vec![DVec3::ZERO; n];
    let mut zero = Vec::new();
    let mut residual = 0.0;
    for t in 0..opts.tmax {
        let prev = x.clone();
        zero.clear();
        for &node in &order {
            if origin[node] {
                r_in[node] = DVec3::ZERO;
            }
            let mut r = r_in[node] - topology.nodes[node].load;
            for &(other, mu, direct) in &devs[node] {
                if direct || t >= 1 {
                    r -= unit(x[other] - x[node]) * mu;
                }
            }
            if topology.nodes[node].is_support {
                reactions[node] = r;
                continue;
            }
            let Some((m, e)) = next[node] else { continue };
            let edge = &topology.trail_edges[e];
            if r == DVec3::ZERO {
                zero.push(node);
            }
            let u = unit(r);
            let mut length = edge.length;
            if let Some(plane) = edge.plane {
                let cos = plane.normal.dot(u);
                if cos.abs() >= 1e-6 {
                    let l = plane.normal.dot(plane.origin - x[node]) / cos;
                    if l != 0.0 {
                        length = l;
                    }
                }
            }
            x[m] = x[node] + u * length;
            trail_forces[e] = edge.length.signum() * r.length();
            r_in[m] = r;
        }
        if x.iter().any(|p| !p.is_finite()) || trail_forces.iter().any(|f| !f.is_finite()) {
            return Err(SolveError::NonFinite(t));
        }
        if t == 0 {
            if opts.tmax <= 1 {
                return Ok(Form {
                    xyz: x,
                    reactions,
                    trail_forces,
                    iterations: 0,
                    residual: 0.0,
                    converged: true,
                    zero_residual_nodes: zero,
                });
            }
            continue;
        }
        residual = x.iter().zip(&prev).map(|(a, b)| (*a - *b).length()).sum();
        if residual < opts.eta {
            return Ok(Form {
                xyz: x,
                reactions,
                trail_forces,
                iterations: t,
                residual,
                converged: true,
                zero_residual_nodes: zero,
            });
        }
    }
    Err(SolveError::NotConverged {
        tmax: opts.tmax,
        residual,
        eta: opts.eta,
    })
}

/// Largest norm of the nodal force balance `q + Σ F·unit(x_other − x) + R`
/// over all nodes: zero for an exact equilibrium form (single-sweep solves
/// reach ~1e-15, iterated ones O(η)).
pub fn max_nodal_residual(topology: &Topology, form: &Form) -> f64 {
    let mut sum: Vec<DVec3> = topology.nodes.iter().map(|n| n.load).collect();
    for (i, r) in form.reactions.iter().enumerate() {
        sum[i] += *r;
    }
    let mut push = |u: usize, v: usize, f: f64| {
        let d = unit(form.xyz[v] - form.xyz[u]);
        sum[u] += d * f;
        sum[v] -= d * f;
    };
    for (i, e) in topology.trail_edges.iter().enumerate() {
        push(e.u, e.v, form.trail_forces[i]);
    }
    for e in &topology.deviation_edges {
        push(e.u, e.v, e.force);
    }
    sum.iter().map(|s| s.length()).fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cem::topology::{Node, TopologyError};

    fn node(key: i64, xyz: [f64; 3], load: [f64; 3], support: bool) -> Node {
        Node {
            key,
            xyz: DVec3::from(xyz),
            load: DVec3::from(load),
            is_support: support,
        }
    }

    /// compas_cem's quick-start: two struts and a compression tie.
    fn quick_start() -> Topology {
        let nodes = vec![
            node(0, [0.0, 0.0, 0.0], [0.0; 3], true),
            node(1, [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], false),
            node(2, [2.5, 0.0, 0.0], [0.0, -1.0, 0.0], false),
            node(3, [3.5, 0.0, 0.0], [0.0; 3], true),
        ];
        Topology::new(
            nodes,
            vec![(0, 1, -1.5, None), (2, 3, -1.5, None)],
            vec![(1, 2, -1.0)],
            false,
        )
        .unwrap()
    }

    #[test]
    fn equilibrium_holds_and_reactions_balance_loads() {
        let t = quick_start();
        let form = solve(&t, &SolveOptions::default()).unwrap();
        assert_eq!(form.iterations, 1);
        assert!(max_nodal_residual(&t, &form) < 1e-12);
        let total: DVec3 =
            form.reactions.iter().copied().sum::<DVec3>() + t.nodes.iter().map(|n| n.load).sum::<DVec3>();
        assert!(total.length() < 1e-12);
    }

    #[test]
    fn auxiliary_trail_gets_a_support_below_the_orphan() {
        let mut nodes = quick_start().nodes;
        nodes.push(node(7, [1.0, 1.0, 0.0], [0.0, -0.5, 0.0], false));
        let t = Topology::new(
            nodes.clone(),
            vec![(0, 1, -1.5, None), (2, 3, -1.5, None)],
            vec![(1, 2, -1.0), (7, 1, 0.3)],
            true,
        )
        .unwrap();
        assert_eq!(t.auxiliary_nodes.len(), 1);
        let aux = &t.nodes[t.auxiliary_nodes[0]];
        assert_eq!(aux.key, 8);
        assert!(aux.is_support);
        let expected = DVec3::new(1.0, 1.0, 0.0) - DVec3::ONE / 3f64.sqrt();
        assert!(aux.xyz.distance(expected) < 1e-15);
        let form = solve(&t, &SolveOptions::default()).unwrap();
        assert!(max_nodal_residual(&t, &form) < 1e-5);
        // Without auxiliary trails the orphan is an error.
        assert_eq!(
            Topology::new(
                nodes,
                vec![(0, 1, -1.5, None), (2, 3, -1.5, None)],
                vec![(1, 2, -1.0)],
                false
            )
            .unwrap_err(),
            TopologyError::NotOnTrail(7)
        );
    }

    #[test]
    fn shifting_a_trail_changes_which_edges_are_direct() {
        let mut t = quick_start();
        let seq = t.sequences();
        assert!(t.is_direct(&t.deviation_edges[0], &seq));
        t.shift_trail(2, 1).unwrap();
        let seq = t.sequences();
        assert!(!t.is_direct(&t.deviation_edges[0], &seq));
        assert_eq!(t.sequence_count(), 3);
        assert_eq!(t.shift_trail(0, 1).unwrap_err(), TopologyError::NotAnOrigin(0));
        // Indirect from the second sweep on: the solve iterates and still balances.
        let form = solve(&t, &SolveOptions::default()).unwrap();
        assert!(form.iterations >= 1 && max_nodal_residual(&t, &form) < 1e-5);
    }

    #[test]
    fn non_convergence_and_zero_residuals_are_reported() {
        let mut t = quick_start();
        t.shift_trail(2, 1).unwrap();
        let err = solve(&t, &SolveOptions { tmax: 2, eta: 1e-30 }).unwrap_err();
        assert!(matches!(err, SolveError::NotConverged { tmax: 2, .. }), "{err}");
        // An unloaded origin with no direct edge: zero residual, flagged.
        let nodes = vec![node(0, [0.0; 3], [0.0; 3], false), node(1, [0.0; 3], [0.0; 3], true)];
        let t = Topology::new(nodes, vec![(0, 1, -1.0, None)], vec![], false).unwrap();
        let form = solve(&t, &SolveOptions::default()).unwrap();
        assert_eq!(form.zero_residual_nodes, vec![0]);
    }

    #[test]
    fn bad_topologies_are_typed_errors() {
        let n = |k| node(k, [k as f64, 0.0, 0.0], [0.0; 3], false);
        let s = |k| node(k, [k as f64, 0.0, 0.0], [0.0; 3], true);
        let err = |nodes, trails: Vec<(i64, i64, f64, Option<crate::cem::Plane>)>, devs| {
            Topology::new(nodes, trails, devs, false).unwrap_err()
        };
        assert_eq!(
            err(
                vec![s(0), n(1), n(2), n(3)],
                vec![(0, 1, 1.0, None), (1, 2, 1.0, None), (1, 3, 1.0, None)],
                vec![]
            ),
            TopologyError::Branching(1)
        );
        assert_eq!(
            err(
                vec![s(0), n(1), s(2)],
                vec![(0, 1, 1.0, None), (1, 2, 1.0, None)],
                vec![]
            ),
            TopologyError::BadTrail(2)
        );
        assert_eq!(
            err(vec![s(0), n(1)], vec![(0, 5, 1.0, None)], vec![]),
            TopologyError::UnknownNode { u: 0, v: 5 }
        );
        assert_eq!(err(vec![s(0), s(0)], vec![], vec![]), TopologyError::DuplicateKey(0));
        assert_eq!(
            err(vec![s(0), n(1)], vec![(1, 1, 1.0, None)], vec![]),
            TopologyError::SelfLoop(1)
        );
        let mut bad = n(1);
        bad.load.y = f64::NAN;
        assert_eq!(
            err(vec![s(0), bad], vec![(0, 1, 1.0, None)], vec![]),
            TopologyError::NonFinite(1)
        );
    }

    #[test]
    fn cycles_duplicates_and_out_of_range_values_are_refused() {
        let n = |k| node(k, [k as f64, 1.0, 0.0], [0.0, 0.0, -1.0], false);
        let s = |k| node(k, [k as f64, 0.0, 0.0], [0.0; 3], true);
        let new = |nodes, trails: Vec<(i64, i64, f64, Option<crate::cem::Plane>)>, devs, aux| {
            Topology::new(nodes, trails, devs, aux)
        };
        // A trail cycle through a support: the closing edge would carry no force.
        assert_eq!(
            new(
                vec![s(0), n(1), n(2)],
                vec![(0, 1, -1.0, None), (1, 2, -1.0, None), (2, 0, -1.0, None)],
                vec![],
                false
            )
            .unwrap_err(),
            TopologyError::SupportInsideTrail(0)
        );
        // The same trail edge twice, either way round, or a deviation edge
        // over a trail edge.
        for (trails, devs) in [
            (vec![(0, 1, -1.0, None), (1, 0, -1.0, None)], vec![]),
            (vec![(0, 1, -1.0, None)], vec![(1, 0, 0.5)]),
        ] {
            assert_eq!(
                new(vec![s(0), n(1)], trails, devs, false).unwrap_err(),
                TopologyError::DuplicateEdge { u: 1, v: 0 }
            );
        }
        assert_eq!(
            new(vec![s(0), n(1)], vec![(0, 1, f64::NAN, None)], vec![], false).unwrap_err(),
            TopologyError::NonFiniteEdge { u: 0, v: 1 }
        );
        // An auxiliary support's key would overflow.
        assert_eq!(
            new(
                vec![s(0), n(1), n(i64::MAX)],
                vec![(0, 1, -1.0, None)],
                vec![(1, i64::MAX, 0.5)],
                true
            )
            .unwrap_err(),
            TopologyError::KeyOverflow(i64::MAX)
        );
        // Shifts: a huge one is refused, a large legal one solves at once.
        let mut t = quick_start();
        assert_eq!(
            t.shift_trail(2, u64::MAX).unwrap_err(),
            TopologyError::ShiftTooLarge {
                key: 2,
                shift: u64::MAX
            }
        );
        t.shift_trail(2, 1_000_000_000).unwrap();
        let form = solve(&t, &SolveOptions::default()).unwrap();
        assert!(max_nodal_residual(&t, &form) < 1e-5);
        // Solver settings out of range.
        for (tmax, eta) in [(0, 1e-6), (MAX_TMAX + 1, 1e-6), (10, f64::NAN), (10, -1.0)] {
            assert!(matches!(
                solve(&quick_start(), &SolveOptions { tmax, eta }),
                Err(SolveError::BadOptions { .. })
            ));
        }
    }

    #[test]
    fn the_stop_is_checked_from_the_second_sweep_as_compas_cem_does() {
        // All edges direct: the second sweep (t = 1) repeats the first, so
        // the solve stops there; with tmax = 1 only the first sweep runs and
        // nothing is checked; tmax = 2 is the least that converges.
        let t = quick_start();
        assert_eq!(solve(&t, &SolveOptions { tmax: 1, eta: 1e-6 }).unwrap().iterations, 0);
        assert_eq!(solve(&t, &SolveOptions { tmax: 2, eta: 1e-6 }).unwrap().iterations, 1);
        assert_eq!(solve(&t, &SolveOptions::default()).unwrap().iterations, 1);
    }

    #[test]
    fn a_trail_plane_puts_the_next_node_on_it() {
        let nodes = vec![
            node(0, [0.0, 5.0, 0.0], [0.3, -1.0, 0.0], false),
            node(1, [0.0; 3], [0.0; 3], true),
        ];
        let plane = crate::cem::Plane {
            origin: DVec3::ZERO,
            normal: DVec3::Y,
        };
        let t = Topology::new(nodes, vec![(0, 1, -1.0, Some(plane))], vec![], false).unwrap();
        let form = solve(&t, &SolveOptions::default()).unwrap();
        assert!(form.xyz[1].y.abs() < 1e-12, "{:?}", form.xyz[1]);
        assert!(max_nodal_residual(&t, &form) < 1e-12);
    }
}
