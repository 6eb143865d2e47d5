//! The library examples in `examples/` run, and do what the CLI does: the
//! reconstruction example's asset is byte for byte the one `procgen3d
//! reconstruct --mcts` exports for the same picture, and the generation
//! example's graph is `procgen3d generate`'s for the same seed.

mod common;

use std::path::PathBuf;
use std::process::{Command, Output};

use common::root;

fn scratch(name: &str) -> PathBuf {
    common::scratch("examples", name)
}

/// Runs an example through cargo (which builds it if it is not built).
fn example(name: &str, args: &[&str]) -> Output {
    let cargo = option_env!("CARGO").unwrap_or("cargo");
    let out = Command::new(cargo)
        .args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "procgen3d",
            "--example",
            name,
            "--",
        ])
        .args(args)
        .current_dir(root())
        .output()
        .expect("run cargo");
    assert!(
        out.status.success(),
        "example {name} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn procgen3d(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_procgen3d"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run procgen3d");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn the_reconstruction_example_exports_what_the_cli_exports() {
    let dir = scratch("reconstruct");
    let (mine, cli) = (dir.join("example.glb"), dir.join("cli.glb"));
    let out = example("reconstruct", &["examples/images/cactus.png", mine.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("edges") && said.contains("IoU"), "{said}");
    procgen3d(&[
        "reconstruct",
        "examples/images/cactus.png",
        "--mcts",
        "--out-mesh",
        cli.to_str().unwrap(),
    ]);
    let (a, b) = (std::fs::read(&mine).unwrap(), std::fs::read(&cli).unwrap());
    assert!(a.starts_with(b"glTF"), "not a GLB");
    assert!(a == b, "the example's asset differs from the CLI's");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_generation_example_writes_the_generators_graph() {
    let dir = scratch("generate");
    let mine = dir.join("pine.glb");
    let out = example("generate", &["pine", "9600", mine.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.starts_with("pine seed 9600:") && said.contains("triangles"),
        "{said}"
    );
    assert!(std::fs::read(&mine).unwrap().starts_with(b"glTF"));
    procgen3d(&[
        "generate",
        "--category",
        "pine",
        "--count",
        "1",
        "--split",
        "test",
        "--out",
        dir.join("cli").to_str().unwrap(),
    ]);
    let theirs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("cli/09600.json")).unwrap()).unwrap();
    let ours: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("pine.json")).unwrap()).unwrap();
    assert_eq!(ours["nodes"], theirs["nodes"]);
    assert_eq!(ours["edges"], theirs["edges"]);
    std::fs::remove_dir_all(&dir).ok();
}
