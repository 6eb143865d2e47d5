"""Writes CEM reference cases solved by compas_cem 0.8.6 into tests/data/cem/.

Not run by CI or the tests (they read the JSON it wrote, committed beside
the older cases). To regenerate:

    python3 -m venv /tmp/cem && /tmp/cem/bin/pip install compas_cem==0.8.6 compas==1.17.10 numpy==1.26.4
    /tmp/cem/bin/python tools/cem-reference/make_cases.py

Each file has the layout of the older cases: `input` (what procgen3d reads),
`solver` (the call and the shifts), and `output` as compas_cem computed it.
"""

import json
import math
import os
import sys

import compas
import compas_cem
import numpy
from compas_cem.diagrams import TopologyDiagram
from compas_cem.elements import DeviationEdge, Node, TrailEdge
from compas_cem.equilibrium import static_equilibrium
from compas_cem.loads import NodeLoad
from compas_cem.supports import NodeSupport

OUT = os.path.join(os.path.dirname(__file__), "..", "..", "tests", "data", "cem")


def build(case):
    topology = TopologyDiagram()
    for n in case["nodes"]:
        topology.add_node(Node(n["key"], n["xyz"]))
        if n.get("is_support"):
            topology.add_support(NodeSupport(n["key"]))
        if any(n.get("load", [0, 0, 0])):
            topology.add_load(NodeLoad(n["key"], n["load"]))
    for e in case["trail_edges"]:
        topology.add_edge(TrailEdge(e["u"], e["v"], e["length"]))
    for e in case["deviation_edges"]:
        topology.add_edge(DeviationEdge(e["u"], e["v"], e["force"]))
    topology.build_trails(auxiliary_trails=False)
    for key, shift in case["shifts"].items():
        topology.shift_trail(int(key), shift)
    return topology


def output(case, tmax, eta):
    form = static_equilibrium(build(case), tmax=tmax, eta=eta)
    node_xyz = {str(k): form.node_coordinates(k) for k in form.nodes()}
    reactions = {str(k): form.reaction_force(k) for k in form.support_nodes()}
    edges = []
    for u, v in form.edges():
        force = form.edge_force((u, v))
        edges.append({
            "u": u,
            "v": v,
            "cem_type": form.edge_attribute((u, v), "type"),
            "force": force,
            "signed_length": form.edge_length_2((u, v)),
        })
    return form, node_xyz, reactions, edges


def iterations(case, tmax, eta):
    """The sweep count compas_cem stops at: the smallest t with a converged solve."""
    for t in range(1, tmax + 1):
        try:
            static_equilibrium(build(case), tmax=t + 1, eta=eta)
            return t
        except ValueError:
            continue
    raise RuntimeError("no convergence")


def residual(form):
    worst = 0.0
    for node in form.nodes():
        total = list(form.node_load(node))
        if form.is_node_support(node):
            total = [a + b for a, b in zip(total, form.reaction_force(node))]
        for u, v in form.connected_edges(node):
            other = v if u == node else u
            a, b = form.node_coordinates(node), form.node_coordinates(other)
            d = [q - p for p, q in zip(a, b)]
            length = math.sqrt(sum(c * c for c in d))
            force = form.edge_force((u, v))
            total = [t + force * c / length for t, c in zip(total, d)]
        worst = max(worst, math.sqrt(sum(c * c for c in total)))
    return worst


def write(name, description, case, tmax=100, eta=1e-6):
    form, node_xyz, reactions, edges = output(case, tmax, eta)
    first, first_xyz, _, _ = output(case, 1, eta)
    doc = {
        "case": name,
        "description": description,
        "solver": {
            "library": "compas_cem " + compas_cem.__version__,
            "compas": compas.__version__,
            "python": sys.version.split()[0],
            "numpy": numpy.__version__,
            "shift_trail_calls": case["shifts"],
            "call": "topology.build_trails(auxiliary_trails=False); "
            + "".join("topology.shift_trail(%s, %d); " % (k, s) for k, s in case["shifts"].items())
            + "compas_cem.equilibrium.static_equilibrium(topology, tmax=%d, eta=%g)" % (tmax, eta),
            "convergence_metric": "sum over nodes of |x_t - x_(t-1)| < eta, checked from t=1",
        },
        "input": {
            "nodes": case["nodes"],
            "trail_edges": case["trail_edges"],
            "deviation_edges": case["deviation_edges"],
            "auxiliary_trails": False,
        },
        "output": {
            "iterations_t": iterations(case, tmax, eta),
            "node_xyz": node_xyz,
            "reaction_forces": reactions,
            "edges": edges,
            "first_sweep_node_xyz_tmax1": first_xyz,
            "max_nodal_equilibrium_residual": residual(form),
        },
    }
    os.makedirs(OUT, exist_ok=True)
    with open(os.path.join(OUT, name + ".json"), "w") as f:
        json.dump(doc, f, indent=1)
    print(name, "t =", doc["output"]["iterations_t"])


def node(key, xyz, load=(0.0, 0.0, 0.0), support=False):
    return {"key": key, "xyz": list(xyz), "load": list(load), "is_support": support}


def quick_start_shifted():
    """compas_cem's quick start with the right trail shifted a sequence on:
    the strut between the two loaded nodes becomes an indirect edge."""
    return {
        "nodes": [
            node(0, (0.0, 0.0, 0.0), support=True),
            node(1, (1.0, 0.0, 0.0), (0.0, -1.0, 0.0)),
            node(2, (2.5, 0.0, 0.0), (0.0, -1.0, 0.0)),
            node(3, (3.5, 0.0, 0.0), support=True),
        ],
        "trail_edges": [{"u": 0, "v": 1, "length": -1.5}, {"u": 2, "v": 3, "length": -1.5}],
        "deviation_edges": [{"u": 1, "v": 2, "force": -1.0}],
        "shifts": {"2": 1},
    }


def shifted_columns():
    """A deck on columns whose trails start at different heights, shifted so
    every column meets the deck at one sequence (all edges direct)."""
    nodes, trails, devs = [], [], []
    for i in range(4):
        top = 10 * i
        nodes.append(node(top, (2.0 * i, 0.0, 3.0 + 0.5 * i), (0.0, 0.0, -1.0)))
        nodes.append(node(top + 1, (2.0 * i, 0.0, 1.5)))
        nodes.append(node(top + 2, (2.0 * i, 0.0, 0.0), support=True))
        trails.append({"u": top, "v": top + 1, "length": -1.5})
        trails.append({"u": top + 1, "v": top + 2, "length": -1.5})
        if i:
            devs.append({"u": top - 10, "v": top, "force": -0.4})
    # A cap node over column 0 pushes its trail one sequence down.
    nodes.append(node(100, (0.0, 0.0, 5.0), (0.0, 0.0, -0.5)))
    trails.append({"u": 100, "v": 0, "length": -1.0})
    return {"nodes": nodes, "trail_edges": trails, "deviation_edges": devs, "shifts": {"10": 1, "20": 1, "30": 1}}


def cable_stayed(n=12):
    """A cable-stayed harp: a pylon trail and a deck trail, every deck node
    hung from a pylon node of another sequence (indirect cables), with a
    back-stay to an anchor. Stiff cables against light trails: compas_cem
    needs 137 sweeps (more than its default tmax of 100)."""
    nodes, trails, devs = [], [], []
    # Pylon: origin at the top (key 100), support at the base.
    for k in range(n + 1):
        key = 100 + k
        nodes.append(node(key, (0.0, 0.0, 2.0 * (n - k) + 1.0), support=(k == n)))
        if k:
            trails.append({"u": key - 1, "v": key, "length": -2.0})
    # Deck: origin at the free tip (key 0), support at the pylon's foot side.
    for k in range(n + 1):
        nodes.append(node(k, (3.0 * (n - k) + 1.0, 0.0, 0.5), (0.0, 0.0, -1.0) if k < n else (0, 0, 0), support=(k == n)))
        if k:
            trails.append({"u": k - 1, "v": k, "length": -3.0})
    for k in range(n):
        # Deck node k (sequence k) to pylon node n - 1 - k (sequence n - 1 - k).
        devs.append({"u": k, "v": 100 + (n - 1 - k), "force": 60.0 * (1.0 + 0.1 * k)})
    # Back-stays from the pylon top to an anchor trail.
    nodes.append(node(200, (-6.0, 0.0, 0.0)))
    nodes.append(node(201, (-6.0, 0.0, -1.0), support=True))
    trails.append({"u": 200, "v": 201, "length": 1.0})
    devs.append({"u": 100, "v": 200, "force": 4.0})
    return {"nodes": nodes, "trail_edges": trails, "deviation_edges": devs, "shifts": {}}


def random_case(seed):
    """Random trails (2 to 5 nodes), shifted 0 to 2 sequences, joined by
    random deviation edges, direct and indirect, under random loads."""
    import random

    rng = random.Random(seed)
    nodes, trails, devs, shifts = [], [], [], {}
    chains = []
    for t in range(rng.randint(2, 4)):
        length = rng.randint(2, 5)
        keys = [10 * t + i for i in range(length)]
        for i, key in enumerate(keys):
            support = i == length - 1
            load = (0.0, 0.0, 0.0) if support else (rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), -rng.uniform(0.2, 1.0))
            nodes.append(node(key, (3.0 * t + rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 4.0 - i), load, support))
        for a, b in zip(keys, keys[1:]):
            trails.append({"u": a, "v": b, "length": -rng.uniform(0.8, 1.5)})
        shift = rng.choice([0, 0, 1, 2])
        if shift:
            shifts[str(keys[0])] = shift
        chains.append(keys[:-1])
    pairs = set()
    for _ in range(rng.randint(2, 6)):
        a, b = rng.sample(range(len(chains)), 2)
        u, v = rng.choice(chains[a]), rng.choice(chains[b])
        if (u, v) in pairs or (v, u) in pairs:
            continue
        pairs.add((u, v))
        devs.append({"u": u, "v": v, "force": rng.choice([-1, 1]) * rng.uniform(0.1, 0.8)})
    return {"nodes": nodes, "trail_edges": trails, "deviation_edges": devs, "shifts": shifts}


if __name__ == "__main__":
    written = 0
    for seed in range(100):
        if written == 8:
            break
        case = random_case(seed)
        if not case["shifts"]:
            continue
        try:
            static_equilibrium(build(case), tmax=100, eta=1e-6)
        except (ValueError, ZeroDivisionError, AssertionError):
            continue
        write("random_%02d_shifted" % seed, random_case.__doc__, case)
        written += 1
    write("shifted_01_quick_start", quick_start_shifted.__doc__, quick_start_shifted())
    write("shifted_02_columns", shifted_columns.__doc__, shifted_columns())
    write("indirect_01_cable_stayed", cable_stayed.__doc__, cable_stayed(), tmax=500)
