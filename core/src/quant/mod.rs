//! int8 matrix–vector products (DESIGN §5): weights int8, symmetric, one f32
//! scale per output row; activations quantised per token to int8; int32
//! accumulation; one float multiply per output.
//!
//! Activations come in two codes. [`quantize`] is DESIGN §5's absmax code,
//! symmetric about zero, for the inputs that straddle it (LayerNorm outputs,
//! attention outputs, embeddings). [`quantize_range`] spends the 255 levels on
//! the vector's own `[min, max]` (a per-token offset): GELU outputs lie in
//! `[−0.17, max]`, so the absmax code wastes half its levels on negatives
//! nobody has; on the trained tree prior it flipped 2% of the head's argmaxes
//! against the float reference where the range code flips 1%
//! (`BENCHMARKS.md`, int8 inference). The offset costs one extra multiply–add
//! per output row (`offset · scale_r · Σ_k w_rk`, with the row sums the model
//! file already carries); the integer dot products are the same kernels.
//!
//! The integer dot products are exact, so every kernel — the portable scalar
//! one and the x86-64 AVX2 and VNNI ones in [`simd`] — gives bit-identical
//! results; [`Kernel::detect`] picks the fastest the CPU has, at run time and
//! without `std`.

pub mod codes;
pub mod cpu;
pub mod float;
pub mod simd;

/// Little-endian 32-bit values borrowed from bytes (model files are not
/// aligned, so values are decoded on access instead of cast).
#[derive(Clone, Copy, Debug, Default)]
pub struct Le32<'a>(pub &'a [u8]);

impl<'a> Le32<'a> {
    /// Number of values.
    pub fn len(&self) -> usize {
        self.0.len() / 4
    }

    /// Whether there is no value.
    pub fn is_empty(&self) -> bool {
        self.0.len() < 4
    }

    fn word(&self, i: usize) -> [u8; 4] {
        match self.0.get(4 * i..4 * i + 4) {
            Some(b) => [b[0], b[1], b[2], b[3]],
            None => [0; 4],
        }
    }

    /// Value `i` as f32 (0 past the end).
    pub fn f32(&self, i: usize) -> f32 {
        f32::from_le_bytes(self.word(i))
    }

    /// Value `i` as i32 (0 past the end).
    pub fn i32(&self, i: usize) -> i32 {
        i32::from_le_bytes(self.word(i))
    }

    /// Copies values `from..from + out.len()` as f32 into `out` (0 past
    /// the end).
    pub fn copy_f32(&self, from: usize, out: &mut [f32]) {
        let (words, rest) = self.words_from(from, out.len());
        for (o, w) in out.iter_mut().zip(words) {
            *o = f32::from_le_bytes([w[0], w[1], w[2], w[3]]);
        }
        let n = out.len();
        out[n - rest..].fill(0.0);
    }

    /// Adds values `from..from + x.len()` as f32 to `x`, element by
    /// element (0 past the end): one pass over whole words the compiler
    /// vectorises, where reading each value by index checked its bounds
    /// one at a time.
    pub fn add_f32(&self, from: usize, x: &mut [f32]) {
        let (words, rest) = self.words_from(from, x.len());
        for (a, w) in x.iter_mut().zip(words) {
            *a += f32::from_le_bytes([w[0], w[1], w[2], w[3]]);
        }
        let n = x.len();
        for a in &mut x[n - rest..] {
            *a += 0.0;
        }
    }

    /// The whole words of values `from..from + n`, and how many of the `n`
    /// lie past the end.
    pub(crate) fn words_from(&self, from: usize, n: usize) -> (core::slice::ChunksExact<'a, u8>, usize) {
        let bytes = self.0.get(from.saturating_mul(4)..).unwrap_or(&[]);
        let have = (bytes.len() / 4).min(n);
        (bytes[..4 * have].chunks_exact(4), n - have)
    }
}

/// A row-major int8 matrix with one scale per row, borrowed from a model file.
///
/// The fields are private so that the shape invariant the SIMD kernels rely
/// on — `data.len() == rows · cols`, at least `rows` scales and row sums —
/// is checked once, in [`QMatrix::new`], and holds for every value of the
/// type.
#[derive(Clone, Copy, Debug)]
pub struct QMatrix<'a> {
    rows: usize,
    cols: usize,
    data: &'a [u8],
    scales: Le32<'a>,
    rowsum: Le32<'a>,
}

/// Why bytes do not make a [`QMatrix`] of the asked shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeError {
    /// `rows · cols` overflows `usize`.
    Overflow,
    /// `data` does not hold exactly `rows · cols` bytes.
    Data {
        /// Bytes the shape needs.
        expected: usize,
        /// Bytes given.
        found: usize,
    },
    /// Fewer than `rows` scales.
    Scales,
    /// Fewer than `rows` row sums.
    RowSums,
}

impl core::fmt::Display for ShapeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ShapeError::Overflow => write!(f, "rows × cols overflows"),
            ShapeError::Data { expected, found } => {
                write!(f, "int8 matrix needs {expected} bytes, has {found}")
            }
            ShapeError::Scales => write!(f, "fewer scales than rows"),
            ShapeError::RowSums => write!(f, "fewer row sums than rows"),
        }
    }
}

impl<'a> QMatrix<'a> {
    /// A `rows × cols` matrix over `data` (row-major int8 as bytes), one f32
    /// scale and one i32 row sum (`Σ_j w_rj`, the VNNI kernel's offset
    /// correction) per row; refuses bytes that do not fit the shape.
    pub fn new(
        rows: usize,
        cols: usize,
        data: &'a [u8],
        scales: Le32<'a>,
        rowsum: Le32<'a>,
    ) -> Result<QMatrix<'a>, ShapeError> {
        let expected = rows.checked_mul(cols).ok_or(ShapeError::Overflow)?;
        if data.len() != expected {
            return Err(ShapeError::Data {
                expected,
                found: data.len(),
            });
        }
        if scales.len() < rows {
            return Err(ShapeError::Scales);
        }
        if rowsum.len() < rows {
            return Err(ShapeError::RowSums);
        }
        Ok(QMatrix {
            rows,
            cols,
            data,
            scales,
            rowsum,
        })
    }

    /// The 0 × 0 matrix (what a missing tensor reads as).
    pub const fn empty() -> QMatrix<'static> {
        QMatrix {
            rows: 0,
            cols: 0,
            data: &[],
            scales: Le32(&[]),
            rowsum: Le32(&[]),
        }
    }

    /// Rows (outputs).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns (inputs).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Row `r`'s weights as bytes (empty past the last row).
    pub fn row(&self, r: usize) -> &'a [u8] {
        let data: &'a [u8] = self.data;
        data.get(r * self.cols..(r + 1) * self.cols).unwrap_or(&[])
    }

    /// Row `r`'s scale.
    pub fn scale(&self, r: usize) -> f32 {
        self.scales.f32(r)
    }

    /// Row `r`'s stored sum `Σ_j w_rj`.
    pub fn rowsum(&self, r: usize) -> i32 {
        self.rowsum.i32(r)
    }
}

/// Whether this build targets Armv7E-M's DSP extension (a build-time
/// choice, `build.rs`: Cortex-M has no run-time feature detection to speak
/// of).
const DSP: bool = cfg!(procgen3d_dsp);

/// Which dot-product kernel runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// Portable Rust.
    Scalar,
    /// AVX2 `maddubs` with the sign trick.
    Avx2,
    /// `vpdpbusd` on 256-bit vectors in its AVX-VNNI (VEX) encoding, with
    /// the +128 activation offset and the 128·rowsum correction.
    VnniVex,
    /// The same instruction in its AVX-512 VNNI + VL (EVEX) encoding.
    VnniEvex,
    /// Armv7E-M's DSP extension (`sxtb16` + `smlad`: two 16-bit
    /// multiply-adds per instruction), on Cortex-M4/M7 builds.
    Dsp,
}

impl Kernel {
    /// Every kernel, the scalar reference first.
    pub const ALL: [Kernel; 5] = [
        Kernel::Scalar,
        Kernel::Avx2,
        Kernel::VnniVex,
        Kernel::VnniEvex,
        Kernel::Dsp,
    ];

    /// The fastest kernel this CPU supports (the VEX encoding where both
    /// VNNI encodings exist: same instruction, shorter code; on Arm, the
    /// DSP kernel wherever the build targets the DSP extension).
    pub fn detect() -> Kernel {
        if DSP {
            return Kernel::Dsp;
        }
        let f = cpu::features();
        if f.avx2 && f.avx_vnni {
            Kernel::VnniVex
        } else if f.avx2 && f.avx512_vnni {
            Kernel::VnniEvex
        } else if f.avx2 {
            Kernel::Avx2
        } else {
            Kernel::Scalar
        }
    }

    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        let f = cpu::features();
        match self {
            Kernel::Scalar => true,
            Kernel::Avx2 => f.avx2,
            Kernel::VnniVex => f.avx2 && f.avx_vnni,
            Kernel::VnniEvex => f.avx2 && f.avx512_vnni,
            Kernel::Dsp => DSP,
        }
    }

    /// Whether the kernel is an x86-64 SIMD one on a CPU with AVX2 (never
    /// off x86-64): where the f32 kernels' and the activation codes' AVX2
    /// twins run ([`float`], [`codes`]).
    pub(crate) fn with_avx2(self) -> bool {
        cfg!(target_arch = "x86_64")
            && matches!(self, Kernel::Avx2 | Kernel::VnniVex | Kernel::VnniEvex)
            && Kernel::Avx2.available()
    }

    /// Whether the kernel is one of this architecture's (an x86-64 kernel
    /// cannot run on Arm, whatever the CPU).
    pub fn native(self) -> bool {
        match self {
            Kernel::Scalar => true,
            Kernel::Avx2 | Kernel::VnniVex | Kernel::VnniEvex => cfg!(target_arch = "x86_64"),
            Kernel::Dsp => cfg!(target_arch = "arm"),
        }
    }

    /// Name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Avx2 => "avx2",
            Kernel::VnniVex => "vnni-vex",
            Kernel::VnniEvex => "vnni-evex",
            Kernel::Dsp => "dsp",
        }
    }
}

/// The SIMD kernels a test run compares with the scalar one: those this
/// CPU runs, or `Err` with the first kernel that `required` names (`all`,
/// or a comma list of [`Kernel::name`]s) but this CPU does not run. Test
/// harnesses read `required` from `PROCGEN3D_REQUIRE_KERNELS`, so that no
/// kernel goes untested unnoticed.
pub fn simd_kernels_under_test(required: &str) -> Result<heapless::Vec<Kernel, 4>, Kernel> {
    let mut run = heapless::Vec::new();
    for kernel in Kernel::ALL.into_iter().skip(1) {
        if kernel.available() {
            // Four SIMD kernels, four slots.
            let _ = run.push(kernel);
        } else if (required == "all" && kernel.native()) || required.split(',').any(|r| r.trim() == kernel.name()) {
            return Err(kernel);
        }
    }
    Ok(run)
}

/// An activation vector quantised to int8 with one scale and one offset.
#[derive(Debug)]
pub struct QVec<'a> {
    /// Quantised values (±127).
    pub values: &'a mut [i8],
    /// `x ≈ offset + values · scale`.
    pub scale: f32,
    /// The code's centre: 0 for [`quantize`], the midpoint of the range for
    /// [`quantize_range`].
    pub offset: f32,
}

/// The code of a vector that is `offset` everywhere: zeros at scale 0.
fn constant(values: &mut [i8], offset: f32) -> QVec<'_> {
    values.fill(0);
    QVec {
        values,
        scale: 0.0,
        offset,
    }
}

/// Quantises `x` into `out` (same length) by absmax: `scale = max|x| / 127`.
/// Zero or non-finite inputs give scale 0 (and zeros).
pub fn quantize<'a>(x: &[f32], out: &'a mut [i8]) -> QVec<'a> {
    quantize_with(Kernel::Scalar, x, out)
}

/// [`quantize`] through `kernel`'s loops ([`codes`]): the same codes and
/// scale bit for bit, eight values at a time on an AVX2 kernel.
pub fn quantize_with<'a>(kernel: Kernel, x: &[f32], out: &'a mut [i8]) -> QVec<'a> {
    let amax = codes::amax(kernel, x);
    let n = x.len().min(out.len());
    if !(amax > 0.0 && amax.is_finite()) {
        return constant(&mut out[..n], 0.0);
    }
    // The products stay within ±127.
    codes::encode(kernel, &x[..n], 0.0, 127.0 / amax, &mut out[..n]);
    QVec {
        values: &mut out[..n],
        scale: amax / 127.0,
        offset: 0.0,
    }
}

/// `libm::roundf(q).clamp(−127, 127) as i8` — rounded half away from zero,
/// saturated, NaN to 0 — without the call: clamped to ±127.5 first (which
/// rounds the same), then truncated and stepped by the exact fraction. Plain
/// arithmetic the compiler vectorises, the same on every target; equal to
/// the libm form for every f32 (an ignored test checks all 2³² of them).
#[inline]
pub fn code(q: f32) -> i8 {
    let c = q.clamp(-127.5, 127.5);
    let t = c as i32;
    let frac = c - t as f32;
    (t + (frac >= 0.5) as i32 - (frac <= -0.5) as i32).clamp(-127, 127) as i8
}

/// Quantises `x` into `out` (same length) over its own range:
/// `offset = (max + min) / 2`, `scale = (max − min) / 254`, so the 255 codes
/// span `[min, max]` whatever its sign. A constant vector is its offset with
/// scale 0; a vector with any non-finite value gives zeros (scale and offset
/// 0).
pub fn quantize_range<'a>(x: &[f32], out: &'a mut [i8]) -> QVec<'a> {
    quantize_range_with(Kernel::Scalar, x, out)
}

/// [`quantize_range`] through `kernel`'s loops ([`codes`]): the same codes,
/// scale and offset bit for bit.
pub fn quantize_range_with<'a>(kernel: Kernel, x: &[f32], out: &'a mut [i8]) -> QVec<'a> {
    let n = x.len().min(out.len());
    let (lo, hi, finite) = codes::extent(kernel, &x[..n]);
    if n == 0 || !finite {
        return constant(&mut out[..n], 0.0);
    }
    let offset = 0.5 * lo + 0.5 * hi;
    let half = 0.5 * hi - 0.5 * lo;
    if half <= 0.0 {
        return constant(&mut out[..n], offset);
    }
    codes::encode(kernel, &x[..n], offset, 127.0 / half, &mut out[..n]);
    QVec {
        values: &mut out[..n],
        scale: half / 127.0,
        offset,
    }
}

/// `y = W x (+ bias)`: integer dots through `kernel`, then one multiply by
/// `scale_r · scale_x` per row (and, for a vector with an offset, plus
/// `offset · scale_r · Σ_k w_rk`). Computes `min(w.rows, y.len())` rows over
/// the first `min(w.cols, x.values.len())` columns, so no length mismatch can
/// reach past either buffer.
pub fn gemv(kernel: Kernel, w: &QMatrix<'_>, x: &QVec<'_>, bias: Option<Le32<'_>>, y: &mut [f32]) {
    let rows = w.rows.min(y.len());
    let cols = w.cols.min(x.values.len());
    let code = Code::of(x);
    let x = &x.values[..cols];
    let mut r = 0;
    while r < rows {
        let span = (rows - r).min(BLOCK_ROWS);
        rows_into(kernel, w, r, span, x, code, bias, y);
        r += span;
    }
}

/// Most rows [`rows_into`] dots in one call.
const BLOCK_ROWS: usize = 64;

/// Rows `r..r + span` of `y` (`span` at most [`BLOCK_ROWS`]) from `x`: as
/// many as the kernel dots in whole blocks at once ([`simd::dot_blocks`]),
/// the rest four at a time ([`simd::dot_rows`]), each rescaled by
/// [`finish_rows`]. The dots are the same either way.
#[allow(clippy::too_many_arguments)]
fn rows_into(
    kernel: Kernel,
    w: &QMatrix<'_>,
    r: usize,
    span: usize,
    x: &[i8],
    code: Code,
    bias: Option<Le32<'_>>,
    y: &mut [f32],
) {
    let mut block = [0i32; BLOCK_ROWS];
    let done = simd::dot_blocks(kernel, w, r, x, &mut block[..span.min(BLOCK_ROWS)]);
    finish_rows(w, r, &block[..done], code, bias, y);
    rows_left(kernel, w, r + done, r + span, x, code, bias, y);
}

/// Rows `q..end` of `y` four at a time ([`simd::dot_rows`]): what whole
/// blocks leave.
#[allow(clippy::too_many_arguments)]
fn rows_left(
    kernel: Kernel,
    w: &QMatrix<'_>,
    mut q: usize,
    end: usize,
    x: &[i8],
    code: Code,
    bias: Option<Le32<'_>>,
    y: &mut [f32],
) {
    while q < end {
        let n = (end - q).min(4);
        let mut acc = [0i32; 4];
        simd::dot_rows(kernel, w, q, n, x, &mut acc);
        finish_rows(w, q, &acc[..n], code, bias, y);
        q += n;
    }
}

/// [`rows_into`] for two lanes at once ([`simd::dot_blocks2`]: each weight
/// read once for both), falling back to one lane at a time where the
/// kernel has no two-lane form. The same dots and rescaling, so each lane
/// is its [`rows_into`] bit for bit.
#[allow(clippy::too_many_arguments)]
fn rows_into2(
    kernel: Kernel,
    w: &QMatrix<'_>,
    r: usize,
    span: usize,
    x: [&[i8]; 2],
    code: [Code; 2],
    bias: Option<Le32<'_>>,
    y: [&mut [f32]; 2],
) {
    let [y0, y1] = y;
    let (mut b0, mut b1) = ([0i32; BLOCK_ROWS], [0i32; BLOCK_ROWS]);
    let span_b = span.min(BLOCK_ROWS);
    let done = simd::dot_blocks2(kernel, w, r, x, [&mut b0[..span_b], &mut b1[..span_b]]);
    if done == 0 {
        rows_into(kernel, w, r, span, x[0], code[0], bias, y0);
        rows_into(kernel, w, r, span, x[1], code[1], bias, y1);
        return;
    }
    finish_rows(w, r, &b0[..done], code[0], bias, y0);
    finish_rows(w, r, &b1[..done], code[1], bias, y1);
    rows_left(kernel, w, r + done, r + span, x[0], code[0], bias, y0);
    rows_left(kernel, w, r + done, r + span, x[1], code[1], bias, y1);
}

/// The scale and offset of a quantised vector whose values lie elsewhere
/// (a lane of [`gemm_lanes`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Code {
    /// [`QVec::scale`].
    pub scale: f32,
    /// [`QVec::offset`].
    pub offset: f32,
}

impl Code {
    /// The code of `x`.
    pub fn of(x: &QVec<'_>) -> Code {
        Code {
            scale: x.scale,
            offset: x.offset,
        }
    }
}

/// Rows `r..r + acc.len()` of `y` from their integer dots `acc`: the one
/// rescaling both [`gemv`] and [`gemm_lanes`] use, so a lane is a `gemv`
/// bit for bit (a row past `y` is left out). A decoder's rows are short, so
/// this runs once per 128–768 multiply-adds: one pass over whole words of
/// the scales, row sums and bias, which the compiler vectorises, instead of
/// reading each by index (the per-row arithmetic is the same, so the
/// results are).
#[inline]
fn finish_rows(w: &QMatrix<'_>, r: usize, acc: &[i32], x: Code, bias: Option<Le32<'_>>, y: &mut [f32]) {
    let y = y.get_mut(r..).unwrap_or(&mut []);
    let n = acc.len().min(y.len());
    let (acc, y) = (&acc[..n], &mut y[..n]);
    let (scales, short_s) = w.scales.words_from(r, n);
    let (sums, short_r) = w.rowsum.words_from(r, n);
    let (bias_words, short_b) = match bias {
        Some(b) => b.words_from(r, n),
        None => (Le32(&[]).words_from(0, 0).0, 0),
    };
    if short_s + short_r + short_b > 0 {
        // Not from a checked matrix and bias: value by value, 0 past an end.
        for (k, (&a, yk)) in acc.iter().zip(y.iter_mut()).enumerate() {
            let scale = w.scale(r + k);
            let mut v = a as f32 * (scale * x.scale);
            if x.offset != 0.0 {
                v += x.offset * (scale * w.rowsum(r + k) as f32);
            }
            *yk = match bias {
                Some(b) => v + b.f32(r + k),
                None => v,
            };
        }
        return;
    }
    let word = |b: &[u8]| [b[0], b[1], b[2], b[3]];
    let rows = acc.iter().zip(y.iter_mut()).zip(scales);
    match (x.offset != 0.0, bias.is_some()) {
        (false, false) => {
            for ((&a, yk), s) in rows {
                *yk = a as f32 * (f32::from_le_bytes(word(s)) * x.scale);
            }
        }
        (false, true) => {
            for (((&a, yk), s), b) in rows.zip(bias_words) {
                *yk = a as f32 * (f32::from_le_bytes(word(s)) * x.scale) + f32::from_le_bytes(word(b));
            }
        }
        (true, false) => {
            for (((&a, yk), s), m) in rows.zip(sums) {
                let scale = f32::from_le_bytes(word(s));
                *yk = a as f32 * (scale * x.scale) + x.offset * (scale * i32::from_le_bytes(word(m)) as f32);
            }
        }
        (true, true) => {
            for ((((&a, yk), s), m), b) in rows.zip(sums).zip(bias_words) {
                let scale = f32::from_le_bytes(word(s));
                let v = a as f32 * (scale * x.scale) + x.offset * (scale * i32::from_le_bytes(word(m)) as f32);
                *yk = v + f32::from_le_bytes(word(b));
            }
        }
    }
}

/// [`gemv`] for several activation vectors at once (lanes): lane `k`'s
/// values are `xs[k·x_stride..]` (its first `min(w.cols, x_stride)`),
/// its code `codes[k]`, and its output `ys[y_at + k·y_stride..]` (`w.rows`
/// values). Each block of up to 64 weight rows is read once and dotted with
/// every lane while it sits in cache, so K lanes cost far less than K
/// calls when the weights, not the arithmetic, bound a call; each lane's
/// result is its `gemv`'s bit for bit (the same kernel and rescaling).
/// Lanes whose buffers fall short are skipped, so no length reaches past
/// a buffer.
#[allow(clippy::too_many_arguments)]
pub fn gemm_lanes(
    kernel: Kernel,
    w: &QMatrix<'_>,
    xs: &[i8],
    x_stride: usize,
    codes: &[Code],
    bias: Option<Le32<'_>>,
    ys: &mut [f32],
    y_at: usize,
    y_stride: usize,
) {
    let cols = w.cols.min(x_stride);
    let rows = w.rows;
    // The lanes whose input and output both fit.
    let (x_len, y_len) = (xs.len(), ys.len());
    let fits = |k: usize| (k + 1) * x_stride <= x_len && y_at + k * y_stride + rows <= y_len;
    let mut r = 0;
    while r < rows {
        // Up to 64 rows at a time: they stay in cache while every lane
        // goes over them.
        let span = (rows - r).min(BLOCK_ROWS);
        let x = |k: usize| &xs[k * x_stride..k * x_stride + cols];
        let mut k = 0;
        while k < codes.len() {
            let at = y_at + k * y_stride;
            // Two lanes together where both fit and their outputs do not
            // overlap (a stride of at least a lane's rows).
            if k + 1 < codes.len() && fits(k) && fits(k + 1) && y_stride >= rows {
                let (first, second) = ys[at..].split_at_mut(y_stride);
                rows_into2(
                    kernel,
                    w,
                    r,
                    span,
                    [x(k), x(k + 1)],
                    [codes[k], codes[k + 1]],
                    bias,
                    [&mut first[..rows], &mut second[..rows]],
                );
                k += 2;
                continue;
            }
            if fits(k) {
                rows_into(kernel, w, r, span, x(k), codes[k], bias, &mut ys[at..at + rows]);
            }
            k += 1;
        }
        r += span;
    }
}

/// Whether `kernel` gives the scalar kernel's integer dots, bit for bit,
/// for every row of `w` with `x`: the twin check a target without a test
/// harness runs on itself (the Cortex-M firmware, over every int8 tensor of
/// its model).
pub fn agrees_with_scalar(kernel: Kernel, w: &QMatrix<'_>, x: &[i8]) -> bool {
    let mut r = 0;
    while r < w.rows() {
        let (mut a, mut b) = ([0i32; 4], [0i32; 4]);
        simd::dot_rows(kernel, w, r, 4, x, &mut a);
        simd::dot_rows(Kernel::Scalar, w, r, 4, x, &mut b);
        if a != b {
            return false;
        }
        r += 4;
    }
    true
}

/// Row sum `r` of an int8 matrix (for [`QMatrix::new`]'s row sums).
pub fn row_sum(data: &[u8], cols: usize, r: usize) -> i32 {
    data.get(r * cols..(r + 1) * cols)
        .map_or(0, |row| row.iter().map(|&b| b as i8 as i32).sum())
}

#[cfg(test)]
mod tests {
    use super::{code, gemm_lanes, gemv, quantize, quantize_range, row_sum, Code, Kernel, Le32, QMatrix};
    use crate::rng::Rng;
    use std::vec::Vec;

    /// The bulk readers of little-endian floats are the value-by-value
    /// reads, bit for bit, past the end (zeros) and with −0 in `x` too.
    #[test]
    fn bulk_reads_are_the_indexed_ones() {
        let vals = [1.5f32, -0.0, 3.25, f32::MIN_POSITIVE, -7.0, 0.1];
        let bytes: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
        let w = Le32(&bytes);
        for from in [0usize, 2, 5, 6, 9, 1000] {
            for n in [0usize, 1, 3, 8] {
                let mut copied = [9.0f32; 8];
                w.copy_f32(from, &mut copied[..n]);
                let mut added = [-0.0f32, 2.0, -0.0, 1.0, -0.0, 0.5, -0.0, 4.0];
                let mut want = added;
                w.add_f32(from, &mut added[..n]);
                for k in 0..n {
                    let v = w.f32(from.saturating_add(k));
                    want[k] += v;
                    assert_eq!(copied[k].to_bits(), v.to_bits(), "copy from {from}, {k}");
                    assert_eq!(added[k].to_bits(), want[k].to_bits(), "add from {from}, {k}");
                }
            }
        }
        // Offsets whose byte position overflows: nothing to read, zeros.
        for from in [usize::MAX / 4 + 1, usize::MAX] {
            let mut copied = [9.0f32; 3];
            w.copy_f32(from, &mut copied);
            assert_eq!(copied, [0.0; 3]);
            let mut added = [1.0f32, -0.0, 2.0];
            w.add_f32(from, &mut added);
            assert_eq!(added.map(f32::to_bits), [1.0f32, 0.0, 2.0].map(f32::to_bits));
        }
    }

    /// A GELU-shaped vector: one-sided, from −0.17 to a few units.
    fn gelu_like(out: &mut [f32; 64]) {
        for (i, v) in out.iter_mut().enumerate() {
            let t = i as f32 / 63.0;
            *v = -0.17 + 3.0 * t * t * t + 0.01 * ((i * 7) % 5) as f32;
        }
    }

    #[test]
    fn the_range_code_reconstructs_within_half_a_step_and_halves_the_step() {
        let mut x = [0f32; 64];
        gelu_like(&mut x);
        let (mut qa, mut qr) = ([0i8; 64], [0i8; 64]);
        let a = quantize(&x, &mut qa);
        let r = quantize_range(&x, &mut qr);
        // [−0.17, 3.07]: absmax steps of 3.07/127, range steps of 3.24/254.
        assert!(r.scale < 0.55 * a.scale, "{} vs {}", r.scale, a.scale);
        for (v, q) in x.iter().zip(r.values.iter()) {
            let back = r.offset + *q as f32 * r.scale;
            assert!((back - v).abs() <= 0.5 * r.scale * 1.0001 + 1e-7, "{v} → {back}");
        }
        // Both ends of the range are codes ±127.
        assert_eq!(r.values.iter().min(), Some(&-127));
        assert_eq!(r.values.iter().max(), Some(&127));
    }

    #[test]
    fn the_range_code_handles_constants_and_non_finite_values() {
        let mut q = [5i8; 4];
        let v = quantize_range(&[0.25; 4], &mut q);
        assert_eq!((v.scale, v.offset), (0.0, 0.25));
        assert_eq!(v.values, &[0; 4]);
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let v = quantize_range(&[1.0, bad, 0.5, 2.0], &mut q);
            assert_eq!((v.scale, v.offset), (0.0, 0.0));
            assert_eq!(v.values, &[0; 4]);
        }
        let v = quantize_range(&[], &mut q);
        assert!(v.values.is_empty());
        // Extremes of f32 do not overflow the midpoint or the step.
        let v = quantize_range(&[f32::MAX, -f32::MAX], &mut q);
        assert!(v.scale.is_finite() && v.offset == 0.0);
        assert_eq!(v.values, &[127, -127]);
    }

    #[test]
    fn gemv_adds_the_offset_through_the_row_sums() {
        // y = W x with x = offset + q·scale, against the float product of W
        // and the dequantised vector; a constant vector (scale 0) is the
        // offset times each row's float sum.
        let (rows, cols) = (3usize, 64usize);
        let mut data = [0u8; 3 * 64];
        for (i, b) in data.iter_mut().enumerate() {
            *b = ((i * 37 % 255) as i32 - 127) as i8 as u8;
        }
        let (mut scales, mut sums) = ([0u8; 12], [0u8; 12]);
        for r in 0..rows {
            scales[4 * r..4 * r + 4].copy_from_slice(&(0.01 * (r + 1) as f32).to_le_bytes());
            sums[4 * r..4 * r + 4].copy_from_slice(&row_sum(&data, cols, r).to_le_bytes());
        }
        let w = QMatrix::new(rows, cols, &data, Le32(&scales), Le32(&sums)).unwrap();
        let mut x = [0f32; 64];
        gelu_like(&mut x);
        let mut q = [0i8; 64];
        let mut bias3 = [0u8; 12];
        for r in 0..rows {
            bias3[4 * r..4 * r + 4].copy_from_slice(&0.5f32.to_le_bytes());
        }
        for constant in [false, true] {
            if constant {
                x = [0.75; 64];
            }
            let v = quantize_range(&x, &mut q);
            let mut y = [0f32; 3];
            gemv(Kernel::Scalar, &w, &v, Some(Le32(&bias3)), &mut y);
            for (r, yr) in y.iter().enumerate() {
                let s = 0.01 * (r + 1) as f32;
                let exact: f32 = (0..cols)
                    .map(|k| s * data[r * cols + k] as i8 as f32 * (v.offset + v.values[k] as f32 * v.scale))
                    .sum::<f32>()
                    + 0.5;
                assert!(
                    (yr - exact).abs() <= 1e-4 * (1.0 + exact.abs()),
                    "row {r}: {yr} vs {exact}"
                );
            }
        }
    }

    /// Every kernel this CPU runs gives the scalar `gemv` bit for bit, on
    /// shapes around the 4-row blocks, the 64-row batches of the AVX2 path
    /// and the 32-column SIMD width, with shorter activation vectors too.
    #[test]
    fn every_kernel_is_the_scalar_gemv() {
        let mut rng = Rng::new(3);
        let kernels: Vec<Kernel> = Kernel::ALL
            .into_iter()
            .filter(|k| k.native() && k.available())
            .collect();
        for rows in [1usize, 3, 4, 5, 63, 64, 65, 130] {
            for cols in [8usize, 32, 48, 64, 96, 192] {
                let data: Vec<u8> = (0..rows * cols).map(|_| (rng.next_u32() & 0xff) as u8).collect();
                let scales: Vec<u8> = (0..rows).flat_map(|_| (rng.f32() * 0.02).to_le_bytes()).collect();
                let sums: Vec<u8> = (0..rows).flat_map(|r| row_sum(&data, cols, r).to_le_bytes()).collect();
                let bias: Vec<u8> = (0..rows).flat_map(|_| (rng.f32() - 0.5).to_le_bytes()).collect();
                let w = QMatrix::new(rows, cols, &data, Le32(&scales), Le32(&sums)).unwrap();
                for len in [cols, cols - cols / 4] {
                    let x: Vec<f32> = (0..len).map(|_| rng.f32() * 4.0 - 1.0).collect();
                    let mut q = std::vec![0i8; len];
                    for range in [false, true] {
                        let v = if range {
                            quantize_range(&x, &mut q)
                        } else {
                            quantize(&x, &mut q)
                        };
                        let run = |kernel: Kernel| {
                            let mut y = std::vec![0f32; rows];
                            gemv(kernel, &w, &v, Some(Le32(&bias)), &mut y);
                            y.iter().map(|v| v.to_bits()).collect::<Vec<u32>>()
                        };
                        let reference = run(Kernel::Scalar);
                        // Three lanes, the vector and two others (its codes
                        // reversed, then negated), their outputs one stride
                        // apart: each is its own `gemv`.
                        let lanes: [Vec<i8>; 3] = [
                            v.values.to_vec(),
                            v.values.iter().rev().copied().collect(),
                            v.values.iter().map(|&c| c.saturating_neg()).collect(),
                        ];
                        let lane_refs: Vec<Vec<u32>> = lanes
                            .iter()
                            .map(|values| {
                                let mut y = std::vec![0f32; rows];
                                let mut values = values.clone();
                                let lane = super::QVec {
                                    values: &mut values,
                                    scale: v.scale,
                                    offset: v.offset,
                                };
                                gemv(Kernel::Scalar, &w, &lane, Some(Le32(&bias)), &mut y);
                                y.iter().map(|v| v.to_bits()).collect()
                            })
                            .collect();
                        for &k in &kernels {
                            assert_eq!(run(k), reference, "{k:?}, {rows}×{cols}, {len} inputs");
                            let (stride, mut xs) = (len + 5, Vec::new());
                            for values in &lanes {
                                xs.extend_from_slice(values);
                                xs.extend_from_slice(&[0i8; 5]);
                            }
                            let mut ys = std::vec![0f32; 2 + 3 * (rows + 1)];
                            let codes = [Code::of(&v); 3];
                            gemm_lanes(k, &w, &xs, stride, &codes, Some(Le32(&bias)), &mut ys, 2, rows + 1);
                            for (lane, want) in lane_refs.iter().enumerate() {
                                let at = 2 + lane * (rows + 1);
                                let got: Vec<u32> = ys[at..at + rows].iter().map(|v| v.to_bits()).collect();
                                assert_eq!(&got, want, "{k:?} lane {lane}, {rows}×{cols}, {len} inputs");
                            }
                        }
                    }
                }
            }
        }
    }

    /// [`code`] is the libm form on the floats around every half and
    /// integer of the code range, the ends, ±∞ and NaN, and a sample of
    /// the rest.
    #[test]
    fn the_code_is_libms_rounding() {
        let reference = |q: f32| libm::roundf(q).clamp(-127.0, 127.0) as i8;
        let mut values = std::vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MAX,
            f32::MIN,
            0.0,
            -0.0
        ];
        for h in -300..=300 {
            let centre = (h as f32 * 0.5).to_bits();
            for d in 0..64u32 {
                values.push(f32::from_bits(centre.wrapping_add(d)));
                values.push(f32::from_bits(centre.wrapping_sub(d)));
            }
        }
        values.extend((0..u32::MAX).step_by(9973).map(f32::from_bits));
        for q in values {
            assert_eq!(code(q), reference(q), "{q:e} ({:#x})", q.to_bits());
        }
    }

    /// Every f32: `cargo test --release -p procgen3d-core -- --ignored every_code`.
    #[test]
    #[ignore]
    fn every_code_is_libms_rounding() {
        for b in 0..=u32::MAX {
            let q = f32::from_bits(b);
            assert_eq!(code(q), libm::roundf(q).clamp(-127.0, 127.0) as i8, "{q:e}");
        }
    }
}
