//! Fuzzes the image path of `reconstruct`: PNG or JPEG bytes, with the mask
//! in the alpha channel or in a second image, through the same decoding,
//! framing and mask checks. Any bytes give a framed 128×128 input with a
//! mask of at least `MIN_MASK_PIXELS`, or an error, never a panic.
//!
//! Input layout: byte 0 even — the rest is the image; odd — bytes 1–2 (LE)
//! split the rest into image and mask.
#![no_main]

use libfuzzer_sys::fuzz_target;
use procgen3d::reconstruct::{prepare_bytes, MIN_MASK_PIXELS};

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else { return };
    let result = if mode % 2 == 0 {
        prepare_bytes(("image", rest), None)
    } else {
        if rest.len() < 2 {
            return;
        }
        let at = (u16::from_le_bytes([rest[0], rest[1]]) as usize).min(rest.len() - 2);
        let (image, mask) = rest[2..].split_at(at);
        prepare_bytes(("image", image), Some(("mask", mask)))
    };
    if let Ok(input) = result {
        assert_eq!(input.rgba.len(), 128 * 128 * 4);
        assert!(input.mask.iter().filter(|&&m| m).count() as u64 >= MIN_MASK_PIXELS);
    }
});
