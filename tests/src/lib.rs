//! Shared helpers of the end-to-end and golden tests in `tests/`.
//!
//! Golden files live in `tests/golden/` (and, for the firmware, in
//! `firmware-sim/assets/`). A test compares what the code produces with the
//! committed file and fails on any difference; run the suite with
//! `UPDATE_GOLDEN=1` to rewrite them after an intended change, then review
//! the diff before committing. Under `CI=true` a rewrite is refused: CI
//! only ever compares.

use std::path::{Path, PathBuf};

use procgen3d_core::graph::Category;
use procgen3d_core::quant::Kernel;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The bundled example graph of a category.
pub fn example_graph(category: Category) -> PathBuf {
    root().join("examples/graphs").join(format!("{}.json", category.name()))
}

/// Compares `actual` with the golden file at `path` (relative to the
/// workspace root), or rewrites the file when `UPDATE_GOLDEN` is set.
pub fn check_golden(path: &str, actual: &[u8]) {
    let full = root().join(path);
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        assert!(
            !is_ci(),
            "UPDATE_GOLDEN is set under CI=true: golden files are compared in CI, never rewritten"
        );
        std::fs::create_dir_all(full.parent().expect("golden files sit in a folder")).expect("create golden folder");
        std::fs::write(&full, actual).expect("write golden file");
        return;
    }
    let expected = std::fs::read(&full)
        .unwrap_or_else(|e| panic!("cannot read golden file {path}: {e} (run with UPDATE_GOLDEN=1 to create it)"));
    if expected != actual {
        panic!(
            "{path} differs from what the code produces ({} bytes expected, {} produced); \
             if the change is intended, rerun with UPDATE_GOLDEN=1 and review the diff",
            expected.len(),
            actual.len()
        );
    }
}

/// The path of a built binary in the target folder of `profile`.
pub fn target_binary(profile: &str, name: &str) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"));
    target.join(profile).join(name)
}

/// Whether the tests run in CI (`CI=true`, as `.ci/run` and most CI
/// services set it).
pub fn is_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// The SIMD kernels to compare with the scalar one: those this CPU runs,
/// printed. `PROCGEN3D_REQUIRE_KERNELS` (set by `.ci/run` from the CPU's own
/// flags) names kernels that must run — `all`, or a comma list like
/// `avx2,vnni-vex` — so a kernel the code fails to detect, or a machine
/// without one, fails the calling test instead of passing untested.
pub fn simd_kernels() -> Vec<Kernel> {
    let required = std::env::var("PROCGEN3D_REQUIRE_KERNELS").unwrap_or_default();
    match procgen3d_core::quant::simd_kernels_under_test(&required) {
        Ok(run) => {
            eprintln!("SIMD kernels tested: {run:?}");
            run.to_vec()
        }
        Err(k) => panic!(
            "PROCGEN3D_REQUIRE_KERNELS={required}, but kernel {} does not run here",
            k.name()
        ),
    }
}

#[cfg(test)]
mod tests {
    /// Under `CI=true` a golden rewrite is refused and writes nothing (the
    /// only test of this crate's library, so setting the environment races
    /// with nothing).
    #[test]
    fn golden_rewrites_are_refused_in_ci() {
        let path = format!("target/golden-refusal-{}.bin", std::process::id());
        std::env::set_var("CI", "true");
        std::env::set_var("UPDATE_GOLDEN", "1");
        let refused = std::panic::catch_unwind(|| super::check_golden(&path, b"new"));
        std::env::remove_var("UPDATE_GOLDEN");
        assert!(refused.is_err());
        assert!(!super::root().join(&path).exists());
    }
}
