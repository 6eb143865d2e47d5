//! The CEM solver against every reference case in `tests/data/cem/`
//! (solved by compas_cem 0.8.6), one test each: positions, reactions and
//! edge forces within 1e-9, and the same iteration count. A file without
//! its test, or a test without its file, fails.

use procgen3d::cem::json::{output_json, parse_problem, solve_json};
use procgen3d::cem::{max_nodal_residual, solve};
use procgen3d_tests::root;
use serde_json::Value;

const TOL: f64 = 1e-9;

fn close(a: &Value, b: &Value, what: &str) {
    let (a, b) = (a.as_array().unwrap(), b.as_array().unwrap());
    assert_eq!(a.len(), b.len(), "{what}");
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
        assert!((x - y).abs() <= TOL, "{what}: {x} vs {y}");
    }
}

/// Compares two objects of xyz vectors key by key (`what`: the messages'
/// prefix); they must have the same keys.
fn close_map(got: &Value, want: &Value, what: &str) {
    let (g, w) = (got.as_object().unwrap(), want.as_object().unwrap());
    assert_eq!(g.len(), w.len(), "{what} count");
    for (k, v) in w {
        close(&g[k], v, &format!("{what} {k}"));
    }
}

/// Solves case `case` and compares everything with compas_cem's output.
fn check(case: &str) {
    let path = root().join("tests/data/cem").join(format!("{case}.json"));
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let text = std::fs::read_to_string(&path).unwrap();
    let reference: Value = serde_json::from_str(&text).unwrap();
    let want = &reference["output"];
    let got = solve_json(&text).unwrap_or_else(|e| panic!("{name}: {e:#}"));
    assert_eq!(got["iterations_t"], want["iterations_t"], "{name}: iterations");
    close_map(&got["node_xyz"], &want["node_xyz"], &format!("{name}: node"));
    close_map(
        &got["reaction_forces"],
        &want["reaction_forces"],
        &format!("{name}: reaction"),
    );
    let (ge, we) = (got["edges"].as_array().unwrap(), want["edges"].as_array().unwrap());
    assert_eq!(ge.len(), we.len(), "{name}: edge count");
    for (g, w) in ge.iter().zip(we) {
        assert_eq!((&g["u"], &g["v"]), (&w["u"], &w["v"]), "{name}: edge order");
        let (gf, wf) = (g["force"].as_f64().unwrap(), w["force"].as_f64().unwrap());
        assert!(
            (gf - wf).abs() <= TOL,
            "{name}: edge {}-{} force {gf} vs {wf}",
            w["u"],
            w["v"]
        );
        assert_eq!(g["cem_type"], w["cem_type"], "{name}");
        let (gl, wl) = (
            g["signed_length"].as_f64().unwrap(),
            w["signed_length"].as_f64().unwrap(),
        );
        assert!(
            (gl - wl).abs() <= TOL,
            "{name}: edge {}-{} length {gl} vs {wl}",
            w["u"],
            w["v"]
        );
    }
    // The first sweep alone (tmax = 1) matches compas_cem's too.
    let mut problem = parse_problem(&text).unwrap();
    problem.options.tmax = 1;
    let first = solve(&problem.topology, &problem.options).unwrap();
    let out = output_json(&problem, &first);
    for (k, w) in want["first_sweep_node_xyz_tmax1"].as_object().unwrap() {
        close(&out["node_xyz"][k], w, &format!("{name}: first sweep node {k}"));
    }
    // And the solved form is in equilibrium to the reference's own level.
    let problem = parse_problem(&text).unwrap();
    let form = solve(&problem.topology, &problem.options).unwrap();
    let residual = max_nodal_residual(&problem.topology, &form);
    let reference = want["max_nodal_equilibrium_residual"].as_f64().unwrap();
    assert!(
        residual <= reference.max(1e-12) * 10.0,
        "{name}: residual {residual:e} vs {reference:e}"
    );
}

/// One test per reference case, and [`CASES`], their names, so that
/// [`every_file_has_its_test`] can hold the folder to the list.
macro_rules! cases {
    ($($name:ident),+ $(,)?) => {
        const CASES: &[&str] = &[$(stringify!($name)),+];
        $(#[test]
        fn $name() {
            check(stringify!($name));
        })+
    };
}

cases!(
    arch_deck_2d,
    indirect_01_cable_stayed,
    random_00_shifted,
    random_01_shifted,
    random_02_shifted,
    random_03_shifted,
    random_04_shifted,
    random_05_shifted,
    random_06_shifted,
    random_07_shifted,
    shifted_01_quick_start,
    shifted_02_columns,
    upstream_01_quick_start,
    upstream_02_braced_tower_2d,
);

#[test]
fn every_file_has_its_test() {
    let dir = root().join("tests/data/cem");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files, CASES, "every reference file in {} needs its test", dir.display());
}
