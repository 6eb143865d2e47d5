//! Float → int8 export: each weight matrix row gets a symmetric scale
//! `max|w| / 127` and its row sum; f32 tensors are stored as they are; the
//! file carries the header and a CRC-32 of all tensor bytes.

use heapless::Vec as HVec;
use procgen3d_core::model::config::TensorKind;
use procgen3d_core::model::file::{tensors_crc, ModelFile, Provenance, Quantization, Tensor, MAGIC, VERSION};

use super::FloatModel;

/// Quantises one row: (int8 bytes, scale = max|w| / 127).
pub fn quantize_row(row: &[f32]) -> (Vec<u8>, f32) {
    let amax = row.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    if !(amax > 0.0 && amax.is_finite()) {
        return (vec![0; row.len()], 0.0);
    }
    let scale = amax / 127.0;
    let q = row
        .iter()
        .map(|v| ((v / scale).round().clamp(-127.0, 127.0) as i8) as u8)
        .collect();
    (q, scale)
}

/// `model` with every int8 tensor replaced by the rounding [`export`] stores
/// (`q · scale` per row), float elsewhere: the float reference run on it
/// isolates the error of the weight format from that of the activations
/// and the KV cache.
pub fn rounded_weights(model: &FloatModel) -> FloatModel {
    let tensors = model
        .specs
        .iter()
        .zip(&model.tensors)
        .map(|((_, spec), values)| match spec.kind {
            TensorKind::Int8 => values
                .chunks(spec.cols)
                .flat_map(|row| {
                    let (q, s) = quantize_row(row);
                    q.into_iter().map(move |b| b as i8 as f32 * s)
                })
                .collect(),
            TensorKind::F32 => values.clone(),
        })
        .collect();
    FloatModel {
        category: model.category,
        config: model.config,
        specs: model.specs.clone(),
        tensors,
    }
}

/// Owned bytes of one exported tensor.
struct Owned {
    data: Vec<u8>,
    scales: Vec<u8>,
    rowsum: Vec<u8>,
}

/// The model file bytes of `model`.
pub fn export(model: &FloatModel, provenance: Provenance<'_>) -> anyhow::Result<Vec<u8>> {
    let mut owned = Vec::with_capacity(model.specs.len());
    for ((_, spec), values) in model.specs.iter().zip(&model.tensors) {
        let o = match spec.kind {
            TensorKind::Int8 => {
                let (mut data, mut scales, mut rowsum) = (Vec::new(), Vec::new(), Vec::new());
                for r in 0..spec.rows {
                    let (q, s) = quantize_row(&values[r * spec.cols..(r + 1) * spec.cols]);
                    let sum: i32 = q.iter().map(|&b| b as i8 as i32).sum();
                    data.extend_from_slice(&q);
                    scales.extend_from_slice(&s.to_le_bytes());
                    rowsum.extend_from_slice(&sum.to_le_bytes());
                }
                Owned { data, scales, rowsum }
            }
            TensorKind::F32 => Owned {
                data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
                scales: Vec::new(),
                rowsum: Vec::new(),
            },
        };
        owned.push(o);
    }
    let mut tensors: HVec<Tensor<'_>, { procgen3d_core::model::file::MAX_TENSORS }> = HVec::new();
    for ((_, spec), o) in model.specs.iter().zip(&owned) {
        tensors
            .push(Tensor {
                id: spec.id,
                rows: spec.rows as u32,
                cols: spec.cols as u32,
                kind: spec.kind,
                data: &o.data,
                scales: &o.scales,
                rowsum: &o.rowsum,
            })
            .map_err(|_| anyhow::anyhow!("too many tensors"))?;
    }
    let crc = tensors_crc(&tensors);
    let file = ModelFile {
        magic: MAGIC,
        version: VERSION,
        category: model.category,
        config: model.config,
        quant: Quantization::Int8PerRow,
        provenance,
        tensors,
        crc,
    };
    Ok(postcard::to_stdvec(&file)?)
}
