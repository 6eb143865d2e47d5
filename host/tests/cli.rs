//! The `procgen3d` binary as a user runs it: `tokenize` prints the golden
//! streams, `detokenize` gives the example graphs back byte for byte, and bad
//! input gets an error naming the file and the field, a non-zero exit and no
//! output file.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::root;

fn procgen3d(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_procgen3d"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run procgen3d")
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("cli", name)
}

const CATEGORIES: [&str; 5] = ["cactus", "tree", "leafy_tree", "pine", "bridge"];

#[test]
fn tokenize_prints_golden_streams_and_detokenize_inverts_it() {
    let dir = scratch("roundtrip");
    for cat in CATEGORIES {
        let graph = format!("examples/graphs/{cat}.json");
        for order in ["dfs", "bfs"] {
            let out = procgen3d(&["tokenize", &graph, "--order", order]);
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            let golden = std::fs::read(root().join(format!("tests/golden/{cat}.{order}.tokens"))).unwrap();
            assert_eq!(out.stdout, golden, "{cat} {order}");
        }
        let out = procgen3d(&["tokenize", &graph]);
        let tokens = dir.join(format!("{cat}.tokens"));
        std::fs::write(&tokens, &out.stdout).unwrap();
        let back = dir.join(format!("{cat}.json"));
        let run = procgen3d(&[
            "detokenize",
            tokens.to_str().unwrap(),
            "--category",
            cat,
            "--out",
            back.to_str().unwrap(),
        ]);
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        assert_eq!(
            std::fs::read(&back).unwrap(),
            std::fs::read(root().join(&graph)).unwrap(),
            "{cat}"
        );
    }
}

#[test]
fn tokenize_out_writes_a_file() {
    let dir = scratch("out");
    let out_file = dir.join("s.tokens");
    let run = procgen3d(&[
        "tokenize",
        "examples/graphs/tree.json",
        "--out",
        out_file.to_str().unwrap(),
    ]);
    assert!(run.status.success());
    assert!(run.stdout.is_empty());
    assert_eq!(
        std::fs::read(&out_file).unwrap(),
        std::fs::read(root().join("tests/golden/tree.dfs.tokens")).unwrap()
    );
}

/// Runs `tokenize` on `json` and returns stderr, asserting failure.
fn tokenize_fails(name: &str, json: &str) -> String {
    let dir = scratch(name);
    let input = dir.join("graph.json");
    std::fs::write(&input, json).unwrap();
    let out_file = dir.join("s.tokens");
    let run = procgen3d(&["tokenize", input.to_str().unwrap(), "--out", out_file.to_str().unwrap()]);
    assert!(!run.status.success(), "tokenize accepted {json}");
    assert!(!out_file.exists(), "a failed tokenize left an output file");
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        1,
        "a failed run left files behind"
    );
    let err = String::from_utf8(run.stderr).unwrap();
    assert!(err.contains("graph.json"), "the error does not name the file: {err}");
    err
}

#[test]
fn bad_graph_json_names_file_and_field() {
    let two = r#"{"pos":[0,0,0],"radius":0.1},{"pos":[0,0.5,0],"radius":0.1}"#;
    let cases = [
        ("syntax", "{\"category\": \"cactus\", \"nodes\": [", "line 1"),
        (
            "category",
            r#"{"category":"teapot","nodes":[],"edges":[]}"#,
            "field `category`: unknown category `teapot`",
        ),
        (
            "pos",
            r#"{"category":"tree","nodes":[{"pos":[0,0,0]},{"pos":[0,"x",0]}],"edges":[]}"#,
            "nodes[1].pos",
        ),
        (
            "radius",
            r#"{"category":"cactus","nodes":[{"pos":[0,0,0]}],"edges":[]}"#,
            "field `nodes[0].radius`: missing",
        ),
        (
            "huge",
            r#"{"category":"tree","nodes":[{"pos":[0,1e300,0]}],"edges":[]}"#,
            "field `nodes[0].pos`",
        ),
        (
            "edge",
            &format!(r#"{{"category":"cactus","nodes":[{two}],"edges":[{{"a":0,"b":7}}]}}"#),
            "field `edges[0].b`: vertex 7 does not exist",
        ),
        (
            "unknown",
            r#"{"category":"tree","nodes":[{"pos":[0,0,0],"colour":1}],"edges":[]}"#,
            "nodes[0]",
        ),
        (
            "bridge-type",
            r#"{"category":"bridge","nodes":[{"pos":[0,0,0],"type":"tower"}],"edges":[]}"#,
            "field `nodes[0].type`: unknown vertex type `tower`",
        ),
        (
            "bridge-cem",
            r#"{"category":"bridge","nodes":[{"pos":[0,0,0],"type":"deck"},{"pos":[1,0,0],"type":"deck"}],"edges":[{"a":0,"b":1,"force":"tension","type":"hanger"}]}"#,
            "field `edges[0].cem`: missing",
        ),
        (
            "tree-force",
            r#"{"category":"tree","nodes":[{"pos":[0,0,0]},{"pos":[0,1,0]}],"edges":[{"a":0,"b":1,"force":"tension"}]}"#,
            "field `edges[0].force`",
        ),
        (
            "empty",
            r#"{"category":"tree","nodes":[{"pos":[0,0,0]}],"edges":[]}"#,
            "graph has no edge",
        ),
        (
            "disconnected",
            r#"{"category":"tree","nodes":[{"pos":[0,0,0]},{"pos":[0,0.5,0]},{"pos":[0.5,0,0]},{"pos":[0.5,0.5,0]}],"edges":[{"a":0,"b":1},{"a":2,"b":3}]}"#,
            "disconnected",
        ),
    ];
    for (name, json, want) in cases {
        let err = tokenize_fails(name, json);
        assert!(err.contains(want), "{name}: expected `{want}` in: {err}");
    }
}

#[test]
fn bad_token_stream_is_refused_without_output() {
    let dir = scratch("badstream");
    let out_file = dir.join("g.json");
    for (name, text, want) in [
        ("word", "64 0 64 64 9 banana <EOS>", "word 6 (`banana`)"),
        ("truncated", "64 0 64 64 <EOS>", "truncated edge"),
        ("no-eos", "64 0 64 64 9 66", "without <EOS>"),
    ] {
        let input = dir.join(format!("{name}.tokens"));
        std::fs::write(&input, text).unwrap();
        let run = procgen3d(&[
            "detokenize",
            input.to_str().unwrap(),
            "--category",
            "tree",
            "--out",
            out_file.to_str().unwrap(),
        ]);
        assert!(!run.status.success());
        let err = String::from_utf8(run.stderr).unwrap();
        assert!(
            err.contains(&format!("{name}.tokens")) && err.contains(want),
            "{name}: {err}"
        );
        assert!(!out_file.exists());
    }
    let missing = procgen3d(&["tokenize", "no/such/graph.json"]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no/such/graph.json"));
}

#[test]
fn cem_solves_a_reference_file_and_refuses_bad_input() {
    let dir = scratch("cem");
    let out = dir.join("form.json");
    let reference = root().join("tests/data/cem/upstream_02_braced_tower_2d.json");
    let run = procgen3d(&["cem", reference.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let form: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(form["iterations_t"], 6);
    assert_eq!(form["edges"].as_array().unwrap().len(), 9);

    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"nodes": [{"key": 0, "xyz": [0, 0, 0], "is_support": true}], "trail_edges": [{"u": 0, "v": 9, "length": 1}]}"#).unwrap();
    let out2 = dir.join("form2.json");
    let run = procgen3d(&["cem", bad.to_str().unwrap(), "--out", out2.to_str().unwrap()]);
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("bad.json") && err.contains("does not exist"), "{err}");
    assert!(!out2.exists());
}

#[test]
fn cem_refuses_invalid_topologies_and_takes_tmax_and_eta() {
    let dir = scratch("cem-invalid");
    let out = dir.join("form.json");
    let cases = [
        (
            "cycle",
            r#"{"nodes": [{"key": 0, "xyz": [0, 0, 0], "is_support": true}, {"key": 1, "xyz": [1, 0, 0], "load": [0, 0, -1]}, {"key": 2, "xyz": [2, 0, 0]}],
                "trail_edges": [{"u": 0, "v": 1, "length": -1}, {"u": 1, "v": 2, "length": -1}, {"u": 2, "v": 0, "length": -1}]}"#,
            "support 0 has two trail edges",
        ),
        (
            "duplicate",
            r#"{"nodes": [{"key": 0, "xyz": [0, 0, 0], "is_support": true}, {"key": 1, "xyz": [1, 0, 0], "load": [0, 0, -1]}],
                "trail_edges": [{"u": 0, "v": 1, "length": -1}, {"u": 0, "v": 1, "length": -1}]}"#,
            "appears twice",
        ),
        (
            "negative_shift",
            r#"{"nodes": [{"key": 0, "xyz": [0, 0, 0], "is_support": true}, {"key": 1, "xyz": [1, 0, 0], "load": [0, 0, -1]}],
                "trail_edges": [{"u": 0, "v": 1, "length": -1}], "shift_trail_calls": {"1": -1}}"#,
            "shift -1 is negative",
        ),
        (
            "key_overflow",
            r#"{"nodes": [{"key": 0, "xyz": [0, 0, 0], "is_support": true}, {"key": 1, "xyz": [1, 0, 0], "load": [0, 0, -1]},
                          {"key": 9223372036854775807, "xyz": [1, 1, 0]}],
                "trail_edges": [{"u": 0, "v": 1, "length": -1}], "deviation_edges": [{"u": 1, "v": 9223372036854775807, "force": 0.5}],
                "auxiliary_trails": true}"#,
            "no key is left",
        ),
    ];
    for (name, json, want) in cases {
        let file = dir.join(format!("{name}.json"));
        std::fs::write(&file, json).unwrap();
        let run = procgen3d(&["cem", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(!run.status.success(), "{name} accepted");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(
            err.contains(&format!("{name}.json")) && err.contains(want),
            "{name}: {err}"
        );
        assert!(!out.exists(), "{name} left an output");
    }
    // A shift of 10¹² solves (no sweep counts through empty sequences).
    let far = dir.join("far_shift.json");
    std::fs::write(
        &far,
        r#"{"nodes": [{"key": 0, "xyz": [0, 0, 0], "is_support": true}, {"key": 1, "xyz": [1, 0, 0], "load": [0, 0, -1]},
                      {"key": 2, "xyz": [3, 0, 0], "is_support": true}, {"key": 3, "xyz": [2, 0, 0], "load": [0, 0, -1]}],
            "trail_edges": [{"u": 0, "v": 1, "length": -1}, {"u": 2, "v": 3, "length": -1}],
            "deviation_edges": [{"u": 1, "v": 3, "force": -1}], "shift_trail_calls": {"3": 1000000000000}}"#,
    )
    .unwrap();
    let run = procgen3d(&["cem", far.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    std::fs::remove_file(&out).unwrap();
    // The cable-stayed case needs 137 sweeps: --tmax 100 fails, --tmax 500
    // solves it (bare input, so the file's own call does not set tmax).
    let case: serde_json::Value =
        serde_json::from_slice(&std::fs::read(root().join("tests/data/cem/indirect_01_cable_stayed.json")).unwrap())
            .unwrap();
    let bare = dir.join("cable_stayed_input.json");
    std::fs::write(&bare, case["input"].to_string()).unwrap();
    let solve = |extra: &[&str]| {
        let _ = std::fs::remove_file(&out);
        let run = procgen3d(&[&["cem", bare.to_str().unwrap(), "--out", out.to_str().unwrap()], extra].concat());
        let form = run
            .status
            .success()
            .then(|| serde_json::from_slice::<serde_json::Value>(&std::fs::read(&out).unwrap()).unwrap());
        (form, String::from_utf8_lossy(&run.stderr).into_owned())
    };
    let (form, err) = solve(&[]);
    assert!(
        form.is_none() && err.contains("no convergence after 100 sweeps"),
        "{err}"
    );
    assert!(!out.exists());
    let (form, err) = solve(&["--tmax", "500"]);
    assert_eq!(form.expect(&err)["iterations_t"], 137);
    // A looser eta stops sooner; a nonsense tmax is refused.
    let (loose, err) = solve(&["--tmax", "500", "--eta", "1e-2"]);
    assert!(loose.expect(&err)["iterations_t"].as_u64().unwrap() < 137);
    let (form, err) = solve(&["--tmax", "0"]);
    assert!(form.is_none() && err.contains("solver settings out of range"), "{err}");
    assert!(!out.exists());
}

#[test]
fn mesh_refuses_an_edgeless_graph() {
    let dir = scratch("mesh-empty");
    let graph = dir.join("empty.json");
    std::fs::write(&graph, r#"{"category": "cactus", "nodes": [], "edges": []}"#).unwrap();
    let out = dir.join("empty.glb");
    let run = procgen3d(&["mesh", graph.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("empty.json") && err.contains("no edge"), "{err}");
    assert!(!out.exists());
}

#[test]
fn silhouette_writes_a_mask() {
    let dir = scratch("silhouette");
    let out = dir.join("mask.png");
    let run = procgen3d(&[
        "silhouette",
        "examples/graphs/cactus.json",
        "--out",
        out.to_str().unwrap(),
        "--size",
        "64",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let png = std::fs::read(&out).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let bad = procgen3d(&[
        "silhouette",
        "examples/graphs/cactus.json",
        "--out",
        dir.join("x.png").to_str().unwrap(),
        "--size",
        "0",
    ]);
    assert!(!bad.status.success());
    assert!(!dir.join("x.png").exists());
}

/// A tiny random model (d 16, one layer, 12 edges) for `category` written to
/// `dir/name`; `eos_bias` pins slot 0's `<EOS>` output bias (high: the model
/// stops after one edge; low: it runs to its edge limit).
fn tiny_model(dir: &Path, name: &str, category: &str, eos_bias: Option<f32>) -> PathBuf {
    tiny_model_reading(dir, name, category, eos_bias, 0)
}

/// [`tiny_model`] reading up to `neighbours` edges of a retrieved sample.
fn tiny_model_reading(dir: &Path, name: &str, category: &str, eos_bias: Option<f32>, neighbours: u16) -> PathBuf {
    use procgen3d::nn::{export::export, FloatModel};
    use procgen3d_core::graph::Category;
    use procgen3d_core::model::config::{Config, Role};
    use procgen3d_core::model::file::Provenance;
    let config = Config {
        d: 16,
        layers: 1,
        heads: 2,
        ffn: 32,
        slot_dim: 4,
        head_hidden: 16,
        max_edges: 12,
        patch: 32,
        neighbours,
        canvas: false,
        aligned: false,
    };
    let prov = Provenance {
        seed_lo: 0,
        seed_hi: 0,
        steps: 0,
        commit: "test",
    };
    let category = Category::ALL.into_iter().find(|c| c.name() == category).unwrap();
    let mut fm = FloatModel::random(category, config, 1);
    if let Some(bias) = eos_bias {
        *fm.get_mut(Role::OutB(0)).last_mut().unwrap() = bias;
    }
    let path = dir.join(name);
    std::fs::write(&path, export(&fm, prov).unwrap()).unwrap();
    path
}

#[test]
fn reconstruct_runs_and_refuses_bad_input() {
    let dir = scratch("reconstruct");
    let model = tiny_model(&dir, "cactus.pg3d", "cactus", None);
    let pine_model = tiny_model(&dir, "pine.pg3d", "pine", None);
    let (mesh, graph, preview) = (dir.join("out.glb"), dir.join("out.json"), dir.join("out.png"));
    let run = |args: &[&str]| procgen3d(&[&["reconstruct"], args].concat());
    let ok = run(&[
        "examples/images/cactus.png",
        "--model",
        model.to_str().unwrap(),
        "--out-mesh",
        mesh.to_str().unwrap(),
        "--out-graph",
        graph.to_str().unwrap(),
        "--preview",
        preview.to_str().unwrap(),
    ]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    assert!(mesh.exists() && graph.exists() && preview.exists());
    // A prior that never chooses `<EOS>` still reconstructs, and says it ran
    // to the model's edge limit.
    let runaway_model = tiny_model(&dir, "runaway.pg3d", "cactus", Some(-40.0));
    let full = run(&[
        "examples/images/cactus.png",
        "--model",
        runaway_model.to_str().unwrap(),
        "--out-graph",
        graph.to_str().unwrap(),
    ]);
    assert!(full.status.success(), "{}", String::from_utf8_lossy(&full.stderr));
    let said = String::from_utf8_lossy(&full.stdout);
    assert!(said.contains("12 edges") && said.contains("edge limit"), "{said}");
    // With the search, as PLY, from a separate mask file.
    let rgb = dir.join("rgb.png");
    let mask = dir.join("mask.png");
    let src = image::open(root().join("examples/images/cactus.png"))
        .unwrap()
        .to_rgba8();
    image::DynamicImage::ImageRgba8(src.clone())
        .to_rgb8()
        .save(&rgb)
        .unwrap();
    image::GrayImage::from_fn(src.width(), src.height(), |x, y| image::Luma([src.get_pixel(x, y)[3]]))
        .save(&mask)
        .unwrap();
    let ply = dir.join("out.ply");
    let searched = run(&[
        rgb.to_str().unwrap(),
        "--mask",
        mask.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--mcts",
        "--seed",
        "3",
        "--out-mesh",
        ply.to_str().unwrap(),
    ]);
    assert!(
        searched.status.success(),
        "{}",
        String::from_utf8_lossy(&searched.stderr)
    );
    assert!(String::from_utf8_lossy(&searched.stdout).contains("simulations"));
    assert!(ply.exists());
    // Bad inputs: each a clear error, non-zero, and no output file.
    let garbage = dir.join("garbage.png");
    std::fs::write(&garbage, b"not a png at all").unwrap();
    let empty = dir.join("empty.png");
    image::RgbaImage::new(32, 32).save(&empty).unwrap();
    let opaque = dir.join("opaque.png");
    image::RgbImage::new(32, 32).save(&opaque).unwrap();
    let speck = dir.join("speck.png");
    let mut img = image::RgbaImage::new(32, 32);
    img.put_pixel(5, 5, image::Rgba([0, 255, 0, 255]));
    img.save(&speck).unwrap();
    // Masks that pass the size check but vanish when framed: thin strips,
    // and 16 pixels in the corners of a large picture.
    let mut thin = Vec::new();
    for (name, w, h) in [
        ("strip_1x5000", 1, 5000),
        ("strip_5000x1", 5000, 1),
        ("strip_4x5000", 4, 5000),
    ] {
        let path = dir.join(format!("{name}.png"));
        image::RgbaImage::from_pixel(w, h, image::Rgba([90, 160, 60, 255]))
            .save(&path)
            .unwrap();
        thin.push(path);
    }
    let corners = dir.join("corners_2000.png");
    let mut img = image::RgbaImage::new(2000, 2000);
    for (x, y) in [(0, 0), (1999, 0), (0, 1999), (1999, 1999)] {
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let (px, py) = (if x == 0 { dx } else { x - dx }, if y == 0 { dy } else { y - dy });
            img.put_pixel(px, py, image::Rgba([255, 255, 255, 255]));
        }
    }
    img.save(&corners).unwrap();
    thin.push(corners);
    for path in &thin {
        let r = run(&[
            path.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
            "--out-mesh",
            dir.join("never.glb").to_str().unwrap(),
        ]);
        assert!(!r.status.success(), "accepted {}", path.display());
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            err.contains(&format!("{}: the mask covers", path.display())) && err.contains("after cropping"),
            "{err}"
        );
        assert!(!dir.join("never.glb").exists());
    }
    // Wider than any input may be (checked from the header, before the
    // pixels are decoded).
    let wide = dir.join("wide_20000.png");
    image::RgbaImage::from_pixel(20000, 2, image::Rgba([1, 2, 3, 255]))
        .save(&wide)
        .unwrap();
    let corrupt = dir.join("corrupt.pg3d");
    std::fs::write(&corrupt, b"PG3D\x01garbage").unwrap();
    let out = dir.join("never.glb");
    for (args, want) in [
        (
            vec![garbage.to_str().unwrap(), "--model", model.to_str().unwrap()],
            "cannot read the image",
        ),
        (
            vec![empty.to_str().unwrap(), "--model", model.to_str().unwrap()],
            "mask is empty",
        ),
        (
            vec![opaque.to_str().unwrap(), "--model", model.to_str().unwrap()],
            "--mask",
        ),
        (
            vec![speck.to_str().unwrap(), "--model", model.to_str().unwrap()],
            "covers only 1 pixel",
        ),
        (
            vec![wide.to_str().unwrap(), "--model", model.to_str().unwrap()],
            "at most 16384 pixels a side",
        ),
        (
            vec![
                "examples/images/cactus.png",
                "--mask",
                empty.to_str().unwrap(),
                "--model",
                model.to_str().unwrap(),
            ],
            "is 32×32",
        ),
        (
            vec!["examples/images/cactus.png", "--model", pine_model.to_str().unwrap()],
            "is for pine, not cactus",
        ),
        (
            vec!["examples/images/cactus.png", "--model", corrupt.to_str().unwrap()],
            "corrupt.pg3d",
        ),
        (
            vec!["examples/images/cactus.png", "--model", "no/such/model.pg3d"],
            "cannot read the model",
        ),
    ] {
        let mut a = args.clone();
        a.extend(["--out-mesh", out.to_str().unwrap()]);
        let r = run(&a);
        assert!(!r.status.success(), "accepted {a:?}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains(want), "expected `{want}` in: {err}");
        assert!(!out.exists(), "a failed run left {}", out.display());
    }
}

#[test]
fn eval_scores_every_method_and_counts_the_stops() {
    let dir = scratch("eval");
    let eager = tiny_model(&dir, "eager.pg3d", "cactus", Some(40.0));
    let runaway = tiny_model(&dir, "runaway.pg3d", "cactus", Some(-40.0));
    let eval = |model: &Path, report: &Path, extra: &[&str]| {
        let args = [
            &[
                "eval",
                "--category",
                "cactus",
                "--split",
                "val",
                "--model",
                model.to_str().unwrap(),
                "--report",
                report.to_str().unwrap(),
            ],
            extra,
        ]
        .concat();
        procgen3d(&args)
    };
    let all = [
        "--limit",
        "2",
        "--mcts",
        "--mcts-ratio",
        "2",
        "--baseline",
        "prior",
        "--baseline",
        "retrieval",
        "--bank",
        "3",
    ];
    for (model, stop, count, edges) in [(&eager, "eos", "2/2", "1"), (&runaway, "full", "0/2", "12")] {
        let report = dir.join(stop);
        let out = eval(model, &report, &all);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let md = std::fs::read_to_string(report.join("report.md")).unwrap();
        let row = |m: &str| {
            md.lines()
                .find(|l| l.starts_with(&format!("| {m} |")))
                .unwrap()
                .to_string()
        };
        // Greedy and unconditioned prior decodes report their stops; the
        // search and retrieval do not.
        assert!(row("w/o MCTS").ends_with(&format!("| {count} |")), "{md}");
        assert!(row("prior").ends_with(&format!("| {count} |")), "{md}");
        assert!(
            row("w/ MCTS").ends_with("| — |") && row("retrieval").ends_with("| — |"),
            "{md}"
        );
        let csv = std::fs::read_to_string(report.join("results.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 1 + 2 * 4, "{csv}");
        assert!(lines[0].ends_with(",edges,stop,valid_bridge"));
        let greedy: Vec<&str> = lines.iter().filter(|l| l.contains(",w/o MCTS,")).copied().collect();
        assert_eq!(greedy.len(), 2);
        for l in greedy {
            // Cacti leave the bridge column empty.
            assert!(l.ends_with(&format!(",{edges},{stop},")), "{l}");
        }
        assert!(report.join("grid.png").exists());
    }
    // Bad input: an error naming it, a non-zero exit and no report.
    for (model, args, want) in [
        (eager.clone(), vec!["--limit", "0"], "--limit"),
        (dir.join("missing.pg3d"), vec!["--limit", "1"], "missing.pg3d"),
        (
            tiny_model(&dir, "pine.pg3d", "pine", None),
            vec!["--limit", "1"],
            "is for pine, not cactus",
        ),
    ] {
        let report = dir.join("never");
        let out = eval(&model, &report, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(want), "{err}");
        assert!(!report.exists());
    }
}

#[test]
fn train_takes_sizes_and_qat_and_refuses_impossible_ones() {
    let dir = scratch("train");
    let out = dir.join("run");
    let train = |extra: &[&str]| {
        let mut args = vec!["train", "--category", "cactus", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        procgen3d(&args)
    };
    for (flag, value, want) in [
        (
            "--width",
            "30",
            "--width 30 --layers 4 --patch 16 make no model: the width must be a positive multiple of the 4 heads",
        ),
        (
            "--patch",
            "12",
            "the layers 1–12 and the patch a power of two from 4 to 128",
        ),
        ("--input-noise", "2", "--input-noise 2: must be a share from 0 to 1"),
    ] {
        let bad = train(&[flag, value]);
        assert!(!bad.status.success());
        let err = String::from_utf8_lossy(&bad.stderr);
        assert!(err.contains(want), "{flag}: {err}");
        assert!(!out.exists(), "{flag}: a refused run leaves nothing behind");
    }
    let run = train(&[
        "--steps", "1", "--batch", "1", "--width", "16", "--layers", "1", "--patch", "32", "--qat",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let (model, opt) = procgen3d::train::checkpoint::load(&out.join("checkpoint.safetensors")).unwrap();
    assert_eq!(
        (
            model.config.d,
            model.config.ffn,
            model.config.layers,
            model.config.patch
        ),
        (16, 64, 1, 32)
    );
    assert_eq!(opt.step, 1);
    assert!(opt.quant_aware, "--qat is recorded in the checkpoint");
    assert!(out.join("model.pg3d").exists());
}

/// `procgen3d bank` for the first `count` cactus training samples, masks
/// 32², into `out`.
fn build_bank(out: &Path, count: usize) -> std::process::Output {
    let count = count.to_string();
    procgen3d(&[
        "bank",
        "--category",
        "cactus",
        "--count",
        &count,
        "--side",
        "32",
        "--out",
        out.to_str().unwrap(),
    ])
}

#[test]
fn a_bank_file_is_built_read_by_eval_and_refused_when_damaged() {
    let dir = scratch("bank");
    let model = tiny_model(&dir, "cactus.pg3d", "cactus", Some(40.0));
    let bank = dir.join("cactus.pgbk");
    let run = build_bank(&bank, 6);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(String::from_utf8_lossy(&run.stdout).contains("6 samples, masks 32²"));
    let eval = |bank_file: &Path, report: &Path| {
        procgen3d(&[
            "eval",
            "--category",
            "cactus",
            "--limit",
            "2",
            "--baseline",
            "retrieval",
            "--model",
            model.to_str().unwrap(),
            "--bank-file",
            bank_file.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ])
    };
    let report = dir.join("report");
    let ok = eval(&bank, &report);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    assert!(String::from_utf8_lossy(&ok.stdout).contains("| retrieval |"));
    // A damaged bank, or one of another category, is named and refused.
    let mut bytes = std::fs::read(&bank).unwrap();
    let n = bytes.len();
    bytes[n - 10] ^= 0x40;
    let damaged = dir.join("damaged.pgbk");
    std::fs::write(&damaged, &bytes).unwrap();
    let pine = dir.join("pine.pgbk");
    let run = procgen3d(&[
        "bank",
        "--category",
        "pine",
        "--count",
        "2",
        "--out",
        pine.to_str().unwrap(),
    ]);
    assert!(run.status.success());
    for (file, want) in [(&damaged, "corrupt"), (&pine, "the bank is for pine, not cactus")] {
        let report = dir.join("never");
        let r = eval(file, &report);
        assert!(!r.status.success());
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            err.contains(file.file_name().unwrap().to_str().unwrap()) && err.contains(want),
            "{err}"
        );
        assert!(!report.join("report.md").exists());
    }
}

/// The copy-and-edit search and a retrieval-augmented model read the bank
/// beside the model (`<category>.pgbk`) or `--bank`: with one, both run and
/// say so in the search statistics; a plain model with none beside it falls
/// back to the plain search with a note; a retrieval-augmented model with
/// none is a clear error naming the missing file, and nothing is written.
#[test]
fn reconstruct_reads_the_bank_beside_the_model() {
    let dir = scratch("reconstruct-bank");
    let plain = tiny_model(&dir, "model.pg3d", "cactus", None);
    let rag_dir = dir.join("rag");
    std::fs::create_dir_all(&rag_dir).unwrap();
    let rag = tiny_model_reading(&rag_dir, "model.pg3d", "cactus", None, 12);
    let out = dir.join("out.json");
    let run = |model: &Path, extra: &[&str]| {
        procgen3d(
            &[
                &[
                    "reconstruct",
                    "examples/images/cactus.png",
                    "--model",
                    model.to_str().unwrap(),
                    "--mcts",
                    "--out-graph",
                    out.to_str().unwrap(),
                ],
                extra,
            ]
            .concat(),
        )
    };
    let fallback = run(&plain, &[]);
    assert!(
        fallback.status.success(),
        "{}",
        String::from_utf8_lossy(&fallback.stderr)
    );
    assert!(String::from_utf8_lossy(&fallback.stderr).contains("the plain search"));
    let _ = std::fs::remove_file(&out);
    let missing = run(&rag, &[]);
    assert!(!missing.status.success());
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(
        err.contains("cactus.pgbk") && err.contains("cannot read the bank"),
        "{err}"
    );
    assert!(!out.exists());
    let bank = dir.join("bank.pgbk");
    let built = build_bank(&bank, 20);
    assert!(built.status.success(), "{}", String::from_utf8_lossy(&built.stderr));
    for model in [&plain, &rag] {
        let ok = run(model, &["--bank", bank.to_str().unwrap()]);
        assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
        assert!(out.exists());
        let _ = std::fs::remove_file(&out);
    }
    std::fs::copy(&bank, rag_dir.join("cactus.pgbk")).unwrap();
    let beside = run(&rag, &[]);
    assert!(beside.status.success(), "{}", String::from_utf8_lossy(&beside.stderr));
}

/// Run from a folder with no models in it, `reconstruct` finds the model
/// through `PROCGEN3D_MODELS`; without it, the error lists every place it
/// looked (the variable's, beside the executable, the working folder) and
/// the command fails with no output file.
#[test]
fn the_model_is_found_from_anywhere_or_the_places_looked_are_listed() {
    let dir = scratch("lookup");
    let picture = root().join("examples/images/cactus.png");
    let mesh = dir.join("cactus.glb");
    let run = |models: Option<&Path>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_procgen3d"));
        cmd.args([
            "reconstruct",
            picture.to_str().unwrap(),
            "--out-mesh",
            mesh.to_str().unwrap(),
        ])
        .current_dir(&dir)
        .env_remove("PROCGEN3D_MODELS");
        if let Some(m) = models {
            cmd.env("PROCGEN3D_MODELS", m);
        }
        cmd.output().expect("run procgen3d")
    };
    let lost = run(None);
    let err = String::from_utf8_lossy(&lost.stderr);
    assert!(!lost.status.success());
    assert!(
        err.contains("no cactus model found") && err.contains("PROCGEN3D_MODELS"),
        "{err}"
    );
    let exe_dir = Path::new(env!("CARGO_BIN_EXE_procgen3d")).parent().unwrap();
    assert!(
        err.contains(&exe_dir.join("models/cactus/model.pg3d").display().to_string()),
        "{err}"
    );
    assert!(err.contains("models/cactus/model.pg3d"), "{err}");
    assert!(!mesh.exists(), "a failed run left {}", mesh.display());
    let found = run(Some(&root().join("models")));
    assert!(found.status.success(), "{}", String::from_utf8_lossy(&found.stderr));
    assert!(String::from_utf8_lossy(&found.stdout).contains("silhouette IoU"));
    assert!(mesh.is_file());
}

/// `eval --seeds A..B` scores exactly seeds A to B−1 of the split (the
/// report names them, the CSV holds them), and a range outside the split,
/// empty or unparsable is refused with the split's seeds named.
#[test]
fn eval_scores_a_seed_range() {
    let dir = scratch("eval-seeds");
    let model = tiny_model(&dir, "eager.pg3d", "cactus", Some(40.0));
    let report = dir.join("report");
    let eval = |seeds: &str| {
        procgen3d(&[
            "eval",
            "--category",
            "cactus",
            "--model",
            model.to_str().unwrap(),
            "--seeds",
            seeds,
            "--report",
            report.to_str().unwrap(),
        ])
    };
    let ok = eval("9610..9612");
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(md.contains("seeds 9610–9611"), "{md}");
    let csv = std::fs::read_to_string(report.join("results.csv")).unwrap();
    let seeds: std::collections::BTreeSet<&str> = csv.lines().skip(1).filter_map(|l| l.split(',').next()).collect();
    assert_eq!(seeds.into_iter().collect::<Vec<_>>(), ["9610", "9611"]);
    for bad in ["9590..9610", "9620..9610", "9999..10001", "ten..twenty"] {
        let out = eval(bad);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(&format!("--seeds {bad}")),
            "{bad}: {err}"
        );
    }
}

/// `--json` prints the result as one line of JSON; `--quiet` prints
/// nothing; progress never reaches a pipe.
#[test]
fn reconstruct_summaries_for_scripts_and_quiet_runs() {
    let dir = scratch("json");
    let mesh = dir.join("c.glb");
    let out = procgen3d(&[
        "reconstruct",
        "examples/images/cactus.png",
        "--mcts",
        "--json",
        "--out-mesh",
        mesh.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 1, "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["category"], "cactus");
    assert!(v["edges"].as_u64().unwrap() > 0);
    let iou = v["iou"].as_f64().unwrap();
    assert!(iou > 0.0 && iou <= 1.0, "{iou}");
    assert!(v["search"]["simulations"].as_u64().unwrap() > 0);
    // The silhouette fit ran and raised the IoU the search left.
    assert!(v["fit"]["moves"].as_u64().unwrap() > 0, "{v}");
    assert!(iou > v["fit"]["iou_before"].as_f64().unwrap(), "{v}");
    assert_eq!(v["outputs"]["mesh"], mesh.to_str().unwrap());
    assert!(v["outputs"]["graph"].is_null());
    assert!(mesh.exists());
    // Standard error is a pipe here: no progress drawn on it.
    assert!(out.stderr.is_empty(), "{}", String::from_utf8_lossy(&out.stderr));

    // --no-fit: the search's own graph, with the IoU the fit started from.
    // (A tree, whose fitted path copies the nearest mask as --no-fit does;
    // a cactus's fitted path copies the medoid of its family's near
    // matches, docs/design.md §8. Two draws per expansion keep it quick.)
    let tree = |extra: &[&str]| {
        let mut args = vec![
            "reconstruct",
            "examples/images/tree.png",
            "--category",
            "tree",
            "--mcts",
            "--mcts-candidates",
            "2",
            "--json",
        ];
        args.extend_from_slice(extra);
        let out = procgen3d(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let (fitted, u) = (tree(&[]), tree(&["--no-fit"]));
    assert!(u["fit"].is_null(), "{u}");
    assert!(fitted["fit"]["moves"].as_u64().unwrap() > 0, "{fitted}");
    assert_eq!(u["iou"].as_f64(), fitted["fit"]["iou_before"].as_f64());
    assert_eq!(u["edges"], fitted["edges"]);

    let quiet = procgen3d(&["--quiet", "reconstruct", "examples/images/cactus.png", "--mcts"]);
    assert!(quiet.status.success());
    assert!(quiet.stdout.is_empty() && quiet.stderr.is_empty());
    let plain = procgen3d(&["reconstruct", "examples/images/cactus.png", "--mcts"]);
    let said = String::from_utf8(plain.stdout).unwrap();
    assert!(
        said.contains("silhouette IoU") && said.contains("simulations"),
        "{said}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A resumed run needs none of its options repeated: the checkpoint keeps
/// them, and one step plus a resume without them is the two-step run, bit
/// for bit.
#[test]
fn train_resume_takes_the_runs_options_from_the_checkpoint() {
    let dir = scratch("resume");
    let (straight, split) = (dir.join("straight"), dir.join("split"));
    let opts = [
        "--category",
        "cactus",
        "--steps",
        "2",
        "--batch",
        "2",
        "--every",
        "1",
        "--input-noise",
        "0.1",
        "--width",
        "32",
        "--layers",
        "1",
    ];
    let train = |out: &Path, extra: &[&str]| {
        let mut args = vec!["--quiet", "train", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = procgen3d(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    train(&straight, &opts);
    let mut first = opts.to_vec();
    first.extend_from_slice(&["--stop-after", "1"]);
    train(&split, &first);
    // The resume names only what it must: where, how far, and that it resumes.
    train(&split, &["--category", "cactus", "--steps", "2", "--resume"]);
    let run = procgen3d::train::checkpoint::load_run(&split.join("checkpoint.safetensors"))
        .unwrap()
        .expect("the checkpoint stores its run's options");
    assert_eq!((run.batch, run.every, run.input_noise), (2, 1, 0.1));
    let load = |d: &Path| procgen3d::train::checkpoint::load(&d.join("checkpoint.safetensors")).unwrap();
    let ((ma, oa), (mb, ob)) = (load(&straight), load(&split));
    assert_eq!(oa.step, 2);
    assert_eq!(ob.step, 2);
    assert!(ma.tensors == mb.tensors, "one step and a resume differ from two steps");
    assert!(oa.m == ob.m && oa.v == ob.v, "the optimiser moments differ");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `train --picture mask --order bfs` (the paper's ablations) is kept by
/// the checkpoint: a resume continues in it unasked, and one that asks for
/// another picture or order is refused with a message naming both and
/// writes nothing.
#[test]
fn train_keeps_its_picture_and_order_on_resume() {
    let dir = scratch("form");
    let out = dir.join("run");
    let train = |extra: &[&str]| {
        let mut args = vec!["--quiet", "train", "--category", "tree", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        procgen3d(&args)
    };
    let first = train(&[
        "--steps",
        "2",
        "--stop-after",
        "1",
        "--batch",
        "2",
        "--width",
        "32",
        "--layers",
        "1",
        "--picture",
        "mask",
        "--order",
        "bfs",
    ]);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let ckpt = out.join("checkpoint.safetensors");
    let before = std::fs::read(&ckpt).unwrap();
    for (flag, value, message) in [
        ("--picture", "rgbm", "was trained on `mask` pictures"),
        ("--order", "dfs", "was trained in bfs order"),
    ] {
        let bad = train(&["--steps", "2", "--resume", flag, value]);
        assert!(!bad.status.success());
        let err = String::from_utf8_lossy(&bad.stderr);
        assert!(
            err.contains(message) && err.contains(&format!("{flag} {value}")),
            "{err}"
        );
        assert_eq!(
            std::fs::read(&ckpt).unwrap(),
            before,
            "{flag} {value} wrote the checkpoint"
        );
    }
    let resumed = train(&["--steps", "2", "--resume"]);
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let run = procgen3d::train::checkpoint::load_run(&ckpt).unwrap().unwrap();
    assert_eq!(
        (run.order.as_deref(), run.picture.as_deref()),
        (Some("bfs"), Some("mask"))
    );
    let (model, opt) = procgen3d::train::checkpoint::load(&ckpt).unwrap();
    assert_eq!(opt.step, 2);
    assert!(model.is_blind_to_colour());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `model-card` measures a shipped model's card figures, a
/// retrieval-augmented model's (the cactus's; the bridge's with aligned
/// inputs too) with the neighbour of its bank; a folder without a model,
/// or without the bank its model reads, is an error naming what is
/// missing.
#[test]
fn model_card_prints_the_cards_figures() {
    let out = procgen3d(&["model-card", "models/bridge", "--seeds", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("bridge.pgbk"));
    let out = procgen3d(&["model-card", "models/cactus", "--seeds", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    for line in [
        "category cactus",
        "neighbours: each picture's nearest sample of",
        "cactus.pgbk",
        "val loss",
        "slot accuracy",
        "argmax agreement",
        "greedy int8 decodes ending in EOS",
    ] {
        assert!(text.contains(line), "no `{line}` in:\n{text}");
    }
    let dir = scratch("card");
    let bad = procgen3d(&["model-card", dir.to_str().unwrap()]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("checkpoint.safetensors"));
    for file in ["checkpoint.safetensors", "model.pg3d"] {
        std::fs::copy(root().join("models/cactus").join(file), dir.join(file)).unwrap();
    }
    let bad = procgen3d(&["model-card", dir.to_str().unwrap(), "--seeds", "1"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("cactus.pgbk"));
    let _ = std::fs::remove_dir_all(&dir);
}
