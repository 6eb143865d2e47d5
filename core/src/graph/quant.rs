//! 128-bin quantisation of continuous attributes (DESIGN §2).
//!
//! Coordinates map over [-1, 1], radii over [0, r_max]. Values outside the
//! range clamp to the end bins (image-aligned normalisation keeps every
//! coordinate within about ±1.05, so only slivers clamp). Dequantisation
//! returns the bin centre, so `quantize(dequantize(b)) == b` for every bin.

/// Number of bins of a continuous attribute.
pub const BINS: u16 = 128;

/// Bin of `v` over `[lo, hi]`. `v` must be finite (callers check).
#[inline]
pub fn quantize(v: f32, lo: f32, hi: f32) -> u8 {
    let t = (v - lo) / (hi - lo) * BINS as f32;
    // `as` saturates, so huge values land in the end bins without UB.
    let b = t as i32;
    b.clamp(0, BINS as i32 - 1) as u8
}

/// Centre of bin `b` over `[lo, hi]`.
#[inline]
pub fn dequantize(b: u8, lo: f32, hi: f32) -> f32 {
    let b = (b as u16).min(BINS - 1) as f32;
    lo + (b + 0.5) * ((hi - lo) / BINS as f32)
}

/// Bin of a coordinate over [-1, 1].
#[inline]
pub fn quantize_coord(v: f32) -> u8 {
    quantize(v, -1.0, 1.0)
}

/// Centre of a coordinate bin.
#[inline]
pub fn dequantize_coord(b: u8) -> f32 {
    dequantize(b, -1.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_round_trip_and_clamp() {
        for b in 0..BINS as u8 {
            assert_eq!(quantize_coord(dequantize_coord(b)), b);
            assert_eq!(quantize(dequantize(b, 0.0, 0.7), 0.0, 0.7), b);
        }
        assert_eq!(quantize_coord(-3.0), 0);
        assert_eq!(quantize_coord(1.0), 127);
        assert_eq!(quantize_coord(f32::MAX), 127);
        assert_eq!(quantize_coord(f32::MIN), 0);
        assert_eq!(quantize_coord(0.0), 64);
        assert_eq!(quantize_coord(-1e-7), 63);
    }
}
