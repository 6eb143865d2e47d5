//! int8 GEMV throughput at one matrix shape, one lane or K lanes
//! (`gemm_lanes`): `gemv_probe ROWS COLS [K] [SECONDS]` — what a decoder
//! step's short rows cost against the bench's 256 × 1024.

use procgen3d_core::quant::{gemm_lanes, gemv, quantize, row_sum, Code, Kernel, Le32, QMatrix};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|s| s.parse().ok()).collect();
    let (rows, cols) = (
        args.first().copied().unwrap_or(576),
        args.get(1).copied().unwrap_or(192),
    );
    let k = args.get(2).copied().unwrap_or(1).max(1);
    let secs = args.get(3).copied().unwrap_or(2) as f64;
    let data: Vec<u8> = (0..rows * cols).map(|i| ((i * 7919 + 13) % 255) as u8).collect();
    let rowsum: Vec<u8> = (0..rows).flat_map(|r| row_sum(&data, cols, r).to_le_bytes()).collect();
    let scales: Vec<u8> = (0..rows).flat_map(|_| 0.01f32.to_le_bytes()).collect();
    let w = QMatrix::new(rows, cols, &data, Le32(&scales), Le32(&rowsum)).map_err(|e| anyhow::anyhow!("{e}"))?;
    let x: Vec<f32> = (0..cols).map(|i| ((i * 31) % 17) as f32 - 8.0).collect();
    let mut qx = vec![0i8; cols];
    let code = Code::of(&quantize(&x, &mut qx));
    let xs: Vec<i8> = (0..k).flat_map(|_| qx.iter().copied()).collect();
    let mut q1 = qx.clone();
    let q = quantize(&x, &mut q1);
    let codes = vec![code; k];
    let mut ys = vec![0f32; rows * k];
    let kernel = Kernel::detect();
    // Ten rounds of `SECONDS / 10`: the best and the median round, the
    // best being what interference on a shared machine leaves alone.
    let mut rates = Vec::new();
    for _ in 0..10 {
        let start = Instant::now();
        let mut calls = 0u64;
        while start.elapsed().as_secs_f64() < secs / 10.0 {
            for _ in 0..20 {
                if k == 1 {
                    gemv(kernel, &w, &q, None, &mut ys);
                } else {
                    gemm_lanes(kernel, &w, &xs, cols, &codes, None, &mut ys, 0, rows);
                }
            }
            calls += 20;
        }
        rates.push((calls * (rows * cols * k) as u64) as f64 / start.elapsed().as_secs_f64() / 1e9);
    }
    rates.sort_by(f64::total_cmp);
    println!(
        "{rows}x{cols} K {k}: best {:.1} median {:.1} GMAC/s ({}), y0 {}",
        rates[9],
        rates[5],
        kernel.name(),
        ys[0]
    );
    Ok(())
}
