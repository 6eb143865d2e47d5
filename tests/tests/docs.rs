//! Every "DESIGN §N" the sources and documents cite names a numbered
//! section of `docs/design.md`, the design as built.

use std::path::{Path, PathBuf};

/// Files under `dir` (recursively) with one of `exts`, skipping build
/// output.
fn files(dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if path.is_dir() {
            if name != "target" && name != ".git" {
                files(&path, exts, out);
            }
        } else if path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| exts.contains(&e))
        {
            out.push(path);
        }
    }
}

#[test]
fn every_design_reference_names_a_section() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let design = std::fs::read_to_string(root.join("docs/design.md")).expect("docs/design.md");
    let sections: Vec<u32> = design
        .lines()
        .filter_map(|l| l.strip_prefix("## "))
        .filter_map(|l| l.split('.').next()?.parse().ok())
        .collect();
    assert!(sections.len() >= 11, "docs/design.md has sections {sections:?}");
    let mut paths = Vec::new();
    for dir in ["core", "host", "firmware-sim", "tests", "docs", "models"] {
        files(&root.join(dir), &["rs", "md"], &mut paths);
    }
    for file in ["README.md", "BENCHMARKS.md"] {
        paths.push(root.join(file));
    }
    let (mut cited, mut unresolved) = (0, Vec::new());
    for path in &paths {
        let Ok(text) = std::fs::read_to_string(path) else {
            continue;
        };
        for (n, line) in text.lines().enumerate() {
            for part in line.split("DESIGN §").skip(1) {
                // A reference is the sign and a number ("§N" in prose is none).
                let digits: String = part.chars().take_while(char::is_ascii_digit).collect();
                let Ok(s) = digits.parse::<u32>() else { continue };
                if sections.contains(&s) {
                    cited += 1;
                } else {
                    unresolved.push(format!("{}:{}: DESIGN §{digits}", path.display(), n + 1));
                }
            }
        }
    }
    assert!(
        unresolved.is_empty(),
        "references without a section:\n{}",
        unresolved.join("\n")
    );
    assert!(
        cited >= 20,
        "only {cited} references found: is the search still reading the sources?"
    );
}
