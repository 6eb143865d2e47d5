//! int8 matrix–vector products (DESIGN §5): weights int8, symmetric, one f32
//! scale per output row; activations quantised per token by absmax to int8;
//! int32 accumulation; one float multiply per output.
//!
//! The integer dot products are exact, so every kernel — the portable scalar
//! one and the x86-64 AVX2 and VNNI ones in [`simd`] — gives bit-identical
//! results; [`Kernel::detect`] picks the fastest the CPU has, at run time and
//! without `std`.

pub mod cpu;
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

    /// Copies values `from..from + out.len()` as f32 into `out`.
    pub fn copy_f32(&self, from: usize, out: &mut [f32]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.f32(from + k);
        }
    }
}

/// A row-major int8 matrix with one scale per row, borrowed from a model file.
#[derive(Clone, Copy, Debug)]
pub struct QMatrix<'a> {
    /// Rows (outputs).
    pub rows: usize,
    /// Columns (inputs).
    pub cols: usize,
    /// `rows × cols` int8 weights stored as bytes.
    pub data: &'a [u8],
    /// One f32 scale per row.
    pub scales: Le32<'a>,
    /// `Σ_j w_rj` per row as i32 (the VNNI kernel's offset correction).
    pub rowsum: Le32<'a>,
}

/// Which dot-product kernel runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// Portable Rust.
    Scalar,
    /// AVX2 `maddubs` with the sign trick.
    Avx2,
    /// `vpdpbusd` on 256-bit vectors (AVX-VNNI or AVX-512 VNNI + VL) with the
    /// +128 activation offset and the 128·rowsum correction.
    Vnni,
}

impl Kernel {
    /// The fastest kernel this CPU supports.
    pub fn detect() -> Kernel {
        let f = cpu::features();
        if f.vnni256 {
            Kernel::Vnni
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
            Kernel::Vnni => f.vnni256,
        }
    }

    /// Name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Avx2 => "avx2",
            Kernel::Vnni => "vnni",
        }
    }
}

/// An activation vector quantised to int8 with one scale.
#[derive(Debug)]
pub struct QVec<'a> {
    /// Quantised values (±127).
    pub values: &'a mut [i8],
    /// `x ≈ values · scale`.
    pub scale: f32,
}

/// Quantises `x` into `out` (same length) by absmax: `scale = max|x| / 127`.
/// Zero or non-finite inputs give scale 0 (and zeros).
pub fn quantize<'a>(x: &[f32], out: &'a mut [i8]) -> QVec<'a> {
    let amax = x.iter().fold(0.0f32, |m, v| if v.abs() > m { v.abs() } else { m });
    let n = x.len().min(out.len());
    if !(amax > 0.0 && amax.is_finite()) {
        out[..n].fill(0);
        return QVec {
            values: &mut out[..n],
            scale: 0.0,
        };
    }
    let inv = 127.0 / amax;
    for (o, v) in out.iter_mut().zip(x) {
        // Round half away from zero; the product stays within ±127.
        let q = libm::roundf(v * inv);
        *o = q.clamp(-127.0, 127.0) as i8;
    }
    QVec {
        values: &mut out[..n],
        scale: amax / 127.0,
    }
}

/// `y = W x (+ bias)`: integer dots through `kernel`, then one multiply by
/// `scale_r · scale_x` per row. `y` must hold `w.rows` values; `x.values`
/// must hold `w.cols`.
pub fn gemv(kernel: Kernel, w: &QMatrix<'_>, x: &QVec<'_>, bias: Option<Le32<'_>>, y: &mut [f32]) {
    let rows = w.rows.min(y.len());
    let cols = w.cols.min(x.values.len());
    let mut r = 0;
    while r < rows {
        let n = (rows - r).min(4);
        let mut acc = [0i32; 4];
        simd::dot_rows(kernel, w, r, n, &x.values[..cols], &mut acc);
        for k in 0..n {
            let v = acc[k] as f32 * (w.scales.f32(r + k) * x.scale);
            y[r + k] = match bias {
                Some(b) => v + b.f32(r + k),
                None => v,
            };
        }
        r += n;
    }
}

/// Row sum `r` of an int8 matrix (for [`QMatrix::rowsum`]).
pub fn row_sum(data: &[u8], cols: usize, r: usize) -> i32 {
    data.get(r * cols..(r + 1) * cols)
        .map_or(0, |row| row.iter().map(|&b| b as i8 as i32).sum())
}
