//! The eval report's results page in a real browser: headless Chromium
//! (Debian's `chromium`, WebGL through SwiftShader) opens `index.html` from
//! `file://`, every 3D view loads its embedded GLB and draws it (the page
//! counts each view whose rendered pixels differ from its background), and
//! a screenshot of the page is not blank.

mod common;

use std::path::Path;
use std::process::Command;

use common::root;

/// Runs headless Chromium on `page` with `args` (a fresh profile named by
/// `run`, no network chatter, software WebGL), waiting up to 60 s of
/// virtual time.
fn chromium(page: &Path, args: &[&str], run: &str) -> std::process::Output {
    let profile = std::env::temp_dir().join(format!("procgen3d-chromium-{}-{run}", std::process::id()));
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
            "--virtual-time-budget=60000",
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

    // SwiftShader on a busy two-core machine can leave views unloaded when
    // the virtual-time budget runs out (CI saw 1 of 8 once, every view the
    // run before): a page that draws them all in one of three fresh
    // browsers passes; a page that cannot draw them fails all three.
    let drawn = format!("data-drawn=\"{views}\"");
    let mut status = String::new();
    let ok = (0..3).any(|attempt| {
        let dom = chromium(&page, &["--dump-dom"], &format!("dom{attempt}"));
        let dom = String::from_utf8_lossy(&dom.stdout);
        status = dom
            .lines()
            .find(|l| l.contains("id=\"status\""))
            .unwrap_or("no status line")
            .to_string();
        let ok = dom.contains(&drawn);
        if !ok {
            eprintln!("try {attempt}: {status}");
        }
        ok
    });
    assert!(ok, "not every view drew in three tries: {status}");

    let shot = dir.join("shot.png");
    let run = chromium(&page, &[&format!("--screenshot={}", shot.display())], "shot");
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
