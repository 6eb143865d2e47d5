//! What the decoder's float functions cost on this target: ticks of the
//! tick counter ([`crate::rt::ticks`]) for a fixed batch of calls of
//! `libm`'s and `micromath`'s `exp` and `sqrt` — the transcendental calls
//! of the attention softmax, GELU (through `tanh`) and LayerNorm — over the
//! arguments the decoder gives them, less the same loop calling nothing;
//! and micromath's largest relative error against libm there. The issue's
//! question (22): would micromath's approximations pay on the M7? The
//! answer is in BENCHMARKS.md.

use core::hint::black_box;

use micromath::F32Ext;

/// Calls per batch.
pub const CALLS: u32 = 4096;

/// Ticks per batch and relative errors (parts per million).
pub struct FloatCosts {
    /// The loop alone.
    pub empty: u32,
    /// `libm::expf`.
    pub libm_exp: u32,
    /// `micromath`'s `exp`.
    pub micromath_exp: u32,
    /// `libm::sqrtf`.
    pub libm_sqrt: u32,
    /// `micromath`'s `sqrt`.
    pub micromath_sqrt: u32,
    /// Largest |micromath − libm| / libm of `exp` over the arguments.
    pub exp_error_ppm: u32,
    /// The same for `sqrt`.
    pub sqrt_error_ppm: u32,
}

/// Arguments of `exp`: −30 to 30, the range of `tanh`'s `e^{2x}` (the
/// softmax's arguments, ≤ 0, are its lower half).
fn exp_arg(i: u32) -> f32 {
    -30.0 + 60.0 * i as f32 / CALLS as f32
}

/// Arguments of `sqrt`: LayerNorm variances, 1e-5 to about 4.
fn sqrt_arg(i: u32) -> f32 {
    1e-5 + 4.0 * i as f32 / CALLS as f32
}

fn batch(f: impl Fn(f32) -> f32, arg: fn(u32) -> f32) -> u32 {
    let ticks = || crate::rt::ticks().unwrap_or(0);
    let t0 = ticks();
    for i in 0..CALLS {
        black_box(f(black_box(arg(i))));
    }
    ticks().wrapping_sub(t0)
}

fn worst(f: impl Fn(f32) -> f32, g: impl Fn(f32) -> f32, arg: fn(u32) -> f32) -> u32 {
    let mut worst = 0.0f32;
    for i in 0..CALLS {
        let (a, b) = (f(arg(i)), g(arg(i)));
        if b != 0.0 && b.is_finite() {
            worst = worst.max(((a - b) / b).abs());
        }
    }
    (worst * 1e6) as u32
}

/// Runs every batch.
pub fn measure() -> FloatCosts {
    FloatCosts {
        empty: batch(|x| x, exp_arg),
        libm_exp: batch(libm::expf, exp_arg),
        micromath_exp: batch(|x| x.exp(), exp_arg),
        libm_sqrt: batch(libm::sqrtf, sqrt_arg),
        micromath_sqrt: batch(|x| x.sqrt(), sqrt_arg),
        exp_error_ppm: worst(|x| x.exp(), libm::expf, exp_arg),
        sqrt_error_ppm: worst(|x| x.sqrt(), libm::sqrtf, sqrt_arg),
    }
}
