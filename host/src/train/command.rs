//! `procgen3d train`: the command line's options checked and resolved (on
//! `--resume`, what the command line leaves out is the checkpoint's) into
//! [`super::run::TrainOptions`], then the run.

use anyhow::{anyhow, Result};
use procgen3d_core::graph::Category;
use procgen3d_core::model::config::Config;
use procgen3d_core::tokens::Order;

use crate::cli::TrainArgs;
use crate::train::checkpoint::RunOptions;
use crate::train::data::{Form, Picture};

/// Runs `procgen3d train` with its parsed options.
pub fn command(args: TrainArgs) -> Result<()> {
    let TrainArgs {
        category,
        out,
        steps,
        batch,
        lr,
        resume,
        every,
        stop_after,
        width,
        layers,
        patch,
        qat,
        input_noise,
        rollouts,
        neighbours,
        canvas,
        aligned,
        bank,
        neighbour_drop,
        neighbour_own,
        neighbour_warp,
        init,
        order,
        picture,
    } = args;
    // What the command line leaves out is the checkpoint's on --resume,
    // otherwise the defaults.
    let ckpt = out.join("checkpoint.safetensors");
    let stored = if resume && ckpt.exists() {
        crate::train::checkpoint::load_run(&ckpt)?
    } else {
        None
    };
    let category = Category::from(category);
    let form = form(
        category,
        order.map(Order::from),
        picture.map(Picture::from),
        stored.as_ref(),
        &ckpt,
    )?;
    let s = stored.unwrap_or(RunOptions::DEFAULT);
    let batch = batch.unwrap_or(s.batch);
    let every = every.unwrap_or(s.every);
    let input_noise = input_noise.unwrap_or(s.input_noise);
    let rollouts = rollouts.unwrap_or(s.rollouts);
    let neighbour_drop = neighbour_drop.unwrap_or(s.neighbour_drop);
    let neighbour_own = neighbour_own.unwrap_or(s.neighbour_own);
    let neighbour_warp = neighbour_warp.unwrap_or(s.neighbour_warp);
    if !(0.0..=0.5).contains(&neighbour_warp) {
        return Err(anyhow!("--neighbour-warp {neighbour_warp}: must be from 0 to 0.5"));
    }
    if !(0.0..=1.0).contains(&neighbour_own) {
        return Err(anyhow!("--neighbour-own {neighbour_own}: must be a share from 0 to 1"));
    }
    let bank = if bank.is_empty() { s.banks } else { bank };
    if !(0.0..=1.0).contains(&input_noise) {
        return Err(anyhow!("--input-noise {input_noise}: must be a share from 0 to 1"));
    }
    if !(0.0..=1.0).contains(&neighbour_drop) {
        return Err(anyhow!(
            "--neighbour-drop {neighbour_drop}: must be a share from 0 to 1"
        ));
    }
    let base = match &init {
        Some(path) if width.is_some() || layers.is_some() => {
            return Err(anyhow!(
                "--init {}: the checkpoint fixes the sizes; drop --width/--layers",
                path.display()
            ))
        }
        Some(path) => crate::train::checkpoint::load(path)?.0.config,
        None => crate::train::run::default_config(category),
    };
    let d = width.unwrap_or(base.d);
    let config = Config {
        d,
        ffn: width.map_or(Some(base.ffn), |d| d.checked_mul(4)).unwrap_or(0),
        layers: layers.unwrap_or(base.layers),
        patch: patch.unwrap_or(base.patch),
        neighbours,
        canvas,
        aligned,
        ..base
    };
    if neighbours > config.max_edges {
        return Err(anyhow!(
            "--neighbours {neighbours}: at most the model's edge limit, {}",
            config.max_edges
        ));
    }
    let neighbours = if bank.is_empty() {
        None
    } else {
        let banks = bank
            .iter()
            .map(|path| crate::bank::BankBytes::read(path))
            .collect::<Result<Vec<_>>>()?;
        let nb = crate::train::data::Neighbours {
            banks,
            drop: neighbour_drop,
            own: neighbour_own,
            warp: neighbour_warp,
        };
        nb.parsed(category)?;
        Some(nb)
    };
    if config.aligned && !config.retrieves() {
        return Err(anyhow!("--aligned: reads a neighbour's edges, so needs --neighbours N"));
    }
    config.validate().map_err(|_| {
        anyhow!(
            "--width {d} --layers {} --patch {} make no model: the width must be a positive multiple of the {} heads \
                 (at most 16383), the layers 1–{} and the patch a power of two from 4 to 128",
            config.layers,
            config.patch,
            config.heads,
            procgen3d_core::model::config::MAX_LAYERS
        )
    })?;
    crate::train::run::train(&crate::train::run::TrainOptions {
        category,
        out,
        steps,
        batch,
        lr,
        resume,
        config,
        every: every.max(1),
        stop_after,
        qat,
        input_noise,
        rollouts,
        neighbours,
        init,
        form,
    })
}

/// The run's [`Form`]: the command line's order and picture where given,
/// else the checkpoint's (`stored`, on a resume; a checkpoint written
/// before they were stored was trained in the shipped form), else the
/// shipped form. A resume that asks for another form than its checkpoint
/// was trained in is refused: the sequences would change under the
/// weights.
fn form(
    category: Category,
    order: Option<Order>,
    picture: Option<Picture>,
    stored: Option<&RunOptions>,
    ckpt: &std::path::Path,
) -> Result<Form> {
    let shipped = Form::shipped(category);
    let bad = |what: &str, name: &str| anyhow!("{}: checkpoint metadata `{what}` {name:?} is unknown", ckpt.display());
    let had = match stored {
        None => None,
        Some(run) => Some(Form {
            order: match &run.order {
                Some(name) => Order::from_name(name).ok_or_else(|| bad("order", name))?,
                None => shipped.order,
            },
            picture: match &run.picture {
                Some(name) => Picture::from_name(name).ok_or_else(|| bad("picture", name))?,
                None => shipped.picture,
            },
        }),
    };
    let Some(had) = had else {
        return Ok(Form {
            order: order.unwrap_or(shipped.order),
            picture: picture.unwrap_or(shipped.picture),
        });
    };
    if let Some(asked) = order.filter(|&o| o != had.order) {
        return Err(anyhow!(
            "--order {}: {} was trained in {} order",
            asked.name(),
            ckpt.display(),
            had.order.name()
        ));
    }
    if let Some(asked) = picture.filter(|&p| p != had.picture) {
        return Err(anyhow!(
            "--picture {}: {} was trained on `{}` pictures",
            asked.name(),
            ckpt.display(),
            had.picture.name()
        ));
    }
    Ok(had)
}
