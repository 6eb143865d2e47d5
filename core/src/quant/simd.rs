//! The dot-product kernels: `dot_rows` computes the exact int32 dot
//! products of up to four consecutive weight rows with one int8 activation
//! vector. The scalar loop is the reference; the x86-64 kernels are small
//! `unsafe` blocks behind run-time feature checks, and the tests compare them
//! with the scalar one bit for bit.

use super::{Kernel, QMatrix};

/// Dots rows `r..r + n` (n ≤ 4) of `w` with `x` into `acc[..n]`.
pub fn dot_rows(kernel: Kernel, w: &QMatrix<'_>, r: usize, n: usize, x: &[i8], acc: &mut [i32; 4]) {
    let cols = x.len();
    #[cfg(target_arch = "x86_64")]
    {
        let simd_cols = cols / 32 * 32;
        if simd_cols > 0 && n == 4 && kernel.available() {
            match kernel {
                Kernel::Avx2 => {
                    x86::avx2_rows4(w, r, x, simd_cols, acc);
                    tail(w, r, n, x, simd_cols, acc);
                    return;
                }
                Kernel::Vnni => {
                    x86::vnni_rows4(w, r, x, simd_cols, acc);
                    tail(w, r, n, x, simd_cols, acc);
                    return;
                }
                Kernel::Scalar => {}
            }
        }
    }
    let _ = kernel;
    *acc = [0; 4];
    tail(w, r, n, x, 0, acc);
}

/// Scalar dots over columns `from..`, added to `acc`.
fn tail(w: &QMatrix<'_>, r: usize, n: usize, x: &[i8], from: usize, acc: &mut [i32; 4]) {
    let cols = x.len();
    for (k, a) in acc.iter_mut().enumerate().take(n) {
        let row = &w.data[(r + k) * w.cols..(r + k) * w.cols + cols];
        let mut s = 0i32;
        for (wb, xb) in row[from..].iter().zip(&x[from..]) {
            s += (*wb as i8 as i32) * (*xb as i32);
        }
        *a += s;
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use core::arch::x86_64::*;

    use super::QMatrix;

    fn hsum(v: __m256i) -> i32 {
        let mut out = [0i32; 8];
        // SAFETY: storing a 256-bit vector into a 32-byte array.
        unsafe { _mm256_storeu_si256(out.as_mut_ptr() as *mut __m256i, v) };
        out.iter().fold(0i32, |a, b| a.wrapping_add(*b))
    }

    /// AVX2: |w| (u8) × sign(w)·x (i8) with `maddubs` (pair sums ≤ 32 512,
    /// so no saturation), widened with `madd` by ones.
    pub fn avx2_rows4(w: &QMatrix<'_>, r: usize, x: &[i8], cols: usize, acc: &mut [i32; 4]) {
        // SAFETY: the caller checked AVX2 at run time; every load reads 32
        // bytes inside `x[..cols]` or inside row `r + k` of `w.data` (cols is
        // a multiple of 32 and at most the row length).
        unsafe { avx2_impl(w, r, x, cols, acc) }
    }

    #[target_feature(enable = "avx2")]
    unsafe fn avx2_impl(w: &QMatrix<'_>, r: usize, x: &[i8], cols: usize, acc: &mut [i32; 4]) {
        let ones = _mm256_set1_epi16(1);
        let mut sums = [_mm256_setzero_si256(); 4];
        let mut j = 0;
        while j < cols {
            let xv = unsafe { _mm256_loadu_si256(x.as_ptr().add(j) as *const __m256i) };
            for (k, s) in sums.iter_mut().enumerate() {
                let p = unsafe { w.data.as_ptr().add((r + k) * w.cols + j) } as *const __m256i;
                let wv = unsafe { _mm256_loadu_si256(p) };
                let aw = _mm256_sign_epi8(wv, wv); // |w| (−128 stays 0x80 = 128 as u8)
                let sx = _mm256_sign_epi8(xv, wv); // x·sign(w)
                let prod = _mm256_maddubs_epi16(aw, sx);
                *s = _mm256_add_epi32(*s, _mm256_madd_epi16(prod, ones));
            }
            j += 32;
        }
        for k in 0..4 {
            acc[k] = hsum(sums[k]);
        }
    }

    /// VNNI: `vpdpbusd` of (x + 128) as u8 with w as i8, minus 128·rowsum(w).
    pub fn vnni_rows4(w: &QMatrix<'_>, r: usize, x: &[i8], cols: usize, acc: &mut [i32; 4]) {
        let f = super::super::cpu::features();
        // SAFETY: the caller checked vnni256 at run time (one of the two
        // encodings is present); loads are in bounds as for AVX2.
        unsafe {
            if f.avx_vnni {
                vnni_vex(w, r, x, cols, acc)
            } else {
                vnni_evex(w, r, x, cols, acc)
            }
        }
        // The offset added 128·Σ_{j<cols} w_rj; remove it (row sums over the
        // SIMD part only, the scalar tail adds its own exact products).
        for (k, a) in acc.iter_mut().enumerate() {
            let row = &w.data[(r + k) * w.cols..(r + k) * w.cols + cols];
            let part: i32 = if cols == w.cols && w.rowsum.len() > r + k {
                w.rowsum.i32(r + k)
            } else {
                row.iter().map(|&b| b as i8 as i32).sum()
            };
            *a = a.wrapping_sub(part.wrapping_mul(128));
        }
    }

    #[target_feature(enable = "avx2,avxvnni")]
    unsafe fn vnni_vex(w: &QMatrix<'_>, r: usize, x: &[i8], cols: usize, acc: &mut [i32; 4]) {
        let off = _mm256_set1_epi8(-128);
        let mut sums = [_mm256_setzero_si256(); 4];
        let mut j = 0;
        while j < cols {
            let xv = unsafe { _mm256_loadu_si256(x.as_ptr().add(j) as *const __m256i) };
            let xu = _mm256_xor_si256(xv, off); // x + 128 as u8
            for (k, s) in sums.iter_mut().enumerate() {
                let p = unsafe { w.data.as_ptr().add((r + k) * w.cols + j) } as *const __m256i;
                let wv = unsafe { _mm256_loadu_si256(p) };
                *s = _mm256_dpbusd_avx_epi32(*s, xu, wv);
            }
            j += 32;
        }
        for k in 0..4 {
            acc[k] = hsum(sums[k]);
        }
    }

    #[target_feature(enable = "avx2,avx512f,avx512vl,avx512vnni")]
    unsafe fn vnni_evex(w: &QMatrix<'_>, r: usize, x: &[i8], cols: usize, acc: &mut [i32; 4]) {
        let off = _mm256_set1_epi8(-128);
        let mut sums = [_mm256_setzero_si256(); 4];
        let mut j = 0;
        while j < cols {
            let xv = unsafe { _mm256_loadu_si256(x.as_ptr().add(j) as *const __m256i) };
            let xu = _mm256_xor_si256(xv, off);
            for (k, s) in sums.iter_mut().enumerate() {
                let p = unsafe { w.data.as_ptr().add((r + k) * w.cols + j) } as *const __m256i;
                let wv = unsafe { _mm256_loadu_si256(p) };
                *s = _mm256_dpbusd_epi32(*s, xu, wv);
            }
            j += 32;
        }
        for k in 0..4 {
            acc[k] = hsum(sums[k]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{gemv, quantize, quantize_range, row_sum, Kernel, Le32, QMatrix};
    use crate::rng::Rng;

    #[test]
    fn simd_kernels_equal_scalar_bit_for_bit() {
        let mut rng = Rng::new(3);
        for &(rows, cols) in &[(4usize, 32usize), (8, 64), (13, 100), (64, 256), (7, 31), (256, 1024)] {
            let mut data = [0u8; 256 * 1024];
            let data = &mut data[..rows * cols];
            for b in data.iter_mut() {
                *b = rng.next_u32() as u8; // includes −128
            }
            let mut scales = [0u8; 1024];
            let mut rowsum = [0u8; 1024];
            for r in 0..rows {
                scales[4 * r..4 * r + 4].copy_from_slice(&(0.001 + rng.f32() * 0.01).to_le_bytes());
                rowsum[4 * r..4 * r + 4].copy_from_slice(&row_sum(data, cols, r).to_le_bytes());
            }
            let w = QMatrix {
                rows,
                cols,
                data,
                scales: Le32(&scales[..4 * rows]),
                rowsum: Le32(&rowsum[..4 * rows]),
            };
            let mut xs = [0f32; 1024];
            for v in xs.iter_mut().take(cols) {
                *v = rng.f32() * 2.0 - 1.0;
            }
            // Both activation codes: absmax, and the range code (with an
            // offset) on a one-sided vector like a GELU output.
            for range in [false, true] {
                let mut qx = [0i8; 1024];
                let q = if range {
                    for v in xs.iter_mut().take(cols) {
                        *v = *v * 1.5 + 1.3;
                    }
                    quantize_range(&xs[..cols], &mut qx)
                } else {
                    quantize(&xs[..cols], &mut qx)
                };
                assert_eq!(q.offset != 0.0, range);
                let mut reference = [0f32; 256];
                gemv(Kernel::Scalar, &w, &q, None, &mut reference[..rows]);
                for kernel in [Kernel::Avx2, Kernel::Vnni] {
                    if !kernel.available() {
                        continue;
                    }
                    let mut y = [0f32; 256];
                    gemv(kernel, &w, &q, None, &mut y[..rows]);
                    for (a, b) in y[..rows].iter().zip(&reference[..rows]) {
                        assert_eq!(
                            a.to_bits(),
                            b.to_bits(),
                            "{} {rows}x{cols} range {range}",
                            kernel.name()
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn quantize_handles_zero_and_extremes() {
        let mut q = [0i8; 4];
        let v = quantize(&[0.0; 4], &mut q);
        assert_eq!(v.scale, 0.0);
        let v = quantize(&[1.0, -2.0, 0.5, f32::NAN], &mut q);
        assert!(v.scale.is_finite());
        let v = quantize(&[1.0, -2.0, 0.5, 2.0], &mut q);
        assert_eq!(v.values, &[64, -127, 32, 127]);
    }
}
