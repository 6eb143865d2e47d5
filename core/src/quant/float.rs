//! The f32 kernels between the int8 products: one query's attention over
//! one head of the int8 KV cache (the scores `q·k_t · s_t`, their softmax,
//! the values mixed by it) and the MLP's GELU.
//!
//! The scalar functions are the reference, and what every target without
//! AVX2 runs (the firmware among them). The AVX2 twins do the same IEEE
//! operations in the same order for every position and column — eight
//! positions or eight columns at a time instead of one, never a reordered
//! sum and never a fused multiply-add — so their results are the scalar
//! ones bit for bit (the tests below, and the decoder's kernel tests over
//! whole sequences). What stays scalar is what has an order to keep: the
//! running maximum and the softmax's sum.
//!
//! The exponential is libm's `expf` (FreeBSD's `e_expf.c`), which host and
//! firmware share. Its twin evaluates the same reduction, polynomial and
//! scaling on eight lanes, and hands any group of eight with a lane outside
//! the ordinary range (|x| ≥ 87.34, NaN, ±∞) to `expf` itself; every one of
//! the 2.2 billion inputs inside it gives libm's bits (an ignored test
//! checks them all).
//!
//! Memory safety rests on `Shape::of`, in safe code: it clamps the
//! positions to what every buffer holds, so each SIMD load below lies inside
//! its slice, as the SAFETY comments spell out.

use super::Kernel;

/// The sizes one call works with: `hd` columns per position and `n`
/// positions, both clamped to what every buffer holds.
#[derive(Clone, Copy)]
struct Shape {
    hd: usize,
    n: usize,
}

impl Shape {
    fn of(
        q: &[f32],
        keys: &[i8],
        key_scales: &[f32],
        values: &[i8],
        value_scales: &[f32],
        scores: &[f32],
        out: &[f32],
    ) -> Shape {
        let hd = q.len().min(out.len());
        // No columns, no positions (`checked_div` is `None` for hd = 0).
        let n = match (keys.len().checked_div(hd), values.len().checked_div(hd)) {
            (Some(k), Some(v)) => scores.len().min(key_scales.len()).min(value_scales.len()).min(k).min(v),
            _ => 0,
        };
        Shape { hd, n }
    }
}

/// Attention of query `q` (already scaled by 1/√hd) over positions
/// `0..scores.len()` of one head: `keys` and `values` hold `hd = q.len()`
/// int8 values per position, `key_scales` and `value_scales` one scale per
/// position; `scores` is scratch, `out` receives the mixed values.
/// Positions beyond what every buffer holds are left out.
#[allow(clippy::too_many_arguments)]
pub fn attend_head(
    kernel: Kernel,
    q: &[f32],
    keys: &[i8],
    key_scales: &[f32],
    values: &[i8],
    value_scales: &[f32],
    scores: &mut [f32],
    out: &mut [f32],
) {
    let s = Shape::of(q, keys, key_scales, values, value_scales, scores, out);
    let (q, out, scores) = (&q[..s.hd], &mut out[..s.hd], &mut scores[..s.n]);
    let simd = simd(kernel, s);
    if simd {
        #[cfg(target_arch = "x86_64")]
        x86::scores(q, keys, key_scales, s, scores);
    } else {
        for (t, score) in scores.iter_mut().enumerate() {
            *score = dot(q, &keys[t * s.hd..(t + 1) * s.hd]) * key_scales[t];
        }
    }
    let mut max = f32::NEG_INFINITY;
    let mut sum = 0.0f32;
    if simd {
        #[cfg(target_arch = "x86_64")]
        {
            max = x86::max(scores);
            sum = x86::exp_shifted(scores, max);
        }
    } else {
        max = scores.iter().fold(max, |m, &v| m.max(v));
        for score in scores.iter_mut() {
            *score = libm::expf(*score - max);
        }
        sum = scores.iter().fold(sum, |a, &e| a + e);
    }
    let inv = if sum > 0.0 { 1.0 / sum } else { 0.0 };
    if simd {
        #[cfg(target_arch = "x86_64")]
        x86::mix(scores, inv, values, value_scales, s, out);
    } else {
        out.fill(0.0);
        for (t, score) in scores.iter().enumerate() {
            let wgt = score * inv * value_scales[t];
            for (o, v) in out.iter_mut().zip(&values[t * s.hd..(t + 1) * s.hd]) {
                *o += wgt * *v as f32;
            }
        }
    }
}

/// Whether the AVX2 twins of one head's attention run: an AVX2 kernel
/// ([`Kernel::with_avx2`]), and whole groups of eight columns.
fn simd(kernel: Kernel, s: Shape) -> bool {
    kernel.with_avx2() && s.hd > 0 && s.hd.is_multiple_of(8)
}

/// tanh through one `exp`: `1 − 2 / (e^{2x} + 1)`, about twice as fast as
/// `tanhf` and within a few ulps of it; saturates cleanly for large |x|.
pub fn tanh(x: f32) -> f32 {
    let x = x.clamp(-15.0, 15.0);
    1.0 - 2.0 / (libm::expf(2.0 * x) + 1.0)
}

/// GELU, tanh form.
pub fn gelu(x: f32) -> f32 {
    0.5 * x * (1.0 + tanh(GELU_A * (x + GELU_B * x * x * x)))
}

/// GELU's tanh-form constants: √(2/π) and the cubic's weight.
const GELU_A: f32 = 0.797_884_6;
const GELU_B: f32 = 0.044_715;

/// [`gelu`] of every value in place: eight at a time on an x86-64 SIMD
/// kernel with AVX2, bit for bit the scalar function.
pub fn gelu_all(kernel: Kernel, xs: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    let done = if kernel.with_avx2() { x86::gelu_groups(xs) } else { 0 };
    #[cfg(not(target_arch = "x86_64"))]
    let (done, _) = (0, kernel);
    for v in &mut xs[done..] {
        *v = gelu(*v);
    }
}

/// `Σ a_i · b_i` in eight running sums, lane `i` taking elements `i`,
/// `i + 8`, … in turn, then summed as a fixed tree: the shape the AVX2 twin
/// computes eight positions at a time.
pub fn dot(a: &[f32], b: &[i8]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let n = a.len().min(b.len());
    let whole = n / 8 * 8;
    for (ca, cb) in a[..whole].chunks_exact(8).zip(b[..whole].chunks_exact(8)) {
        for i in 0..8 {
            lanes[i] += ca[i] * cb[i] as f32;
        }
    }
    for i in whole..n {
        lanes[i - whole] += a[i] * b[i] as f32;
    }
    ((lanes[0] + lanes[1]) + (lanes[2] + lanes[3])) + ((lanes[4] + lanes[5]) + (lanes[6] + lanes[7]))
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use super::{dot, Shape};
    use core::arch::x86_64::*;

    /// `scores[t] = dot(q, key t) · key_scales[t]`, eight positions at a
    /// time, the rest through [`dot`]. The caller has checked AVX2 and that
    /// `s` came from [`Shape::of`] with `s.hd` a multiple of 8.
    pub fn scores(q: &[f32], keys: &[i8], key_scales: &[f32], s: Shape, scores: &mut [f32]) {
        let whole = s.n / 8 * 8;
        // SAFETY: AVX2 was checked by the caller (`super::simd`); `Shape::of`
        // gives keys.len() ≥ n·hd, key_scales.len() ≥ n, scores.len() = n and
        // q.len() = hd, so every load and store below at t < whole ≤ n and
        // column j < hd lies inside its slice.
        unsafe { scores_avx2(q, keys, key_scales, s.hd, whole, scores) };
        for t in whole..s.n {
            scores[t] = dot(q, &keys[t * s.hd..(t + 1) * s.hd]) * key_scales[t];
        }
    }

    #[target_feature(enable = "avx2")]
    unsafe fn scores_avx2(q: &[f32], keys: &[i8], key_scales: &[f32], hd: usize, whole: usize, scores: &mut [f32]) {
        let mut t = 0;
        while t < whole {
            let mut acc = [_mm256_setzero_ps(); 8];
            for (p, a) in acc.iter_mut().enumerate() {
                let row = (t + p) * hd;
                let mut j = 0;
                while j < hd {
                    // SAFETY: j + 8 ≤ hd = q.len(), and row + j + 8 ≤ n·hd ≤
                    // keys.len() (see `scores`).
                    let (qv, kv) = unsafe {
                        (
                            _mm256_loadu_ps(q.as_ptr().add(j)),
                            _mm_loadl_epi64(keys.as_ptr().add(row + j) as *const __m128i),
                        )
                    };
                    let kf = _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(kv));
                    *a = _mm256_add_ps(*a, _mm256_mul_ps(qv, kf));
                    j += 8;
                }
            }
            // Lane sums as `dot`'s tree: (0+1)+(2+3) in each half's low
            // lanes, (4+5)+(6+7) in its high ones, then the two added.
            let r0 = _mm256_hadd_ps(_mm256_hadd_ps(acc[0], acc[1]), _mm256_hadd_ps(acc[2], acc[3]));
            let r1 = _mm256_hadd_ps(_mm256_hadd_ps(acc[4], acc[5]), _mm256_hadd_ps(acc[6], acc[7]));
            let low = _mm256_permute2f128_ps(r0, r1, 0x20);
            let high = _mm256_permute2f128_ps(r0, r1, 0x31);
            // SAFETY: t + 8 ≤ whole ≤ n ≤ key_scales.len() and scores.len().
            unsafe {
                let sc = _mm256_loadu_ps(key_scales.as_ptr().add(t));
                _mm256_storeu_ps(scores.as_mut_ptr().add(t), _mm256_mul_ps(_mm256_add_ps(low, high), sc));
            }
            t += 8;
        }
    }

    /// The largest score (NaN ignored, −∞ for none), as `f32::max` folds
    /// it: a maximum does not depend on the order it is taken in.
    pub fn max(scores: &[f32]) -> f32 {
        let whole = scores.len() / 8 * 8;
        // SAFETY: AVX2 was checked by the caller (`super::simd`); loads of
        // whole groups of eight inside `scores`.
        let m = unsafe { max_avx2(&scores[..whole]) };
        scores[whole..].iter().fold(m, |m, &v| m.max(v))
    }

    #[target_feature(enable = "avx2")]
    unsafe fn max_avx2(scores: &[f32]) -> f32 {
        let mut m = _mm256_set1_ps(f32::NEG_INFINITY);
        for group in scores.chunks_exact(8) {
            // SAFETY: the group is eight floats. `max(v, m)` returns m where
            // v is NaN, as `f32::max` ignores a NaN.
            m = _mm256_max_ps(unsafe { _mm256_loadu_ps(group.as_ptr()) }, m);
        }
        let mut lanes = [0.0f32; 8];
        // SAFETY: a store of eight floats into eight floats.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), m) };
        lanes.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v))
    }

    /// `scores[t] = expf(scores[t] − max)`, eight at a time, and their sum
    /// in order (each group's values added as soon as they exist, so the
    /// sum's chain of dependent adds overlaps the next groups' work).
    pub fn exp_shifted(scores: &mut [f32], max: f32) -> f32 {
        let whole = scores.len() / 8 * 8;
        let mut sum = 0.0f32;
        for group in scores[..whole].chunks_exact_mut(8) {
            // SAFETY: AVX2 was checked by the caller (`super::simd`); the
            // group is exactly eight values.
            let done = unsafe { exp_group(group, max) };
            if !done {
                for v in group.iter_mut() {
                    *v = libm::expf(*v - max);
                }
            }
            sum = group.iter().fold(sum, |a, &e| a + e);
        }
        for v in &mut scores[whole..] {
            *v = libm::expf(*v - max);
            sum += *v;
        }
        sum
    }

    /// `expf(x − max)` of eight values in place, as libm computes it;
    /// returns false, touching nothing, when a lane lies outside the range
    /// handled here.
    #[target_feature(enable = "avx2")]
    unsafe fn exp_group(group: &mut [f32], max: f32) -> bool {
        // SAFETY: group.len() = 8 (`exp_shifted`).
        let x = _mm256_sub_ps(unsafe { _mm256_loadu_ps(group.as_ptr()) }, _mm256_set1_ps(max));
        match exp8(x) {
            Some(e) => {
                // SAFETY: as for the load.
                unsafe { _mm256_storeu_ps(group.as_mut_ptr(), e) };
                true
            }
            None => false,
        }
    }

    /// libm's `expf` on eight lanes, for |x| < 87.33655 (`None` if any lane
    /// is outside). Step by step the scalar function's: k from x·(1/ln 2)
    /// rounded half away from zero (or ±1 just above ½ ln 2, 0 below),
    /// x − k·ln 2 in two parts, the rational approximation, then 2^k, which
    /// stays normal in this range; `1 + x` for |x| ≤ 2⁻¹⁴.
    #[target_feature(enable = "avx2")]
    unsafe fn exp8(x: __m256) -> Option<__m256> {
        // libm's constants, by their bits.
        let ln2_hi = f32::from_bits(0x3f31_7200);
        let ln2_lo = f32::from_bits(0x35bf_be8e);
        let inv_ln2 = f32::from_bits(0x3fb8_aa3b);
        let p1 = f32::from_bits(0x3e2a_aa8f);
        let p2 = f32::from_bits(0xbb35_5215);
        let bits = _mm256_castps_si256(x);
        let hx = _mm256_and_si256(bits, _mm256_set1_epi32(0x7fff_ffff));
        // |x| ≥ 87.33655 (0x42aeac50), NaN or ±∞: the scalar path.
        if _mm256_movemask_epi8(_mm256_cmpgt_epi32(hx, _mm256_set1_epi32(0x42ae_ac4f))) != 0 {
            return None;
        }
        let sign = _mm256_srli_epi32(bits, 31);
        let half = _mm256_or_ps(_mm256_set1_ps(0.5), _mm256_and_ps(x, _mm256_set1_ps(-0.0)));
        let k_far = _mm256_cvttps_epi32(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(inv_ln2), x), half));
        let k_near = _mm256_sub_epi32(_mm256_set1_epi32(1), _mm256_add_epi32(sign, sign));
        let far = _mm256_cmpgt_epi32(hx, _mm256_set1_epi32(0x3f85_1592)); // |x| > 1.5 ln 2
        let near = _mm256_cmpgt_epi32(hx, _mm256_set1_epi32(0x3eb1_7218)); // |x| > 0.5 ln 2
        let k = _mm256_blendv_epi8(_mm256_and_si256(k_near, near), k_far, far);
        let kf = _mm256_cvtepi32_ps(k);
        // k = 0 leaves hi = x − 0 = x and lo = 0, libm's own values there.
        let hi = _mm256_sub_ps(x, _mm256_mul_ps(kf, _mm256_set1_ps(ln2_hi)));
        let lo = _mm256_mul_ps(kf, _mm256_set1_ps(ln2_lo));
        let r = _mm256_sub_ps(hi, lo);
        let rr = _mm256_mul_ps(r, r);
        let poly = _mm256_add_ps(_mm256_set1_ps(p1), _mm256_mul_ps(rr, _mm256_set1_ps(p2)));
        let c = _mm256_sub_ps(r, _mm256_mul_ps(rr, poly));
        let ratio = _mm256_div_ps(_mm256_mul_ps(r, c), _mm256_sub_ps(_mm256_set1_ps(2.0), c));
        let one = _mm256_set1_ps(1.0);
        let y = _mm256_add_ps(one, _mm256_add_ps(_mm256_sub_ps(ratio, lo), hi));
        // 2^k for −126 ≤ k ≤ 126 (1.0 for k = 0, where libm returns y).
        let scale = _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_add_epi32(k, _mm256_set1_epi32(127)), 23));
        let e = _mm256_mul_ps(y, scale);
        let tiny = _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_set1_epi32(0x3900_0001), hx)); // |x| ≤ 2⁻¹⁴
        Some(_mm256_blendv_ps(e, _mm256_add_ps(one, x), tiny))
    }

    /// [`super::gelu`] of the whole groups of eight in `xs`, a group with a
    /// NaN through the scalar function; returns how many values it did.
    /// The caller has checked AVX2.
    pub fn gelu_groups(xs: &mut [f32]) -> usize {
        let whole = xs.len() / 8 * 8;
        for group in xs[..whole].chunks_exact_mut(8) {
            // SAFETY: AVX2 was checked by the caller (`super::gelu_all`); the
            // group is exactly eight values.
            let done = unsafe { gelu_group(group) };
            if !done {
                for v in group.iter_mut() {
                    *v = super::gelu(*v);
                }
            }
        }
        whole
    }

    /// [`super::gelu`] of eight values in place; false, touching nothing,
    /// if one is NaN (the clamp is `min`/`max` here, which treat NaN
    /// otherwise than `f32::clamp`).
    #[target_feature(enable = "avx2")]
    unsafe fn gelu_group(group: &mut [f32]) -> bool {
        // SAFETY: group.len() = 8 (`gelu_groups`).
        let x = unsafe { _mm256_loadu_ps(group.as_ptr()) };
        if _mm256_movemask_ps(_mm256_cmp_ps(x, x, _CMP_UNORD_Q)) != 0 {
            return false;
        }
        let cube = _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(super::GELU_B), x), x), x);
        let inner = _mm256_mul_ps(_mm256_set1_ps(super::GELU_A), _mm256_add_ps(x, cube));
        let t = _mm256_min_ps(_mm256_max_ps(inner, _mm256_set1_ps(-15.0)), _mm256_set1_ps(15.0));
        // SAFETY: AVX2 is enabled in this function.
        let Some(e) = (unsafe { exp8(_mm256_mul_ps(_mm256_set1_ps(2.0), t)) }) else {
            return false;
        };
        let one = _mm256_set1_ps(1.0);
        let tanh = _mm256_sub_ps(one, _mm256_div_ps(_mm256_set1_ps(2.0), _mm256_add_ps(e, one)));
        let g = _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(0.5), x), _mm256_add_ps(one, tanh));
        // SAFETY: as for the load.
        unsafe { _mm256_storeu_ps(group.as_mut_ptr(), g) };
        true
    }

    /// `out = Σ_t (scores[t] · inv · value_scales[t]) · value t`, the
    /// weights first computed in place, then eight columns at a time with
    /// the positions in order. Preconditions as [`scores`].
    pub fn mix(scores: &mut [f32], inv: f32, values: &[i8], value_scales: &[f32], s: Shape, out: &mut [f32]) {
        for (w, vs) in scores.iter_mut().zip(value_scales) {
            *w = *w * inv * vs;
        }
        // SAFETY: AVX2 was checked by the caller (`super::simd`); `Shape::of`
        // gives values.len() ≥ n·hd, scores.len() = n and out.len() = hd, a
        // multiple of 8, so every load and store below lies inside its slice.
        unsafe { mix_avx2(scores, values, s.hd, out) };
    }

    #[target_feature(enable = "avx2")]
    unsafe fn mix_avx2(weights: &[f32], values: &[i8], hd: usize, out: &mut [f32]) {
        // Up to four groups of eight columns share each weight's broadcast.
        let mut j = 0;
        while j < hd {
            let groups = ((hd - j) / 8).min(4);
            let mut acc = [_mm256_setzero_ps(); 4];
            for (t, &w) in weights.iter().enumerate() {
                let wv = _mm256_set1_ps(w);
                for (g, a) in acc.iter_mut().enumerate().take(groups) {
                    // SAFETY: t·hd + j + 8g + 8 ≤ n·hd ≤ values.len().
                    let v = unsafe { _mm_loadl_epi64(values.as_ptr().add(t * hd + j + 8 * g) as *const __m128i) };
                    *a = _mm256_add_ps(*a, _mm256_mul_ps(wv, _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(v))));
                }
            }
            for (g, a) in acc.iter().enumerate().take(groups) {
                // SAFETY: j + 8g + 8 ≤ hd = out.len().
                unsafe { _mm256_storeu_ps(out.as_mut_ptr().add(j + 8 * g), *a) };
            }
            j += 8 * groups;
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;
        use std::vec::Vec;

        fn exp_lanes(xs: &[f32; 8]) -> Option<[f32; 8]> {
            let mut out = [0.0f32; 8];
            // SAFETY: tests run only where AVX2 is checked first; loads and
            // stores of eight floats into eight-float arrays.
            unsafe {
                let e = exp8(_mm256_loadu_ps(xs.as_ptr()))?;
                _mm256_storeu_ps(out.as_mut_ptr(), e);
            }
            Some(out)
        }

        /// Every `stride`-th bit pattern of |x| < 87.33655 in both signs,
        /// plus the patterns around each branch of libm's `expf`.
        fn check_exp(stride: u32) {
            let mut hs: Vec<u32> = (0..0x42ae_ac50u32).step_by(stride as usize).collect();
            // libm's branch points, and where k·ln 2 changes k: x·(1/ln 2)
            // ± ½ crossing an integer, at |x| = (m + ½)·ln 2.
            let ks = (1..126).map(|m| ((m as f32 + 0.5) * core::f32::consts::LN_2).to_bits());
            for edge in [0x3900_0000u32, 0x3eb1_7218, 0x3f85_1592, 0x42ae_ac4f]
                .into_iter()
                .chain(ks)
            {
                hs.extend(edge.saturating_sub(256)..(edge + 256).min(0x42ae_ac50));
            }
            let xs = hs
                .iter()
                .flat_map(|&h| [f32::from_bits(h), f32::from_bits(h | 0x8000_0000)]);
            let mut group = [0.0f32; 8];
            let mut filled = 0;
            let check = |group: &[f32; 8], filled: usize| {
                let got = exp_lanes(group).expect("inside the range");
                for (g, x) in got.iter().zip(group).take(filled) {
                    assert_eq!(g.to_bits(), libm::expf(*x).to_bits(), "expf({x:e})");
                }
            };
            for x in xs {
                group[filled] = x;
                filled += 1;
                if filled == 8 {
                    check(&group, 8);
                    filled = 0;
                }
            }
            if filled > 0 {
                check(&group, filled);
            }
        }

        #[test]
        fn the_eight_lane_exp_is_libms() {
            if !crate::quant::Kernel::Avx2.available() {
                std::eprintln!("no AVX2 on this CPU: the twin is not run here");
                return;
            }
            check_exp(101);
            let out_of_range = [0.0, 1.0, -90.0, 0.0, 0.0, 0.0, 0.0, f32::NAN];
            assert!(exp_lanes(&out_of_range).is_none());
        }

        /// Every pattern of the range (about 2·1.1 billion): `cargo test
        /// --release -p procgen3d-core -- --ignored every_exp`.
        #[test]
        #[ignore]
        fn every_exp_pattern_is_libms() {
            if crate::quant::Kernel::Avx2.available() {
                check_exp(1);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use std::vec::Vec;

    /// Random heads of every width the models use (and odd ones), every
    /// length around the groups of eight, scores spread wide enough that
    /// some exponents leave the twin's range: the SIMD kernels' output is
    /// the scalar one bit for bit.
    #[test]
    fn the_avx2_attention_is_the_scalar_one() {
        let kernels: Vec<Kernel> = Kernel::ALL
            .into_iter()
            .filter(|k| *k != Kernel::Scalar && k.native() && k.available())
            .collect();
        let mut rng = Rng::new(11);
        for hd in [8usize, 12, 32, 48, 64] {
            for n in [0usize, 1, 7, 8, 9, 31, 64, 129] {
                for spread in [0.1f32, 3.0, 40.0] {
                    let q: Vec<f32> = (0..hd).map(|_| (rng.f32() - 0.5) * spread).collect();
                    let keys: Vec<i8> = (0..n * hd).map(|_| (rng.next_u32() & 0xff) as u8 as i8).collect();
                    let values: Vec<i8> = (0..n * hd).map(|_| (rng.next_u32() & 0xff) as u8 as i8).collect();
                    let ks: Vec<f32> = (0..n).map(|_| rng.f32() * 0.05).collect();
                    let vs: Vec<f32> = (0..n).map(|_| rng.f32() * 0.05).collect();
                    let run = |kernel: Kernel| {
                        let (mut scores, mut out) = (std::vec![0.0f32; n], std::vec![0.0f32; hd]);
                        attend_head(kernel, &q, &keys, &ks, &values, &vs, &mut scores, &mut out);
                        out.iter().map(|v| v.to_bits()).collect::<Vec<u32>>()
                    };
                    let reference = run(Kernel::Scalar);
                    for &k in &kernels {
                        assert_eq!(run(k), reference, "{k:?}, hd {hd}, {n} positions, spread {spread}");
                    }
                }
            }
        }
    }

    /// GELU over values from tiny to huge, NaN and ±∞ among them, in
    /// lengths around the groups of eight: the SIMD kernels' is the scalar
    /// one bit for bit.
    #[test]
    fn the_avx2_gelu_is_the_scalar_one() {
        let mut rng = Rng::new(5);
        for n in [0usize, 1, 7, 8, 9, 63, 768, 1025] {
            for spread in [1e-6f32, 0.5, 4.0, 60.0] {
                let mut xs: Vec<f32> = (0..n).map(|_| (rng.f32() - 0.5) * spread).collect();
                if n > 20 {
                    xs[3] = f32::NAN;
                    xs[11] = f32::INFINITY;
                    xs[12] = f32::NEG_INFINITY;
                    xs[13] = -0.0;
                }
                let reference: Vec<u32> = xs.iter().map(|&v| gelu(v).to_bits()).collect();
                for kernel in Kernel::ALL.into_iter().filter(|k| k.native() && k.available()) {
                    let mut got = xs.clone();
                    gelu_all(kernel, &mut got);
                    let got: Vec<u32> = got.iter().map(|v| v.to_bits()).collect();
                    assert_eq!(got, reference, "{kernel:?}, {n} values, spread {spread}");
                }
            }
        }
    }

    /// Buffers shorter than the positions asked for clamp the positions
    /// (no read past any of them).
    #[test]
    fn short_buffers_clamp_the_positions() {
        let q = [0.5f32; 8];
        let keys = [1i8; 8 * 3];
        let values = [2i8; 8 * 2];
        let scales = [1.0f32; 5];
        for kernel in Kernel::ALL.into_iter().filter(|k| k.native() && k.available()) {
            let (mut scores, mut out) = ([0.0f32; 5], [0.0f32; 8]);
            attend_head(kernel, &q, &keys, &scales, &values, &scales, &mut scores, &mut out);
            // Two positions, equal weights: the mean of two equal values.
            assert_eq!(out, [2.0f32; 8], "{kernel:?}");
        }
    }
}
