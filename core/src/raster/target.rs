//! An embedded-graphics [`DrawTarget`] over a [`Bitmask`], so any
//! embedded-graphics primitive can draw into a silhouette buffer (for
//! cross-checks against the scanline filler, and for firmware displays).

use core::convert::Infallible;

use embedded_graphics::pixelcolor::BinaryColor;
use embedded_graphics::prelude::{DrawTarget, OriginDimensions, Pixel, Size};

use super::bitmask::Bitmask;

impl OriginDimensions for Bitmask<'_> {
    fn size(&self) -> Size {
        Size::new(Bitmask::size(self), Bitmask::size(self))
    }
}

impl DrawTarget for Bitmask<'_> {
    type Color = BinaryColor;
    type Error = Infallible;

    fn draw_iter<I>(&mut self, pixels: I) -> Result<(), Self::Error>
    where
        I: IntoIterator<Item = Pixel<Self::Color>>,
    {
        for Pixel(p, color) in pixels {
            if p.x < 0 || p.y < 0 {
                continue;
            }
            let (x, y) = (p.x as u32, p.y as u32);
            match color {
                BinaryColor::On => self.set(x, y),
                BinaryColor::Off => self.unset(x, y),
            }
        }
        Ok(())
    }
}
