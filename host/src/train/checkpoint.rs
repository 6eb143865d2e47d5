//! Float checkpoints in safetensors: every model tensor under its role's
//! name, the AdamW moments under `adam.m.*` / `adam.v.*`, and the category,
//! configuration, step, schedule and quantisation-aware flag in the
//! metadata — everything an exact resume needs. A shipped checkpoint may
//! drop the moments ([`save_weights`], a third of the bytes): it still
//! exports, starts fine-tunes and resumes, with fresh moments.

use std::borrow::Cow;
use std::collections::HashMap;
use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use procgen3d_core::graph::Category;
use procgen3d_core::model::config::Config;
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

use super::optim::AdamW;
use crate::nn::FloatModel;

fn name(model: &FloatModel, i: usize) -> String {
    format!("{:?}", model.specs[i].0)
        .replace(['(', ')'], "_")
        .trim_end_matches('_')
        .to_string()
}

fn bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Writes model and optimiser state atomically, with the run's options,
/// so that `--resume` needs none of them repeated ([`load_run`]).
pub fn save(path: &Path, model: &FloatModel, opt: &AdamW, run: &RunOptions) -> Result<()> {
    write(path, model, opt, true, Some(run))
}

/// Writes the model and the schedule but not the AdamW moments: the
/// checkpoint a model ships with when no run continues from it.
pub fn save_weights(path: &Path, model: &FloatModel, opt: &AdamW) -> Result<()> {
    write(path, model, opt, false, None)
}

/// The options of a training run that a resumed run takes over unless told
/// otherwise (the sizes, the schedule and quantisation-aware training are
/// the checkpoint's own).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunOptions {
    /// Sequences per step.
    pub batch: usize,
    /// Steps between checkpoints and validations.
    pub every: u64,
    /// Input noise share.
    pub input_noise: f64,
    /// Rollouts per step.
    pub rollouts: usize,
    /// Bank files a retrieval-augmented model trains with.
    pub banks: Vec<std::path::PathBuf>,
    /// Share of sequences trained without their neighbour.
    pub neighbour_drop: f64,
    /// Share of the neighbours that are the sequence's own graph,
    /// disturbed; absent (0) in checkpoints written before it existed.
    #[serde(default)]
    pub neighbour_own: f64,
    /// How far own neighbours are warped as a whole; absent (0) in
    /// checkpoints written before it existed.
    #[serde(default)]
    pub neighbour_warp: f64,
    /// Edge order of the sequences ([`Order::name`]); absent in checkpoints
    /// written before it was stored, whose runs used the category's.
    ///
    /// [`Order::name`]: procgen3d_core::tokens::Order::name
    #[serde(default)]
    pub order: Option<String>,
    /// Picture channels ([`super::data::Picture::name`]); absent: the
    /// colour picture.
    #[serde(default)]
    pub picture: Option<String>,
}

impl RunOptions {
    /// What a fresh run uses where the command line is silent.
    pub const DEFAULT: RunOptions = RunOptions {
        batch: 16,
        every: 50,
        input_noise: 0.0,
        rollouts: 0,
        banks: Vec::new(),
        neighbour_drop: 0.2,
        neighbour_own: 0.0,
        neighbour_warp: 0.0,
        order: None,
        picture: None,
    };
}

/// The run options a checkpoint stores (`None` for one written before they
/// were stored, or by [`save_weights`]). Reads the file's header only (the
/// safetensors format: a little-endian u64 length, then the JSON header),
/// not its tensors, which the run reads afterwards anyway.
pub fn load_run(path: &Path) -> Result<Option<RunOptions>> {
    use std::io::Read;
    let bad = |what: &str| anyhow!("{}: not a safetensors checkpoint ({what})", path.display());
    let mut file = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut len = [0u8; 8];
    file.read_exact(&mut len).map_err(|_| bad("no header length"))?;
    let len = u64::from_le_bytes(len);
    // safetensors itself refuses headers over 100 MB.
    if len > 100_000_000 {
        return Err(bad("header too long"));
    }
    let mut header = vec![0u8; len as usize];
    file.read_exact(&mut header).map_err(|_| bad("truncated header"))?;
    let header: serde_json::Value = serde_json::from_slice(&header).map_err(|_| bad("header is not JSON"))?;
    match header
        .get("__metadata__")
        .and_then(|m| m.get("run"))
        .and_then(|r| r.as_str())
    {
        None => Ok(None),
        Some(json) => serde_json::from_str(json)
            .map(Some)
            .map_err(|e| anyhow!("{}: checkpoint metadata `run`: {e}", path.display())),
    }
}

fn write(path: &Path, model: &FloatModel, opt: &AdamW, moments: bool, run: Option<&RunOptions>) -> Result<()> {
    let mut blobs: Vec<(String, Vec<u8>, usize)> = Vec::new();
    for i in 0..model.tensors.len() {
        let n = model.tensors[i].len();
        blobs.push((name(model, i), bytes(&model.tensors[i]), n));
        if moments {
            blobs.push((format!("adam.m.{}", name(model, i)), bytes(&opt.m[i]), n));
            blobs.push((format!("adam.v.{}", name(model, i)), bytes(&opt.v[i]), n));
        }
    }
    let views: Vec<(String, TensorView<'_>)> = blobs
        .iter()
        .map(|(k, b, n)| Ok((k.clone(), TensorView::new(Dtype::F32, vec![*n], b)?)))
        .collect::<Result<_, safetensors::SafeTensorError>>()?;
    let mut meta = HashMap::new();
    meta.insert("category".to_string(), model.category.name().to_string());
    meta.insert("config".to_string(), serde_json::to_string(&model.config)?);
    meta.insert("step".to_string(), opt.step.to_string());
    meta.insert("lr".to_string(), opt.lr.to_string());
    meta.insert("warmup".to_string(), opt.warmup.to_string());
    meta.insert("total".to_string(), opt.total.to_string());
    meta.insert("quant_aware".to_string(), opt.quant_aware.to_string());
    if let Some(run) = run {
        meta.insert("run".to_string(), serde_json::to_string(run)?);
    }
    let data = safetensors::serialize(views, &Some(meta))?;
    crate::fsio::write_atomic(path, &data)
}

/// Reads a checkpoint back.
pub fn load(path: &Path) -> Result<(FloatModel, AdamW)> {
    let data = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let (_, header) = SafeTensors::read_metadata(&data)
        .map_err(|e| anyhow!("{}: not a safetensors checkpoint: {e}", path.display()))?;
    let meta = header
        .metadata()
        .clone()
        .ok_or_else(|| anyhow!("{}: checkpoint has no metadata", path.display()))?;
    let get = |k: &str| {
        meta.get(k)
            .cloned()
            .ok_or_else(|| anyhow!("{}: checkpoint metadata lacks `{k}`", path.display()))
    };
    let category =
        Category::from_name(&get("category")?).ok_or_else(|| anyhow!("{}: unknown category", path.display()))?;
    let config: Config = serde_json::from_str(&get("config")?)?;
    let st = SafeTensors::deserialize(&data).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let mut model = FloatModel::random(category, config, 0);
    let mut opt = AdamW::new(
        &model,
        get("lr")?.parse()?,
        get("warmup")?.parse()?,
        get("total")?.parse()?,
    );
    opt.step = get("step")?.parse()?;
    // Absent in checkpoints written before quantisation-aware training.
    opt.quant_aware = match meta.get("quant_aware").map(String::as_str) {
        None | Some("false") => false,
        Some("true") => true,
        Some(other) => bail!("{}: checkpoint metadata `quant_aware` is `{other}`", path.display()),
    };
    let read = |key: &str, out: &mut Vec<f32>| -> Result<()> {
        let t = st
            .tensor(key)
            .map_err(|e| anyhow!("{}: tensor `{key}`: {e}", path.display()))?;
        if t.dtype() != Dtype::F32 || t.data().len() != 4 * out.len() {
            bail!("{}: tensor `{key}` has the wrong type or size", path.display());
        }
        for (o, c) in out.iter_mut().zip(t.data().chunks_exact(4)) {
            *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        Ok(())
    };
    // A weights-only checkpoint ([`save_weights`]) has no moment at all;
    // one with some but not all is corrupt.
    let moments = st.names().iter().any(|k| k.starts_with("adam."));
    for i in 0..model.tensors.len() {
        let n = name(&model, i);
        let mut v = std::mem::take(&mut model.tensors[i]);
        read(&n, &mut v)?;
        model.tensors[i] = v;
        if moments {
            read(&format!("adam.m.{n}"), &mut opt.m[i])?;
            read(&format!("adam.v.{n}"), &mut opt.v[i])?;
        }
    }
    Ok((model, opt))
}

/// The float model a checkpoint stands for: its weights, or for a
/// quantisation-aware run the int8 format's rounding of them (the network
/// its steps trained and validated, and exactly what the export holds).
pub fn reference<'a>(model: &'a FloatModel, opt: &AdamW) -> Cow<'a, FloatModel> {
    if opt.quant_aware {
        Cow::Owned(crate::nn::export::rounded_weights(model))
    } else {
        Cow::Borrowed(model)
    }
}
