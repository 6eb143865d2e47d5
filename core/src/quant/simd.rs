//! The dot-product kernels: `dot_rows` computes the exact int32 dot
//! products of up to four consecutive weight rows with one int8 activation
//! vector, `dot_blocks` those of many blocks of four in one call (what a
//! GEMV spends its time in: no dispatch per block, and the VNNI kernels
//! eight rows at a time, so that enough `vpdpbusd` chains run side by side
//! to hide its latency). The scalar loop is the reference; the x86-64 kernels are small
//! `unsafe` blocks behind run-time feature checks, the Cortex-M kernel
//! (Armv7E-M's DSP extension) is chosen at build time, and the tests compare
//! each with the scalar one bit for bit (the Arm one on the target: the
//! firmware's self-check and its graph, `tests/tests/firmware.rs`).
//!
//! Memory safety rests on two checks, both in safe code: [`QMatrix::new`]
//! (every matrix holds exactly `rows · cols` bytes) and the clamping at the
//! top of [`dot_rows`] (the rows asked for exist and the activation vector is
//! no longer than a row). Every SIMD load then lies inside `x` or inside one
//! row of the matrix, as each SAFETY comment spells out.

use super::{Kernel, QMatrix};

/// Dots rows `r..r + n` of `w` with `x` into `acc[..n]`. `n` is clamped to
/// 4 and to the rows that exist, `x` to the row length; `acc` entries past
/// the clamped `n` are zero.
pub fn dot_rows(kernel: Kernel, w: &QMatrix<'_>, r: usize, n: usize, x: &[i8], acc: &mut [i32; 4]) {
    *acc = [0; 4];
    let n = n.min(4).min(w.rows().saturating_sub(r));
    let x = &x[..x.len().min(w.cols())];
    if n == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        // From here: r + 4 ≤ rows when n == 4, and x.len() ≤ cols.
        let simd_cols = x.len() / 32 * 32;
        if simd_cols > 0 && n == 4 {
            let rows = [w.row(r), w.row(r + 1), w.row(r + 2), w.row(r + 3)];
            let vnni = matches!(kernel, Kernel::VnniVex | Kernel::VnniEvex);
            let ran = match kernel {
                Kernel::Avx2 => x86::avx2_rows4(&rows, x, simd_cols, acc),
                Kernel::VnniVex => x86::vnni_rows4(&rows, x, simd_cols, acc, true),
                Kernel::VnniEvex => x86::vnni_rows4(&rows, x, simd_cols, acc, false),
                Kernel::Scalar | Kernel::Dsp => false,
            };
            if ran {
                if vnni {
                    // The VNNI offset correction over the SIMD columns: the
                    // stored row sum when they are the whole row (the
                    // loader checked it), else recounted.
                    for (k, a) in acc.iter_mut().enumerate() {
                        let part = match rows[k].get(..simd_cols) {
                            Some(_) if simd_cols == w.cols() => w.rowsum(r + k),
                            Some(part) => part.iter().map(|&b| b as i8 as i32).sum(),
                            None => 0,
                        };
                        *a = a.wrapping_sub(part.wrapping_mul(128));
                    }
                }
                tail(w, r, n, x, simd_cols, acc);
                return;
            }
        }
    }
    #[cfg(procgen3d_dsp)]
    {
        let words = x.len() / 4 * 4;
        if kernel == Kernel::Dsp && n == 4 && words > 0 {
            let rows = [w.row(r), w.row(r + 1), w.row(r + 2), w.row(r + 3)];
            dsp::rows4(&rows, &x[..words], acc);
            tail(w, r, n, x, words, acc);
            return;
        }
    }
    let _ = kernel;
    tail(w, r, n, x, 0, acc);
}

/// Dots as many whole blocks of four rows from `r` as `acc` holds (its
/// length rounded down to four, and the rows left) with `x`, into `acc`,
/// in one call: what [`dot_rows`] gives block by block, without its
/// per-block dispatch. Runs for the x86-64 SIMD kernels and an `x` whose
/// length is a non-zero multiple of 32 no longer than a row (the VNNI ones:
/// exactly a row, so the stored row sums make their offset correction);
/// returns how many rows it did (0: it did nothing, use [`dot_rows`]).
pub fn dot_blocks(kernel: Kernel, w: &QMatrix<'_>, r: usize, x: &[i8], acc: &mut [i32]) -> usize {
    #[cfg(target_arch = "x86_64")]
    match kernel {
        Kernel::Avx2 => return x86::avx2_blocks(w, r, x, acc),
        Kernel::VnniVex => return x86::vnni_blocks(w, r, x, acc, true),
        Kernel::VnniEvex => return x86::vnni_blocks(w, r, x, acc, false),
        Kernel::Scalar | Kernel::Dsp => {}
    }
    let _ = (kernel, w, r, x, acc);
    0
}

/// [`dot_blocks`] for two activation vectors of the same length at once
/// (two lanes of [`super::gemm_lanes`]): each weight is loaded once for
/// both (on AVX2 its magnitude taken once too, so a product costs three
/// operations on the multiply ports instead of four). The x86-64 SIMD
/// kernels only (0 elsewhere: use [`dot_blocks`] per lane); the dots are
/// [`dot_blocks`]' exactly.
pub fn dot_blocks2(kernel: Kernel, w: &QMatrix<'_>, r: usize, x: [&[i8]; 2], acc: [&mut [i32]; 2]) -> usize {
    #[cfg(target_arch = "x86_64")]
    match kernel {
        Kernel::Avx2 => return x86::avx2_blocks2(w, r, x, acc),
        Kernel::VnniVex => return x86::vnni_blocks2(w, r, x, acc, true),
        Kernel::VnniEvex => return x86::vnni_blocks2(w, r, x, acc, false),
        Kernel::Scalar | Kernel::Dsp => {}
    }
    let _ = (kernel, w, r, x, acc);
    0
}

/// Scalar dots over columns `from..x.len()`, added to `acc`.
fn tail(w: &QMatrix<'_>, r: usize, n: usize, x: &[i8], from: usize, acc: &mut [i32; 4]) {
    for (k, a) in acc.iter_mut().enumerate().take(n) {
        let row = w.row(r + k);
        let mut s = 0i32;
        let (row, x) = (row.get(from..).unwrap_or(&[]), x.get(from..).unwrap_or(&[]));
        for (wb, xb) in row.iter().zip(x) {
            s += (*wb as i8 as i32) * (*xb as i32);
        }
        *a += s;
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use super::{Kernel, QMatrix};
    use core::arch::x86_64::*;

    /// Four rows of weights, each at least `cols` bytes long.
    type Rows<'a> = [&'a [u8]; 4];

    /// The four rows' sums, each over its eight 32-bit lanes, into `acc`:
    /// pairwise `hadd`s, then the two halves added. Wrapping integer sums
    /// are the same in any order, so this is the scalar fold's result.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn hsum4(sums: &[__m256i; 4], acc: &mut [i32; 4]) {
        let t = _mm256_hadd_epi32(_mm256_hadd_epi32(sums[0], sums[1]), _mm256_hadd_epi32(sums[2], sums[3]));
        let four = _mm_add_epi32(_mm256_castsi256_si128(t), _mm256_extracti128_si256(t, 1));
        // SAFETY: an unaligned store of 16 bytes into a 16-byte array.
        unsafe { _mm_storeu_si128(acc.as_mut_ptr() as *mut __m128i, four) };
    }

    /// What a tiled kernel dots from row `r` of `w` with vectors of `n`
    /// columns into outputs of `out` values: as many whole blocks of four
    /// rows as both `w` and the outputs hold, and those rows' bytes as one
    /// slice that every load stays inside — `None` where there is no block
    /// or `n` is not a non-zero multiple of 32 within a row (`whole`:
    /// exactly a row, which the VNNI offset correction needs). Checked here,
    /// in safe code, for every tiled kernel alike.
    fn tiled<'a>(w: &QMatrix<'a>, r: usize, n: usize, out: usize, whole: bool) -> Option<(usize, &'a [u8])> {
        let cols = w.cols();
        let rows = 4 * (out / 4).min(w.rows().saturating_sub(r) / 4);
        let fits = if whole { n == cols } else { n <= cols };
        if rows == 0 || n == 0 || !n.is_multiple_of(32) || !fits {
            return None;
        }
        let at = r.checked_mul(cols)?;
        let data = w.data.get(at..at.checked_add(rows.checked_mul(cols)?)?)?;
        Some((rows, data))
    }

    /// The VNNI kernel of an encoding.
    fn vnni(vex: bool) -> Kernel {
        if vex {
            Kernel::VnniVex
        } else {
            Kernel::VnniEvex
        }
    }

    /// The bounds every kernel's loads stay within: `cols` is a multiple of
    /// 32 no longer than `x` and than any row. Checked here, in safe code,
    /// so a wrong caller gets no SIMD run (and `dot_rows` the scalar loop)
    /// instead of a wild read.
    fn in_bounds(rows: &Rows<'_>, x: &[i8], cols: usize) -> bool {
        cols.is_multiple_of(32) && cols <= x.len() && rows.iter().all(|row| cols <= row.len())
    }

    /// AVX2: |w| (u8) × sign(w)·x (i8) with `maddubs` (pair sums ≤ 32 512,
    /// so no saturation), widened with `madd` by ones. Returns whether it
    /// ran (false: the CPU lacks AVX2 or the bounds fail; `acc` untouched).
    pub fn avx2_rows4(rows: &Rows<'_>, x: &[i8], cols: usize, acc: &mut [i32; 4]) -> bool {
        if !(in_bounds(rows, x, cols) && Kernel::Avx2.available()) {
            return false;
        }
        // SAFETY: AVX2 was checked at run time just above, and `in_bounds`
        // holds, so every 32-byte load at j < cols (j a multiple of 32) is
        // inside `x` and inside each row.
        unsafe { avx2_impl(rows, x, cols, acc) };
        true
    }

    /// [`super::dot_blocks`] for AVX2: tiles of eight rows (then four)
    /// inside one function with the feature enabled.
    pub fn avx2_blocks(w: &QMatrix<'_>, r: usize, x: &[i8], acc: &mut [i32]) -> usize {
        let Some((rows, data)) = tiled(w, r, x.len(), acc.len(), false) else {
            return 0;
        };
        if !Kernel::Avx2.available() {
            return 0;
        }
        // SAFETY: AVX2 was checked at run time just above; `tiled` gave
        // `rows` rows of `w.cols() ≥ x.len()` bytes in `data`, `x.len()` a
        // multiple of 32, and `acc` holds at least `rows` values.
        unsafe { avx2_tiles(data, w.cols(), rows, x, acc) };
        rows
    }

    #[target_feature(enable = "avx2")]
    unsafe fn avx2_tiles(data: &[u8], cols: usize, rows: usize, x: &[i8], acc: &mut [i32]) {
        let mut i = 0;
        while i + 8 <= rows {
            // SAFETY: AVX2 is enabled here; rows i..i + 8 lie in `data`, each
            // `cols ≥ x.len()` bytes, and acc holds i + 8 ≤ rows values.
            unsafe { avx2_tile::<8>(data, cols, i, x, &mut acc[i..i + 8]) };
            i += 8;
        }
        if i < rows {
            // SAFETY: as above for the last four rows.
            unsafe { avx2_tile::<4>(data, cols, i, x, &mut acc[i..i + 4]) };
        }
    }

    /// [`super::dot_blocks2`] for AVX2: whole blocks of four rows from `r`
    /// for both vectors; returns how many rows it did (0: nothing).
    pub fn avx2_blocks2(w: &QMatrix<'_>, r: usize, x: [&[i8]; 2], acc: [&mut [i32]; 2]) -> usize {
        let [a0, a1] = acc;
        let (cols, n) = (w.cols(), x[0].len());
        let Some((rows, data)) = tiled(w, r, n, a0.len().min(a1.len()), false) else {
            return 0;
        };
        if n != x[1].len() || !Kernel::Avx2.available() {
            return 0;
        }
        for i in (0..rows).step_by(4) {
            // SAFETY: AVX2 was checked just above; rows i..i + 4 lie in
            // `data`, each `cols ≥ n` bytes, both vectors are n ≤ cols long
            // with n a multiple of 32, and both outputs hold i + 4 ≤ rows.
            unsafe { avx2_tile2(data, cols, i, x, [&mut a0[i..i + 4], &mut a1[i..i + 4]]) };
        }
        rows
    }

    /// Rows `i..i + 4` of `data` dotted with both vectors: `|w|` once per
    /// weight for the two, then `sign(w)·x`, `maddubs` and the widening
    /// per vector. The caller guarantees what [`avx2_tile`] needs, for both.
    #[target_feature(enable = "avx2")]
    unsafe fn avx2_tile2(data: &[u8], cols: usize, i: usize, x: [&[i8]; 2], out: [&mut [i32]; 2]) {
        let ones = _mm256_set1_epi16(1);
        let (mut s0, mut s1) = ([_mm256_setzero_si256(); 4], [_mm256_setzero_si256(); 4]);
        let base = data.as_ptr();
        let mut j = 0;
        while j < x[0].len() {
            // SAFETY: j + 32 ≤ n for both vectors, and (i + k)·cols + j + 32
            // ≤ (i + k + 1)·cols ≤ data.len() for k < 4 (the caller).
            unsafe {
                let x0 = _mm256_loadu_si256(x[0].as_ptr().add(j) as *const __m256i);
                let x1 = _mm256_loadu_si256(x[1].as_ptr().add(j) as *const __m256i);
                for k in 0..4 {
                    let wv = _mm256_loadu_si256(base.add((i + k) * cols + j) as *const __m256i);
                    let aw = _mm256_sign_epi8(wv, wv);
                    let p0 = _mm256_maddubs_epi16(aw, _mm256_sign_epi8(x0, wv));
                    let p1 = _mm256_maddubs_epi16(aw, _mm256_sign_epi8(x1, wv));
                    s0[k] = _mm256_add_epi32(s0[k], _mm256_madd_epi16(p0, ones));
                    s1[k] = _mm256_add_epi32(s1[k], _mm256_madd_epi16(p1, ones));
                }
            }
            j += 32;
        }
        let [o0, o1] = out;
        let (mut f0, mut f1) = ([0i32; 4], [0i32; 4]);
        hsum4(&s0, &mut f0);
        hsum4(&s1, &mut f1);
        o0.copy_from_slice(&f0);
        o1.copy_from_slice(&f1);
    }

    /// Rows `i..i + N` of `data` (rows `cols` bytes apart) dotted with `x`
    /// into `out` (N values): each `x` load serves all N rows, and the N
    /// sums are folded and stored together. `N` is 4 or 8; the caller
    /// guarantees `(i + N)·cols ≤ data.len()`, `x.len() ≤ cols` and a
    /// multiple of 32, and AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn avx2_tile<const N: usize>(data: &[u8], cols: usize, i: usize, x: &[i8], out: &mut [i32]) {
        let ones = _mm256_set1_epi16(1);
        let mut sums = [_mm256_setzero_si256(); N];
        let base = data.as_ptr();
        let mut j = 0;
        while j < x.len() {
            // SAFETY: j + 32 ≤ x.len(), and (i + k)·cols + j + 32 ≤
            // (i + k + 1)·cols ≤ data.len() for every k < N (the caller).
            unsafe {
                let xv = _mm256_loadu_si256(x.as_ptr().add(j) as *const __m256i);
                for (k, s) in sums.iter_mut().enumerate() {
                    let wv = _mm256_loadu_si256(base.add((i + k) * cols + j) as *const __m256i);
                    let aw = _mm256_sign_epi8(wv, wv); // |w| (−128 stays 0x80 = 128 as u8)
                    let sx = _mm256_sign_epi8(xv, wv); // x·sign(w)
                    *s = _mm256_add_epi32(*s, _mm256_madd_epi16(_mm256_maddubs_epi16(aw, sx), ones));
                }
            }
            j += 32;
        }
        for (sums, out) in sums.chunks_exact(4).zip(out.chunks_exact_mut(4)) {
            let mut four = [0i32; 4];
            hsum4(&[sums[0], sums[1], sums[2], sums[3]], &mut four);
            out.copy_from_slice(&four);
        }
    }

    #[target_feature(enable = "avx2")]
    unsafe fn avx2_impl(rows: &Rows<'_>, x: &[i8], cols: usize, acc: &mut [i32; 4]) {
        let ones = _mm256_set1_epi16(1);
        let mut sums = [_mm256_setzero_si256(); 4];
        let mut j = 0;
        while j < cols {
            // SAFETY: j + 32 ≤ cols ≤ x.len() (`in_bounds`).
            let xv = unsafe { _mm256_loadu_si256(x.as_ptr().add(j) as *const __m256i) };
            for (row, s) in rows.iter().zip(sums.iter_mut()) {
                // SAFETY: j + 32 ≤ cols ≤ row.len() (`in_bounds`).
                let wv = unsafe { _mm256_loadu_si256(row.as_ptr().add(j) as *const __m256i) };
                let aw = _mm256_sign_epi8(wv, wv); // |w| (−128 stays 0x80 = 128 as u8)
                let sx = _mm256_sign_epi8(xv, wv); // x·sign(w)
                let prod = _mm256_maddubs_epi16(aw, sx);
                *s = _mm256_add_epi32(*s, _mm256_madd_epi16(prod, ones));
            }
            j += 32;
        }
        hsum4(&sums, acc);
    }

    /// VNNI: `vpdpbusd` of (x + 128) as u8 with w as i8, in the VEX (`vex`)
    /// or EVEX encoding. The caller removes the 128·Σw offset. Returns
    /// whether it ran, as [`avx2_rows4`].
    pub fn vnni_rows4(rows: &Rows<'_>, x: &[i8], cols: usize, acc: &mut [i32; 4], vex: bool) -> bool {
        let kernel = vnni(vex);
        if !(in_bounds(rows, x, cols) && kernel.available()) {
            return false;
        }
        // SAFETY: the encoding's features were checked at run time just
        // above, and `in_bounds` holds, so loads are in bounds as for AVX2.
        unsafe {
            if vex {
                vnni_vex(rows, x, cols, acc)
            } else {
                vnni_evex(rows, x, cols, acc)
            }
        }
        true
    }

    /// [`super::dot_blocks`] for VNNI: tiles of eight rows (then four)
    /// over one bounds-checked slice of the rows' bytes, as for AVX2, then
    /// the 128·Σw offset removed with the stored row sums (so `x` must
    /// cover whole rows).
    pub fn vnni_blocks(w: &QMatrix<'_>, r: usize, x: &[i8], acc: &mut [i32], vex: bool) -> usize {
        let cols = x.len();
        let Some((rows, data)) = tiled(w, r, cols, acc.len(), true) else {
            return 0;
        };
        if !vnni(vex).available() {
            return 0;
        }
        // SAFETY: the encoding's features were checked at run time just
        // above; `tiled` gave `rows` rows of `cols` bytes in `data`, `x` is
        // `cols` long, a multiple of 32, and `acc` holds at least `rows`
        // values.
        unsafe {
            if vex {
                vnni_vex_tiles(data, cols, rows, x, acc)
            } else {
                vnni_evex_tiles(data, cols, rows, x, acc)
            }
        }
        unbias(w, r, &mut acc[..rows]);
        rows
    }

    /// [`super::dot_blocks2`] for VNNI: four rows at a time for both
    /// vectors (eight accumulator chains, each weight loaded once), then
    /// both offsets removed.
    pub fn vnni_blocks2(w: &QMatrix<'_>, r: usize, x: [&[i8]; 2], acc: [&mut [i32]; 2], vex: bool) -> usize {
        let [a0, a1] = acc;
        let (cols, n) = (w.cols(), x[0].len());
        let Some((rows, data)) = tiled(w, r, n, a0.len().min(a1.len()), true) else {
            return 0;
        };
        if n != x[1].len() || !vnni(vex).available() {
            return 0;
        }
        // SAFETY: as in `vnni_blocks`, for both vectors and outputs.
        unsafe {
            if vex {
                vnni_vex_tiles2(data, cols, rows, x, [&mut *a0, &mut *a1])
            } else {
                vnni_evex_tiles2(data, cols, rows, x, [&mut *a0, &mut *a1])
            }
        }
        unbias(w, r, &mut a0[..rows]);
        unbias(w, r, &mut a1[..rows]);
        rows
    }

    /// Removes the 128·Σw that dotting x + 128 added to each row's sum.
    fn unbias(w: &QMatrix<'_>, r: usize, acc: &mut [i32]) {
        for (k, a) in acc.iter_mut().enumerate() {
            *a = a.wrapping_sub(w.rowsum(r + k).wrapping_mul(128));
        }
    }

    /// The VNNI tiles, one set per encoding: `vpdpbusd` of x + 128 (as u8)
    /// with the weights (as i8) adds into its accumulator, so a tile keeps
    /// eight dependent chains going — eight rows, or four rows for two
    /// vectors — enough to cover its latency, each `x` load serving every
    /// row and each weight load every vector. Exact integer sums, so every
    /// row's result is the four-row kernel's. The callers guarantee the
    /// features, `rows` rows of `cols` bytes in `data` (`rows` a multiple
    /// of four), `x` of `cols` bytes (a multiple of 32), and room for
    /// `rows` values in each output.
    macro_rules! vnni_tiles {
        ($tiles:ident, $tile:ident, $tiles2:ident, $features:literal, $dpbusd:ident) => {
            #[target_feature(enable = $features)]
            unsafe fn $tiles(data: &[u8], cols: usize, rows: usize, x: &[i8], out: &mut [i32]) {
                let mut i = 0;
                while i + 8 <= rows {
                    // SAFETY: rows i..i + 8 lie in `data` (the caller).
                    unsafe { $tile::<8>(data, cols, i, x, &mut out[i..i + 8]) };
                    i += 8;
                }
                if i < rows {
                    // SAFETY: as above for the last four rows.
                    unsafe { $tile::<4>(data, cols, i, x, &mut out[i..i + 4]) };
                }
            }

            #[target_feature(enable = $features)]
            #[inline]
            unsafe fn $tile<const N: usize>(data: &[u8], cols: usize, i: usize, x: &[i8], out: &mut [i32]) {
                let off = _mm256_set1_epi8(-128);
                let mut sums = [_mm256_setzero_si256(); N];
                let base = data.as_ptr();
                let mut j = 0;
                while j < cols {
                    // SAFETY: j + 32 ≤ cols = x.len(), and (i + k)·cols + j +
                    // 32 ≤ (i + k + 1)·cols ≤ data.len() for k < N.
                    unsafe {
                        let xu = _mm256_xor_si256(_mm256_loadu_si256(x.as_ptr().add(j) as *const __m256i), off);
                        for (k, s) in sums.iter_mut().enumerate() {
                            let wv = _mm256_loadu_si256(base.add((i + k) * cols + j) as *const __m256i);
                            *s = $dpbusd(*s, xu, wv);
                        }
                    }
                    j += 32;
                }
                for (sums, out) in sums.chunks_exact(4).zip(out.chunks_exact_mut(4)) {
                    let mut four = [0i32; 4];
                    hsum4(&[sums[0], sums[1], sums[2], sums[3]], &mut four);
                    out.copy_from_slice(&four);
                }
            }

            #[target_feature(enable = $features)]
            unsafe fn $tiles2(data: &[u8], cols: usize, rows: usize, x: [&[i8]; 2], out: [&mut [i32]; 2]) {
                let off = _mm256_set1_epi8(-128);
                let base = data.as_ptr();
                let [o0, o1] = out;
                for i in (0..rows).step_by(4) {
                    let (mut s0, mut s1) = ([_mm256_setzero_si256(); 4], [_mm256_setzero_si256(); 4]);
                    let mut j = 0;
                    while j < cols {
                        // SAFETY: j + 32 ≤ cols = both vectors' length, and
                        // (i + k)·cols + j + 32 ≤ data.len() for k < 4.
                        unsafe {
                            let x0 = _mm256_xor_si256(_mm256_loadu_si256(x[0].as_ptr().add(j) as *const __m256i), off);
                            let x1 = _mm256_xor_si256(_mm256_loadu_si256(x[1].as_ptr().add(j) as *const __m256i), off);
                            for k in 0..4 {
                                let wv = _mm256_loadu_si256(base.add((i + k) * cols + j) as *const __m256i);
                                s0[k] = $dpbusd(s0[k], x0, wv);
                                s1[k] = $dpbusd(s1[k], x1, wv);
                            }
                        }
                        j += 32;
                    }
                    let (mut f0, mut f1) = ([0i32; 4], [0i32; 4]);
                    hsum4(&s0, &mut f0);
                    hsum4(&s1, &mut f1);
                    o0[i..i + 4].copy_from_slice(&f0);
                    o1[i..i + 4].copy_from_slice(&f1);
                }
            }
        };
    }
    vnni_tiles!(
        vnni_vex_tiles,
        vnni_vex_tile,
        vnni_vex_tiles2,
        "avx2,avxvnni",
        _mm256_dpbusd_avx_epi32
    );
    vnni_tiles!(
        vnni_evex_tiles,
        vnni_evex_tile,
        vnni_evex_tiles2,
        "avx2,avx512f,avx512vl,avx512vnni",
        _mm256_dpbusd_epi32
    );

    #[target_feature(enable = "avx2,avxvnni")]
    unsafe fn vnni_vex(rows: &Rows<'_>, x: &[i8], cols: usize, acc: &mut [i32; 4]) {
        let off = _mm256_set1_epi8(-128);
        let mut sums = [_mm256_setzero_si256(); 4];
        let mut j = 0;
        while j < cols {
            // SAFETY: j + 32 ≤ cols ≤ x.len() (`in_bounds`).
            let xv = unsafe { _mm256_loadu_si256(x.as_ptr().add(j) as *const __m256i) };
            let xu = _mm256_xor_si256(xv, off); // x + 128 as u8
            for (row, s) in rows.iter().zip(sums.iter_mut()) {
                // SAFETY: j + 32 ≤ cols ≤ row.len() (`in_bounds`).
                let wv = unsafe { _mm256_loadu_si256(row.as_ptr().add(j) as *const __m256i) };
                *s = _mm256_dpbusd_avx_epi32(*s, xu, wv);
            }
            j += 32;
        }
        hsum4(&sums, acc);
    }

    #[target_feature(enable = "avx2,avx512f,avx512vl,avx512vnni")]
    unsafe fn vnni_evex(rows: &Rows<'_>, x: &[i8], cols: usize, acc: &mut [i32; 4]) {
        let off = _mm256_set1_epi8(-128);
        let mut sums = [_mm256_setzero_si256(); 4];
        let mut j = 0;
        while j < cols {
            // SAFETY: j + 32 ≤ cols ≤ x.len() (`in_bounds`).
            let xv = unsafe { _mm256_loadu_si256(x.as_ptr().add(j) as *const __m256i) };
            let xu = _mm256_xor_si256(xv, off);
            for (row, s) in rows.iter().zip(sums.iter_mut()) {
                // SAFETY: j + 32 ≤ cols ≤ row.len() (`in_bounds`).
                let wv = unsafe { _mm256_loadu_si256(row.as_ptr().add(j) as *const __m256i) };
                *s = _mm256_dpbusd_epi32(*s, xu, wv);
            }
            j += 32;
        }
        hsum4(&sums, acc);
    }
}

/// The Cortex-M kernel: Armv7E-M's DSP extension, the CMSIS-NN way. A word
/// of four int8 is split by `sxtb16` into its even and odd bytes, each pair
/// sign-extended to two 16-bit halves, and `smlad` adds both halves'
/// products to a 32-bit accumulator: four multiply-adds in four
/// instructions per row, where the scalar loop needs eight or more. The
/// integer sums are exact, so the result is the scalar loop's bit for bit.
/// The instructions are reached through `asm!` (their intrinsics are not
/// stable); they touch registers only.
#[cfg(procgen3d_dsp)]
#[allow(unsafe_code)]
mod dsp {
    use core::arch::asm;

    /// Bytes 0 and 2 of `x`, each sign-extended to a 16-bit half.
    #[inline(always)]
    fn even(x: u32) -> u32 {
        let r: u32;
        // SAFETY: a register-to-register instruction of every Armv7E-M core.
        unsafe {
            asm!("sxtb16 {r}, {x}", r = lateout(reg) r, x = in(reg) x, options(pure, nomem, nostack, preserves_flags))
        };
        r
    }

    /// Bytes 1 and 3 of `x`, each sign-extended to a 16-bit half.
    #[inline(always)]
    fn odd(x: u32) -> u32 {
        let r: u32;
        // SAFETY: as `even`, with the operand rotated by 8 bits first.
        unsafe {
            asm!("sxtb16 {r}, {x}, ror #8", r = lateout(reg) r, x = in(reg) x, options(pure, nomem, nostack, preserves_flags))
        };
        r
    }

    /// `acc + lo(a)·lo(b) + hi(a)·hi(b)`, 16-bit signed halves.
    #[inline(always)]
    fn smlad(a: u32, b: u32, acc: i32) -> i32 {
        let r: i32;
        // SAFETY: a register-to-register instruction of every Armv7E-M core
        // (it may set the sticky Q flag, which nothing here reads).
        unsafe {
            asm!("smlad {r}, {a}, {b}, {acc}", r = lateout(reg) r, a = in(reg) a, b = in(reg) b, acc = in(reg) acc, options(pure, nomem, nostack))
        };
        r
    }

    fn word(b: &[u8]) -> u32 {
        u32::from_le_bytes([b[0], b[1], b[2], b[3]])
    }

    /// Dots of four rows with `x` (its length a multiple of 4, no longer
    /// than any row: the caller clamps) added to `acc`, two rows at a
    /// time: each word of `x` is loaded and split once for both, and the
    /// loop's state (two accumulators, three pointers) stays in the
    /// registers a Cortex-M has (four rows at a time spill to the stack).
    pub fn rows4(rows: &[&[u8]; 4], x: &[i8], acc: &mut [i32; 4]) {
        let n = x.len() / 4 * 4;
        for pair in 0..2 {
            let (a, b) = (&rows[2 * pair][..n], &rows[2 * pair + 1][..n]);
            let (mut sa, mut sb) = (acc[2 * pair], acc[2 * pair + 1]);
            for ((x4, a4), b4) in x.chunks_exact(4).zip(a.chunks_exact(4)).zip(b.chunks_exact(4)) {
                let xw = u32::from_le_bytes([x4[0] as u8, x4[1] as u8, x4[2] as u8, x4[3] as u8]);
                let (xe, xo) = (even(xw), odd(xw));
                let (wa, wb) = (word(a4), word(b4));
                sa = smlad(odd(wa), xo, smlad(even(wa), xe, sa));
                sb = smlad(odd(wb), xo, smlad(even(wb), xe, sb));
            }
            acc[2 * pair] = sa;
            acc[2 * pair + 1] = sb;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{gemv, quantize, quantize_range, row_sum, Kernel, Le32, QMatrix};
    use crate::rng::Rng;

    /// The SIMD kernels to test, as `tests/src/lib.rs` picks them.
    fn simd_kernels() -> std::vec::Vec<Kernel> {
        let required = std::env::var("PROCGEN3D_REQUIRE_KERNELS").unwrap_or_default();
        match super::super::simd_kernels_under_test(&required) {
            Ok(run) => {
                std::eprintln!("SIMD kernels tested: {:?}", run);
                run.to_vec()
            }
            Err(k) => panic!(
                "PROCGEN3D_REQUIRE_KERNELS={required}, but kernel {} does not run here",
                k.name()
            ),
        }
    }

    #[test]
    fn simd_kernels_equal_scalar_bit_for_bit() {
        let kernels = simd_kernels();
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
            let w = QMatrix::new(rows, cols, data, Le32(&scales[..4 * rows]), Le32(&rowsum[..4 * rows])).unwrap();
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
                for &kernel in &kernels {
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
    fn short_or_mismatched_buffers_are_refused_or_clamped() {
        let data = [1u8; 64];
        let four = [0u8; 16];
        // A matrix whose bytes do not fit its shape cannot be built.
        assert_eq!(
            QMatrix::new(4, 32, &data[..100 % 64], Le32(&four), Le32(&four)).unwrap_err(),
            super::super::ShapeError::Data {
                expected: 128,
                found: 36
            }
        );
        assert_eq!(
            QMatrix::new(usize::MAX, 2, &data, Le32(&four), Le32(&four)).unwrap_err(),
            super::super::ShapeError::Overflow
        );
        assert_eq!(
            QMatrix::new(2, 32, &data, Le32(&four[..4]), Le32(&four)).unwrap_err(),
            super::super::ShapeError::Scales
        );
        // Asking for rows past the end, or with a longer vector than a row,
        // reads only what exists, for every kernel.
        let w = QMatrix::new(2, 32, &data, Le32(&four), Le32(&four)).unwrap();
        let x = [1i8; 96];
        for kernel in Kernel::ALL {
            let mut acc = [7; 4];
            super::dot_rows(kernel, &w, 1, 4, &x, &mut acc);
            assert_eq!(acc, [32, 0, 0, 0], "{}", kernel.name());
            super::dot_rows(kernel, &w, 5, 4, &x, &mut acc);
            assert_eq!(acc, [0; 4]);
            let mut y = [0f32; 8];
            let mut q = [0i8; 96];
            let v = quantize(&[1.0; 96], &mut q);
            gemv(kernel, &w, &v, None, &mut y);
            assert_eq!(y[2..], [0.0; 6]);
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
