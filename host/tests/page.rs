//! The eval report's results page in a real browser: headless Chromium
//! (Debian's `chromium`, WebGL through SwiftShader) opens `index.html` from
//! `file://`, every 3D view loads its embedded GLB and draws it (the page
//! counts each view whose rendered pixels differ from its background), and
//! a screenshot of the page is not blank.

mod common;

use std::path::Path;
use std::process::Command;

use common::root;

/// Runs headless Chromium on `page` with `args` (a fresh profile, no
/// network chatter, software WebGL), waiting up to 30 s of virtual time.
fn chromium(page: &Path, args: &[&str]) -> std::process::Output {
    let profile = std::env::temp_dir().join(format!("procgen3d-chromium-{}-{}", std::process::id(), args.len()));
    Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--use-gl=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--disable-quic",
            "--virtual-time-budget=30000",
            "--window-size=1400,1100",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("run chromium (Debian's package `chromium`)")
}

#[test]
#[ignore = "needs Debian's chromium; CI installs it and runs: cargo test --release -p procgen3d --test page -- --ignored"]
fn the_results_page_draws_every_3d_view_offline() {
    let dir = common::scratch("page", "eval");
    let out = Command::new(env!("CARGO_BIN_EXE_procgen3d"))
        .args([
            "--quiet",
            "eval",
            "--category",
            "cactus",
            "--limit",
            "2",
            "--mcts",
            "--baseline",
            "retrieval",
            "--page",
            "2",
            "--report",
        ])
        .arg(&dir)
        .current_dir(root())
        .output()
        .expect("run procgen3d eval");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let page = dir.join("index.html");
    let html = std::fs::read_to_string(&page).unwrap();
    // Two seeds × (ground truth, retrieval, w/o MCTS, w/ MCTS).
    let views = html.matches("<model-viewer ").count();
    assert_eq!(views, 8);
    assert!(
        !html.contains("src=\"http") && !html.contains("type=\"module\""),
        "the page must open offline"
    );

    let dom = chromium(&page, &["--dump-dom"]);
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains(&format!("data-drawn=\"{views}\"")),
        "not every view drew: {}",
        dom.lines()
            .find(|l| l.contains("id=\"status\""))
            .unwrap_or("no status line")
    );

    let shot = dir.join("shot.png");
    let run = chromium(&page, &[&format!("--screenshot={}", shot.display())]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let img = image::open(&shot).unwrap().to_rgb8();
    // The views' green cacti: many pixels well off grey.
    let green = img
        .pixels()
        .filter(|p| p[1] as i32 > p[0] as i32 + 40 && p[1] as i32 > p[2] as i32 + 40)
        .count();
    assert!(green > 20_000, "only {green} green pixels in the screenshot");
    let _ = std::fs::remove_dir_all(&dir);
}
