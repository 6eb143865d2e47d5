//! The model file (postcard): a header — magic, format version, category,
//! configuration, quantisation, training provenance — and the tensors as
//! byte slices borrowed zero-copy from the input, protected by a CRC-32.
//!
//! Loading checks, in order: the postcard structure, magic, version, the
//! configuration, the category (when one is expected), every tensor's id,
//! shape and byte lengths against the layout, the CRC, and every int8
//! tensor's row sums against its weights. Each failure is a
//! [`ModelError`]; nothing panics on any input.

use heapless::Vec;
use serde::{Deserialize, Serialize};

use super::config::{for_each_tensor, tensor_count, Config, Spec, TensorKind};
use crate::crc::Crc32;
use crate::graph::Category;

/// First bytes of every model file.
pub const MAGIC: [u8; 4] = *b"PG3D";
/// Format version this build writes (version 2 added
/// [`Config::neighbours`]); [`VERSION_1`] files still load, as plain priors.
pub const VERSION: u16 = 2;
/// The first format, whose configuration has no neighbour capacity.
pub const VERSION_1: u16 = 1;
/// Most tensors a file may hold.
pub const MAX_TENSORS: usize = 192;

/// How weights are quantised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Quantization {
    /// Symmetric int8, one f32 scale per output row, activations per token.
    Int8PerRow,
}

/// Where a model came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance<'a> {
    /// First training seed.
    pub seed_lo: u64,
    /// One past the last training seed.
    pub seed_hi: u64,
    /// Optimiser steps.
    pub steps: u64,
    /// Git commit of the trainer (or "unknown").
    #[serde(borrow)]
    pub commit: &'a str,
}

/// One stored tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tensor<'a> {
    /// Layout id.
    pub id: u16,
    /// Rows.
    pub rows: u32,
    /// Columns.
    pub cols: u32,
    /// Kind.
    pub kind: TensorKind,
    /// int8 weights (Int8) or f32 LE values (F32).
    #[serde(borrow)]
    pub data: &'a [u8],
    /// f32 LE scale per row (Int8; empty for F32).
    #[serde(borrow)]
    pub scales: &'a [u8],
    /// i32 LE row sums (Int8; empty for F32).
    #[serde(borrow)]
    pub rowsum: &'a [u8],
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFile<'a> {
    /// [`MAGIC`].
    pub magic: [u8; 4],
    /// [`VERSION`].
    pub version: u16,
    /// Category the model generates.
    pub category: Category,
    /// Sizes.
    pub config: Config,
    /// Quantisation scheme.
    pub quant: Quantization,
    /// Training provenance.
    #[serde(borrow)]
    pub provenance: Provenance<'a>,
    /// Tensors in layout order.
    #[serde(borrow)]
    pub tensors: Vec<Tensor<'a>, MAX_TENSORS>,
    /// CRC-32 of every tensor's data, scales and row sums, in order.
    pub crc: u32,
}

/// [`Config`] as format version 1 stored it (no neighbour capacity).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct ConfigV1 {
    d: u16,
    layers: u8,
    heads: u8,
    ffn: u16,
    slot_dim: u16,
    head_hidden: u16,
    max_edges: u16,
    patch: u8,
}

/// A format-version-1 file: [`ModelFile`] with a [`ConfigV1`].
#[derive(Deserialize)]
struct FileV1<'a> {
    magic: [u8; 4],
    version: u16,
    category: Category,
    config: ConfigV1,
    quant: Quantization,
    #[serde(borrow)]
    provenance: Provenance<'a>,
    #[serde(borrow)]
    tensors: Vec<Tensor<'a>, MAX_TENSORS>,
    crc: u32,
}

impl<'a> FileV1<'a> {
    /// The same model in the current form: a plain prior (no neighbour).
    fn upgrade(self) -> ModelFile<'a> {
        let c = self.config;
        ModelFile {
            magic: self.magic,
            version: self.version,
            category: self.category,
            config: Config {
                d: c.d,
                layers: c.layers,
                heads: c.heads,
                ffn: c.ffn,
                slot_dim: c.slot_dim,
                head_hidden: c.head_hidden,
                max_edges: c.max_edges,
                patch: c.patch,
                neighbours: 0,
            },
            quant: self.quant,
            provenance: self.provenance,
            tensors: self.tensors,
            crc: self.crc,
        }
    }
}

/// Why a model cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelError {
    /// The bytes are not a postcard model file (truncated or garbled).
    Malformed,
    /// The magic is not `PG3D`.
    BadMagic,
    /// A format version this build does not read.
    BadVersion(u16),
    /// The configuration is inconsistent.
    BadConfig,
    /// The model is for another category.
    WrongCategory {
        /// Category wanted.
        expected: Category,
        /// Category in the file.
        found: Category,
    },
    /// A tensor is missing, extra, or has the wrong shape or byte length.
    BadShape(u16),
    /// An int8 tensor's stored row sums are not the sums of its rows (the
    /// VNNI kernel would then disagree with the scalar one).
    BadRowSum(u16),
    /// The checksum does not match.
    BadCrc {
        /// Stored.
        stored: u32,
        /// Computed.
        computed: u32,
    },
    /// A workspace buffer is too small for this model.
    WorkspaceTooSmall,
    /// The sequence is full (`max_edges`).
    SequenceFull,
    /// A token is outside its slot's range.
    BadToken,
    /// The picture is not 128×128 pixels of 4 bytes.
    BadImage {
        /// Its length in bytes.
        bytes: usize,
    },
    /// An edge came before any picture was encoded.
    NotEncoded,
}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ModelError::Malformed => write!(f, "not a procgen3d model file (truncated or corrupt)"),
            ModelError::BadMagic => write!(f, "not a procgen3d model file (bad magic)"),
            ModelError::BadVersion(v) => write!(
                f,
                "model format version {v} is not supported (this build reads {VERSION_1} to {VERSION})"
            ),
            ModelError::BadConfig => write!(f, "the model's configuration is inconsistent"),
            ModelError::WrongCategory { expected, found } => {
                write!(f, "the model is for {}, not {}", found.name(), expected.name())
            }
            ModelError::BadShape(id) => write!(f, "tensor {id} is missing or has the wrong shape"),
            ModelError::BadRowSum(id) => write!(f, "tensor {id}'s stored row sums do not match its weights"),
            ModelError::BadCrc { stored, computed } => {
                write!(
                    f,
                    "checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is corrupt"
                )
            }
            ModelError::WorkspaceTooSmall => write!(f, "workspace too small for this model"),
            ModelError::SequenceFull => write!(f, "the sequence is full"),
            ModelError::BadToken => write!(f, "token outside its slot's range"),
            ModelError::BadImage { bytes } => write!(
                f,
                "the picture is {bytes} bytes, not 128×128 pixels of 4 bytes ({})",
                crate::model::config::IMAGE_SIDE * crate::model::config::IMAGE_SIDE * 4
            ),
            ModelError::NotEncoded => write!(f, "no picture has been encoded yet"),
        }
    }
}

impl core::error::Error for ModelError {}

/// The CRC of a tensor list.
pub fn tensors_crc(tensors: &[Tensor<'_>]) -> u32 {
    let mut c = Crc32::new();
    for t in tensors {
        c.update(t.data);
        c.update(t.scales);
        c.update(t.rowsum);
    }
    c.finish()
}

/// Parses and checks a model file; `expected` refuses models of another
/// [`Category::model_family`] (a tree model serves leafy trees too).
pub fn parse(bytes: &[u8], expected: Option<Category>) -> Result<ModelFile<'_>, ModelError> {
    if bytes.len() >= 4 && bytes[..4] != MAGIC {
        return Err(ModelError::BadMagic);
    }
    let (magic, version) = postcard::take_from_bytes::<([u8; 4], u16)>(bytes)
        .map_err(|_| ModelError::Malformed)?
        .0;
    if magic != MAGIC {
        return Err(ModelError::BadMagic);
    }
    let file: ModelFile<'_> = match version {
        VERSION => postcard::from_bytes(bytes).map_err(|_| ModelError::Malformed)?,
        VERSION_1 => postcard::from_bytes::<FileV1<'_>>(bytes)
            .map_err(|_| ModelError::Malformed)?
            .upgrade(),
        v => return Err(ModelError::BadVersion(v)),
    };
    file.config.validate().map_err(|_| ModelError::BadConfig)?;
    if let Some(expected) = expected {
        if expected.model_family() != file.category.model_family() {
            return Err(ModelError::WrongCategory {
                expected,
                found: file.category,
            });
        }
    }
    if file.tensors.len() != tensor_count(&file.config, file.category) {
        return Err(ModelError::BadShape(file.tensors.len() as u16));
    }
    let mut bad = None;
    for_each_tensor(&file.config, file.category, |_, spec: Spec| {
        if bad.is_some() {
            return;
        }
        let Some(t) = file.tensors.get(spec.id as usize) else {
            bad = Some(spec.id);
            return;
        };
        let (rows, cols) = (spec.rows, spec.cols);
        let ok = t.id == spec.id
            && t.rows as usize == rows
            && t.cols as usize == cols
            && t.kind == spec.kind
            && match spec.kind {
                TensorKind::Int8 => {
                    t.data.len() == rows * cols && t.scales.len() == 4 * rows && t.rowsum.len() == 4 * rows
                }
                TensorKind::F32 => t.data.len() == 4 * rows * cols && t.scales.is_empty() && t.rowsum.is_empty(),
            };
        if !ok {
            bad = Some(spec.id);
        }
    });
    if let Some(id) = bad {
        return Err(ModelError::BadShape(id));
    }
    let computed = tensors_crc(&file.tensors);
    if computed != file.crc {
        return Err(ModelError::BadCrc {
            stored: file.crc,
            computed,
        });
    }
    for t in file.tensors.iter().filter(|t| t.kind == TensorKind::Int8) {
        let cols = t.cols as usize;
        let stored = crate::quant::Le32(t.rowsum);
        let ok = (0..t.rows as usize).all(|r| stored.i32(r) == crate::quant::row_sum(t.data, cols, r));
        if !ok {
            return Err(ModelError::BadRowSum(t.id));
        }
    }
    Ok(file)
}
