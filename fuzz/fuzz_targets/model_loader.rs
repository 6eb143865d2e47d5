//! Fuzzes the model-file loader: any bytes must give a model or a typed
//! error, never a panic; a loaded model must also decode a step.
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
            }
        }
    }
});
