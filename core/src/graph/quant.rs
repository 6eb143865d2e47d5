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
pub const fn quantize(v: f32, lo: f32, hi: f32) -> u8 {
    let t = (v - lo) / (hi - lo) * BINS as f32;
    // `as` saturates (NaN gives 0), so huge values land in the end bins
    // without UB.
    let b = t as i32;
    if b < 0 {
        0
    } else if b > BINS as i32 - 1 {
        (BINS - 1) as u8
    } else {
        b as u8
    }
}

/// Centre of bin `b` over `[lo, hi]`.
#[inline]
pub fn dequantize(b: u8, lo: f32, hi: f32) -> f32 {
    let b = (b as u16).min(BINS - 1) as f32;
    lo + (b + 0.5) * ((hi - lo) / BINS as f32)
}

/// Bin of a coordinate over [-1, 1].
#[inline]
pub const fn quantize_coord(v: f32) -> u8 {
    quantize(v, -1.0, 1.0)
}

/// Whether coordinate `v` lies in bin `b` — `quantize_coord(v) == b`, bit
/// for bit, by two comparisons against the bin's bounds in
/// [`COORD_BIN_BOUNDS`] instead of a division: what a scan of a graph's
/// vertices for a key does per vertex.
#[inline]
pub fn coord_in_bin(v: f32, b: u8) -> bool {
    match COORD_BIN_BOUNDS.get(b as usize) {
        // NaN quantises to bin 0 (`as` gives 0) and compares false.
        Some(&(lo, hi)) => (v >= lo && v <= hi) || (b == 0 && v.is_nan()),
        None => false,
    }
}

/// The least and greatest f32 of every coordinate bin (−∞ and +∞ at the
/// ends), found at compile time by bisecting the floats in order with
/// [`quantize_coord`] itself, which never decreases as `v` grows.
pub const COORD_BIN_BOUNDS: [(f32, f32); BINS as usize] = coord_bin_bounds();

/// Position of a non-NaN float in the order of the floats (−∞ lowest),
/// and back.
const fn float_order(v: f32) -> u32 {
    let b = v.to_bits();
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}

const fn float_at(o: u32) -> f32 {
    f32::from_bits(if o & 0x8000_0000 != 0 { o & 0x7fff_ffff } else { !o })
}

/// The first float, in order from −∞, whose bin is at least `b`.
const fn first_at_least(b: u8) -> f32 {
    let (mut lo, mut hi) = (float_order(f32::NEG_INFINITY), float_order(f32::INFINITY));
    // Invariant: the answer lies in lo..=hi (+∞'s bin is the last).
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if quantize_coord(float_at(mid)) >= b {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    float_at(lo)
}

const fn coord_bin_bounds() -> [(f32, f32); BINS as usize] {
    let mut out = [(0.0f32, 0.0f32); BINS as usize];
    let mut b = 0;
    while b < BINS as usize {
        let lo = if b == 0 {
            f32::NEG_INFINITY
        } else {
            first_at_least(b as u8)
        };
        let hi = if b + 1 == BINS as usize {
            f32::INFINITY
        } else {
            float_at(float_order(first_at_least(b as u8 + 1)) - 1)
        };
        out[b] = (lo, hi);
        b += 1;
    }
    out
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

    /// Each bin's bounds quantise into it and their neighbouring floats
    /// out of it; since `quantize_coord` never decreases, that makes
    /// `coord_in_bin` its equality test for every float. NaN is bin 0's.
    #[test]
    fn the_bin_bounds_are_exact() {
        let next_up = |v: f32| float_at(float_order(v) + 1);
        let next_down = |v: f32| float_at(float_order(v) - 1);
        for (b, &(lo, hi)) in COORD_BIN_BOUNDS.iter().enumerate() {
            let b = b as u8;
            assert!(lo <= hi, "bin {b}");
            assert_eq!(quantize_coord(lo), b);
            assert_eq!(quantize_coord(hi), b);
            if b > 0 {
                assert_eq!(quantize_coord(next_down(lo)), b - 1, "below bin {b}");
                assert_eq!(next_up(COORD_BIN_BOUNDS[b as usize - 1].1), lo);
            }
            if b < 127 {
                assert_eq!(quantize_coord(next_up(hi)), b + 1, "above bin {b}");
            }
            for v in [lo, hi, next_up(lo), next_down(hi), dequantize_coord(b)] {
                for c in 0..BINS as u8 {
                    assert_eq!(coord_in_bin(v, c), quantize_coord(v) == c, "{v:e} in bin {c}");
                }
            }
        }
        for c in 0..BINS as u8 {
            assert_eq!(coord_in_bin(f32::NAN, c), quantize_coord(f32::NAN) == c);
            assert_eq!(coord_in_bin(-0.0, c), quantize_coord(-0.0) == c);
        }
        assert!(!coord_in_bin(0.0, 200));
    }
}
