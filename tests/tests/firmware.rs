//! The firmware simulator: built with the `firmware` profile, it must link
//! without any allocator or libc, and print the same token streams as the
//! host's `tokenize` for the graphs it embeds.

use std::process::Command;

use procgen3d::graph_io::read_graph;
use procgen3d::token_io::{stream_to_text, tokenize};
use procgen3d_core::graph::Category;
use procgen3d_core::tokens::Vocab;
use procgen3d_tests::{example_graph, root, target_binary};

const NAME: &str = "procgen3d-firmware-sim";

fn build_firmware() -> std::path::PathBuf {
    let cargo = option_env!("CARGO").unwrap_or("cargo");
    let status = Command::new(cargo)
        .args([
            "build",
            "--quiet",
            "-p",
            NAME,
            "--features",
            "firmware",
            "--profile",
            "firmware",
        ])
        .current_dir(root())
        .status()
        .expect("run cargo to build the firmware");
    assert!(status.success(), "the firmware build failed");
    target_binary("firmware", NAME)
}

fn nm(args: &[&str], binary: &std::path::Path) -> String {
    let out = Command::new("nm")
        .args(args)
        .arg(binary)
        .output()
        .expect("run nm (binutils)");
    assert!(
        out.status.success(),
        "nm failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("nm prints text")
}

#[test]
fn firmware_links_no_allocator_and_no_libc() {
    let bin = build_firmware();
    let symbols = nm(&[], &bin);
    // The symbol table is there (an empty one would prove nothing).
    assert!(
        symbols.lines().any(|l| l.ends_with(" _start")),
        "no _start in:\n{symbols}"
    );
    assert!(symbols.contains("firmware_main"), "no firmware_main in:\n{symbols}");
    for forbidden in [
        "__rust_alloc",
        "__rdl_alloc",
        "__rg_alloc",
        "__rust_alloc_error_handler",
        "malloc",
        "calloc",
        "realloc",
        "free",
    ] {
        let hit = symbols
            .lines()
            .find(|l| l.split_whitespace().last() == Some(forbidden) || l.contains("__rust_alloc"));
        assert!(hit.is_none(), "the firmware links `{forbidden}`: {hit:?}");
    }
    let undefined = nm(&["-u"], &bin);
    assert!(
        undefined.trim().is_empty(),
        "the firmware imports symbols (it must be freestanding):\n{undefined}"
    );
}

#[test]
fn firmware_tokens_equal_host_tokens() {
    let bin = build_firmware();
    let out = Command::new(&bin).output().expect("run the firmware");
    assert!(
        out.status.success(),
        "firmware failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let firmware = String::from_utf8(out.stdout).expect("firmware prints text");
    let mut host = String::new();
    for category in Category::ALL {
        let file = read_graph(&example_graph(category)).unwrap();
        let stream = tokenize(&file.graph, category.default_order()).unwrap();
        host.push_str(&stream_to_text(&Vocab::of_category(category), &stream));
    }
    assert_eq!(firmware.lines().count(), Category::ALL.len());
    assert_eq!(firmware, host);
}
