//! `matrixmultiply` against `gemm` (faer's) on the trainer's GEMM shapes,
//! one thread, best of five interleaved runs: the measurement behind the
//! trainer's choice (see BENCHMARKS.md).

use std::time::Instant;

/// `c = a·b`, row-major, through matrixmultiply.
fn mm(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], c: &mut [f32]) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    // SAFETY: the assertion keeps every strided access inside the slices.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            k as isize,
            1,
            b.as_ptr(),
            n as isize,
            1,
            0.0,
            c.as_mut_ptr(),
            n as isize,
            1,
        )
    }
}

/// `c = a·b`, row-major, through gemm.
fn gg(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], c: &mut [f32]) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    // SAFETY: as above; `read_dst` false, so `c` is only written.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.as_ptr(),
            1,
            k as isize,
            b.as_ptr(),
            1,
            n as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

fn main() {
    // (positions, in, out) of the trainer: attention products (k = head
    // width 32), Wo, Wqkv, W1, W2, and a whole batch stacked.
    for &(m, k, n) in &[
        (104, 32, 104),
        (128, 128, 128),
        (128, 128, 384),
        (128, 128, 512),
        (128, 512, 128),
        (2048, 128, 512),
    ] {
        let a: Vec<f32> = (0..m * k).map(|i| (i % 7) as f32 * 0.1).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i % 5) as f32 * 0.1).collect();
        let mut c = vec![0.0f32; m * n];
        let reps = (200_000_000 / (m * k * n)).max(3);
        let (mut t1, mut t2) = (f64::MAX, f64::MAX);
        for _ in 0..5 {
            let s = Instant::now();
            for _ in 0..reps {
                mm(m, k, n, &a, &b, &mut c);
            }
            t1 = t1.min(s.elapsed().as_secs_f64());
            let s = Instant::now();
            for _ in 0..reps {
                gg(m, k, n, &a, &b, &mut c);
            }
            t2 = t2.min(s.elapsed().as_secs_f64());
        }
        let flops = 2.0 * (m * k * n * reps) as f64;
        println!(
            "{m}x{k}x{n}: matrixmultiply {:.1} GFLOP/s, gemm {:.1} GFLOP/s, gemm speed-up {:.2}",
            flops / t1 / 1e9,
            flops / t2 / 1e9,
            t1 / t2
        );
    }
}
