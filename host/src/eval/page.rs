//! The report's results page, `index.html`: the table, and for the first
//! seeds the input, the ground truth and each method's asset as
//! interactive 3D (Google's `<model-viewer>`, whose UMD build — three.js
//! bundled, a classic script — is written beside the page). Every picture and
//! GLB is embedded as a data URI, so the page opens offline from `file://`,
//! where a browser lets a page neither fetch sibling files nor import
//! modules.
//!
//! The page checks itself: when a view has loaded, it renders it to a PNG
//! (`toBlob`) and counts the pixels that differ from the background; the
//! status line says how many of the views drew something, and
//! `<body data-drawn="N">` records it for the headless-browser test.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;

/// The viewer, from npm (`tools/viewer/update.sh`; Apache-2.0, licence in
/// `assets/viewer/`).
static VIEWER: &[u8] = include_bytes!("../../assets/viewer/model-viewer-umd.min.js");

/// The viewer's file name beside the page.
pub const VIEWER_FILE: &str = "model-viewer-umd.min.js";

/// One seed of the page.
pub struct PageSeed {
    /// The seed.
    pub seed: u64,
    /// The input picture, PNG.
    pub input_png: Vec<u8>,
    /// Ground truth, then each method's asset, GLB, with their captions.
    pub assets: Vec<(String, Vec<u8>)>,
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(ABC[(n >> shift & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Text as HTML.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A Markdown table (as [`super::table`] writes it) as an HTML table.
fn html_table(markdown: &str) -> String {
    let mut html = String::from("<table>\n");
    let rows: Vec<&str> = markdown.lines().filter(|l| l.starts_with('|')).collect();
    for (i, row) in rows.iter().enumerate() {
        if i == 1 && row.contains("---") {
            continue;
        }
        let cells: Vec<&str> = row.trim().trim_matches('|').split('|').map(str::trim).collect();
        let tag = if i == 0 { "th" } else { "td" };
        html.push_str("<tr>");
        for c in cells {
            let c = escape(&c.replace("**", "").replace('`', ""));
            let _ = write!(html, "<{tag}>{c}</{tag}>");
        }
        html.push_str("</tr>\n");
    }
    html.push_str("</table>\n");
    html
}

/// Checks each view once it has loaded and keeps the status line current.
const SCRIPT: &str = r#"
const views = [...document.querySelectorAll('model-viewer')];
const status = document.getElementById('status');
let drawn = 0, done = 0;
function report() {
  const left = views.length - done;
  status.textContent = `3D views drawn: ${drawn} of ${views.length}` + (left ? ` (${left} not yet: a view draws when it scrolls into sight)` : '');
  if (!left) document.body.dataset.drawn = String(drawn);
}
async function check(view) {
  // Two frames, so that the view has rendered, then its pixels.
  await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
  const bitmap = await createImageBitmap(await view.toBlob({ mimeType: 'image/png' }));
  const canvas = new OffscreenCanvas(bitmap.width, bitmap.height);
  const g = canvas.getContext('2d');
  g.drawImage(bitmap, 0, 0);
  const px = g.getImageData(0, 0, bitmap.width, bitmap.height).data;
  let differ = 0;
  for (let i = 0; i < px.length; i += 4) {
    const d = Math.abs(px[i] - px[0]) + Math.abs(px[i + 1] - px[1]) + Math.abs(px[i + 2] - px[2]) + Math.abs(px[i + 3] - px[3]);
    if (d > 24) differ++;
  }
  return differ > 0.002 * (px.length / 4);
}
// A view counts as drawn once its rendered pixels differ from its
// background; it is checked when the model first shows (`model-visibility`),
// then again a few times, since the first frames may still be blank.
for (const view of views) {
  let settled = false;
  const settle = ok => { if (settled) return; settled = true; if (ok) drawn++; done++; report(); };
  view.addEventListener('model-visibility', async e => {
    if (!e.detail.visible) return;
    for (let attempt = 0; attempt < 8 && !settled; attempt++) {
      try { if (await check(view)) { settle(true); return; } } catch (err) { console.error(err); }
      await new Promise(r => setTimeout(r, 250));
    }
    settle(false);
  });
  view.addEventListener('error', () => settle(false));
}
report();
"#;

/// Writes `index.html` and the viewer into `dir`.
pub fn write(dir: &Path, title: &str, intro: &str, table_md: &str, seeds: &[&PageSeed]) -> Result<()> {
    let mut html = String::new();
    let _ = write!(
        html,
        r#"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<script src="{VIEWER_FILE}"></script>
<style>
body {{ font-family: sans-serif; margin: 24px; color: #222; }}
table {{ border-collapse: collapse; margin: 12px 0; }}
td, th {{ border: 1px solid #ccc; padding: 3px 8px; text-align: right; }}
th:first-child, td:first-child {{ text-align: left; }}
.seed {{ display: flex; flex-wrap: wrap; gap: 10px; margin-bottom: 18px; }}
.cell {{ width: 240px; text-align: center; font-size: 14px; }}
.cell img, model-viewer {{ width: 240px; height: 240px; background: #eef0f3; display: block; }}
.cell img {{ image-rendering: pixelated; }}
#status {{ font-weight: bold; }}
</style>
</head>
<body>
<h1>{title}</h1>
<p>{intro}</p>
{table}
<p id="status">3D views drawn: 0 of 0</p>
<p>Drag to turn an asset, scroll to zoom. Each view is the asset the method decoded, in the canonical camera's frame.</p>
"#,
        title = escape(title),
        intro = escape(intro),
        table = html_table(table_md),
    );
    for s in seeds {
        let _ = write!(html, "<h2>Seed {}</h2>\n<div class=\"seed\">\n", s.seed);
        let _ = writeln!(
            html,
            "<div class=\"cell\"><img alt=\"input\" src=\"data:image/png;base64,{}\">input</div>",
            base64(&s.input_png)
        );
        for (caption, glb) in &s.assets {
            let _ = writeln!(
                html,
                "<div class=\"cell\"><model-viewer src=\"data:model/gltf-binary;base64,{}\" alt=\"{c}\" camera-controls auto-rotate shadow-intensity=\"0.6\" exposure=\"1.1\" interaction-prompt=\"none\"></model-viewer>{c}</div>",
                base64(glb),
                c = escape(caption)
            );
        }
        html.push_str("</div>\n");
    }
    let _ = write!(html, "<script>{SCRIPT}</script>\n</body>\n</html>\n");
    std::fs::create_dir_all(dir)?;
    crate::fsio::write_atomic(&dir.join(VIEWER_FILE), VIEWER)?;
    crate::fsio::write_atomic(&dir.join("index.html"), html.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_is_rfc_4648() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn the_table_becomes_html() {
        let md = "| method | CD² |\n|---|---|\n| **w/ MCTS** | 1.2 |\n";
        let html = html_table(md);
        assert!(html.contains("<th>method</th><th>CD²</th>"), "{html}");
        assert!(html.contains("<td>w/ MCTS</td><td>1.2</td>"), "{html}");
        assert!(!html.contains("---"));
    }
}
