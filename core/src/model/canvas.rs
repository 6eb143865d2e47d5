//! Canvas feedback (issue 20's lever 2): what a decision position of a
//! [`Config::canvas`](super::Config::canvas) model reads besides the
//! tokens — for each patch of the image grid, the share of its pixels that
//! the picture's mask covers and the graph drawn so far does not
//! (*uncovered*), and the share the graph draws outside the mask
//! (*overdrawn*). "Where to draw next" is then an input, instead of
//! something the model must infer from 64 patch tokens and the edges it
//! has read.
//!
//! What "drawn so far" means is fixed here so that the trainer, the
//! decoder's callers and the firmware agree: a fresh
//! [`Silhouette`] drawer (nothing prepared)
//! draws each edge once, when the decoder reads it, into one mask; BOS
//! reads the canvas with nothing drawn. [`Canvas`] holds that state.

use crate::graph::Graph;
use crate::raster::{Bitmask, Silhouette};

/// Inputs of one position's canvas for a `grid`×`grid` patch grid: the
/// uncovered shares of every patch (row-major), then the overdrawn shares.
pub const fn inputs(grid: usize) -> usize {
    2 * grid * grid
}

/// Most inputs a canvas may have (a 32×32 grid, the finest
/// [`Config::validate`](super::Config::validate) allows).
pub const MAX_INPUTS: usize = inputs(32);

/// Writes the canvas of `drawn` against `target` (two masks of one side,
/// which `grid` divides) into `out` ([`inputs`]`(grid)` values, see the
/// module docs). Pixels are counted a row of a patch at a time from the
/// masks' words. Writes nothing where the sizes disagree or `out` is short;
/// the callers size both from one configuration.
pub fn features(target: &Bitmask<'_>, drawn: &Bitmask<'_>, grid: usize, out: &mut [f32]) {
    let side = target.size() as usize;
    let cells = grid * grid;
    if grid == 0 || drawn.size() != target.size() || !side.is_multiple_of(grid) || out.len() < 2 * cells {
        return;
    }
    let cell = side / grid;
    let stride = side.div_ceil(64);
    let (t, d) = (target.words(), drawn.words());
    let (uncovered, overdrawn) = out[..2 * cells].split_at_mut(cells);
    uncovered.fill(0.0);
    overdrawn.fill(0.0);
    let (mut open, mut over) = ([0u32; 32], [0u32; 32]);
    for gy in 0..grid {
        open[..grid].fill(0);
        over[..grid].fill(0);
        for y in gy * cell..(gy + 1) * cell {
            for gx in 0..grid {
                let mut x = gx * cell;
                while x < (gx + 1) * cell {
                    // The bits of this row from x to the cell's end or the
                    // word's, whichever comes first.
                    let (w, bit) = (y * stride + x / 64, x % 64);
                    let n = ((gx + 1) * cell - x).min(64 - bit);
                    let keep = if n == 64 { u64::MAX } else { ((1u64 << n) - 1) << bit };
                    let (tw, dw) = (t[w] & keep, d[w] & keep);
                    open[gx] += (tw & !dw).count_ones();
                    over[gx] += (dw & !tw).count_ones();
                    x += n;
                }
            }
        }
        let area = (cell * cell) as f32;
        for gx in 0..grid {
            uncovered[gy * grid + gx] = open[gx] as f32 / area;
            overdrawn[gy * grid + gx] = over[gx] as f32 / area;
        }
    }
}

/// The drawing a decode keeps for its canvas: the target mask, what has
/// been drawn, and the drawer — all borrowed from the caller (the search's
/// [`Buffers`](crate::mcts::Buffers) hold one of each).
pub struct Canvas<'b, 'a, const N: usize> {
    target: &'b Bitmask<'a>,
    drawn: Bitmask<'b>,
    drawer: &'b mut Silhouette<N>,
    grid: usize,
}

impl<'b, 'a, const N: usize> Canvas<'b, 'a, N> {
    /// A canvas over `target` with nothing drawn, `drawn` (cleared) and
    /// `drawer` (reset) its own for the decode.
    pub fn new(target: &'b Bitmask<'a>, drawn: Bitmask<'b>, drawer: &'b mut Silhouette<N>, grid: usize) -> Self {
        let mut drawn = drawn;
        drawn.clear();
        drawer.reset();
        Canvas {
            target,
            drawn,
            drawer,
            grid,
        }
    }

    /// Draws edge `index` of `graph` (the edge the decoder reads next).
    pub fn draw<const M: usize>(&mut self, graph: &Graph<N, M>, index: usize) {
        self.drawer.draw_edge(graph, index, &mut self.drawn);
    }

    /// The canvas of what is drawn into `out` (see [`features`]).
    pub fn features(&self, out: &mut [f32]) {
        features(self.target, &self.drawn, self.grid, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(target: &Bitmask<'_>, drawn: &Bitmask<'_>, grid: usize) -> [f32; MAX_INPUTS] {
        let side = target.size() as usize;
        let cell = side / grid;
        let mut out = [0.0f32; MAX_INPUTS];
        let mut counts = [[0u32; 2]; 1024];
        for y in 0..side {
            for x in 0..side {
                let (t, d) = (target.get(x as u32, y as u32), drawn.get(x as u32, y as u32));
                let c = (y / cell) * grid + x / cell;
                counts[c][0] += u32::from(t && !d);
                counts[c][1] += u32::from(d && !t);
            }
        }
        for c in 0..grid * grid {
            out[c] = counts[c][0] as f32 / (cell * cell) as f32;
            out[grid * grid + c] = counts[c][1] as f32 / (cell * cell) as f32;
        }
        out
    }

    #[test]
    fn the_word_counts_are_the_pixel_counts() {
        let mut rng = crate::rng::Rng::new(7);
        for (side, grid) in [(128u32, 8usize), (128, 4), (128, 16), (128, 32), (96, 8), (64, 1)] {
            let (mut tw, mut dw) = ([0u64; 256], [0u64; 256]);
            let mut target = Bitmask::new(&mut tw, side).unwrap();
            let mut drawn = Bitmask::new(&mut dw, side).unwrap();
            for _ in 0..3000 {
                let (x, y) = (rng.range(0, side), rng.range(0, side));
                target.fill_span(y as i32, x as i32, (x + rng.range(0, 40)) as i32);
                let (x, y) = (rng.range(0, side), rng.range(0, side));
                drawn.fill_span(y as i32, x as i32, (x + rng.range(0, 40)) as i32);
            }
            let mut out = [0.0f32; MAX_INPUTS];
            features(&target, &drawn, grid, &mut out);
            let want = naive(&target, &drawn, grid);
            assert_eq!(out[..inputs(grid)], want[..inputs(grid)], "side {side}, grid {grid}");
            assert!(out[..inputs(grid)].iter().any(|&v| v > 0.0));
        }
    }

    #[test]
    fn nothing_drawn_leaves_the_mask_uncovered() {
        let (mut tw, mut dw) = ([0u64; 256], [0u64; 256]);
        let mut target = Bitmask::new(&mut tw, 128).unwrap();
        for y in 0..16 {
            target.fill_span(y, 0, 15);
        }
        let drawn = Bitmask::new(&mut dw, 128).unwrap();
        let mut out = [9.0f32; 128];
        features(&target, &drawn, 8, &mut out);
        assert_eq!(out[0], 1.0);
        assert!(out[1..].iter().all(|&v| v == 0.0));
    }
}
