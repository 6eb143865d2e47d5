//! Decoder positions one at a time (push, save, roll back) at a shipped
//! model's shape, for profiling a step: `step_probe CATEGORY [POSITIONS] [K] [CONTEXT]`
//! (random weights of the shipped shape; K > 1 pushes K lanes at a time;
//! CONTEXT edges, 200 unless given, before the measured positions).

use procgen3d::nn::export::export;
use procgen3d::nn::{FloatModel, OwnedWorkspace};
use procgen3d_core::graph::Category;
use procgen3d_core::model::file::Provenance;
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let category = Category::from_name(args.first().map_or("pine", String::as_str))
        .ok_or_else(|| anyhow::anyhow!("unknown category"))?;
    let positions: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let k: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let err = |e: procgen3d_core::model::ModelError| anyhow::anyhow!("{e}");
    let config = procgen3d::train::run::default_config(category);
    let provenance = Provenance {
        seed_lo: 0,
        seed_hi: 0,
        steps: 0,
        commit: "probe",
    };
    let bytes = export(&FloatModel::random(category, config, 3), provenance)?;
    let model = Model::load(&bytes, Some(category)).map_err(err)?;
    let mut ws = OwnedWorkspace::new(&config, category);
    let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(err)?;
    let p = category.schema().tokens_per_edge();
    let edge: Vec<_> = (0..p)
        .map(|j| procgen3d_core::tokens::grammar::slot_range(category.schema(), j).map_or(0, |r| r.start))
        .collect();
    dec.encode(&vec![90u8; 128 * 128 * 4], &[]).map_err(err)?;
    let context: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(200);
    for _ in 0..context.min(config.max_edges as usize - 1) {
        dec.push_edge(&edge).map_err(err)?;
    }
    dec.mark();
    let mut pushes = procgen3d::bench::SiblingPushes::new(&config);
    // Ten rounds of POSITIONS / 10: the best and the median round, the best
    // being what interference on a shared machine leaves alone.
    let mut rates = Vec::new();
    for _ in 0..10 {
        let start = Instant::now();
        for _ in 0..positions / 10 / k {
            pushes.push(&mut dec, &edge, k).map_err(err)?;
        }
        rates.push((positions / 10 / k * k) as f64 / start.elapsed().as_secs_f64());
    }
    rates.sort_by(f64::total_cmp);
    println!(
        "{} K {k}: best {:.0} median {:.0} positions/s ({}), {} positions in",
        category.name(),
        rates[9],
        rates[5],
        dec.kernel().name(),
        dec.len()
    );
    Ok(())
}
