//! The firmware simulator: built with the `firmware` profile, it must link
//! without any allocator or libc, emit the same token streams as the host's
//! `tokenize` for the graphs it embeds, and reconstruct its embedded test
//! image with MCTS into exactly the graph host `reconstruct` gives.

use std::process::Command;

use procgen3d::graph_io::read_graph;
use procgen3d::token_io::{stream_to_text, tokenize};
use procgen3d_core::graph::Category;
use procgen3d_core::tokens::Vocab;
use procgen3d_tests::{check_golden, example_graph, root, target_binary};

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

/// The firmware's standard output, parsed.
fn run_firmware() -> procgen3d::firmware::FirmwareOutput {
    let bin = build_firmware();
    let out = Command::new(&bin).output().expect("run the firmware");
    assert!(
        out.status.success(),
        "firmware failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    procgen3d::firmware::parse(&out.stdout, "firmware output").unwrap()
}

/// The model input the firmware embeds is cactus test seed 9600, as the
/// host renders it.
#[test]
fn firmware_input_is_the_cactus_test_image() {
    let sample = procgen3d::dataset::sample(Category::Cactus, 9600, 128).unwrap();
    let input: Vec<u8> = sample.image.model_input().into_iter().flatten().collect();
    check_golden("firmware-sim/assets/cactus_9600.rgba", &input);
}

#[test]
fn firmware_tokens_equal_host_tokens() {
    let firmware = run_firmware();
    let mut host = Vec::new();
    for category in Category::ALL {
        let file = read_graph(&example_graph(category)).unwrap();
        let stream = tokenize(&file.graph, category.default_order()).unwrap();
        let text = stream_to_text(&Vocab::of_category(category), &stream);
        host.push(text.trim_end_matches('\n').to_string());
    }
    assert_eq!(firmware.streams, host);
}

/// The host's reconstruction of the picture the firmware embeds, with the
/// same model, bank, search, seed and silhouette fit.
fn host_reconstruction() -> (
    Box<procgen3d_core::graph::ProcGraph>,
    procgen3d_core::reconstruct::Outcome,
) {
    let input = std::fs::read(root().join("firmware-sim/assets/cactus_9600.rgba")).unwrap();
    let model = std::fs::read(root().join("models/cactus/model.pg3d")).unwrap();
    let bank = std::fs::read(root().join("models/cactus/cactus.pgbk")).unwrap();
    let bank = procgen3d_core::retrieval::Bank::parse(&bank, Some(Category::Cactus)).unwrap();
    let method = procgen3d_core::reconstruct::Method::Mcts(procgen3d::reconstruct::mcts_config(Category::Cactus));
    procgen3d::reconstruct::run_core(
        &input,
        Category::Cactus,
        &model,
        "cactus model",
        Some(&bank),
        &method,
        0,
    )
    .unwrap()
}

/// The int8 tensors of the shipped cactus model (what the firmware checks
/// its kernel against the scalar one on).
fn int8_tensors() -> usize {
    let bytes = std::fs::read(root().join("models/cactus/model.pg3d")).unwrap();
    let model = procgen3d_core::model::Model::load(&bytes, None).unwrap();
    let int8 = procgen3d_core::model::config::TensorKind::Int8;
    model.file.tensors.iter().filter(|t| t.kind == int8).count()
}

/// The whole reconstruction as firmware: static buffers, no allocator, the
/// int8 cactus model and MCTS — and the graph bit-identical to the host's
/// for the same input and seed.
#[test]
fn firmware_reconstruction_equals_host_reconstruction() {
    let firmware = run_firmware();
    let (graph, outcome) = host_reconstruction();
    assert_eq!(firmware.graph, graph, "firmware and host graphs differ");
    assert_eq!(
        procgen3d::graph_io::graph_to_postcard(&firmware.graph),
        procgen3d::graph_io::graph_to_postcard(&graph)
    );
    let search = outcome.search.unwrap();
    assert_eq!(firmware.stat("edges"), Some(outcome.edges.to_string().as_str()));
    assert_eq!(
        firmware.stat("simulations"),
        Some(search.simulations.to_string().as_str())
    );
    assert_eq!(
        firmware.stat("iou_ppm"),
        Some(((outcome.iou * 1e6) as u32).to_string().as_str())
    );
    let fit = outcome.fit.unwrap();
    assert!(fit.moves > 0, "the fit moved nothing on the firmware's picture");
    assert_eq!(firmware.stat("fit_trials"), Some(fit.trials.to_string().as_str()));
    assert_eq!(firmware.stat("fit_moves"), Some(fit.moves.to_string().as_str()));
    assert_eq!(
        firmware.stat("kernel_matrices_equal_to_scalar"),
        Some(int8_tensors().to_string().as_str())
    );
    // The frame shows something: the overlay's orange and the graph's white.
    let rgb = firmware.frame_rgb();
    assert!(
        rgb.iter().any(|p| p[0] == 255 && p[2] < 128),
        "no silhouette overlay in the frame"
    );
    assert!(rgb.contains(&[255, 255, 255]), "no graph lines in the frame");
    let peak: usize = firmware.stat("stack_peak").unwrap().parse().unwrap();
    let size: usize = firmware.stat("stack_size").unwrap().parse().unwrap();
    assert!(peak > 0 && peak < size, "stack peak {peak} of {size}");
}

/// The Cortex-M7 build under QEMU (`tools/m7/run`): inside a real part's
/// memory map (its link fails otherwise), with the DSP kernel, it emits
/// the x86 firmware's records byte for byte — token streams, graph (so the
/// host's graph too) and frame — and its kernel equals the scalar one on
/// every int8 tensor of the model.
#[test]
#[ignore = "needs the thumbv7em-none-eabihf target and qemu-system-arm, which tools/m7/run installs (as root); CI runs it: cargo test --release -p procgen3d-tests --test firmware -- --ignored m7"]
fn m7_firmware_equals_x86_firmware_and_host() {
    let dir = tempfile_dir();
    let file = dir.join("m7.bin");
    let status = Command::new(root().join("tools/m7/run"))
        .arg(&file)
        .current_dir(root())
        .status()
        .expect("run tools/m7/run");
    assert!(status.success(), "tools/m7/run failed");
    let bytes = std::fs::read(&file).unwrap();
    let m7 = procgen3d::firmware::parse(&bytes, "Cortex-M7 firmware output").unwrap();
    let x86 = run_firmware();
    assert_eq!(m7.streams, x86.streams);
    assert_eq!(m7.graph, x86.graph, "the M7 and x86 firmware graphs differ");
    assert_eq!(
        procgen3d::graph_io::graph_to_postcard(&m7.graph),
        procgen3d::graph_io::graph_to_postcard(&host_reconstruction().0)
    );
    assert_eq!(m7.frame_rgb(), x86.frame_rgb());
    assert_eq!(m7.stat("kernel"), Some("dsp"));
    assert_eq!(
        m7.stat("kernel_matrices_equal_to_scalar"),
        Some(int8_tensors().to_string().as_str())
    );
    for key in [
        "edges",
        "commits",
        "simulations",
        "pushes",
        "iou_ppm",
        "neighbour",
        "fit_trials",
        "fit_moves",
    ] {
        assert_eq!(m7.stat(key), x86.stat(key), "{key}");
    }
    let peak: usize = m7.stat("stack_peak").unwrap().parse().unwrap();
    let size: usize = m7.stat("stack_size").unwrap().parse().unwrap();
    assert!(peak > 0 && peak < size, "stack peak {peak} of {size}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A fresh folder for the test's files.
fn tempfile_dir() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("procgen3d-m7-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
