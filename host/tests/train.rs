//! The trainer end to end on a tiny model: loss falls, a checkpoint resumes
//! exactly (bit-identical to an uninterrupted run), and the export loads as
//! an int8 model.

use std::path::Path;

use procgen3d::nn::reference::FloatDecoder;
use procgen3d::nn::FloatModel;
use procgen3d::train::checkpoint;
use procgen3d::train::data::{sequence_as, Form, Picture};
use procgen3d::train::run::{train, TrainOptions};
use procgen3d_core::graph::Category;
use procgen3d_core::model::config::{Config, Role};
use procgen3d_core::model::weights::role_id;
use procgen3d_core::model::Model;
use procgen3d_core::tokens::Order;

fn options(out: &Path, steps: u64, resume: bool) -> TrainOptions {
    TrainOptions {
        category: Category::Cactus,
        out: out.to_path_buf(),
        steps,
        batch: 4,
        lr: 3e-3,
        resume,
        config: Config {
            d: 32,
            layers: 1,
            heads: 2,
            ffn: 64,
            slot_dim: 8,
            head_hidden: 32,
            max_edges: 128,
            patch: 32,
            neighbours: 0,
            canvas: false,
            aligned: false,
        },
        every: 3,
        stop_after: None,
        qat: false,
        // Noisy inputs too: their draws must repeat on resume.
        input_noise: 0.25,
        // And rollouts, decoded by the model at each step (the tiny
        // model's decodes run away: stop sequences).
        rollouts: 2,
        neighbours: None,
        init: None,
        form: Form::shipped(Category::Cactus),
    }
}

/// A retrieval-augmented fine-tune of the tiny plain model: started from
/// its checkpoint (the segment vector at zero, every shared tensor
/// copied), trained reading neighbours from a 40-sample bank, stopped and
/// resumed exactly; its export reads neighbours. A plain model with a bank,
/// and a retrieving one without, are refused.
#[test]
fn a_plain_prior_fine_tunes_into_a_retrieval_augmented_one() {
    use procgen3d::train::data::Neighbours;
    use procgen3d_core::model::config::Role;
    let base = std::env::temp_dir().join(format!("procgen3d-rag-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let plain = base.join("plain");
    let mut o = options(&plain, 2, false);
    o.rollouts = 0;
    train(&o).unwrap();
    let bank = procgen3d::bank::BankBytes {
        bytes: procgen3d::bank::build(Category::Cactus, 40, 32).unwrap(),
        source: "test bank".to_string(),
    };
    let rag = |dir: &str, steps: u64, resume: bool| {
        let mut o = options(&base.join(dir), steps, resume);
        o.config.neighbours = 16;
        o.init = Some(plain.join("checkpoint.safetensors"));
        o.neighbours = Some(Neighbours {
            banks: vec![bank.clone()],
            drop: 0.25,
            own: 0.0,
            warp: 0.0,
        });
        o
    };
    let mut no_bank = rag("refused", 1, false);
    no_bank.neighbours = None;
    assert!(train(&no_bank).unwrap_err().to_string().contains("--bank"));
    let mut plain_bank = options(&base.join("refused2"), 1, false);
    plain_bank.neighbours = rag("x", 1, false).neighbours;
    assert!(train(&plain_bank)
        .unwrap_err()
        .to_string()
        .contains("reads no neighbour"));
    // Step 0 of the fine-tune starts from the plain weights.
    let (p, _) = checkpoint::load(&plain.join("checkpoint.safetensors")).unwrap();
    let mut first = rag("b", 4, false);
    first.stop_after = Some(2);
    train(&first).unwrap();
    train(&rag("b", 4, true)).unwrap();
    train(&rag("a", 4, false)).unwrap();
    let (ma, _) = checkpoint::load(&base.join("a/checkpoint.safetensors")).unwrap();
    let (mb, _) = checkpoint::load(&base.join("b/checkpoint.safetensors")).unwrap();
    assert!(
        ma.tensors == mb.tensors,
        "a resumed fine-tune must equal an uninterrupted one"
    );
    assert_eq!(ma.config.neighbours, 16);
    assert!(
        ma.get(Role::SegEmb).iter().any(|&v| v != 0.0),
        "the segment vector trained"
    );
    assert_ne!(ma.get(Role::PatchW), p.get(Role::PatchW));
    assert_eq!(ma.get(Role::PatchW).len(), p.get(Role::PatchW).len());
    let bytes = std::fs::read(base.join("a/model.pg3d")).unwrap();
    let model = Model::load(&bytes, Some(Category::Cactus)).unwrap();
    assert!(model.config().retrieves());
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn training_resumes_exactly_and_exports() {
    let base = std::env::temp_dir().join(format!("procgen3d-train-{}", std::process::id()));
    let (a, b) = (base.join("a"), base.join("b"));
    let _ = std::fs::remove_dir_all(&base);
    train(&options(&a, 6, false)).unwrap();
    // The same 6-step schedule, stopped after 3 steps and resumed.
    let mut first = options(&b, 6, false);
    first.stop_after = Some(3);
    train(&first).unwrap();
    train(&options(&b, 6, true)).unwrap();
    let (ma, oa) = checkpoint::load(&a.join("checkpoint.safetensors")).unwrap();
    let (mb, ob) = checkpoint::load(&b.join("checkpoint.safetensors")).unwrap();
    assert_eq!(oa.step, 6);
    assert_eq!(ob.step, 6);
    assert!(
        ma.tensors == mb.tensors,
        "a resumed run must equal an uninterrupted one"
    );
    assert!(oa.m == ob.m && oa.v == ob.v, "optimiser state must match too");
    // The loss fell and the export is a valid model.
    let log = std::fs::read_to_string(a.join("train.csv")).unwrap();
    let losses: Vec<f32> = log
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(losses.len(), 6);
    assert!(losses[5] < losses[0], "loss did not fall: {losses:?}");
    let bytes = std::fs::read(a.join("model.pg3d")).unwrap();
    let model = Model::load(&bytes, Some(Category::Cactus)).unwrap();
    assert_eq!(model.file.provenance.steps, 6);
    // A longer schedule on resume extends the run; a shorter one does not
    // cut it.
    train(&options(&a, 8, true)).unwrap();
    let (_, extended) = checkpoint::load(&a.join("checkpoint.safetensors")).unwrap();
    assert_eq!((extended.step, extended.total), (8, 8));
    train(&options(&a, 2, true)).unwrap();
    let (_, same) = checkpoint::load(&a.join("checkpoint.safetensors")).unwrap();
    assert_eq!((same.step, same.total), (8, 8));
    let _ = std::fs::remove_dir_all(&base);
}

/// A step's gradients do not depend on how many threads compute them.
#[test]
fn batch_gradients_are_the_same_on_one_thread_and_on_many() {
    use procgen3d::train::data::sequence;
    use procgen3d::train::run::batch_grads;
    let model = procgen3d::nn::FloatModel::random(Category::Cactus, options(Path::new("."), 1, false).config, 3);
    let seqs: Vec<_> = (0..7).map(|s| sequence(Category::Cactus, s, s % 3).unwrap()).collect();
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| batch_grads(&model, &seqs))
    };
    let (l1, g1) = on(1);
    let (l3, g3) = on(3);
    assert_eq!(l1.to_bits(), l3.to_bits());
    assert!(g1 == g3, "gradients differ between 1 and 3 threads");
    assert!(g1.iter().flatten().any(|&x| x != 0.0));
}

/// Rollouts enter the step: the same step with and without them gives
/// different weights (the tiny model's decodes run away).
#[test]
fn rollouts_enter_the_step() {
    let base = std::env::temp_dir().join(format!("procgen3d-stop-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let run = |dir: &str, rollouts: usize| {
        let mut o = options(&base.join(dir), 1, false);
        o.rollouts = rollouts;
        train(&o).unwrap();
        checkpoint::load(&base.join(dir).join("checkpoint.safetensors"))
            .unwrap()
            .0
    };
    let (with, without) = (run("with", 2), run("without", 0));
    assert!(with.tensors != without.tensors);
    let _ = std::fs::remove_dir_all(&base);
}

/// A quantisation-aware step is the plain step's arithmetic with the
/// gradients taken at the int8 rounding of the weights and applied to the
/// float ones; the checkpoint records it and a later resume keeps it on.
#[test]
fn quant_aware_steps_take_gradients_at_the_rounded_weights() {
    use procgen3d::nn::export::rounded_weights;
    use procgen3d::train::data::sequence;
    use procgen3d::train::run::{batch_grads, batch_seeds};
    let base = std::env::temp_dir().join(format!("procgen3d-qat-{}", std::process::id()));
    let (a, b) = (base.join("a"), base.join("b"));
    let _ = std::fs::remove_dir_all(&base);
    // Plain inputs: the step by hand below reads the targets.
    let mut plain = options(&a, 4, false);
    plain.input_noise = 0.0;
    plain.rollouts = 0;
    plain.stop_after = Some(2);
    train(&plain).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    std::fs::copy(a.join("checkpoint.safetensors"), b.join("checkpoint.safetensors")).unwrap();
    // Step 3 quantisation-aware.
    let mut qat = options(&a, 4, true);
    qat.qat = true;
    qat.input_noise = 0.0;
    qat.rollouts = 0;
    qat.stop_after = Some(3);
    train(&qat).unwrap();
    let (trained, after) = checkpoint::load(&a.join("checkpoint.safetensors")).unwrap();
    assert!(after.quant_aware && after.step == 3);
    // The same step by hand, from the copy of step 2, at the rounded and at
    // the float weights.
    let step = |rounded: bool| {
        let (mut model, mut opt) = checkpoint::load(&b.join("checkpoint.safetensors")).unwrap();
        assert!(!opt.quant_aware);
        let seqs: Vec<_> = batch_seeds(2, 4)
            .into_iter()
            .map(|(s, v)| sequence(Category::Cactus, s, v).unwrap())
            .collect();
        let at = if rounded {
            rounded_weights(&model)
        } else {
            model.clone()
        };
        let (_, grads) = batch_grads(&at, &seqs);
        opt.update(&mut model, &grads);
        model
    };
    assert!(
        trained.tensors == step(true).tensors,
        "the step must use the rounded weights"
    );
    assert!(trained.tensors != step(false).tensors, "rounding must change the step");
    // The reference of a quantisation-aware checkpoint is its rounding.
    assert!(checkpoint::reference(&trained, &after).tensors == rounded_weights(&trained).tensors);
    // Resumed without the flag, the run stays quantisation-aware.
    train(&options(&a, 4, true)).unwrap();
    let (_, last) = checkpoint::load(&a.join("checkpoint.safetensors")).unwrap();
    assert!(last.quant_aware && last.step == 4);
    let _ = std::fs::remove_dir_all(&base);
}

/// A weights-only checkpoint (no AdamW moments) loads with fresh moments,
/// exports the same model and is a third of the size.
#[test]
fn a_weights_only_checkpoint_exports_the_same_model() {
    let base = std::env::temp_dir().join(format!("procgen3d-weights-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let mut o = options(&base, 2, false);
    o.rollouts = 0;
    train(&o).unwrap();
    let full = base.join("checkpoint.safetensors");
    let (model, opt) = checkpoint::load(&full).unwrap();
    let slim = base.join("slim.safetensors");
    checkpoint::save_weights(&slim, &model, &opt).unwrap();
    let (m2, o2) = checkpoint::load(&slim).unwrap();
    assert!(m2.tensors == model.tensors && o2.step == opt.step);
    assert!(o2.m.iter().flatten().all(|&x| x == 0.0));
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    assert!(size(&slim) * 2 < size(&full));
    procgen3d::train::run::export_checkpoint(&slim, &base.join("slim.pg3d")).unwrap();
    assert_eq!(
        std::fs::read(base.join("slim.pg3d")).unwrap(),
        std::fs::read(base.join("model.pg3d")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&base);
}

/// Every committed checkpoint's run options still read (options a later
/// version dropped, such as `eos_weight` and `stop_only`, are ignored), so
/// each run can be resumed.
#[test]
fn committed_checkpoints_keep_resumable_run_options() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut found = 0;
    for dir in [
        "models/cactus",
        "models/tree",
        "models/tree/rag-run",
        "models/pine",
        "models/bridge",
    ] {
        let path = root.join(dir).join("checkpoint.safetensors");
        if path.exists() {
            checkpoint::load_run(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            found += 1;
        }
    }
    assert!(found > 0, "no committed checkpoint found");
    // Run options as session 13 stored them, with the two dropped fields.
    let old = r#"{"batch":16,"every":50,"eos_weight":2.7,"input_noise":0.0,"rollouts":16,"stop_only":true,"banks":[],"neighbour_drop":0.2}"#;
    let run: checkpoint::RunOptions = serde_json::from_str(old).unwrap();
    assert_eq!((run.batch, run.rollouts), (16, 16));
}

/// A mask-only run (`train --picture mask`) starts with its colour weights
/// at zero and keeps them there through its steps (quantisation-aware ones
/// too), so the trained model reads the same from a picture with or without
/// its colour; the checkpoint remembers the form, a resume continues in it,
/// and the export's int8 colour weights are zero.
#[test]
fn a_mask_only_run_reads_no_colour() {
    let dir = std::env::temp_dir().join(format!("procgen3d-mask-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let form = Form {
        order: Order::Dfs,
        picture: Picture::Mask,
    };
    train(&TrainOptions {
        form,
        ..options(&dir, 3, false)
    })
    .unwrap();
    let ckpt = dir.join("checkpoint.safetensors");
    let (model, _) = checkpoint::load(&ckpt).unwrap();
    assert!(model.is_blind_to_colour());
    let run = checkpoint::load_run(&ckpt).unwrap().unwrap();
    assert_eq!(
        (run.order.as_deref(), run.picture.as_deref()),
        (Some("dfs"), Some("mask"))
    );
    train(&TrainOptions {
        form,
        qat: true,
        ..options(&dir, 5, true)
    })
    .unwrap();
    let (model, opt) = checkpoint::load(&ckpt).unwrap();
    assert_eq!(opt.step, 5);
    assert!(model.is_blind_to_colour());
    // The mask columns moved, so colour leaking in would show.
    let mut fresh = FloatModel::random(Category::Cactus, model.config, 0);
    fresh.blind_to_colour();
    assert_ne!(model.get(Role::PatchW), fresh.get(Role::PatchW));
    let coloured = sequence_as(Category::Cactus, 9500, 0, Form::shipped(Category::Cactus))
        .unwrap()
        .image;
    let masked = sequence_as(Category::Cactus, 9500, 0, form).unwrap().image;
    assert_ne!(coloured, masked);
    let hidden = |image: &[u8]| {
        let mut dec = FloatDecoder::new(&model);
        dec.encode_image(image);
        dec.hidden().to_vec()
    };
    assert_eq!(hidden(&coloured), hidden(&masked));
    let bytes = std::fs::read(dir.join("model.pg3d")).unwrap();
    let file = procgen3d_core::model::file::parse(&bytes, Some(Category::Cactus)).unwrap();
    let id = role_id(Role::PatchW, Category::Cactus.schema().tokens_per_edge(), &file.config);
    let patch = file.tensors[id].data;
    assert!(patch.chunks_exact(4).all(|w| w[..3] == [0, 0, 0] && w.len() == 4));
    assert!(patch.chunks_exact(4).any(|w| w[3] != 0));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A fine-tune into canvas feedback (issue 20's lever 2): started from a
/// tiny plain checkpoint with the canvas projection at zero, trained with
/// rollouts (greedy decodes that read their own canvas), exported and
/// loaded as an int8 model that reads it. The canvas the trainer computes
/// for a prefix is the one a core decode reads: a sampled decode that sets
/// each step's canvas from the trainer's rows of its prefix draws the
/// graph `decode_graph_in` draws, edge for edge. The decode without masks
/// to draw a canvas with is refused, with its typed error.
#[test]
fn a_prior_fine_tunes_into_canvas_feedback_and_decodes_with_it() {
    use procgen3d::reconstruct::OwnedSearch;
    use procgen3d::train::model::{canvas_rows, Sequence};
    use procgen3d_core::graph::ProcGraph;
    use procgen3d_core::model::{Decoder, ModelError};
    use procgen3d_core::quant::Kernel;
    use procgen3d_core::reconstruct::{decode_graph, decode_graph_in};
    use procgen3d_core::rng::Rng;
    use procgen3d_core::sample::{sample_edge, Drawn, SamplerConfig};
    use procgen3d_core::tokens::builder::append_edge;
    let base = std::env::temp_dir().join(format!("procgen3d-canvas-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let plain = base.join("plain");
    let mut o = options(&plain, 2, false);
    o.rollouts = 0;
    train(&o).unwrap();
    let mut c = options(&base.join("canvas"), 3, false);
    c.config.canvas = true;
    c.init = Some(plain.join("checkpoint.safetensors"));
    train(&c).unwrap();
    let (fm, _) = checkpoint::load(&base.join("canvas/checkpoint.safetensors")).unwrap();
    assert!(fm.config.canvas);
    assert!(
        fm.get(Role::CanvasW).iter().any(|&v| v != 0.0),
        "the projection trained"
    );
    let bytes = std::fs::read(base.join("canvas/model.pg3d")).unwrap();
    let model = Model::load(&bytes, Some(Category::Cactus)).unwrap();
    assert!(model.config().canvas);
    assert_eq!(model.file.version, procgen3d_core::model::file::VERSION);
    let image = sequence_as(Category::Cactus, 9500, 0, Form::shipped(Category::Cactus))
        .unwrap()
        .image;
    let mut ws = procgen3d::nn::OwnedWorkspace::new(model.config(), Category::Cactus);
    let mut dec = Decoder::new(&model, ws.view(), Kernel::Scalar).unwrap();
    let mut graph = Box::new(ProcGraph::new(Category::Cactus));
    // Sampled: the tiny model's greedy decode ends at once.
    let greedy = SamplerConfig::SEARCH;
    assert_eq!(
        decode_graph(&mut dec, &image, &[], &mut *graph, &greedy, 1).unwrap_err(),
        ModelError::Canvas
    );
    let mut search = OwnedSearch::new(2);
    // The first seed whose decode has a few edges (the tiny model's
    // stop is strong).
    let seed = (1..200)
        .find(|&seed| {
            decode_graph_in(&mut dec, &image, &[], &mut *graph, &greedy, seed, &mut search.view()).unwrap();
            graph.edges().len() >= 4
        })
        .expect("a decode of four edges or more");
    let decoded: Vec<_> = graph.edges().to_vec();
    // The same decode, each canvas from the trainer.
    let p = Category::Cactus.schema().tokens_per_edge();
    let n = model.config().canvas_inputs();
    let mut mine = Box::new(ProcGraph::new(Category::Cactus));
    let mut edges: Vec<Vec<u16>> = Vec::new();
    let rows = |edges: &[Vec<u16>]| {
        let seq = Sequence::new(image.clone(), edges.to_vec());
        canvas_rows(&fm, &seq, edges.len() + 1)
    };
    dec.set_canvas(&rows(&edges)[..n]).unwrap();
    dec.encode(&image, &[]).unwrap();
    let mut rng = Rng::new(seed);
    while let Drawn::Edge(t) = sample_edge(&mut dec, &*mine, &greedy, &mut rng).unwrap() {
        append_edge(&mut *mine, &t[..p]).unwrap();
        edges.push(t[..p].to_vec());
        let r = rows(&edges);
        dec.set_canvas(&r[edges.len() * n..]).unwrap();
        if dec.push_edge(&t[..p]).is_err() {
            break;
        }
    }
    assert_eq!(mine.edges(), &decoded[..]);
    assert_eq!(
        dec.set_canvas(&[0.0; 3]).unwrap_err(),
        ModelError::Canvas,
        "a canvas of the wrong length"
    );
    let _ = std::fs::remove_dir_all(&base);
}
