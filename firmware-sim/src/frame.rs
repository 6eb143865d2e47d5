//! The display: a 128×128 Rgb565 framebuffer, in bands, as an embedded-graphics
//! `DrawTarget`, and the picture the firmware shows — the input, the
//! reconstruction's silhouette over it, and the projected graph.

use core::convert::Infallible;

use embedded_graphics::pixelcolor::raw::RawU16;
use embedded_graphics::pixelcolor::Rgb565;
use embedded_graphics::prelude::*;
use embedded_graphics::primitives::{Line, PrimitiveStyle};
use procgen3d_core::camera::Camera;
use procgen3d_core::graph::Graph;
use procgen3d_core::raster::Bitmask;

use crate::memory::{BAND, FRAME};

/// A band of [`BAND`] rows (from row `top`) of a 128×128 Rgb565
/// framebuffer, borrowed, row-major: the firmware draws the picture one
/// band at a time and sends each, so that 4 KiB of SRAM hold what would
/// take 32. Drawing outside the band is clipped away.
pub struct Frame<'a> {
    pixels: &'a mut [u16; FRAME * BAND],
    top: usize,
}

impl<'a> Frame<'a> {
    /// The band of `pixels` starting at row `top`.
    pub fn band(pixels: &'a mut [u16; FRAME * BAND], top: usize) -> Frame<'a> {
        Frame { pixels, top }
    }

    /// The band's raw pixels.
    pub fn pixels(&self) -> &[u16; FRAME * BAND] {
        self.pixels
    }

    fn put(&mut self, x: usize, y: usize, c: Rgb565) {
        if x < FRAME && (self.top..self.top + BAND).contains(&y) {
            self.pixels[(y - self.top) * FRAME + x] = RawU16::from(c).into_inner();
        }
    }
}

impl OriginDimensions for Frame<'_> {
    fn size(&self) -> Size {
        Size::new(FRAME as u32, FRAME as u32)
    }
}

impl DrawTarget for Frame<'_> {
    type Color = Rgb565;
    type Error = Infallible;

    fn draw_iter<I>(&mut self, pixels: I) -> Result<(), Self::Error>
    where
        I: IntoIterator<Item = Pixel<Self::Color>>,
    {
        for Pixel(p, c) in pixels {
            if p.x >= 0 && p.y >= 0 {
                self.put(p.x as usize, p.y as usize, c);
            }
        }
        Ok(())
    }
}

fn rgb565(r: u8, g: u8, b: u8) -> Rgb565 {
    Rgb565::new(r >> 3, g >> 2, b >> 3)
}

/// Draws the input (128×128×4: RGB, mask), the silhouette in `sil` blended
/// orange over it, and the graph's edges projected by the canonical camera.
pub fn draw<const N: usize, const M: usize>(
    frame: &mut Frame<'_>,
    input: &[u8],
    sil: &Bitmask<'_>,
    graph: &Graph<N, M>,
) {
    let rows = frame.top * FRAME..(frame.top + BAND) * FRAME;
    for (i, px) in input.chunks_exact(4).enumerate().take(rows.end).skip(rows.start) {
        let (x, y) = (i % FRAME, i / FRAME);
        let c = if sil.get(x as u32, y as u32) {
            rgb565(255, px[1] / 2, px[2] / 4)
        } else {
            rgb565(px[0] / 2, px[1] / 2, px[2] / 2)
        };
        frame.put(x, y, c);
    }
    let cam = Camera::canonical();
    let at = |p: [f32; 3]| {
        let q = cam.project(p.into())?;
        let (x, y) = Camera::ndc_to_pixel(q.x, q.y, FRAME as u32);
        let ok = x.is_finite() && y.is_finite() && x.abs() < 1e4 && y.abs() < 1e4;
        ok.then(|| Point::new(x as i32, y as i32))
    };
    let style = PrimitiveStyle::with_stroke(Rgb565::WHITE, 1);
    let nodes = graph.nodes();
    for e in graph.edges() {
        let (Some(a), Some(b)) = (nodes.get(e.a as usize), nodes.get(e.b as usize)) else {
            continue;
        };
        if let (Some(pa), Some(pb)) = (at(a.pos), at(b.pos)) {
            // Drawing into a framebuffer cannot fail (`Infallible`).
            let _ = Line::new(pa, pb).into_styled(style).draw(frame);
        }
    }
}
