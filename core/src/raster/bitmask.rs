//! A square 1-bit image in caller-provided `u64` words, row-major, each row
//! padded to whole words. Spans are filled word by word and counted with
//! `popcount`, which is what makes the reward cheap.

use crate::error::{Error, Result};

/// Largest supported side (pixels).
pub const MAX_SIZE: u32 = 4096;

/// A `size`×`size` bitmask over borrowed words.
#[derive(Debug)]
pub struct Bitmask<'a> {
    words: &'a mut [u64],
    size: u32,
    stride: usize,
}

impl<'a> Bitmask<'a> {
    /// Words needed for a `size`×`size` mask.
    pub const fn words_for(size: u32) -> usize {
        let stride = (size as usize).div_ceil(64);
        stride * size as usize
    }

    /// A cleared mask over `words` (at least [`Bitmask::words_for`] long).
    pub fn new(words: &'a mut [u64], size: u32) -> Result<Bitmask<'a>> {
        let need = Self::words_for(size);
        if size == 0 || size > MAX_SIZE || words.len() < need {
            return Err(Error::MaskBuffer {
                side: size,
                words: words.len().min(u32::MAX as usize) as u32,
            });
        }
        let words = &mut words[..need];
        words.fill(0);
        Ok(Bitmask {
            words,
            size,
            stride: (size as usize).div_ceil(64),
        })
    }

    /// Side in pixels.
    pub fn size(&self) -> u32 {
        self.size
    }

    /// The words, row-major.
    pub fn words(&self) -> &[u64] {
        self.words
    }

    /// Clears every pixel.
    pub fn clear(&mut self) {
        self.words.fill(0);
    }

    /// Copies `other` (same size) into `self`; a size mismatch is an error.
    pub fn copy_from(&mut self, other: &Bitmask<'_>) -> Result<()> {
        if other.size != self.size {
            return Err(Error::MaskMismatch {
                side: self.size,
                other: other.size,
            });
        }
        self.words.copy_from_slice(other.words);
        Ok(())
    }

    /// Whether pixel (x, y) is set (false outside).
    pub fn get(&self, x: u32, y: u32) -> bool {
        if x >= self.size || y >= self.size {
            return false;
        }
        let w = self.words[y as usize * self.stride + x as usize / 64];
        (w >> (x % 64)) & 1 == 1
    }

    /// Sets pixel (x, y); ignored outside.
    pub fn set(&mut self, x: u32, y: u32) {
        if x < self.size && y < self.size {
            self.words[y as usize * self.stride + x as usize / 64] |= 1 << (x % 64);
        }
    }

    /// Clears pixel (x, y); ignored outside.
    pub fn unset(&mut self, x: u32, y: u32) {
        if x < self.size && y < self.size {
            self.words[y as usize * self.stride + x as usize / 64] &= !(1 << (x % 64));
        }
    }

    /// Sets pixels `x0..=x1` of row `y` (clipped; empty when `x0 > x1`).
    pub fn fill_span(&mut self, y: i32, x0: i32, x1: i32) {
        if y < 0 || y >= self.size as i32 {
            return;
        }
        let x0 = x0.max(0);
        let x1 = x1.min(self.size as i32 - 1);
        if x0 > x1 {
            return;
        }
        let row = &mut self.words[y as usize * self.stride..(y as usize + 1) * self.stride];
        let (w0, w1) = (x0 as usize / 64, x1 as usize / 64);
        let lo = !0u64 << (x0 % 64);
        let hi = !0u64 >> (63 - x1 % 64);
        if w0 == w1 {
            row[w0] |= lo & hi;
        } else {
            row[w0] |= lo;
            for w in &mut row[w0 + 1..w1] {
                *w = !0;
            }
            row[w1] |= hi;
        }
    }

    /// Number of set pixels.
    pub fn count(&self) -> u32 {
        self.words.iter().map(|w| w.count_ones()).sum()
    }

    /// Number of pixels set in both masks (0 if the sizes differ).
    pub fn intersection(&self, other: &Bitmask<'_>) -> u32 {
        if other.size != self.size {
            return 0;
        }
        self.words
            .iter()
            .zip(other.words.iter())
            .map(|(a, b)| (a & b).count_ones())
            .sum()
    }

    /// Sets `self |= other` (ignored if the sizes differ).
    pub fn union_with(&mut self, other: &Bitmask<'_>) {
        if other.size == self.size {
            for (a, b) in self.words.iter_mut().zip(other.words.iter()) {
                *a |= b;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_counts_and_bounds() {
        let mut buf = [0u64; Bitmask::words_for(130)];
        let mut m = Bitmask::new(&mut buf, 130).unwrap();
        m.fill_span(3, 60, 70);
        m.fill_span(4, -5, 200);
        m.fill_span(5, 10, 9);
        m.fill_span(-1, 0, 10);
        m.fill_span(130, 0, 10);
        assert_eq!(m.count(), 11 + 130);
        assert!(m.get(60, 3) && m.get(70, 3) && !m.get(71, 3) && !m.get(59, 3));
        assert!(m.get(129, 4) && !m.get(130, 4));
        let mut buf2 = [0u64; Bitmask::words_for(130)];
        let mut n = Bitmask::new(&mut buf2, 130).unwrap();
        n.fill_span(3, 0, 64);
        assert_eq!(m.intersection(&n), 5);
        n.copy_from(&m).unwrap();
        assert_eq!(n.count(), m.count());
        let mut small = [0u64; 3];
        assert!(Bitmask::new(&mut small, 130).is_err());
        assert!(Bitmask::new(&mut small, 0).is_err());
    }
}
