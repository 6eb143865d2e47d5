//! PNG output of renders, masks and grids (atomic, via [`crate::fsio`]).

use std::path::Path;

use anyhow::{Context, Result};
use image::{ImageBuffer, ImageFormat, Luma, Rgb};

use crate::fsio::write_atomic;

/// PNG bytes of an RGB image.
pub fn png_rgb(width: u32, height: u32, pixels: &[[u8; 3]]) -> Result<Vec<u8>> {
    let flat: Vec<u8> = pixels.iter().flatten().copied().collect();
    let img: ImageBuffer<Rgb<u8>, _> =
        ImageBuffer::from_raw(width, height, flat).context("image size does not match its pixels")?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, ImageFormat::Png)?;
    Ok(out.into_inner())
}

/// Writes an RGB PNG.
pub fn write_rgb(path: &Path, width: u32, height: u32, pixels: &[[u8; 3]]) -> Result<()> {
    write_atomic(path, &png_rgb(width, height, pixels)?)
}

/// Writes a mask as an 8-bit grey PNG (255 inside).
pub fn write_mask(path: &Path, size: u32, mask: &[bool]) -> Result<()> {
    let flat: Vec<u8> = mask.iter().map(|&m| if m { 255 } else { 0 }).collect();
    let img: ImageBuffer<Luma<u8>, _> =
        ImageBuffer::from_raw(size, size, flat).context("mask size does not match its pixels")?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, ImageFormat::Png)?;
    write_atomic(path, &out.into_inner())
}

/// Writes an RGBA PNG.
pub fn write_rgba(path: &Path, width: u32, height: u32, pixels: &[[u8; 4]]) -> Result<()> {
    let flat: Vec<u8> = pixels.iter().flatten().copied().collect();
    let img: ImageBuffer<image::Rgba<u8>, _> =
        ImageBuffer::from_raw(width, height, flat).context("image size does not match its pixels")?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, ImageFormat::Png)?;
    write_atomic(path, &out.into_inner())
}
