//! Model configuration and the tensor layout every producer and consumer of
//! a model shares (the exporter, the loader, the float reference).

use serde::{Deserialize, Serialize};

use crate::graph::Category;
use crate::tokens::grammar::slot_range;

/// Input image side (pixels) and channels (RGB with background zeroed, mask).
pub const IMAGE_SIDE: usize = 128;
/// Input channels.
pub const CHANNELS: usize = 4;
/// Most transformer layers a model file may have.
pub const MAX_LAYERS: usize = 12;

/// Sizes of one model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Config {
    /// Hidden width d.
    pub d: u16,
    /// Decoder blocks.
    pub layers: u8,
    /// Attention heads (d must divide by it).
    pub heads: u8,
    /// MLP width.
    pub ffn: u16,
    /// Width of each slot's token embedding (the edge embedding concatenates p of them).
    pub slot_dim: u16,
    /// Hidden width of the within-edge head.
    pub head_hidden: u16,
    /// Most edges per sequence (positions after BOS).
    pub max_edges: u16,
    /// Patch side: the 128×128 image becomes (128/patch)² prefix positions.
    pub patch: u8,
    /// Most edges of a retrieved neighbour the model reads between the image
    /// prefix and BOS (the retrieval-augmented prior, see [`super::decoder`]); 0: the
    /// paper's plain image-conditioned prior. At most `max_edges`, since a
    /// neighbour edge shares its position embedding with the output edge of
    /// the same index (copying is then a matter of looking one row back).
    /// Absent (0) in checkpoints' JSON written before it existed.
    #[serde(default)]
    pub neighbours: u16,
    /// Whether each decision position also reads *canvas feedback*: per
    /// patch of the image grid, how much of the mask the graph drawn so far
    /// leaves uncovered and how much it draws outside it
    /// ([`super::canvas`]), so that where to draw next is an input rather
    /// than something to infer from the patch tokens (issue 20's lever 2).
    /// Absent (false) in checkpoints' JSON written before it existed.
    #[serde(default)]
    pub canvas: bool,
    /// Whether each decision position also reads the retrieved neighbour's
    /// edge of the index it predicts (BOS the neighbour's first edge, the
    /// position after edge t the neighbour's edge t + 1), its slot
    /// embeddings projected into the position's input: a copy path that
    /// needs no attention to find the edge; and a *copy head*
    /// adds to each slot's logits, at that edge's token and the bins
    /// beside it ([`COPY_OFFSETS`]), gates computed from the head's hidden
    /// units, so that copying a token is one learned scalar rather than a
    /// route through the residual stream. Only with
    /// [`Config::neighbours`] > 0. Absent (false) in checkpoints' JSON
    /// written before it existed.
    #[serde(default)]
    pub aligned: bool,
}

/// Why a configuration is unusable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BadConfig;

impl Config {
    /// The shipped models' sizes, per category — the one table the
    /// trainer's defaults, the bench's shapes and the model cards follow
    /// (beside [`crate::mcts::MctsConfig::for_category`], the search's):
    /// d 128, 4 layers, FFN 512 for cacti (up to 128 edges) and bridges
    /// (384); d 192, 6 layers, FFN 768 for trees, leafy trees and pines (640
    /// edges); 4 heads, 32-wide slot embeddings, a 128-wide head and 16×16
    /// patches for all. A plain prior (no neighbour): a retrieval-augmented
    /// model sets [`Config::neighbours`] on top.
    pub const fn for_category(category: Category) -> Config {
        let base = Config {
            d: 128,
            layers: 4,
            heads: 4,
            ffn: 512,
            slot_dim: 32,
            head_hidden: 128,
            max_edges: 128,
            patch: 16,
            neighbours: 0,
            canvas: false,
            aligned: false,
        };
        match category {
            Category::Cactus => base,
            Category::Bridge => Config { max_edges: 384, ..base },
            Category::Tree | Category::LeafyTree | Category::Pine => Config {
                d: 192,
                layers: 6,
                ffn: 768,
                max_edges: 640,
                ..base
            },
        }
    }

    /// Checks divisibility and bounds; every other method assumes it passed.
    pub fn validate(&self) -> Result<(), BadConfig> {
        let ok = self.d > 0
            && self.heads > 0
            && self.d.is_multiple_of(self.heads as u16)
            && self.layers as usize <= MAX_LAYERS
            && self.layers > 0
            && self.ffn > 0
            && self.slot_dim > 0
            && self.head_hidden > 0
            && self.max_edges > 0
            && self.patch > 0
            && self.neighbours <= self.max_edges
            && (!self.aligned || self.neighbours > 0)
            && IMAGE_SIDE.is_multiple_of(self.patch as usize)
            && (IMAGE_SIDE / self.patch as usize) <= 32;
        if ok {
            Ok(())
        } else {
            Err(BadConfig)
        }
    }

    /// Grid side of the image prefix.
    pub fn grid(&self) -> usize {
        IMAGE_SIDE / self.patch as usize
    }

    /// Prefix positions (the paper's image tokens).
    pub fn prefix_len(&self) -> usize {
        self.grid() * self.grid()
    }

    /// Inputs of one patch.
    pub fn patch_inputs(&self) -> usize {
        self.patch as usize * self.patch as usize * CHANNELS
    }

    /// Most positions: prefix, neighbour edges, BOS and the edges.
    pub fn max_positions(&self) -> usize {
        self.prefix_len() + self.neighbours as usize + 1 + self.max_edges as usize
    }

    /// Whether the model reads a retrieved neighbour.
    pub fn retrieves(&self) -> bool {
        self.neighbours > 0
    }

    /// Inputs of one position's canvas feedback (two per patch of the
    /// grid; 0 for a model without it).
    pub fn canvas_inputs(&self) -> usize {
        if self.canvas {
            super::canvas::inputs(self.grid())
        } else {
            0
        }
    }

    /// Width of one head.
    pub fn head_dim(&self) -> usize {
        self.d as usize / self.heads as usize
    }
}

/// Size of slot `j`'s token range for `category` (128 for bins, n classes).
pub fn slot_size(category: Category, j: usize) -> usize {
    slot_range(category.schema(), j).map_or(0, |r| (r.end - r.start) as usize)
}

/// Outputs of slot `j`'s head: its range, plus `<EOS>` on slot 0.
pub fn slot_outputs(category: Category, j: usize) -> usize {
    slot_size(category, j) + usize::from(j == 0)
}

/// Kind of a tensor in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum TensorKind {
    /// int8 rows with one f32 scale and an i32 row sum per row.
    Int8,
    /// Plain f32 values.
    F32,
}

/// One tensor of the layout: id, shape and kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Spec {
    /// Position in the layout (tensors are stored in this order).
    pub id: u16,
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// Kind.
    pub kind: TensorKind,
}

/// What a tensor is, for names and lookups.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Patch projection weight `[d, patch²·4]`.
    PatchW,
    /// Patch projection bias `[1, d]`.
    PatchB,
    /// Prefix row embedding `[grid, d]`.
    RowEmb,
    /// Prefix column embedding `[grid, d]`.
    ColEmb,
    /// Slot `j` token embedding `[V_j, slot_dim]`.
    TokEmb(u8),
    /// Edge projection `[d, p·slot_dim]`.
    EdgeW,
    /// Edge projection bias.
    EdgeB,
    /// Edge position embedding `[max_edges + 1, d]` (0 is BOS).
    PosEmb,
    /// The BOS vector `[1, d]`.
    Bos,
    /// Layer `l`: first LayerNorm gain.
    Ln1G(u8),
    /// Layer `l`: first LayerNorm bias.
    Ln1B(u8),
    /// Layer `l`: fused Q, K, V `[3d, d]`.
    Wqkv(u8),
    /// Layer `l`: Q, K, V bias.
    Bqkv(u8),
    /// Layer `l`: attention output `[d, d]`.
    Wo(u8),
    /// Layer `l`: attention output bias.
    Bo(u8),
    /// Layer `l`: second LayerNorm gain.
    Ln2G(u8),
    /// Layer `l`: second LayerNorm bias.
    Ln2B(u8),
    /// Layer `l`: MLP in `[ffn, d]`.
    W1(u8),
    /// Layer `l`: MLP in bias.
    B1(u8),
    /// Layer `l`: MLP out `[d, ffn]`.
    W2(u8),
    /// Layer `l`: MLP out bias.
    B2(u8),
    /// Final LayerNorm gain.
    LnfG,
    /// Final LayerNorm bias.
    LnfB,
    /// Head: slot `j` token embedding `[V_j, d]` (feeds later slots).
    HeadEmb(u8),
    /// Head: slot position embeddings `[p, d]`.
    HeadPos,
    /// Head: hidden layer `[head_hidden, d]`.
    HeadW,
    /// Head: hidden bias.
    HeadB,
    /// Head: slot `j` output `[outputs_j, head_hidden]`.
    OutW(u8),
    /// Head: slot `j` output bias.
    OutB(u8),
    /// Segment vector `[1, d]` added to every neighbour edge's embedding
    /// (only in models with `neighbours > 0`; last in the layout, so a plain
    /// model's ids are unchanged).
    SegEmb,
    /// Canvas feedback projection `[d, 2·grid²]`, added to every decision
    /// position's input (only in models with [`Config::canvas`]; after
    /// [`Role::SegEmb`] where there is one).
    CanvasW,
    /// Aligned neighbour edge projection `[d, p·slot_dim]` (only in models
    /// with [`Config::aligned`], as are the copy head's two).
    AlignW,
    /// Copy head gates `[p·|COPY_OFFSETS|, head_hidden]`: row `j·3 + k`
    /// weighs slot j's hidden units for offset k.
    CopyW,
    /// Copy head gate biases `[1, p·|COPY_OFFSETS|]`.
    CopyB,
}

/// The bins around an aligned neighbour token that the copy head raises
/// ([`Config::aligned`]): the token itself and one either side.
pub const COPY_OFFSETS: [i32; 3] = [-1, 0, 1];

/// Calls `f` with every tensor of the layout of `config` for `category`, in
/// file order.
pub fn for_each_tensor(config: &Config, category: Category, mut f: impl FnMut(Role, Spec)) {
    let (d, ffn, hh) = (config.d as usize, config.ffn as usize, config.head_hidden as usize);
    let p = category.schema().tokens_per_edge();
    let mut id = 0u16;
    let mut put = |role: Role, rows: usize, cols: usize, kind: TensorKind| {
        f(role, Spec { id, rows, cols, kind });
        id += 1;
    };
    use TensorKind::{Int8 as Q, F32 as F};
    put(Role::PatchW, d, config.patch_inputs(), Q);
    put(Role::PatchB, 1, d, F);
    put(Role::RowEmb, config.grid(), d, F);
    put(Role::ColEmb, config.grid(), d, F);
    for j in 0..p {
        put(
            Role::TokEmb(j as u8),
            slot_size(category, j),
            config.slot_dim as usize,
            F,
        );
    }
    put(Role::EdgeW, d, p * config.slot_dim as usize, Q);
    put(Role::EdgeB, 1, d, F);
    put(Role::PosEmb, config.max_edges as usize + 1, d, F);
    put(Role::Bos, 1, d, F);
    for l in 0..config.layers {
        put(Role::Ln1G(l), 1, d, F);
        put(Role::Ln1B(l), 1, d, F);
        put(Role::Wqkv(l), 3 * d, d, Q);
        put(Role::Bqkv(l), 1, 3 * d, F);
        put(Role::Wo(l), d, d, Q);
        put(Role::Bo(l), 1, d, F);
        put(Role::Ln2G(l), 1, d, F);
        put(Role::Ln2B(l), 1, d, F);
        put(Role::W1(l), ffn, d, Q);
        put(Role::B1(l), 1, ffn, F);
        put(Role::W2(l), d, ffn, Q);
        put(Role::B2(l), 1, d, F);
    }
    put(Role::LnfG, 1, d, F);
    put(Role::LnfB, 1, d, F);
    for j in 0..p {
        put(Role::HeadEmb(j as u8), slot_size(category, j), d, F);
    }
    put(Role::HeadPos, p, d, F);
    put(Role::HeadW, hh, d, Q);
    put(Role::HeadB, 1, hh, F);
    for j in 0..p {
        put(Role::OutW(j as u8), slot_outputs(category, j), hh, Q);
        put(Role::OutB(j as u8), 1, slot_outputs(category, j), F);
    }
    if config.retrieves() {
        put(Role::SegEmb, 1, d, F);
    }
    if config.canvas {
        put(Role::CanvasW, d, config.canvas_inputs(), Q);
    }
    if config.aligned {
        put(Role::AlignW, d, p * config.slot_dim as usize, Q);
        put(Role::CopyW, p * COPY_OFFSETS.len(), hh, F);
        put(Role::CopyB, 1, p * COPY_OFFSETS.len(), F);
    }
}

/// Number of tensors in the layout.
pub fn tensor_count(config: &Config, category: Category) -> usize {
    let mut n = 0;
    for_each_tensor(config, category, |_, _| n += 1);
    n
}

/// Parameters of the layout (weights and biases).
pub fn parameter_count(config: &Config, category: Category) -> usize {
    let mut n = 0;
    for_each_tensor(config, category, |_, s| n += s.rows * s.cols);
    n
}

/// The inputs of patch (`gx`, `gy`) of a 128×128×4 picture (`IMAGE_SIDE`
/// square, row-major u8), each byte scaled to [0, 1], pixel by pixel within
/// the patch, four channels each, into `out` (`patch² · 4` values): the one
/// definition the int8 decoder, the float reference and the trainer share,
/// so all three read the same numbers. Stops short where `image` or `out`
/// do (the callers check their lengths).
pub fn patch_input(image: &[u8], patch: usize, gx: usize, gy: usize, out: &mut [f32]) {
    for py in 0..patch {
        for px in 0..patch {
            let (y, x) = (gy * patch + py, gx * patch + px);
            for ch in 0..4 {
                let (Some(o), Some(&v)) = (
                    out.get_mut((py * patch + px) * 4 + ch),
                    image.get((y * IMAGE_SIDE + x) * 4 + ch),
                ) else {
                    return;
                };
                *o = v as f32 * (1.0 / 255.0);
            }
        }
    }
}
