//! The loss curve of a training log as a PNG: training loss (grey, and its
//! 50-step running mean in blue) and validation loss (red dots) against the
//! step, on a log-free linear scale from 0 to the largest loss.

use std::path::Path;

use anyhow::{Context, Result};

/// Reads `train.csv` (step, loss, val_loss, …) and writes the plot.
pub fn loss_curve(csv: &Path, out: &Path) -> Result<()> {
    let text = std::fs::read_to_string(csv).with_context(|| format!("cannot read {}", csv.display()))?;
    let mut rows: Vec<(f32, f32, f32)> = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() < 3 {
            continue;
        }
        let (Ok(s), Ok(l)) = (f[0].parse::<f32>(), f[1].parse::<f32>()) else {
            continue;
        };
        rows.push((s, l, f[2].parse::<f32>().unwrap_or(f32::NAN)));
    }
    let (w, h) = (640u32, 360u32);
    let mut px = vec![[255u8; 3]; (w * h) as usize];
    if rows.is_empty() {
        return crate::imageio::write_rgb(out, w, h, &px);
    }
    let max_step = rows.iter().map(|r| r.0).fold(1.0, f32::max);
    let max_loss = rows.iter().map(|r| r.1).filter(|v| v.is_finite()).fold(1e-3, f32::max) * 1.05;
    let (x0, y0, x1, y1) = (40.0, 10.0, w as f32 - 10.0, h as f32 - 30.0);
    let to_px = |s: f32, l: f32| {
        (
            (x0 + (x1 - x0) * s / max_step) as i32,
            (y1 - (y1 - y0) * (l / max_loss).clamp(0.0, 1.0)) as i32,
        )
    };
    let mut dot = |x: i32, y: i32, c: [u8; 3], r: i32| {
        for dy in -r..=r {
            for dx in -r..=r {
                let (xx, yy) = (x + dx, y + dy);
                if xx >= 0 && yy >= 0 && (xx as u32) < w && (yy as u32) < h {
                    px[(yy as u32 * w + xx as u32) as usize] = c;
                }
            }
        }
    };
    // Axes.
    for x in x0 as i32..x1 as i32 {
        dot(x, y1 as i32, [0, 0, 0], 0);
    }
    for y in y0 as i32..=y1 as i32 {
        dot(x0 as i32, y, [0, 0, 0], 0);
    }
    // Gridlines every unit of loss.
    let mut g = 1.0;
    while g < max_loss {
        let (_, y) = to_px(0.0, g);
        for x in (x0 as i32..x1 as i32).step_by(4) {
            dot(x, y, [200, 200, 200], 0);
        }
        g += 1.0;
    }
    let mut mean = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        let (x, y) = to_px(r.0, r.1);
        dot(x, y, [170, 170, 170], 0);
        let lo = i.saturating_sub(49);
        let m = rows[lo..=i].iter().map(|r| r.1).sum::<f32>() / (i - lo + 1) as f32;
        mean.push(to_px(r.0, m));
    }
    for (x, y) in mean {
        dot(x, y, [30, 80, 200], 1);
    }
    for r in rows.iter().filter(|r| r.2.is_finite()) {
        let (x, y) = to_px(r.0, r.2);
        dot(x, y, [220, 30, 30], 3);
    }
    crate::imageio::write_rgb(out, w, h, &px)
}
