//! Plots as PNGs, drawn with `plotters` into a bitmap: a training log's
//! loss against the step, and an evaluation's Chamfer distance per seed
//! against retrieval's. Labels use the DejaVu Sans subset in
//! `assets/fonts/` (compiled in, so a plot looks the same on every machine,
//! with no system fonts).

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;
use std::sync::Once;

use anyhow::{anyhow, bail, Context, Result};
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;

/// The labels' font.
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans-subset.ttf");

/// Registers [`FONT`] as plotters' "sans-serif", once.
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in and valid; a failure would only leave
        // the plots without text, so it is not an error of the caller's.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Draws with `draw` into a `w × h` canvas and writes it as a PNG.
fn png(
    out: &Path,
    (w, h): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    register_font();
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present()
            .map_err(|e| anyhow!("{}: cannot draw the plot: {e}", out.display()))?;
    }
    let px: Vec<[u8; 3]> = buf.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    crate::imageio::write_rgb(out, w, h, &px)
}

/// plotters' errors as ours.
fn drawn<T, E: std::fmt::Debug>(r: std::result::Result<T, E>) -> Result<T> {
    r.map_err(|e| anyhow!("cannot draw the plot: {e:?}"))
}

/// The chart's legend at `at`, boxed, in both plots' style.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    at: SeriesLabelPosition,
) -> Result<()> {
    drawn(
        chart
            .configure_series_labels()
            .position(at)
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw(),
    )
}

/// A log-scale range around the positive values of `values`, padded.
fn log_range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return 0.1..10.0;
    }
    (lo / 1.3)..(hi * 1.3).max(lo * 1.5)
}

/// One row of `train.csv`: step, training loss, validation loss (NaN where
/// the step had no validation).
fn read_log(csv: &Path) -> Result<Vec<(f64, f64, f64)>> {
    let text = std::fs::read_to_string(csv).with_context(|| format!("cannot read {}", csv.display()))?;
    let mut rows = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() < 3 {
            continue;
        }
        let (Ok(s), Ok(l)) = (f[0].parse::<f64>(), f[1].parse::<f64>()) else {
            continue;
        };
        rows.push((s, l, f[2].parse::<f64>().unwrap_or(f64::NAN)));
    }
    Ok(rows)
}

/// The loss curve of a training log (`train.csv`: step, loss, val_loss, …):
/// training loss per step (grey), its 50-step running mean (blue) and
/// validation loss (red), against the step, on a log scale.
pub fn loss_curve(csv: &Path, out: &Path) -> Result<()> {
    let rows = read_log(csv)?;
    if rows.is_empty() {
        bail!("{}: no logged steps to plot", csv.display());
    }
    let steps = rows.first().map_or(0.0, |r| r.0)..rows.last().map_or(1.0, |r| r.0).max(1.0);
    // The y axis is ln(loss), labelled with the loss: ticks evenly spaced
    // in log scale at whatever range the losses span (plotters' own log
    // axis labels only a few round values).
    let losses = log_range(rows.iter().flat_map(|r| [r.1, r.2]));
    let losses = losses.start.ln()..losses.end.ln();
    let ln = |v: f64| v.max(1e-12).ln();
    let train: Vec<(f64, f64)> = rows.iter().map(|r| (r.0, ln(r.1))).collect();
    let mean: Vec<(f64, f64)> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let w = &rows[i.saturating_sub(49)..=i];
            (r.0, ln(w.iter().map(|x| x.1).sum::<f64>() / w.len() as f64))
        })
        .collect();
    let val: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.2.is_finite())
        .map(|r| (r.0, ln(r.2)))
        .collect();
    let name = csv.parent().map_or(String::new(), |p| p.display().to_string());
    png(out, (800, 450), |root| {
        drawn(root.fill(&WHITE))?;
        let mut chart = drawn(
            ChartBuilder::on(root)
                .caption(format!("training loss: {name}"), ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d(steps.clone(), losses.clone()),
        )?;
        drawn(
            chart
                .configure_mesh()
                .x_desc("optimiser step")
                .y_desc("loss, nats per slot (log scale)")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_labels(10)
                .y_label_formatter(&|v| format!("{:.2}", v.exp()))
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 15))
                .draw(),
        )?;
        let grey = RGBColor(185, 185, 185);
        drawn(chart.draw_series(LineSeries::new(train, grey)))?
            .label("training (per step)")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], grey));
        drawn(chart.draw_series(LineSeries::new(mean, BLUE.stroke_width(2))))?
            .label("training (50-step mean)")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        drawn(chart.draw_series(LineSeries::new(val.iter().copied(), RED.stroke_width(1))))?;
        drawn(chart.draw_series(val.iter().map(|&p| Circle::new(p, 4, RED.filled()))))?
            .label("validation")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, RED.filled()));
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
}

/// Colours of the methods in the per-seed plot, in table order.
const PALETTE: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// The per-seed plot of an evaluation (`results.csv`): every method's CD²
/// of a seed against retrieval's on the same seed, log-log, with the
/// diagonal where they are equal (below it: better than retrieval). Fails
/// if the file has no retrieval rows.
pub fn per_seed(csv: &Path, out: &Path) -> Result<()> {
    let text = std::fs::read_to_string(csv).with_context(|| format!("cannot read {}", csv.display()))?;
    let mut header = text.lines().next().unwrap_or("").split(',');
    let (Some(col_seed), Some(col_method), Some(col_cd)) = (
        header.clone().position(|c| c == "seed"),
        header.clone().position(|c| c == "method"),
        header.position(|c| c == "cd_sq"),
    ) else {
        bail!(
            "{}: not an eval results.csv (no seed, method and cd_sq columns)",
            csv.display()
        );
    };
    // method → seed → CD² ×10³, methods in the order they first appear.
    let mut order: Vec<String> = Vec::new();
    let mut by: BTreeMap<String, BTreeMap<u64, f64>> = BTreeMap::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (Some(seed), Some(method), Some(cd)) = (f.get(col_seed), f.get(col_method), f.get(col_cd)) else {
            continue;
        };
        let (Ok(seed), Ok(cd)) = (seed.parse::<u64>(), cd.parse::<f64>()) else {
            continue;
        };
        if !order.iter().any(|m| m == method) {
            order.push(method.to_string());
        }
        by.entry(method.to_string()).or_default().insert(seed, cd * 1e3);
    }
    let Some(retrieval) = by.get("retrieval") else {
        bail!("{}: no retrieval rows to compare against", csv.display());
    };
    let series: Vec<(String, Vec<(f64, f64)>)> = order
        .iter()
        .filter(|m| *m != "retrieval")
        .map(|m| {
            let pts = by[m]
                .iter()
                .filter_map(|(s, &y)| retrieval.get(s).map(|&x| (x, y)))
                .collect();
            (m.clone(), pts)
        })
        .collect();
    let range = log_range(series.iter().flat_map(|(_, p)| p.iter().flat_map(|&(x, y)| [x, y])));
    let seeds = retrieval.len();
    png(out, (640, 600), |root| {
        drawn(root.fill(&WHITE))?;
        let mut chart = drawn(
            ChartBuilder::on(root)
                .caption(
                    format!("CD² per seed against retrieval ({seeds} seeds)"),
                    ("sans-serif", 19),
                )
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d(range.clone().log_scale(), range.clone().log_scale()),
        )?;
        drawn(
            chart
                .configure_mesh()
                .x_desc("retrieval CD² ×10³ (log scale)")
                .y_desc("method CD² ×10³ (log scale)")
                .x_label_formatter(&|v| format!("{v}"))
                .y_label_formatter(&|v| format!("{v}"))
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 15))
                .draw(),
        )?;
        drawn(chart.draw_series(LineSeries::new(
            [(range.start, range.start), (range.end, range.end)],
            BLACK.mix(0.6),
        )))?
        .label("equal to retrieval (below: better)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.6)));
        for (i, (name, pts)) in series.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            let below = pts.iter().filter(|(x, y)| y < x).count();
            drawn(chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.mix(0.75).filled()))))?
                .label(format!("{name} ({below} of {} below)", pts.len()))
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("procgen3d-plot-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn pixels(path: &Path) -> image::RgbImage {
        image::open(path).unwrap().to_rgb8()
    }

    fn has(img: &image::RgbImage, f: impl Fn(&image::Rgb<u8>) -> bool) -> usize {
        img.pixels().filter(|p| f(p)).count()
    }

    #[test]
    fn the_loss_curve_has_its_series_and_its_labels() {
        let dir = scratch("loss");
        let csv = dir.join("train.csv");
        let mut text = String::from("step,loss,val_loss,lr,grad_norm,seq_per_s,elapsed_s\n");
        for s in 1..=400 {
            let loss = 3.0 / (1.0 + s as f64 / 40.0) + 0.05 * ((s * 7919) % 13) as f64 / 13.0;
            let val = if s % 50 == 0 {
                format!("{:.4}", loss * 0.9)
            } else {
                "NaN".into()
            };
            text.push_str(&format!("{s},{loss:.5},{val},0.001,1.0,50,1\n"));
        }
        std::fs::write(&csv, text).unwrap();
        let out = dir.join("loss.png");
        loss_curve(&csv, &out).unwrap();
        let img = pixels(&out);
        assert_eq!(img.dimensions(), (800, 450));
        let red = has(&img, |p| p[0] > 200 && p[1] < 60 && p[2] < 60);
        let blue = has(&img, |p| p[2] > 200 && p[0] < 60 && p[1] < 60);
        let dark = has(&img, |p| p[0] < 80 && p[1] < 80 && p[2] < 80);
        assert!(red > 50 && blue > 200, "validation {red}, mean {blue} pixels");
        assert!(dark > 1000, "axes and labels: {dark} dark pixels");
        // A log with nothing in it is an error, not an empty picture.
        std::fs::write(&csv, "step,loss,val_loss\n").unwrap();
        assert!(loss_curve(&csv, &out).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_per_seed_plot_needs_retrieval_and_draws_each_method() {
        let dir = scratch("seeds");
        let csv = dir.join("results.csv");
        let mut text = String::from("seed,method,cd_sq,cd\n");
        for s in 0..30u64 {
            let r = 0.001 * (1.0 + s as f64 / 10.0);
            text.push_str(&format!("{s},retrieval,{r:.6},0\n{s},w/ MCTS,{:.6},0\n", r * 0.8));
        }
        std::fs::write(&csv, &text).unwrap();
        let out = dir.join("seeds.png");
        per_seed(&csv, &out).unwrap();
        let img = pixels(&out);
        // The first palette colour (red) marks the one method.
        assert!(has(&img, |p| p[0] > 180 && p[1] < 90 && p[2] < 90) > 100);
        std::fs::write(&csv, text.replace("retrieval", "prior")).unwrap();
        let err = per_seed(&csv, &out).unwrap_err().to_string();
        assert!(err.contains("no retrieval rows"), "{err}");
        std::fs::write(&csv, "a,b\n1,2\n").unwrap();
        assert!(per_seed(&csv, &out).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
