//! The JSON form of CEM problems and solutions, as in the reference files of
//! `tests/data/cem/` (solved by compas_cem): an `input` object in (nodes with key, xyz, load
//! and support flag; trail edges with signed length and optional plane;
//! deviation edges with signed force; the auxiliary-trail switch), and an
//! `output` object out (`node_xyz`, `reaction_forces`, `edges[]` with force
//! and signed length, `iterations_t`).
//!
//! A file may be a whole reference file (with `input`, and `solver` holding
//! `shift_trail_calls` and the `tmax`/`eta` of its call) or a bare input
//! object. Shifts and solver settings may also sit in the input itself
//! (`shift_trail_calls`, `tmax`, `eta`).

use anyhow::{anyhow, bail, Context, Result};
use glam::DVec3;
use serde::Deserialize;
use serde_json::{json, Map, Value};

use super::topology::{Node, Plane, Topology};
use super::{solve, Form, SolveOptions};

#[derive(Deserialize)]
struct NodeDoc {
    key: i64,
    xyz: [f64; 3],
    #[serde(default)]
    load: [f64; 3],
    #[serde(default)]
    is_support: bool,
}

#[derive(Deserialize)]
struct TrailDoc {
    u: i64,
    v: i64,
    length: f64,
    #[serde(default)]
    plane: Option<PlaneDoc>,
    #[serde(default)]
    semantic: Option<String>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum PlaneDoc {
    Pair([[f64; 3]; 2]),
    Named { origin: [f64; 3], normal: [f64; 3] },
}

#[derive(Deserialize)]
struct DevDoc {
    u: i64,
    v: i64,
    force: f64,
    #[serde(default)]
    semantic: Option<String>,
}

#[derive(Deserialize)]
struct InputDoc {
    nodes: Vec<NodeDoc>,
    #[serde(default)]
    trail_edges: Vec<TrailDoc>,
    #[serde(default)]
    deviation_edges: Vec<DevDoc>,
    #[serde(default)]
    auxiliary_trails: bool,
    #[serde(default)]
    shift_trail_calls: Option<Value>,
    #[serde(default)]
    tmax: Option<usize>,
    #[serde(default)]
    eta: Option<f64>,
}

/// A parsed problem: the topology, solver settings and edge labels.
pub struct Problem {
    /// The topology (trails built, shifts applied).
    pub topology: Topology,
    /// Solver settings.
    pub options: SolveOptions,
    /// Semantic labels of trail edges, in order.
    pub trail_semantics: Vec<Option<String>>,
    /// Semantic labels of deviation edges, in order.
    pub deviation_semantics: Vec<Option<String>>,
}

/// Reads shifts as `{ "key": shift }`, `[[key, shift]]` or
/// `[{ "key": k, "shift": s }]`; a shift is a non-negative integer.
fn shifts(value: &Value) -> Result<Vec<(i64, u64)>> {
    let num = |v: &Value| -> Result<i64> {
        v.as_i64()
            .or_else(|| v.as_str().and_then(|s| s.parse().ok()))
            .ok_or_else(|| anyhow!("not an integer: {v}"))
    };
    let shift = |v: &Value| -> Result<u64> {
        let s = num(v)?;
        u64::try_from(s).map_err(|_| anyhow!("shift_trail_calls: shift {s} is negative (sequences start at 0)"))
    };
    let mut out = Vec::new();
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                out.push((k.parse().with_context(|| format!("shift key `{k}`"))?, shift(v)?));
            }
        }
        Value::Array(items) => {
            for item in items {
                match item {
                    Value::Array(pair) if pair.len() == 2 => out.push((num(&pair[0])?, shift(&pair[1])?)),
                    Value::Object(o) => {
                        let key = o
                            .get("key")
                            .or_else(|| o.get("node"))
                            .ok_or_else(|| anyhow!("shift without `key`"))?;
                        let s = o.get("shift").ok_or_else(|| anyhow!("shift without `shift`"))?;
                        out.push((num(key)?, shift(s)?));
                    }
                    _ => bail!("unreadable shift entry {item}"),
                }
            }
        }
        Value::Null => {}
        _ => bail!("unreadable shift_trail_calls {value}"),
    }
    Ok(out)
}

/// `tmax` and `eta` from a call string like `static_equilibrium(t, tmax=100, eta=1e-06)`.
fn call_settings(call: &str) -> (Option<usize>, Option<f64>) {
    let grab = |name: &str| -> Option<String> {
        let at = call.find(&format!("{name}="))? + name.len() + 1;
        Some(
            call[at..]
                .chars()
                .take_while(|c| c.is_ascii_digit() || "+-.eE".contains(*c))
                .collect(),
        )
    };
    (
        grab("tmax").and_then(|s| s.parse().ok()),
        grab("eta").and_then(|s| s.parse().ok()),
    )
}

/// Parses a problem from JSON text.
pub fn parse_problem(text: &str) -> Result<Problem> {
    let doc: Value = serde_json::from_str(text).context("not JSON")?;
    let (input, solver) = match doc.get("input") {
        Some(input) => (input.clone(), doc.get("solver").cloned()),
        None => (doc.clone(), None),
    };
    let de = serde_path_to_error::deserialize::<_, InputDoc>(input)
        .map_err(|e| anyhow!("field `input.{}`: {}", e.path(), e.inner()))?;
    let nodes = de
        .nodes
        .iter()
        .map(|n| Node {
            key: n.key,
            xyz: DVec3::from(n.xyz),
            load: DVec3::from(n.load),
            is_support: n.is_support,
        })
        .collect();
    let trails = de
        .trail_edges
        .iter()
        .map(|e| {
            let plane = e.plane.as_ref().map(|p| match p {
                PlaneDoc::Pair([o, n]) => Plane {
                    origin: DVec3::from(*o),
                    normal: DVec3::from(*n),
                },
                PlaneDoc::Named { origin, normal } => Plane {
                    origin: DVec3::from(*origin),
                    normal: DVec3::from(*normal),
                },
            });
            (e.u, e.v, e.length, plane)
        })
        .collect();
    let devs = de.deviation_edges.iter().map(|e| (e.u, e.v, e.force)).collect();
    let mut topology = Topology::new(nodes, trails, devs, de.auxiliary_trails)?;
    let mut options = SolveOptions::default();
    let mut shift_list = Vec::new();
    if let Some(solver) = &solver {
        if let Some(call) = solver.get("call").and_then(Value::as_str) {
            let (tmax, eta) = call_settings(call);
            options.tmax = tmax.unwrap_or(options.tmax);
            options.eta = eta.unwrap_or(options.eta);
        }
        if let Some(s) = solver.get("shift_trail_calls") {
            shift_list.extend(shifts(s)?);
        }
    }
    if let Some(s) = &de.shift_trail_calls {
        shift_list.extend(shifts(s)?);
    }
    options.tmax = de.tmax.unwrap_or(options.tmax);
    options.eta = de.eta.unwrap_or(options.eta);
    for (key, shift) in shift_list {
        topology.shift_trail(key, shift)?;
    }
    Ok(Problem {
        topology,
        options,
        trail_semantics: de.trail_edges.into_iter().map(|e| e.semantic).collect(),
        deviation_semantics: de.deviation_edges.into_iter().map(|e| e.semantic).collect(),
    })
}

/// The output object of a solved problem. Edges are listed as `compas`
/// iterates them: by first endpoint in node order, then by the order in
/// which that node's adjacencies were added (trail edges, then deviation
/// edges, then auxiliary trail edges).
pub fn output_json(problem: &Problem, form: &Form) -> Value {
    let t = &problem.topology;
    let key = |i: usize| t.nodes[i].key.to_string();
    let mut xyz = Map::new();
    for (i, p) in form.xyz.iter().enumerate() {
        xyz.insert(key(i), json!([p.x, p.y, p.z]));
    }
    let mut reactions = Map::new();
    for (i, n) in t.nodes.iter().enumerate() {
        if n.is_support {
            let r = form.reactions[i];
            reactions.insert(key(i), json!([r.x, r.y, r.z]));
        }
    }
    // Adjacency in insertion order; each edge remembers its stored direction.
    let n = t.nodes.len();
    let mut adjacency: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
    let n_trails_input = problem.trail_semantics.len();
    let mut entries: Vec<(usize, usize, Value)> = Vec::new();
    let mut add = |u: usize, v: usize, value: Value, adjacency: &mut Vec<Vec<(usize, usize)>>| {
        let id = entries.len();
        entries.push((u, v, value));
        adjacency[u].push((v, id));
        adjacency[v].push((u, id));
    };
    let distance = |u: usize, v: usize| form.xyz[u].distance(form.xyz[v]);
    let state = |f: f64| if f < 0.0 { "compression" } else { "tension" };
    let trail_json = |i: usize| {
        let e = &t.trail_edges[i];
        let f = form.trail_forces[i];
        let semantic = if i < n_trails_input {
            problem.trail_semantics[i].clone()
        } else {
            Some("auxiliary_trail".into())
        };
        json!({"u": t.nodes[e.u].key, "v": t.nodes[e.v].key, "cem_type": "trail", "semantic": semantic,
               "force": f, "signed_length": f.signum() * distance(e.u, e.v), "state": state(f)})
    };
    for i in 0..n_trails_input.min(t.trail_edges.len()) {
        let e = &t.trail_edges[i];
        add(e.u, e.v, trail_json(i), &mut adjacency);
    }
    for (i, e) in t.deviation_edges.iter().enumerate() {
        let value = json!({"u": t.nodes[e.u].key, "v": t.nodes[e.v].key, "cem_type": "deviation",
               "semantic": problem.deviation_semantics.get(i).cloned().flatten(),
               "force": e.force, "signed_length": e.force.signum() * distance(e.u, e.v), "state": state(e.force)});
        add(e.u, e.v, value, &mut adjacency);
    }
    for i in n_trails_input..t.trail_edges.len() {
        let e = &t.trail_edges[i];
        add(e.u, e.v, trail_json(i), &mut adjacency);
    }
    let mut edges = Vec::new();
    for (u, adj) in adjacency.iter().enumerate() {
        for &(_, id) in adj {
            if entries[id].0 == u {
                edges.push(entries[id].2.clone());
            }
        }
    }
    let zero: Vec<i64> = form.zero_residual_nodes.iter().map(|&i| t.nodes[i].key).collect();
    json!({
        "iterations_t": form.iterations,
        "final_residual_distance": form.residual,
        "node_xyz": xyz,
        "reaction_forces": reactions,
        "edges": edges,
        "zero_residual_nodes": zero,
    })
}

/// Parses, solves and returns the output object.
pub fn solve_json(text: &str) -> Result<Value> {
    let problem = parse_problem(text)?;
    let form = solve(&problem.topology, &problem.options)?;
    Ok(output_json(&problem, &form))
}
