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
use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};

use super::config::{for_each_tensor, tensor_count, Config, Spec, TensorKind};
use crate::crc::Crc32;
use crate::graph::Category;

/// First bytes of every model file.
pub const MAGIC: [u8; 4] = *b"PG3D";
/// Format version this build writes (version 2 added
/// [`Config::neighbours`], version 3 [`Config::canvas`] and
/// [`Config::aligned`]); [`VERSION_2`]
/// and [`VERSION_1`] files still load, as models without canvas feedback
/// (and, for version 1, plain priors).
pub const VERSION: u16 = 3;
/// The format of the retrieval-augmented models, before canvas feedback.
pub const VERSION_2: u16 = 2;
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

impl<'a> Tensor<'a> {
    /// The int8 matrix this tensor holds (`None` for an f32 tensor, or bytes
    /// that do not fit its shape — which [`parse`] refuses).
    pub fn matrix(&self) -> Option<crate::quant::QMatrix<'a>> {
        if self.kind != TensorKind::Int8 {
            return None;
        }
        let (scales, rowsum) = (crate::quant::Le32(self.scales), crate::quant::Le32(self.rowsum));
        crate::quant::QMatrix::new(self.rows as usize, self.cols as usize, self.data, scales, rowsum).ok()
    }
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

impl ConfigV1 {
    /// The same configuration in the current form: a plain prior (no
    /// neighbour).
    fn upgrade(self) -> Config {
        Config {
            d: self.d,
            layers: self.layers,
            heads: self.heads,
            ffn: self.ffn,
            slot_dim: self.slot_dim,
            head_hidden: self.head_hidden,
            max_edges: self.max_edges,
            patch: self.patch,
            neighbours: 0,
            canvas: false,
            aligned: false,
        }
    }
}

/// [`Config`] as format version 2 stored it (no canvas feedback).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct ConfigV2 {
    v1: ConfigV1,
    neighbours: u16,
}

impl ConfigV2 {
    /// The same configuration in the current form, reading no canvas.
    fn upgrade(self) -> Config {
        Config {
            neighbours: self.neighbours,
            ..self.v1.upgrade()
        }
    }
}

impl ModelFile<'_> {
    /// A file with no tensors (what [`parse_into`] fills).
    pub const EMPTY: ModelFile<'static> = ModelFile {
        magic: MAGIC,
        version: VERSION,
        category: Category::Cactus,
        config: Config {
            d: 0,
            layers: 0,
            heads: 0,
            ffn: 0,
            slot_dim: 0,
            head_hidden: 0,
            max_edges: 0,
            patch: 0,
            neighbours: 0,
            canvas: false,
            aligned: false,
        },
        quant: Quantization::Int8PerRow,
        provenance: Provenance {
            seed_lo: 0,
            seed_hi: 0,
            steps: 0,
            commit: "",
        },
        tensors: Vec::new(),
        crc: 0,
    };
}

/// Reads a file's fields into a [`ModelFile`] in place — the tensor table
/// one tensor at a time — so that no copy of the table passes through the
/// stack (a microcontroller's stack is a few tens of KiB; the table of 192
/// tensors is 7–10 KB, and decoding it by value moves it several times).
/// Format versions 1 and 2 store a [`ConfigV1`] and a [`ConfigV2`],
/// upgraded here.
struct FileSeed<'f, 'a> {
    file: &'f mut ModelFile<'a>,
}

impl<'a> DeserializeSeed<'a> for FileSeed<'_, 'a> {
    type Value = ();

    fn deserialize<D: de::Deserializer<'a>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_tuple(8, self)
    }
}

impl<'a> Visitor<'a> for FileSeed<'_, 'a> {
    type Value = ();

    fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("a procgen3d model file")
    }

    fn visit_seq<A: SeqAccess<'a>>(self, mut seq: A) -> Result<(), A::Error> {
        fn next<'a, T: Deserialize<'a>, A: SeqAccess<'a>>(seq: &mut A, at: usize) -> Result<T, A::Error> {
            seq.next_element()?
                .ok_or_else(|| de::Error::invalid_length(at, &"a model file's eight fields"))
        }
        let f = self.file;
        f.magic = next(&mut seq, 0)?;
        f.version = next(&mut seq, 1)?;
        f.category = next(&mut seq, 2)?;
        f.config = match f.version {
            VERSION_1 => next::<ConfigV1, _>(&mut seq, 3)?.upgrade(),
            VERSION_2 => next::<ConfigV2, _>(&mut seq, 3)?.upgrade(),
            _ => next(&mut seq, 3)?,
        };
        f.quant = next(&mut seq, 4)?;
        f.provenance = next(&mut seq, 5)?;
        f.tensors.clear();
        seq.next_element_seed(TensorsSeed(&mut f.tensors))?
            .ok_or_else(|| de::Error::invalid_length(6, &"a model file's eight fields"))?;
        f.crc = next(&mut seq, 7)?;
        Ok(())
    }
}

/// The tensor table, appended to the caller's list.
struct TensorsSeed<'f, 'a>(&'f mut Vec<Tensor<'a>, MAX_TENSORS>);

impl<'a> DeserializeSeed<'a> for TensorsSeed<'_, 'a> {
    type Value = ();

    fn deserialize<D: de::Deserializer<'a>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'a> Visitor<'a> for TensorsSeed<'_, 'a> {
    type Value = ();

    fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "at most {MAX_TENSORS} tensors")
    }

    fn visit_seq<A: SeqAccess<'a>>(self, mut seq: A) -> Result<(), A::Error> {
        while let Some(t) = seq.next_element::<Tensor<'a>>()? {
            self.0
                .push(t)
                .map_err(|_| de::Error::invalid_length(MAX_TENSORS + 1, &self))?;
        }
        Ok(())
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
    /// A rewind to more edges than the sequence holds
    /// ([`crate::model::Decoder::restore_edge_at`]).
    PastEnd {
        /// Edges asked for.
        edges: usize,
        /// Edges the sequence holds.
        held: usize,
    },
    /// A search was asked to take an edge that another search committed at
    /// what should be the same prefix, and its own prefix does not allow it
    /// (`mcts::Searcher::rewind_follow`): the two searches differ.
    Diverged,
    /// The model reads canvas feedback ([`Config::canvas`]) at every
    /// decision and none was set for this one, or a canvas of the wrong
    /// length was, or the path (lanes) does not supply it.
    Canvas,
    /// The search does not supply canvas feedback ([`Config::canvas`]: a
    /// lever measured without search, not shipped), so it refuses such a
    /// model.
    NotSearchable,
    /// A mask buffer of the search or the reward is the wrong size.
    Mask(crate::Error),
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
            ModelError::PastEnd { edges, held } => {
                write!(f, "cannot rewind to edge {edges}: the sequence holds {held}")
            }
            ModelError::Diverged => write!(f, "two searches that should hold the same prefix differ"),
            ModelError::Canvas => write!(
                f,
                "the model reads canvas feedback at every decision, and this one has none (or a canvas of the wrong length)"
            ),
            ModelError::NotSearchable => write!(
                f,
                "the search does not supply canvas feedback: decode this model without MCTS"
            ),
            ModelError::Mask(e) => write!(f, "mask buffer: {e}"),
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
    let mut file = ModelFile::EMPTY;
    parse_into(bytes, expected, &mut file)?;
    Ok(file)
}

/// [`parse`] into `file` in place: the tensor table is read one tensor at a
/// time, so no copy of it passes through the stack. On an error `file`
/// holds a partial, unchecked parse.
pub fn parse_into<'a>(bytes: &'a [u8], expected: Option<Category>, file: &mut ModelFile<'a>) -> Result<(), ModelError> {
    if bytes.len() >= 4 && bytes[..4] != MAGIC {
        return Err(ModelError::BadMagic);
    }
    let (magic, version) = postcard::take_from_bytes::<([u8; 4], u16)>(bytes)
        .map_err(|_| ModelError::Malformed)?
        .0;
    if magic != MAGIC {
        return Err(ModelError::BadMagic);
    }
    if !(VERSION_1..=VERSION).contains(&version) {
        return Err(ModelError::BadVersion(version));
    }
    let mut de = postcard::Deserializer::from_bytes(bytes);
    FileSeed { file: &mut *file }
        .deserialize(&mut de)
        .map_err(|_| ModelError::Malformed)?;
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
    Ok(())
}
