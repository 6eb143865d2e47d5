//! Scanline fills: a tapered capsule (the convex hull of two discs, the
//! silhouette of a cone frustum seen from the side) and convex polygons.
//! A pixel is set when its centre lies inside the shape. Every input is
//! clamped or rejected without panicking: NaN, zero length, huge radii and
//! off-screen shapes are all fine.

use super::bitmask::Bitmask;

/// A point in pixel coordinates (x right, y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// x.
    pub x: f32,
    /// y.
    pub y: f32,
}

impl Point {
    /// A point.
    pub const fn new(x: f32, y: f32) -> Point {
        Point { x, y }
    }
}

/// Row interval accumulator.
#[derive(Clone, Copy)]
struct Span {
    lo: f32,
    hi: f32,
}

impl Span {
    const EMPTY: Span = Span {
        lo: f32::INFINITY,
        hi: f32::NEG_INFINITY,
    };
    fn add(&mut self, x: f32) {
        self.lo = self.lo.min(x);
        self.hi = self.hi.max(x);
    }
}

/// Adds the interval of a disc on the line at height `y`.
fn disc_span(span: &mut Span, c: Point, r: f32, y: f32) {
    let dy = y - c.y;
    let h = r * r - dy * dy;
    if h >= 0.0 {
        let w = libm::sqrtf(h);
        span.add(c.x - w);
        span.add(c.x + w);
    }
}

/// Adds where the segment `p`–`q` crosses the line at height `y`.
fn edge_span(span: &mut Span, p: Point, q: Point, y: f32) {
    let (lo, hi) = if p.y <= q.y { (p, q) } else { (q, p) };
    if y < lo.y || y > hi.y {
        return;
    }
    if hi.y - lo.y <= f32::EPSILON {
        span.add(lo.x);
        span.add(hi.x);
    } else {
        let t = (y - lo.y) / (hi.y - lo.y);
        span.add(lo.x + (hi.x - lo.x) * t);
    }
}

fn finite(p: Point) -> bool {
    p.x.is_finite() && p.y.is_finite()
}

/// Largest radius drawn, in pixels (bigger is clamped: it covers any image).
const MAX_RADIUS: f32 = 1.0e5;
/// Farthest coordinate accepted (beyond it a shape is clipped away).
const MAX_COORD: f32 = 1.0e6;

/// Fills the convex hull of the discs (a, ra) and (b, rb).
pub fn fill_capsule(mask: &mut Bitmask<'_>, a: Point, ra: f32, b: Point, rb: f32) {
    if !(finite(a) && finite(b) && ra.is_finite() && rb.is_finite()) {
        return;
    }
    if a.x.abs() > MAX_COORD || a.y.abs() > MAX_COORD || b.x.abs() > MAX_COORD || b.y.abs() > MAX_COORD {
        return;
    }
    let (ra, rb) = (ra.clamp(0.0, MAX_RADIUS), rb.clamp(0.0, MAX_RADIUS));
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let len = libm::sqrtf(dx * dx + dy * dy);
    // Tangent quad between the discs (absent when one disc holds the other).
    let quad = if len > (ra - rb).abs() && len > 1e-6 {
        let (ux, uy) = (dx / len, dy / len);
        let c = (ra - rb) / len;
        let s = libm::sqrtf((1.0 - c * c).max(0.0));
        let n1 = (ux * c - uy * s, uy * c + ux * s);
        let n2 = (ux * c + uy * s, uy * c - ux * s);
        Some([
            Point::new(a.x + n1.0 * ra, a.y + n1.1 * ra),
            Point::new(b.x + n1.0 * rb, b.y + n1.1 * rb),
            Point::new(b.x + n2.0 * rb, b.y + n2.1 * rb),
            Point::new(a.x + n2.0 * ra, a.y + n2.1 * ra),
        ])
    } else {
        None
    };
    let top = (a.y - ra).min(b.y - rb);
    let bottom = (a.y + ra).max(b.y + rb);
    scan(mask, top, bottom, |span, yc| {
        disc_span(span, a, ra, yc);
        disc_span(span, b, rb, yc);
        if let Some(q) = &quad {
            for i in 0..4 {
                edge_span(span, q[i], q[(i + 1) % 4], yc);
            }
        }
    });
}

/// Fills a convex polygon (any winding; up to any number of vertices).
pub fn fill_convex(mask: &mut Bitmask<'_>, pts: &[Point]) {
    if pts.len() < 3
        || pts
            .iter()
            .any(|p| !finite(*p) || p.x.abs() > MAX_COORD || p.y.abs() > MAX_COORD)
    {
        return;
    }
    let top = pts.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
    let bottom = pts.iter().map(|p| p.y).fold(f32::NEG_INFINITY, f32::max);
    scan(mask, top, bottom, |span, yc| {
        for i in 0..pts.len() {
            edge_span(span, pts[i], pts[(i + 1) % pts.len()], yc);
        }
    });
}

/// Visits the rows whose centres lie in `[top, bottom]` (clipped to the
/// mask): `row` adds the shape's crossings at the row centre to a span,
/// which is then filled.
fn scan(mask: &mut Bitmask<'_>, top: f32, bottom: f32, mut row: impl FnMut(&mut Span, f32)) {
    let top = top.max(0.0);
    let bottom = bottom.min(mask.size() as f32);
    // Also rejects NaN bounds.
    if top.partial_cmp(&bottom) != Some(core::cmp::Ordering::Less) {
        return;
    }
    let (y0, y1) = (floor(top) as i32, ceil(bottom) as i32);
    for y in y0..y1 {
        let mut span = Span::EMPTY;
        row(&mut span, y as f32 + 0.5);
        fill_row(mask, y, span);
    }
}

/// Sets the pixels of row `y` whose centres lie in `span`.
fn fill_row(mask: &mut Bitmask<'_>, y: i32, span: Span) {
    if span.lo > span.hi {
        return;
    }
    // Centre x + 0.5 inside [lo, hi]  ⇔  ceil(lo − 0.5) ≤ x ≤ floor(hi − 0.5).
    let x0 = ceil(span.lo - 0.5).max(-1.0);
    let x1 = floor(span.hi - 0.5).min(mask.size() as f32);
    if x0 <= x1 {
        mask.fill_span(y, x0 as i32, x1 as i32);
    }
}

/// Floats this large are integers already (and floor and ceil keep them).
const INTEGRAL: f32 = 8_388_608.0;

/// `libm::floorf(x)`, bit for bit, by a conversion to integers: two per
/// row filled, where libm's bit-level version was 3% of a pine's
/// reconstruction (BENCHMARKS.md, session 27). Floats of 2²³ or more,
/// infinities and NaN come back as they are; so does a zero, sign kept.
#[inline]
fn floor(x: f32) -> f32 {
    // NaN too: it is not below.
    if x.abs().partial_cmp(&INTEGRAL) != Some(core::cmp::Ordering::Less) {
        return x;
    }
    let t = x as i32 as f32;
    if t > x {
        t - 1.0
    } else if t == x {
        x
    } else {
        t
    }
}

/// `libm::ceilf(x)`, bit for bit, as [`floor`]: a value in (−1, 0)
/// rounds up to −0.
#[inline]
fn ceil(x: f32) -> f32 {
    // NaN too: it is not below.
    if x.abs().partial_cmp(&INTEGRAL) != Some(core::cmp::Ordering::Less) {
        return x;
    }
    let t = x as i32 as f32;
    if t < x {
        t + 1.0
    } else if t == x {
        x
    } else {
        // t is 0 here only for x in (−1, 0): ceil gives −0.
        f32::from_bits(t.to_bits() | (x.to_bits() & 0x8000_0000))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_and_ceil_are_libms_bit_for_bit() {
        let check = |x: f32| {
            assert_eq!(
                floor(x).to_bits(),
                libm::floorf(x).to_bits(),
                "floor {x:e} ({:#x})",
                x.to_bits()
            );
            assert_eq!(
                ceil(x).to_bits(),
                libm::ceilf(x).to_bits(),
                "ceil {x:e} ({:#x})",
                x.to_bits()
            );
        };
        // Every 997th bit pattern (both signs, every exponent, NaNs and
        // infinities among them), then the edges around integers and 2²³.
        let mut bits = 0u32;
        while let Some(next) = bits.checked_add(997) {
            let x = f32::from_bits(bits);
            if !x.is_nan() {
                check(x);
            } else {
                assert!(floor(x).is_nan() && ceil(x).is_nan());
            }
            bits = next;
        }
        for k in -300i32..300 {
            let v = k as f32 * 0.5;
            for x in [
                v,
                f32::from_bits(v.to_bits() + 1),
                f32::from_bits(v.to_bits().wrapping_sub(1)),
            ] {
                check(x);
                check(-x);
            }
        }
        for x in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1e-40,
            -1e-40,
            INTEGRAL,
            -INTEGRAL,
            INTEGRAL - 0.5,
            1.0e6 + 0.25,
            f32::MAX,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ] {
            check(x);
            check(-x);
        }
    }
}
