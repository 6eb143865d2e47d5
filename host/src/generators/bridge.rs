//! Bridges by Combinatorial Equilibrium Modelling.
//!
//! Each family is drawn as one planar *plan* (x along the span, y up): nodes
//! with loads and semantic types, trail edges with signed lengths and
//! deviation edges with signed forces. The plan is mirrored into two girder
//! planes at z = ±width/2 joined by crossbeams (and pylon beams, arch
//! bracing), solved with [`crate::cem`], and checked.
//!
//! Forces are seeded from local equilibrium of a nominal geometry, in closed
//! form per family, so that the unperturbed solve reproduces the nominal
//! shape; lengths and forces are then perturbed (×U(0.9, 1.1) and
//! ×U(0.85, 1.15)) and CEM turns the perturbed parameters into a new
//! equilibrium form. Families:
//!
//! * **deck arch** — half-arch trails from the crown (origin) to the
//!   springings, half-deck trails from midspan to the abutments, columns as
//!   direct deviation edges, a crown thrust link and a deck link;
//! * **suspension** — cable trails from midspan over the pylon top down the
//!   pylon, hangers to the deck, backstays from the pylon tops to anchors
//!   (indirect edges to origins, two or three sweeps);
//! * **cable-stayed harp** — a central pylon trail from its top through the
//!   stay anchors to the foundation, deck trails from the outer ends to
//!   bearings beside the pylon, parallel stays between nodes of equal
//!   sequence (all direct);
//! * **cable-stayed fan** — as harp, with every stay at the pylon top
//!   (indirect to the origin);
//! * **truss** — top and bottom chord trails from midspan to end bearings,
//!   verticals (direct) and diagonals (indirect), seeded from the method of
//!   joints of a parallel-chord Pratt truss.
//!
//! A draw is rejected when the solve does not converge, meets a zero
//! residual, produces members shorter than 1% of the span or members that
//! cross (closer than 0.5% of the span without sharing a node), or has a
//! vertex count outside 20–140.

use glam::DVec3;
use procgen3d_core::graph::{CemType, EdgeType, ForceSign, NodeType};
use procgen3d_core::rng::Rng;

use crate::cem::{max_nodal_residual, solve, SolveOptions, Topology};

/// The bridge families.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// Deck arch.
    DeckArch,
    /// Suspension bridge.
    Suspension,
    /// Cable-stayed, parallel (harp) stays.
    Harp,
    /// Cable-stayed, stays fanning from the pylon top.
    Fan,
    /// Parallel-chord truss.
    Truss,
}

impl Family {
    /// Every family.
    pub const ALL: [Family; 5] = [
        Family::DeckArch,
        Family::Suspension,
        Family::Harp,
        Family::Fan,
        Family::Truss,
    ];

    /// Name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Family::DeckArch => "deck_arch",
            Family::Suspension => "suspension",
            Family::Harp => "cable_stayed_harp",
            Family::Fan => "cable_stayed_fan",
            Family::Truss => "truss",
        }
    }
}

#[derive(Clone, Debug)]
struct PNode {
    pos: DVec3,
    load: f64,
    support: bool,
    kind: NodeType,
    /// Joined to its twin in the other plane by this member, if any.
    cross: Option<EdgeType>,
}

#[derive(Clone, Debug, Default)]
struct Plan {
    nodes: Vec<PNode>,
    trails: Vec<(usize, usize, f64, EdgeType)>,
    devs: Vec<(usize, usize, f64, EdgeType)>,
}

impl Plan {
    fn node(&mut self, x: f64, y: f64, load: f64, support: bool, kind: NodeType, cross: Option<EdgeType>) -> usize {
        self.nodes.push(PNode {
            pos: DVec3::new(x, y, 0.0),
            load,
            support,
            kind,
            cross,
        });
        self.nodes.len() - 1
    }
    fn trail(&mut self, u: usize, v: usize, length: f64, kind: EdgeType) {
        self.trails.push((u, v, length, kind));
    }
    fn dev(&mut self, u: usize, v: usize, force: f64, kind: EdgeType) {
        self.devs.push((u, v, force, kind));
    }
}

/// A solved bridge in world units: positions, vertex types and members.
#[derive(Clone, Debug)]
pub struct Bridge {
    /// Family drawn.
    pub family: Family,
    /// Vertex positions.
    pub pos: Vec<DVec3>,
    /// Vertex semantic types.
    pub kinds: Vec<NodeType>,
    /// Members: endpoints, force sign, semantic type, CEM type.
    pub edges: Vec<(usize, usize, ForceSign, EdgeType, CemType)>,
    /// Span (for scale-relative checks).
    pub span: f64,
}

/// Draws one bridge of `family`; `None` when the draw is rejected.
pub fn grow_family(rng: &mut Rng, family: Family) -> Option<Bridge> {
    let span = rng.uniform(40.0, 120.0);
    let width = span * rng.uniform(0.08, 0.16);
    let load = 1.0;
    let (plan, tmax) = match family {
        Family::DeckArch => (deck_arch(rng, span, load), 10),
        Family::Suspension => (suspension(rng, span, load), 50),
        Family::Harp => (cable_stayed(rng, span, load, false), 10),
        Family::Fan => (cable_stayed(rng, span, load, true), 50),
        Family::Truss => (truss(rng, span, load), 100),
    };
    let plan = perturb(rng, plan);
    build(family, &plan, width, span, rng, tmax)
}

fn perturb(rng: &mut Rng, mut plan: Plan) -> Plan {
    for t in &mut plan.trails {
        t.2 *= rng.uniform(0.9, 1.1);
    }
    for d in &mut plan.devs {
        d.2 *= rng.uniform(0.85, 1.15);
    }
    for n in &mut plan.nodes {
        n.load *= rng.uniform(0.8, 1.2);
    }
    plan
}

/// Mirrors the plan into two planes, solves it and converts the result.
fn build(family: Family, plan: &Plan, width: f64, span: f64, rng: &mut Rng, tmax: usize) -> Option<Bridge> {
    let np = plan.nodes.len();
    let mut nodes = Vec::with_capacity(2 * np);
    let mut kinds = Vec::with_capacity(2 * np);
    for side in [-1.0, 1.0] {
        for n in &plan.nodes {
            let key = nodes.len() as i64;
            nodes.push(crate::cem::Node {
                key,
                xyz: n.pos + DVec3::Z * side * width * 0.5,
                load: DVec3::new(0.0, -n.load, 0.0),
                is_support: n.support,
            });
            kinds.push(n.kind);
        }
    }
    let mut trails = Vec::new();
    let mut trail_kinds = Vec::new();
    let mut devs = Vec::new();
    let mut dev_kinds = Vec::new();
    for side in 0..2 {
        let o = (side * np) as i64;
        for &(u, v, l, k) in &plan.trails {
            trails.push((u as i64 + o, v as i64 + o, l, None));
            trail_kinds.push(k);
        }
        for &(u, v, f, k) in &plan.devs {
            devs.push((u as i64 + o, v as i64 + o, f));
            dev_kinds.push(k);
        }
    }
    let typical = plan.nodes.iter().map(|n| n.load).fold(0.0, f64::max).max(1e-3);
    for (i, n) in plan.nodes.iter().enumerate() {
        if let Some(kind) = n.cross {
            // Crossbeams carry a small force of either sign: the planes lean
            // in or out a little, as real decks and basket-handle arches do.
            let f = typical * rng.uniform(-0.05, 0.05);
            devs.push((i as i64, (i + np) as i64, if f == 0.0 { 0.01 } else { f }));
            dev_kinds.push(kind);
        }
    }
    let topology = Topology::new(nodes, trails, devs, false).ok()?;
    let form = solve(&topology, &SolveOptions { tmax, eta: 1e-6 }).ok()?;
    if !form.zero_residual_nodes.is_empty() || max_nodal_residual(&topology, &form) > 1e-4 * typical {
        return None;
    }
    let mut edges = Vec::new();
    for (i, e) in topology.trail_edges.iter().enumerate() {
        let sign = if form.trail_forces[i] < 0.0 {
            ForceSign::Compression
        } else {
            ForceSign::Tension
        };
        edges.push((e.u, e.v, sign, trail_kinds[i], CemType::Trail));
    }
    for (i, e) in topology.deviation_edges.iter().enumerate() {
        let sign = if e.force < 0.0 {
            ForceSign::Compression
        } else {
            ForceSign::Tension
        };
        edges.push((e.u, e.v, sign, dev_kinds[i], CemType::Deviation));
    }
    let bridge = Bridge {
        family,
        pos: form.xyz,
        kinds,
        edges,
        span,
    };
    sound(&bridge).then_some(bridge)
}

/// No short members, no crossing members, finite.
fn sound(b: &Bridge) -> bool {
    let min_len = 0.01 * b.span;
    if b.pos.iter().any(|p| !p.is_finite()) {
        return false;
    }
    if b.edges.iter().any(|e| b.pos[e.0].distance(b.pos[e.1]) < min_len) {
        return false;
    }
    let gap = 0.005 * b.span;
    for (i, e) in b.edges.iter().enumerate() {
        for f in &b.edges[i + 1..] {
            if e.0 == f.0 || e.0 == f.1 || e.1 == f.0 || e.1 == f.1 {
                continue;
            }
            if segment_distance(b.pos[e.0], b.pos[e.1], b.pos[f.0], b.pos[f.1]) < gap {
                return false;
            }
        }
    }
    true
}

/// Closest distance between segments pq and rs.
fn segment_distance(p: DVec3, q: DVec3, r: DVec3, s: DVec3) -> f64 {
    let (d1, d2, w) = (q - p, s - r, p - r);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(w));
    let (c, b) = (d1.dot(w), d1.dot(d2));
    let denom = a * e - b * b;
    let mut t = if denom > 1e-12 {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut u = if e > 1e-12 { (b * t + f) / e } else { 0.0 };
    if u < 0.0 {
        u = 0.0;
        t = if a > 1e-12 { (-c / a).clamp(0.0, 1.0) } else { 0.0 };
    } else if u > 1.0 {
        u = 1.0;
        t = if a > 1e-12 { ((b - c) / a).clamp(0.0, 1.0) } else { 0.0 };
    }
    (p + d1 * t).distance(r + d2 * u)
}

/// Deck arch (see the module docs). Half-span panels `n`; panel `p`; node
/// `k` of each half at x = ±(k + ½)p.
fn deck_arch(rng: &mut Rng, span: f64, load: f64) -> Plan {
    let n = rng.range(3, 8) as usize;
    let p = span / (2 * n + 1) as f64;
    let rise = span * rng.uniform(0.08, 0.2);
    let clear = p * rng.uniform(0.3, 0.8);
    let deck_y = rise + clear;
    let (pd, pa) = (load, load * rng.uniform(0.3, 0.6));
    let w = pd + pa;
    // Funicular: vertical force after node k is (k+1)·w, horizontal h;
    // total drop Σ p·(k+1)w/h = rise.
    let h = p * w * (n * (n + 1)) as f64 / 2.0 / rise;
    let mut plan = Plan::default();
    let mut arch_origins = [0; 2];
    let mut deck_origins = [0; 2];
    for (s, sign) in [(0, -1.0), (1, 1.0)] {
        let mut arch = Vec::new();
        let mut deck = Vec::new();
        let mut y = rise;
        for k in 0..=n {
            let x = sign * (k as f64 + 0.5) * p;
            let last = k == n;
            let cross_a = if k % 2 == 0 && !last {
                Some(EdgeType::Bracing)
            } else {
                None
            };
            arch.push(plan.node(
                x,
                y,
                if last { 0.0 } else { pa },
                last,
                if last { NodeType::Bearing } else { NodeType::Arch },
                cross_a,
            ));
            deck.push(plan.node(
                x,
                deck_y,
                if last { 0.0 } else { pd },
                last,
                if last { NodeType::Abutment } else { NodeType::Deck },
                Some(EdgeType::Crossbeam),
            ));
            let v = (k + 1) as f64 * w;
            y -= p * v / h;
        }
        for k in 0..n {
            let v = (k + 1) as f64 * w;
            plan.trail(arch[k], arch[k + 1], -p * (h * h + v * v).sqrt() / h, EdgeType::ArchRib);
            plan.trail(deck[k], deck[k + 1], -p, EdgeType::DeckGirder);
            plan.dev(deck[k], arch[k], -pd, EdgeType::Strut);
        }
        arch_origins[s] = arch[0];
        deck_origins[s] = deck[0];
    }
    plan.dev(arch_origins[0], arch_origins[1], -h, EdgeType::ArchRib);
    plan.dev(
        deck_origins[0],
        deck_origins[1],
        -load * rng.uniform(0.5, 2.0),
        EdgeType::DeckGirder,
    );
    plan
}

/// Suspension bridge: main span between two pylons, backstays to anchors.
fn suspension(rng: &mut Rng, span: f64, load: f64) -> Plan {
    let n = rng.range(3, 8) as usize;
    let p = span / (2 * n + 1) as f64;
    let sag = span * rng.uniform(0.08, 0.2);
    let deck_y = 0.0;
    let low = p * rng.uniform(0.2, 0.5); // cable clearance above the deck at midspan
    let (pd, pc) = (load, load * 0.1);
    let w = pd + pc;
    let h = p * w * (n * (n + 1)) as f64 / 2.0 / sag;
    let pylon_base = -span * rng.uniform(0.05, 0.12);
    let mut plan = Plan::default();
    let mut cable_origins = [0; 2];
    let mut deck_origins = [0; 2];
    for (s, sign) in [(0, -1.0), (1, 1.0)] {
        let mut cable = Vec::new();
        let mut deck = Vec::new();
        let mut y = deck_y + low;
        for k in 0..n {
            let x = sign * (k as f64 + 0.5) * p;
            cable.push(plan.node(x, y, pc, false, NodeType::MainCable, None));
            deck.push(plan.node(x, deck_y, pd, false, NodeType::Deck, Some(EdgeType::Crossbeam)));
            y += p * ((k + 1) as f64 * w) / h;
        }
        let xt = sign * (n as f64 + 0.5) * p;
        let top_y = y;
        let top = plan.node(
            xt,
            top_y,
            load * 0.5,
            false,
            NodeType::PylonTop,
            Some(EdgeType::PylonBeam),
        );
        let base = plan.node(xt, pylon_base, 0.0, true, NodeType::Pylon, None);
        let bearing = plan.node(xt, deck_y, 0.0, true, NodeType::Bearing, Some(EdgeType::Crossbeam));
        for k in 0..n {
            plan.dev(cable[k], deck[k], pd, EdgeType::Hanger);
        }
        for k in 0..n - 1 {
            let v = (k + 1) as f64 * w;
            plan.trail(
                cable[k],
                cable[k + 1],
                p * (h * h + v * v).sqrt() / h,
                EdgeType::MainCable,
            );
            plan.trail(deck[k], deck[k + 1], -p, EdgeType::DeckGirder);
        }
        let v = n as f64 * w;
        plan.trail(cable[n - 1], top, p * (h * h + v * v).sqrt() / h, EdgeType::MainCable);
        plan.trail(deck[n - 1], bearing, -p, EdgeType::DeckGirder);
        plan.trail(top, base, -(top_y - pylon_base), EdgeType::PylonLeg);
        // Backstay to an anchor behind the pylon, balancing the cable's pull.
        let back = p * rng.uniform(1.5, 3.0);
        let xa = xt + sign * back;
        let ya = deck_y - p * 0.2;
        let anchor = plan.node(xa, ya, load, false, NodeType::Anchor, None);
        let ground = plan.node(xa, ya - p * 0.3, 0.0, true, NodeType::Abutment, None);
        plan.trail(anchor, ground, p * 0.3, EdgeType::MainCable);
        let cos = back / (back * back + (top_y - ya).powi(2)).sqrt();
        plan.dev(top, anchor, h / cos, EdgeType::MainCable);
        // The pylon top sits at sequence n, the anchor (an origin) at 0: the
        // backstay is indirect towards an origin and settles in a few sweeps.
        cable_origins[s] = cable[0];
        deck_origins[s] = deck[0];
    }
    plan.dev(cable_origins[0], cable_origins[1], h, EdgeType::MainCable);
    plan.dev(
        deck_origins[0],
        deck_origins[1],
        -load * rng.uniform(0.5, 2.0),
        EdgeType::DeckGirder,
    );
    plan
}

/// Cable-stayed with one central pylon; harp (parallel stays, all direct) or
/// fan (all stays at the top, indirect towards the origin).
fn cable_stayed(rng: &mut Rng, span: f64, load: f64, fan: bool) -> Plan {
    let n = rng.range(3, 10) as usize;
    let p = span / (2 * n + 1) as f64;
    let angle = rng.uniform(22f64.to_radians(), 40f64.to_radians());
    let depth = span * rng.uniform(0.05, 0.12);
    let pd = load;
    let mut plan = Plan::default();
    // Pylon: top (origin) → anchors → deck joint → foundation.
    let height = |i: usize| (n - i) as f64 * p * angle.tan();
    let top_h = if fan {
        (n as f64 + 0.5) * p * angle.tan()
    } else {
        height(0)
    };
    let mut pylon = Vec::new();
    let levels: Vec<usize> = if fan { vec![0] } else { (0..n).collect() };
    for (j, &i) in levels.iter().enumerate() {
        let y = if fan { top_h } else { height(i) };
        let kind = if j == 0 { NodeType::PylonTop } else { NodeType::Pylon };
        let cross = if j == 0 { Some(EdgeType::PylonBeam) } else { None };
        pylon.push(plan.node(0.0, y, load * 0.3, false, kind, cross));
    }
    let joint = plan.node(0.0, 0.0, load * 0.3, false, NodeType::Pylon, Some(EdgeType::PylonBeam));
    let foot = plan.node(0.0, -depth, 0.0, true, NodeType::Pier, None);
    pylon.push(joint);
    for w in pylon.windows(2) {
        let (a, b) = (plan.nodes[w[0]].pos, plan.nodes[w[1]].pos);
        plan.trail(w[0], w[1], -a.distance(b), EdgeType::PylonLeg);
    }
    plan.trail(joint, foot, -depth, EdgeType::PierColumn);
    for sign in [-1.0, 1.0] {
        // Deck: outer end (origin, i = 0) → bearing beside the pylon (i = n).
        let mut deck = Vec::new();
        for i in 0..=n {
            let x = sign * ((n - i) as f64 + 0.5) * p;
            let last = i == n;
            deck.push(plan.node(
                x,
                0.0,
                if last { 0.0 } else { pd },
                last,
                if last { NodeType::Bearing } else { NodeType::Deck },
                Some(EdgeType::Crossbeam),
            ));
        }
        for i in 0..n {
            plan.trail(deck[i], deck[i + 1], -p, EdgeType::DeckGirder);
            let anchor = if fan { pylon[0] } else { pylon[i] };
            let d = plan.nodes[anchor].pos - plan.nodes[deck[i]].pos;
            let sin = d.y / d.length();
            plan.dev(deck[i], anchor, pd / sin, EdgeType::Stay);
        }
    }
    plan
}

/// Bowstring truss: a funicular top chord above the deck (origin at the
/// crown, compression), the deck as a second trail, hangers in tension
/// (direct) and light diagonals (indirect, so the solve iterates).
fn truss(rng: &mut Rng, span: f64, load: f64) -> Plan {
    let n = rng.range(3, 8) as usize;
    let p = span / (2 * n + 1) as f64;
    let rise = span * rng.uniform(0.08, 0.2);
    let (pd, pt) = (load, load * rng.uniform(0.2, 0.4));
    let w = pd + pt;
    // The last top-chord segment reaches 1.3 panels out, beside the bearing.
    let reach = |k: usize| if k + 1 == n { 1.3 * p } else { p };
    let drop: f64 = (0..n).map(|k| reach(k) * (k + 1) as f64).sum::<f64>() * w;
    let h = drop / rise;
    let mut plan = Plan::default();
    let mut origins = [[0usize; 2]; 2];
    for (s, sign) in [(0usize, -1.0), (1, 1.0)] {
        let mut top = Vec::new();
        let mut deck = Vec::new();
        let mut y = rise;
        let mut x = 0.5 * p;
        for k in 0..=n {
            let last = k == n;
            top.push(plan.node(
                sign * x,
                y,
                if last { 0.0 } else { pt },
                last,
                if last { NodeType::Abutment } else { NodeType::Truss },
                if last { None } else { Some(EdgeType::Bracing) },
            ));
            if k < n {
                y -= reach(k) * (k + 1) as f64 * w / h;
                x += reach(k);
            }
        }
        for k in 0..=n {
            let last = k == n;
            deck.push(plan.node(
                sign * (k as f64 + 0.5) * p,
                0.0,
                if last { 0.0 } else { pd },
                last,
                if last { NodeType::Bearing } else { NodeType::Deck },
                Some(EdgeType::Crossbeam),
            ));
        }
        for k in 0..n {
            let v = (k + 1) as f64 * w;
            plan.trail(
                top[k],
                top[k + 1],
                -reach(k) * (h * h + v * v).sqrt() / h,
                EdgeType::TrussChord,
            );
            plan.trail(deck[k], deck[k + 1], p, EdgeType::TrussChord);
            plan.dev(top[k], deck[k], pd, EdgeType::TrussVertical);
            if k + 1 < n {
                plan.dev(
                    top[k + 1],
                    deck[k],
                    pd * rng.uniform(0.02, 0.1),
                    EdgeType::TrussDiagonal,
                );
            }
        }
        origins[s] = [top[0], deck[0]];
    }
    plan.dev(origins[0][0], origins[1][0], -h, EdgeType::TrussChord);
    plan.dev(
        origins[0][1],
        origins[1][1],
        load * rng.uniform(0.5, 2.0),
        EdgeType::TrussChord,
    );
    plan
}
