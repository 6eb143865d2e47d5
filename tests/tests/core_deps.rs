//! The core's dependency tree holds only `no_std` crates with no `std` or
//! `alloc` feature switched on (proc-macro crates run on the build machine
//! and are allowed).

use std::process::Command;

use procgen3d_tests::root;

/// Crates known to build without `std` (or to be proc-macro support that
/// never reaches the target).
const ALLOWED: &[&str] = &[
    "procgen3d-core",
    "heapless",
    "hash32",
    "byteorder",
    "stable_deref_trait",
    "libm",
    "glam",
    "embedded-graphics",
    "embedded-graphics-core",
    "az",
    "float-cmp",
    "micromath",
    "num-traits",
    "postcard",
    "cobs",
    "thiserror",
    "thiserror-impl",
    "serde",
    "serde_core",
    // proc-macro and its support crates
    "serde_derive",
    "proc-macro2",
    "quote",
    "syn",
    "unicode-ident",
];

#[test]
fn core_depends_only_on_no_std_crates() {
    let cargo = option_env!("CARGO").unwrap_or("cargo");
    let out = Command::new(cargo)
        .args([
            "tree",
            "-p",
            "procgen3d-core",
            "-e",
            "features,normal",
            "--prefix",
            "none",
        ])
        .current_dir(root())
        .output()
        .expect("run cargo tree");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let tree = String::from_utf8(out.stdout).unwrap();
    let mut crates = 0;
    for line in tree.lines() {
        let name = line.split_whitespace().next().unwrap_or_default();
        assert!(
            ALLOWED.contains(&name),
            "the core depends on `{name}`, which is not known to be no_std: {line}"
        );
        assert!(
            !line.contains("feature \"std\"") && !line.contains("feature \"alloc\""),
            "a core dependency has std or alloc enabled: {line}"
        );
        crates += 1;
    }
    assert!(crates > 3, "cargo tree printed too little:\n{tree}");
}
