//! Host helpers around the core rasterizer: a graph's silhouette as a
//! boolean mask, and masks as bitmasks.

use procgen3d_core::graph::{ProcGraph, MAX_NODES};
use procgen3d_core::raster::{Bitmask, Overlap, Silhouette};

/// The core silhouette of `graph` at `size`×`size`, row-major.
pub fn silhouette(graph: &ProcGraph, size: u32) -> anyhow::Result<Vec<bool>> {
    let mut words = vec![0u64; Bitmask::words_for(size)];
    let mut mask = Bitmask::new(&mut words, size).map_err(|e| anyhow::anyhow!("silhouette size {size}: {e}"))?;
    let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
    drawer.draw_graph(graph, &mut mask);
    Ok((0..size * size).map(|i| mask.get(i % size, i / size)).collect())
}

/// Packs a boolean mask into `words` (sized by [`Bitmask::words_for`]).
pub fn to_bitmask<'a>(mask: &[bool], size: u32, words: &'a mut [u64]) -> anyhow::Result<Bitmask<'a>> {
    let mut m = Bitmask::new(words, size).map_err(|e| anyhow::anyhow!("mask size {size}: {e}"))?;
    for (i, &on) in mask.iter().enumerate().take((size * size) as usize) {
        if on {
            m.set(i as u32 % size, i as u32 / size);
        }
    }
    Ok(m)
}

/// IoU of two boolean masks of equal size.
pub fn iou(a: &[bool], b: &[bool]) -> f32 {
    let (mut both, mut either) = (0u32, 0u32);
    for (x, y) in a.iter().zip(b) {
        both += (*x && *y) as u32;
        either += (*x || *y) as u32;
    }
    if either == 0 {
        0.0
    } else {
        both as f32 / either as f32
    }
}

/// The reward of `drawn` against `target` (boolean masks of one size).
pub fn reward(target: &[bool], drawn: &[bool], size: u32, lambda: f32) -> anyhow::Result<f32> {
    let (mut wt, mut wd) = (
        vec![0u64; Bitmask::words_for(size)],
        vec![0u64; Bitmask::words_for(size)],
    );
    let t = to_bitmask(target, size, &mut wt)?;
    let d = to_bitmask(drawn, size, &mut wd)?;
    Ok(Overlap::of(&t, &d).reward(lambda))
}
