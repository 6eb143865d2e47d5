//! AVX2 twins of the activation codes' loops ([`super::quantize`],
//! [`super::quantize_range`]): the vector's extent (its largest |x|, or its
//! minimum and maximum) and the codes themselves, eight values at a time.
//! Every step is exact — a maximum or minimum does not depend on the order
//! it is taken in, and each code is the scalar [`super::code`]'s arithmetic
//! lane by lane — so the results are the scalar loops' bit for bit
//! (`every_kernel_codes_as_the_scalar_loops`). A decoder step codes a
//! vector before each of its matrix products, and the scalar loops, which
//! the compiler cannot turn into vector code (the folds' order, the clamps'
//! NaN rules), cost about a tenth of it.

use super::Kernel;

/// The largest |x| over `x` (NaN ignored, 0 for none), as
/// `quantize`'s fold gives it.
pub fn amax(kernel: Kernel, x: &[f32]) -> f32 {
    let mut m = 0.0f32;
    #[cfg(target_arch = "x86_64")]
    let done = if kernel.with_avx2() { x86::amax(x, &mut m) } else { 0 };
    #[cfg(not(target_arch = "x86_64"))]
    let (done, _) = (0, kernel);
    for v in &x[done..] {
        if v.abs() > m {
            m = v.abs();
        }
    }
    m
}

/// The minimum and maximum of `x` and whether every value is finite, as
/// `quantize_range`'s fold gives them (only used when all are finite, where
/// either order gives the same values).
pub fn extent(kernel: Kernel, x: &[f32]) -> (f32, f32, bool) {
    let (mut lo, mut hi, mut finite) = (f32::INFINITY, f32::NEG_INFINITY, true);
    #[cfg(target_arch = "x86_64")]
    let done = if kernel.with_avx2() {
        x86::extent(x, &mut lo, &mut hi, &mut finite)
    } else {
        0
    };
    #[cfg(not(target_arch = "x86_64"))]
    let (done, _) = (0, kernel);
    for &v in &x[done..] {
        finite &= v.is_finite();
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo, hi, finite)
}

/// `out[i] = code((x[i] − offset) · inv)` over the shorter of the two
/// (with `offset` 0 this is `code(x[i] · inv)`: `x − 0 = x` for every x,
/// −0 and NaN included).
pub fn encode(kernel: Kernel, x: &[f32], offset: f32, inv: f32, out: &mut [i8]) {
    let n = x.len().min(out.len());
    #[cfg(target_arch = "x86_64")]
    let done = if kernel.with_avx2() {
        x86::encode(&x[..n], offset, inv, &mut out[..n])
    } else {
        0
    };
    #[cfg(not(target_arch = "x86_64"))]
    let (done, _) = (0, kernel);
    for (o, v) in out[done..n].iter_mut().zip(&x[done..n]) {
        *o = super::code((v - offset) * inv);
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use core::arch::x86_64::*;

    /// Folds the whole groups of eight of `x` into `m` (see
    /// [`super::amax`]); returns how many values it did. The caller has
    /// checked AVX2.
    pub fn amax(x: &[f32], m: &mut f32) -> usize {
        let whole = x.len() / 8 * 8;
        if whole > 0 {
            // SAFETY: AVX2 was checked by the caller; loads at i + 8 ≤ whole
            // ≤ x.len().
            *m = unsafe { amax_avx2(&x[..whole]) };
        }
        whole
    }

    #[target_feature(enable = "avx2")]
    unsafe fn amax_avx2(x: &[f32]) -> f32 {
        let abs = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
        let mut m = _mm256_setzero_ps();
        for group in x.chunks_exact(8) {
            // SAFETY: the group is eight floats.
            let v = _mm256_and_ps(unsafe { _mm256_loadu_ps(group.as_ptr()) }, abs);
            // `max(a, b)` returns b where either is NaN: a NaN |x| leaves m,
            // as the scalar `|x| > m` test does.
            m = _mm256_max_ps(v, m);
        }
        let mut lanes = [0.0f32; 8];
        // SAFETY: a store of eight floats into eight floats.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), m) };
        lanes.iter().fold(0.0f32, |m, &v| if v > m { v } else { m })
    }

    /// Folds the whole groups of eight of `x` into `lo`, `hi` and `finite`
    /// (see [`super::extent`]); returns how many values it did. The caller
    /// has checked AVX2.
    pub fn extent(x: &[f32], lo: &mut f32, hi: &mut f32, finite: &mut bool) -> usize {
        let whole = x.len() / 8 * 8;
        if whole > 0 {
            // SAFETY: AVX2 was checked by the caller; loads at i + 8 ≤ whole.
            let (l, h, f) = unsafe { extent_avx2(&x[..whole]) };
            (*lo, *hi, *finite) = (l, h, f);
        }
        whole
    }

    #[target_feature(enable = "avx2")]
    unsafe fn extent_avx2(x: &[f32]) -> (f32, f32, bool) {
        let exponent = _mm256_set1_epi32(0x7f80_0000);
        let (mut lo, mut hi) = (_mm256_set1_ps(f32::INFINITY), _mm256_set1_ps(f32::NEG_INFINITY));
        let mut bad = _mm256_setzero_si256();
        for group in x.chunks_exact(8) {
            // SAFETY: the group is eight floats.
            let v = unsafe { _mm256_loadu_ps(group.as_ptr()) };
            // Non-finite: every exponent bit set (±∞ and NaN).
            let e = _mm256_and_si256(_mm256_castps_si256(v), exponent);
            bad = _mm256_or_si256(bad, _mm256_cmpeq_epi32(e, exponent));
            lo = _mm256_min_ps(v, lo);
            hi = _mm256_max_ps(v, hi);
        }
        let (mut l, mut h) = ([0.0f32; 8], [0.0f32; 8]);
        // SAFETY: stores of eight floats into eight floats.
        unsafe {
            _mm256_storeu_ps(l.as_mut_ptr(), lo);
            _mm256_storeu_ps(h.as_mut_ptr(), hi);
        }
        let finite = _mm256_testz_si256(bad, bad) == 1;
        (
            l.iter().fold(f32::INFINITY, |m, &v| m.min(v)),
            h.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v)),
            finite,
        )
    }

    /// Codes the whole groups of sixteen of `x` into `out` (same length);
    /// returns how many it did. The caller has checked AVX2.
    pub fn encode(x: &[f32], offset: f32, inv: f32, out: &mut [i8]) -> usize {
        let whole = x.len().min(out.len()) / 16 * 16;
        for (xs, os) in x[..whole].chunks_exact(16).zip(out[..whole].chunks_exact_mut(16)) {
            // SAFETY: AVX2 was checked by the caller; sixteen floats in and
            // sixteen bytes out.
            unsafe { encode16(xs, offset, inv, os) };
        }
        whole
    }

    /// Eight codes as [`crate::quant::code`] computes them, as i32 lanes:
    /// NaN to 0 first (the scalar clamp keeps a NaN, its cast makes it 0,
    /// and 0 codes as 0), clamped to ±127.5, truncated, stepped by the
    /// exact fraction, clamped to ±127.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn code8(q: __m256) -> __m256i {
        let q = _mm256_and_ps(q, _mm256_cmp_ps(q, q, _CMP_ORD_Q));
        let c = _mm256_min_ps(_mm256_max_ps(q, _mm256_set1_ps(-127.5)), _mm256_set1_ps(127.5));
        let t = _mm256_cvttps_epi32(c);
        let frac = _mm256_sub_ps(c, _mm256_cvtepi32_ps(t));
        // A true comparison is all ones (−1): up subtracts it, down adds it.
        let up = _mm256_castps_si256(_mm256_cmp_ps(frac, _mm256_set1_ps(0.5), _CMP_GE_OQ));
        let down = _mm256_castps_si256(_mm256_cmp_ps(frac, _mm256_set1_ps(-0.5), _CMP_LE_OQ));
        let stepped = _mm256_add_epi32(_mm256_sub_epi32(t, up), down);
        _mm256_max_epi32(
            _mm256_min_epi32(stepped, _mm256_set1_epi32(127)),
            _mm256_set1_epi32(-127),
        )
    }

    #[target_feature(enable = "avx2")]
    unsafe fn encode16(x: &[f32], offset: f32, inv: f32, out: &mut [i8]) {
        let (off, inv) = (_mm256_set1_ps(offset), _mm256_set1_ps(inv));
        // SAFETY: x holds sixteen floats (`encode`).
        let (a, b) = unsafe { (_mm256_loadu_ps(x.as_ptr()), _mm256_loadu_ps(x.as_ptr().add(8))) };
        let a = code8(_mm256_mul_ps(_mm256_sub_ps(a, off), inv));
        let b = code8(_mm256_mul_ps(_mm256_sub_ps(b, off), inv));
        // Saturating packs (the values already lie in ±127) interleave the
        // 128-bit halves: a0–3 b0–3 | a4–7 b4–7 as i16, then those bytes
        // twice over; the permutation puts a0–7 b0–7 in the low half.
        let words = _mm256_packs_epi32(a, b);
        let bytes = _mm256_packs_epi16(words, words);
        let ordered = _mm256_permutevar8x32_epi32(bytes, _mm256_setr_epi32(0, 4, 1, 5, 0, 4, 1, 5));
        // SAFETY: out holds sixteen bytes (`encode`).
        unsafe { _mm_storeu_si128(out.as_mut_ptr() as *mut __m128i, _mm256_castsi256_si128(ordered)) };
    }
}

#[cfg(test)]
mod tests {
    use super::super::{code, quantize, quantize_range, quantize_range_with, quantize_with, Kernel};
    use crate::rng::Rng;
    use std::vec::Vec;

    /// Vectors of every length up to 40 and the decoder's, with the values
    /// a code has to get right: halves and their neighbours, ±0, the clamp's
    /// ends, huge values, ±∞ and NaN — each code and scale is the scalar
    /// loops' on every kernel this CPU runs.
    #[test]
    fn every_kernel_codes_as_the_scalar_loops() {
        let mut rng = Rng::new(11);
        let kernels: Vec<Kernel> = Kernel::ALL
            .into_iter()
            .filter(|k| k.native() && k.available())
            .collect();
        let special = [
            0.5f32,
            -0.5,
            0.0,
            -0.0,
            127.5,
            -127.5,
            1e30,
            -1e30,
            f32::from_bits(0x3eff_ffff),
            f32::from_bits(0xbeff_ffff),
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        for len in (0..41).chain([128, 192, 512, 768]) {
            for case in 0..12 {
                let mut x: Vec<f32> = (0..len).map(|_| rng.f32() * 8.0 - 4.0).collect();
                match case {
                    // Each special value once somewhere (NaN and ±∞ only in
                    // some cases, so that finite vectors are coded too).
                    1..=6 if len > 0 => {
                        let v = special[(case * 3 + len) % (special.len() - 3)];
                        x[(case * 7) % len] = v;
                    }
                    7 if len > 0 => x[len / 2] = f32::NAN,
                    8 if len > 0 => x[len - 1] = f32::INFINITY,
                    // Values on and beside the halves of the code's steps.
                    9 => {
                        for (i, v) in x.iter_mut().enumerate() {
                            let h = (i as f32 - 20.0) + 0.5;
                            *v = f32::from_bits((h.to_bits() as i32 + (i as i32 % 3) - 1) as u32);
                        }
                    }
                    10 => x.iter_mut().for_each(|v| *v = 1.25),
                    11 => x.iter_mut().for_each(|v| *v = -0.0),
                    _ => {}
                }
                let (mut a, mut b) = (std::vec![0i8; len], std::vec![0i8; len]);
                for &k in &kernels {
                    for range in [false, true] {
                        let (s, v) = if range {
                            let v = quantize_range_with(k, &x, &mut a);
                            let s = quantize_range(&x, &mut b);
                            ((s.scale, s.offset), (v.scale, v.offset))
                        } else {
                            let v = quantize_with(k, &x, &mut a);
                            let s = quantize(&x, &mut b);
                            ((s.scale, s.offset), (v.scale, v.offset))
                        };
                        assert_eq!(s.0.to_bits(), v.0.to_bits(), "{k:?} scale, len {len} case {case}");
                        assert_eq!(s.1.to_bits(), v.1.to_bits(), "{k:?} offset, len {len} case {case}");
                        assert_eq!(a, b, "{k:?} codes, len {len} case {case} range {range}");
                    }
                }
            }
        }
        // The codes alone, straight at the boundary values.
        let x: Vec<f32> = special.iter().copied().cycle().take(64).collect();
        for &k in &kernels {
            let mut out = std::vec![0i8; 64];
            super::encode(k, &x, 0.0, 1.0, &mut out);
            let want: Vec<i8> = x.iter().map(|&v| code(v)).collect();
            assert_eq!(out, want, "{k:?}");
        }
    }
}
