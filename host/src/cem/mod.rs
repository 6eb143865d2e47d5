//! Combinatorial Equilibrium Modelling (CEM; Ohlbrock & D'Acunto 2020), the
//! form finder behind the bridge generator, computed as the public
//! `compas_cem` package computes it.
//!
//! # The model
//!
//! A **topology** has nodes (position, load, support flag), **trail edges**
//! with a signed length λ (λ < 0 compression, λ > 0 tension) and
//! **deviation edges** with a signed force μ. Trail edges form disjoint paths,
//! each ending at exactly one support; the other end is the trail's
//! **origin**. Only origin positions are inputs; every other position is
//! computed.
//!
//! * **Trails** are built support by support, in node order: walk along
//!   trail edges away from the support until no new trail neighbour is left;
//!   that node is the origin; the trail is stored origin → support.
//! * **Sequences**: node `i` of a trail has sequence `i`, or `shift + i`
//!   after [`Topology::shift_trail`], which aligns trails so that edges meet
//!   nodes of equal sequence.
//! * A deviation edge is **direct** when its ends have the same sequence and
//!   **indirect** otherwise.
//! * **Auxiliary trails**: with `auxiliary_trails`, a node on no trail gets a
//!   new support at `x + λ_aux·unit(v_aux)` (λ_aux = −1, v_aux = (1, 1, 1))
//!   joined by a trail edge of length λ_aux, making it the origin of a
//!   two-node trail.
//!
//! # Form finding (see [`solve`])
//!
//! Sweeps repeat until the form stops moving. In a sweep, sequences are
//! visited in ascending order and, within one, trails in trail order. At
//! node `n` the residual is
//! `r_n = r_in − q_n − Σ_e μ_e · unit(x_other − x_n)` over its deviation
//! edges (direct ones always, indirect ones from the second sweep on), with
//! `r_in = 0` at an origin and the predecessor's residual elsewhere. The next
//! node of the trail is placed at `x_n + λ · unit(r_n)` (or on the trail
//! edge's plane when it has one) and the trail edge carries
//! `sign(λ)·|r_n|`. At a support, `r_n` is the reaction. Positions update in
//! place (Gauss–Seidel). From the second sweep on, the solve has converged
//! when the sum over nodes of the distance moved is below η (1e-6); after
//! `tmax` sweeps without that, it has not.
//!
//! A zero residual gives a zero direction (the next node lands on the
//! current one), as `compas_cem` does; it is reported in
//! [`Form::zero_residual_nodes`], never silently. Non-finite values and
//! non-convergence are errors.

pub mod json;
mod solve;
mod topology;

pub use solve::{max_nodal_residual, solve, Form, SolveError, SolveOptions, MAX_TMAX};
pub use topology::{DeviationEdge, Node, Plane, Topology, TopologyError, TrailEdge};
