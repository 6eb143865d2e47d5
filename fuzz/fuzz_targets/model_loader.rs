//! Fuzzes the model-file loader: any bytes must give a model or a typed
//! error, never a panic; a loaded model must also decode a step, and read
//! the input's own tail as a neighbour stream (any tokens: read or refused
//! with a typed error).
#![no_main]

use libfuzzer_sys::fuzz_target;
use procgen3d_core::model::{Model, WorkspaceSizes};

fuzz_target!(|data: &[u8]| {
    if let Ok(model) = Model::load(data, None) {
        let sizes = WorkspaceSizes::of(model.config(), model.category());
        // Keep memory bounded: only run tiny models.
        if sizes.bytes() < (8 << 20) {
            let mut f = vec![0f32; sizes.f32s];
            let mut q = vec![0i8; sizes.i8s];
            let mut kv = vec![0i8; sizes.kv];
            let mut ks = vec![0f32; sizes.kv_scales];
            let ws = procgen3d_core::model::Workspace { f32s: &mut f, i8s: &mut q, kv: &mut kv, kv_scales: &mut ks };
            if let Ok(mut dec) = procgen3d_core::model::Decoder::new(&model, ws, procgen3d_core::quant::Kernel::Scalar) {
                let image = vec![7u8; 128 * 128 * 4];
                let _ = dec.encode_image(&image);
                let mut logits = [0f32; 160];
                let _ = dec.slot_logits(0, &[], &mut logits);
                let tail = &data[data.len().saturating_sub(512)..];
                let neighbour: Vec<u16> = tail.iter().map(|&b| b as u16).collect();
                if dec.encode(&image, &neighbour).is_ok() {
                    let _ = dec.slot_logits(0, &[], &mut logits);
                }
            }
        }
    }
});
