//! Named stretches of one flat scratch buffer.
//!
//! The decoder keeps every activation of a position (hidden, normed, fused
//! QKV, attention, MLP, head) in one caller-provided `f32` buffer, so that
//! nothing allocates and the whole workspace is one borrow. A [`Region`]
//! names where one activation lives; [`two`] hands out two of them at once,
//! one to read and one to write, without offset arithmetic at the call
//! site. The layout that places them (`decoder::Layout`) never overlaps two
//! regions.

use core::ops::Range;

/// Where one activation lives in a scratch buffer: its first index and its
/// length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    /// First index.
    pub at: usize,
    /// Values.
    pub len: usize,
}

impl Region {
    /// The region of `len` values from `at`.
    pub const fn new(at: usize, len: usize) -> Region {
        Region { at, len }
    }

    /// Its indices.
    pub const fn range(self) -> Range<usize> {
        self.at..self.at + self.len
    }

    /// Row `i` of its `width`-wide rows (one prefix position's hidden, one
    /// head's slice).
    pub const fn row(self, i: usize, width: usize) -> Region {
        Region {
            at: self.at + i * width,
            len: width,
        }
    }

    /// Its first `n` values (all of it if `n` is longer).
    pub const fn first(self, n: usize) -> Region {
        Region {
            at: self.at,
            len: if n < self.len { n } else { self.len },
        }
    }

    /// Its values in `buf` (none if `buf` is too short: the decoder checks
    /// its workspace against the layout once, when it is made, so a region
    /// is never out of range and the accessors need no panic path).
    #[inline(never)]
    pub fn of(self, buf: &[f32]) -> &[f32] {
        buf.get(self.range()).unwrap_or(&[])
    }

    /// Its values in `buf`, to write (none if `buf` is too short).
    #[inline(never)]
    pub fn of_mut(self, buf: &mut [f32]) -> &mut [f32] {
        buf.get_mut(self.range()).unwrap_or(&mut [])
    }

    /// Whether it shares an index with `other`.
    pub const fn overlaps(self, other: Region) -> bool {
        self.at < other.at + other.len && other.at < self.at + self.len
    }
}

/// Regions `a` and `b` of `buf` at once, in that order. They must not
/// overlap (the decoder's layout never makes two that do; checked in debug
/// builds); one out of range comes back empty, as from [`Region::of`].
#[inline(never)]
pub fn two(buf: &mut [f32], a: Region, b: Region) -> (&mut [f32], &mut [f32]) {
    debug_assert!(!a.overlaps(b), "{a:?} overlaps {b:?}");
    let (first, second) = if a.at < b.at { (a, b) } else { (b, a) };
    let split = second.at.min(buf.len());
    let (lo, hi) = buf.split_at_mut(split);
    let (lo, hi) = (first.of_mut(lo), Region::new(0, second.len).of_mut(hi));
    if a.at < b.at {
        (lo, hi)
    } else {
        (hi, lo)
    }
}

/// Regions `a`, `b` and `c` of `buf` at once, in that order, on the same
/// terms as [`two`].
#[inline(never)]
pub fn three(buf: &mut [f32], a: Region, b: Region, c: Region) -> (&mut [f32], &mut [f32], &mut [f32]) {
    debug_assert!(
        !a.overlaps(b) && !a.overlaps(c) && !b.overlaps(c),
        "{a:?}, {b:?}, {c:?} overlap"
    );
    // The region starting last is split off; the other two come from `two`.
    let last = if a.at >= b.at && a.at >= c.at {
        0
    } else if b.at >= c.at {
        1
    } else {
        2
    };
    let top = [a, b, c][last];
    let (lo, hi) = buf.split_at_mut(top.at.min(buf.len()));
    let top = Region::new(0, top.len).of_mut(hi);
    match last {
        0 => {
            let (x, y) = two(lo, b, c);
            (top, x, y)
        }
        1 => {
            let (x, y) = two(lo, a, c);
            (x, top, y)
        }
        _ => {
            let (x, y) = two(lo, a, b);
            (x, y, top)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_regions_either_way_round() {
        let mut buf = [0.0f32; 10];
        for (i, v) in buf.iter_mut().enumerate() {
            *v = i as f32;
        }
        let (a, b) = (Region::new(1, 2), Region::new(6, 3));
        let (x, y) = two(&mut buf, a, b);
        assert_eq!((&x[..], &y[..]), (&[1.0, 2.0][..], &[6.0, 7.0, 8.0][..]));
        let (y, x) = two(&mut buf, b, a);
        y[0] = -1.0;
        x[1] = -2.0;
        assert_eq!((buf[6], buf[2]), (-1.0, -2.0));
        assert_eq!(Region::new(4, 6).row(1, 2), Region::new(6, 2));
        assert_eq!(Region::new(4, 6).first(9), Region::new(4, 6));
        assert!(Region::new(0, 3).overlaps(Region::new(2, 1)));
        assert!(!Region::new(0, 3).overlaps(Region::new(3, 1)));
    }

    #[test]
    fn three_regions_in_any_order() {
        let mut buf = [0.0f32; 10];
        for (i, v) in buf.iter_mut().enumerate() {
            *v = i as f32;
        }
        let (a, b, c) = (Region::new(0, 2), Region::new(3, 1), Region::new(7, 3));
        for order in [[a, b, c], [a, c, b], [b, a, c], [b, c, a], [c, a, b], [c, b, a]] {
            let (x, y, z) = three(&mut buf, order[0], order[1], order[2]);
            let firsts = [x[0], y[0], z[0]];
            assert_eq!(firsts, [order[0].at as f32, order[1].at as f32, order[2].at as f32]);
            assert_eq!([x.len(), y.len(), z.len()], [order[0].len, order[1].len, order[2].len]);
        }
    }
}
