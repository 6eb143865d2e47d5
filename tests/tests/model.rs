//! The int8 model: file checks, agreement with the float reference, kernel
//! bit-identity, KV rollback, and sampling that always detokenises (and
//! keeps plants trees).

mod common;
use common::{image, random_model_bytes, small, PROVENANCE};

use procgen3d::nn::export::{export, rounded_weights};
use procgen3d::nn::reference::FloatDecoder;
use procgen3d::nn::{FloatModel, OwnedWorkspace};
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::model::config::Config;
use procgen3d_core::model::config::Role;
use procgen3d_core::model::file::ModelError;
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::decode_graph;
use procgen3d_core::rng::Rng;
use procgen3d_core::sample::{sample_edge, Drawn, SamplerConfig, Stop};
use procgen3d_core::tokens::builder::append_edge;
use procgen3d_core::tokens::{ProcCodec, Token, Vocab};

/// Greedy (or sampled) generation through the core decoder into a graph.
fn generate(
    model: &Model<'_>,
    img: &[u8],
    cfg: &SamplerConfig,
    seed: u64,
    kernel: Kernel,
) -> (Box<ProcGraph>, Vec<[Token; 11]>) {
    let mut ws = OwnedWorkspace::new(model.config(), model.category());
    let mut dec = Decoder::new(model, ws.view(), kernel).unwrap();
    dec.encode_image(img).unwrap();
    let mut graph = Box::new(ProcGraph::new(model.category()));
    let mut rng = Rng::new(seed);
    let mut edges = Vec::new();
    let p = model.category().schema().tokens_per_edge();
    while let Drawn::Edge(t) = sample_edge(&mut dec, &graph, cfg, &mut rng).unwrap() {
        append_edge(&mut graph, &t[..p]).unwrap();
        dec.push_edge(&t[..p]).unwrap();
        edges.push(t);
    }
    (graph, edges)
}

#[test]
fn a_decode_says_why_it_stopped() {
    // Slot 0's `<EOS>` bias pinned high, the model stops as soon as the
    // grammar lets it (after one edge); pinned low, it runs to its edge
    // limit, where `sample_edge` draws nothing more.
    let cfg = small(6);
    for (bias, want, edges) in [(40.0, Stop::Eos, 1), (-40.0, Stop::Full, 6)] {
        let mut fm = FloatModel::random(Category::Cactus, cfg, 7);
        *fm.get_mut(Role::OutB(0)).last_mut().unwrap() = bias;
        let bytes = export(&fm, PROVENANCE).unwrap();
        let model = Model::load(&bytes, None).unwrap();
        let mut ws = OwnedWorkspace::new(model.config(), Category::Cactus);
        let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).unwrap();
        let mut graph = Box::new(ProcGraph::new(Category::Cactus));
        let img = image(Category::Cactus, 3);
        for sampler in [SamplerConfig::GREEDY, SamplerConfig::SEARCH] {
            let stop = decode_graph(&mut dec, &img, &[], &mut graph, &sampler, 1).unwrap();
            assert_eq!((stop, graph.edges().len()), (want, edges), "bias {bias}");
            if want == Stop::Full {
                let next = sample_edge(&mut dec, &graph, &sampler, &mut Rng::new(2)).unwrap();
                assert_eq!(next, Drawn::End(Stop::Full));
            }
        }
    }
}

#[test]
fn model_file_errors_are_typed() {
    let fm = FloatModel::random(Category::Cactus, small(96), 1);
    let bytes = export(&fm, PROVENANCE).unwrap();
    let model = Model::load(&bytes, Some(Category::Cactus)).unwrap();
    assert_eq!(model.config(), &small(96));
    let err = |b: &[u8], c: Option<Category>| Model::load(b, c).err().unwrap();
    assert_eq!(
        err(&bytes, Some(Category::Pine)),
        ModelError::WrongCategory {
            expected: Category::Pine,
            found: Category::Cactus
        }
    );
    // Plants share a schema but not a model: a pine model is no tree model,
    // while the tree model serves leafy trees.
    let pine = export(&FloatModel::random(Category::Pine, small(96), 1), PROVENANCE).unwrap();
    assert_eq!(
        err(&pine, Some(Category::Tree)),
        ModelError::WrongCategory {
            expected: Category::Tree,
            found: Category::Pine
        }
    );
    let tree = export(&FloatModel::random(Category::Tree, small(96), 1), PROVENANCE).unwrap();
    assert!(Model::load(&tree, Some(Category::LeafyTree)).is_ok());
    assert_eq!(err(b"GIF89a", None), ModelError::BadMagic);
    assert_eq!(err(&bytes[..bytes.len() / 2], None), ModelError::Malformed);
    assert_eq!(err(&[], None), ModelError::Malformed);
    let mut v = bytes.clone();
    v[4] = 9; // version (postcard varint right after the 4 magic bytes)
    assert_eq!(err(&v, None), ModelError::BadVersion(9));
    let mut v = bytes.clone();
    let n = v.len();
    v[n - 100] ^= 0x55; // inside the last tensor's bytes
    assert!(matches!(err(&v, None), ModelError::BadCrc { .. }));
    // A wrong shape: export a model whose config says more layers than it has.
    let mut fm2 = fm.clone();
    fm2.config.layers = 3;
    let b2 = export(&fm2, PROVENANCE).unwrap();
    assert!(matches!(err(&b2, None), ModelError::BadShape(_)));
    // Row sums that do not match the weights, under a valid CRC.
    let original: procgen3d_core::model::file::ModelFile<'_> = postcard::from_bytes(&bytes).unwrap();
    let t = original.tensors.iter().position(|t| !t.rowsum.is_empty()).unwrap();
    let mut sums = original.tensors[t].rowsum.to_vec();
    sums[0] ^= 1;
    let mut file = original.clone();
    file.tensors[t].rowsum = &sums;
    file.crc = procgen3d_core::model::file::tensors_crc(&file.tensors);
    let forged = postcard::to_stdvec(&file).unwrap();
    assert_eq!(err(&forged, None), ModelError::BadRowSum(file.tensors[t].id));
    let mut fm3 = fm.clone();
    fm3.config.heads = 5; // 64 is not divisible by 5
    let b3 = export(&fm3, PROVENANCE).unwrap();
    assert_eq!(err(&b3, None), ModelError::BadConfig);
    // A workspace too small.
    let mut ws = OwnedWorkspace::new(
        &Config {
            max_edges: 4,
            ..small(96)
        },
        Category::Cactus,
    );
    assert_eq!(
        Decoder::new(&model, ws.view(), Kernel::Scalar).err(),
        Some(ModelError::WorkspaceTooSmall)
    );
}

#[test]
fn int8_agrees_with_float_on_next_slot_argmax() {
    // Sixteen random models (four per category), six pictures each, the
    // first 40 edges of a real graph per picture, teacher-forced. The
    // whole int8 decoder is compared with the float reference, and so is
    // the float reference run on the int8 model's rounded weights (every
    // activation and the KV cache in float): the share of the flips that
    // the per-row weight format alone causes.
    let (mut agree, mut agree_w, mut total, mut max_err) = (0usize, 0usize, 0usize, 0.0f32);
    let cfg = small(96);
    let argmax = |v: &[f32]| v.iter().enumerate().fold(0, |b, (i, x)| if *x > v[b] { i } else { b });
    for m in 0..4u64 {
        for (k, category) in [Category::Cactus, Category::Tree, Category::Bridge, Category::Pine]
            .into_iter()
            .enumerate()
        {
            let fm = FloatModel::random(category, cfg, 110 + 4 * m + k as u64);
            let fm_w = rounded_weights(&fm);
            let bytes = export(&fm, PROVENANCE).unwrap();
            let model = Model::load(&bytes, None).unwrap();
            for seed in 0..6u64 {
                let img = image(category, seed);
                let g = procgen3d::generators::sample(category, seed).unwrap();
                let stream = procgen3d::token_io::tokenize(&g, category.default_order()).unwrap();
                let p = category.schema().tokens_per_edge();
                let edges: Vec<&[Token]> = stream.chunks(p + 1).map(|c| &c[..p]).take(40).collect();
                let mut ws = OwnedWorkspace::new(model.config(), category);
                let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).unwrap();
                dec.encode_image(&img).unwrap();
                let (mut fdec, mut wdec) = (FloatDecoder::new(&fm), FloatDecoder::new(&fm_w));
                fdec.encode_image(&img);
                wdec.encode_image(&img);
                let mut logits = [0.0f32; 160];
                for e in &edges {
                    for j in 0..p {
                        let n = dec.slot_logits(j, &e[..j], &mut logits).unwrap();
                        let reference = fdec.slot_logits(j, &e[..j]);
                        let best = argmax(&reference);
                        agree += (argmax(&logits[..n]) == best) as usize;
                        agree_w += (argmax(&wdec.slot_logits(j, &e[..j])) == best) as usize;
                        total += 1;
                        for (a, b) in logits[..n].iter().zip(&reference) {
                            max_err = max_err.max((a - b).abs());
                        }
                    }
                    dec.push_edge(e).unwrap();
                    fdec.push_edge(e);
                    wdec.push_edge(e);
                }
            }
        }
    }
    let (rate, rate_w) = (agree as f64 / total as f64, agree_w as f64 / total as f64);
    println!(
        "int8 vs float next-slot argmax agreement {rate:.4} over {total} slots; max logit error {max_err:.4}; \
         float on the int8 weights (activations and KV cache in float) {rate_w:.4}"
    );
    // Measured 0.9836 for the int8 decoder (0.9814 before GELU outputs took
    // the range code, `quant::quantize_range`) and 0.9864 for the rounded
    // weights alone: on random models (128-way logits full of near-ties)
    // the per-row int8 weight format by itself flips 1.4% of the argmaxes,
    // so DESIGN's 99% cannot be met by any activation or cache scheme here
    // (see the issue note). The bounds guard the measured levels.
    assert!(rate >= 0.981, "agreement {rate}");
    assert!(rate_w >= 0.982, "weights-only agreement {rate_w}");
    assert!(
        rate_w >= rate - 0.002,
        "activation rounding should not help: {rate} vs {rate_w}"
    );
    assert!(max_err < 0.25, "max logit error {max_err}");
}

/// A retrieval-augmented model: the int8 decoder reading a neighbour
/// agrees with the float reference reading it (the same bar as the plain
/// decoder's), the neighbour changes the logits, a neighbour longer than the
/// capacity is cut to it, and every kernel reads it bit-identically.
#[test]
fn a_neighbour_is_read_as_the_float_reference_reads_it() {
    let cfg = procgen3d_core::model::config::Config {
        neighbours: 24,
        ..small(96)
    };
    let argmax = |v: &[f32]| v.iter().enumerate().fold(0, |b, (i, x)| if *x > v[b] { i } else { b });
    let (mut agree, mut total, mut changed) = (0usize, 0usize, 0usize);
    for (k, category) in [Category::Cactus, Category::Bridge, Category::Pine]
        .into_iter()
        .enumerate()
    {
        let fm = FloatModel::random(category, cfg, 300 + k as u64);
        let bytes = export(&fm, PROVENANCE).unwrap();
        let model = Model::load(&bytes, None).unwrap();
        assert!(model.config().retrieves());
        let p = category.schema().tokens_per_edge();
        for seed in 0..4u64 {
            let img = image(category, seed);
            let g = procgen3d::generators::sample(category, seed).unwrap();
            let stream = procgen3d::token_io::tokenize(&g, category.default_order()).unwrap();
            let near = procgen3d::generators::sample(category, seed + 50).unwrap();
            let near = procgen3d::token_io::tokenize(&near, category.default_order()).unwrap();
            let edges: Vec<&[Token]> = stream.chunks(p + 1).map(|c| &c[..p]).take(20).collect();
            let mut ws = OwnedWorkspace::new(model.config(), category);
            let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).unwrap();
            let mut ws2 = OwnedWorkspace::new(model.config(), category);
            let mut plain = Decoder::new(&model, ws2.view(), Kernel::detect()).unwrap();
            dec.encode(&img, &near).unwrap();
            plain.encode_image(&img).unwrap();
            assert_eq!(dec.neighbour_edges(), (near.len() / (p + 1)).min(24));
            assert_eq!(plain.neighbour_edges(), 0);
            let mut fdec = FloatDecoder::new(&fm);
            fdec.encode(&img, &near);
            let (mut logits, mut other) = ([0.0f32; 160], [0.0f32; 160]);
            for e in &edges {
                for j in 0..p {
                    let n = dec.slot_logits(j, &e[..j], &mut logits).unwrap();
                    plain.slot_logits(j, &e[..j], &mut other).unwrap();
                    agree += (argmax(&logits[..n]) == argmax(&fdec.slot_logits(j, &e[..j]))) as usize;
                    changed += (logits[..n] != other[..n]) as usize;
                    total += 1;
                }
                dec.push_edge(e).unwrap();
                plain.push_edge(e).unwrap();
                fdec.push_edge(e);
            }
            assert_eq!(dec.edges(), edges.len());
        }
        // Every kernel reads the neighbour alike.
        let img = image(category, 1);
        let near = procgen3d::token_io::tokenize(
            &procgen3d::generators::sample(category, 60).unwrap(),
            category.default_order(),
        )
        .unwrap();
        let run = |kernel: Kernel| {
            let mut ws = OwnedWorkspace::new(model.config(), category);
            let mut dec = Decoder::new(&model, ws.view(), kernel).unwrap();
            dec.encode(&img, &near).unwrap();
            let mut l = [0.0f32; 160];
            let n = dec.slot_logits(0, &[], &mut l).unwrap();
            l[..n].iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        };
        let reference = run(Kernel::Scalar);
        for kernel in procgen3d_tests::simd_kernels() {
            assert_eq!(run(kernel), reference, "{}", kernel.name());
        }
    }
    let rate = agree as f64 / total as f64;
    println!("with a neighbour: int8 vs float argmax agreement {rate:.4} over {total} slots");
    assert!(rate >= 0.981, "agreement {rate}");
    assert_eq!(changed, total, "the neighbour must reach every slot's logits");
}

/// A model with canvas feedback and aligned neighbour inputs (issue 20's
/// levers): the int8 decoder reading both agrees with the float reference
/// reading the same (the plain decoder's bar), both reach the logits, every
/// kernel reads them bit-identically, and a decision position without its
/// canvas set is refused, as are lanes and the search (the decoder finds
/// the aligned edge itself, in the neighbour it encoded).
#[test]
fn canvas_and_aligned_inputs_are_read_as_the_float_reference_reads_them() {
    let cfg = Config {
        neighbours: 24,
        canvas: true,
        aligned: true,
        ..small(96)
    };
    let argmax = |v: &[f32]| v.iter().enumerate().fold(0, |b, (i, x)| if *x > v[b] { i } else { b });
    let (mut agree, mut total) = (0usize, 0usize);
    for (k, category) in [Category::Cactus, Category::Bridge].into_iter().enumerate() {
        let fm = FloatModel::random(category, cfg, 400 + k as u64);
        let bytes = export(&fm, PROVENANCE).unwrap();
        let model = Model::load(&bytes, None).unwrap();
        let (p, n) = (category.schema().tokens_per_edge(), cfg.canvas_inputs());
        let img = image(category, 2);
        let g = procgen3d::generators::sample(category, 2).unwrap();
        let stream = procgen3d::token_io::tokenize(&g, category.default_order()).unwrap();
        let near = procgen3d::generators::sample(category, 52).unwrap();
        let near = procgen3d::token_io::tokenize(&near, category.default_order()).unwrap();
        let edges: Vec<&[Token]> = stream.chunks(p + 1).map(|c| &c[..p]).take(12).collect();
        let mut rng = Rng::new(9);
        let canvases: Vec<Vec<f32>> = (0..=edges.len())
            .map(|_| (0..n).map(|_| (rng.next_u32() % 17) as f32 / 16.0).collect())
            .collect();
        let run = |kernel: Kernel, zero_canvas: bool| {
            let mut ws = OwnedWorkspace::new(model.config(), category);
            let mut dec = Decoder::new(&model, ws.view(), kernel).unwrap();
            assert_eq!(dec.encode(&img, &near).unwrap_err(), ModelError::Canvas);
            let canvas = |t: usize| if zero_canvas { vec![0.0; n] } else { canvases[t].clone() };
            dec.set_canvas(&canvas(0)).unwrap();
            dec.encode(&img, &near).unwrap();
            let mut out = Vec::new();
            let mut l = [0.0f32; 160];
            for (t, e) in edges.iter().enumerate() {
                for j in 0..p {
                    let m = dec.slot_logits(j, &e[..j], &mut l).unwrap();
                    out.push(l[..m].to_vec());
                }
                assert_eq!(dec.push_edge(e).unwrap_err(), ModelError::Canvas);
                dec.set_canvas(&canvas(t + 1)).unwrap();
                dec.push_edge(e).unwrap();
            }
            out
        };
        let reference = run(Kernel::Scalar, false);
        for kernel in procgen3d_tests::simd_kernels() {
            let got = run(kernel, false);
            let bits = |v: &Vec<Vec<f32>>| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&reference), "{}", kernel.name());
        }
        assert_ne!(run(Kernel::Scalar, true), reference, "the canvas reaches the logits");
        // The search supplies no canvas: it refuses the model at once.
        let mut ws = OwnedWorkspace::new(model.config(), category);
        let mut dec = Decoder::new(&model, ws.view(), Kernel::Scalar).unwrap();
        let mut graph = Box::new(ProcGraph::new(category));
        let mut buffers = procgen3d::reconstruct::OwnedSearch::new(64);
        let cfg = procgen3d_core::mcts::MctsConfig::for_category(category);
        let searched = procgen3d_core::mcts::search(
            &mut dec,
            &img,
            &near,
            &mut *graph,
            &cfg,
            &mut buffers.view(),
            &mut |_| {},
        );
        assert_eq!(searched.unwrap_err(), ModelError::NotSearchable);
        let mut fdec = FloatDecoder::new(&fm);
        fdec.set_canvas(&canvases[0]);
        fdec.encode(&img, &near);
        let mut i = 0;
        for (t, e) in edges.iter().enumerate() {
            for j in 0..p {
                agree += (argmax(&reference[i]) == argmax(&fdec.slot_logits(j, &e[..j]))) as usize;
                total += 1;
                i += 1;
            }
            fdec.set_canvas(&canvases[t + 1]);
            fdec.push_edge(e);
        }
    }
    let rate = agree as f64 / total as f64;
    println!("canvas and aligned inputs: int8 vs float argmax agreement {rate:.4} over {total} slots");
    assert!(rate >= 0.98, "agreement {rate}");
}

#[test]
fn every_kernel_decodes_bit_identically() {
    let bytes = random_model_bytes(Category::Pine, small(96), 5);
    let model = Model::load(&bytes, None).unwrap();
    let img = image(Category::Pine, 3);
    let reference = generate(&model, &img, &SamplerConfig::SEARCH, 7, Kernel::Scalar);
    for kernel in procgen3d_tests::simd_kernels() {
        let got = generate(&model, &img, &SamplerConfig::SEARCH, 7, kernel);
        assert_eq!(got.1, reference.1, "{}", kernel.name());
    }
    assert!(!reference.1.is_empty());
}

#[test]
fn rollback_reuses_the_scratch_positions() {
    let bytes = random_model_bytes(Category::Cactus, small(96), 6);
    let model = Model::load(&bytes, None).unwrap();
    let img = image(Category::Cactus, 2);
    let g = procgen3d::generators::sample(Category::Cactus, 2).unwrap();
    let stream = procgen3d::token_io::tokenize(&g, Category::Cactus.default_order()).unwrap();
    let edges: Vec<&[Token]> = stream.chunks(9).map(|c| &c[..8]).collect();
    let mut ws = OwnedWorkspace::new(model.config(), Category::Cactus);
    let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).unwrap();
    dec.encode_image(&img).unwrap();
    dec.push_edge(edges[0]).unwrap();
    dec.mark();
    let h0 = dec.hidden().to_vec();
    let mut l0 = [0.0f32; 160];
    let n = dec.slot_logits(0, &[], &mut l0).unwrap();
    dec.push_edge(edges[1]).unwrap();
    let h1 = dec.hidden().to_vec();
    dec.push_edge(edges[2]).unwrap();
    dec.push_edge(edges[3]).unwrap();
    dec.rollback();
    assert_eq!(dec.edges(), 1);
    assert_eq!(dec.committed_edges(), 1);
    // The committed position's state is back, so the search can expand it.
    assert_eq!(dec.hidden(), &h0[..]);
    let mut again = [0.0f32; 160];
    dec.slot_logits(0, &[], &mut again).unwrap();
    assert_eq!(l0[..n], again[..n]);
    dec.push_edge(edges[1]).unwrap();
    assert_eq!(dec.hidden(), &h1[..]);
}

#[test]
fn sampled_sequences_always_detokenise() {
    for (k, category) in Category::ALL.into_iter().enumerate() {
        let bytes = random_model_bytes(category, small(96), 20 + k as u64);
        let model = Model::load(&bytes, None).unwrap();
        let img = image(category, 1);
        for seed in 0..6 {
            let cfg = if seed == 0 {
                SamplerConfig::GREEDY
            } else {
                SamplerConfig {
                    temperature: 1.5,
                    top_k: 0,
                    top_p: 1.0,
                }
            };
            let (graph, edges) = generate(&model, &img, &cfg, seed, Kernel::detect());
            let vocab = Vocab::of_category(category);
            let p = vocab.tokens_per_edge;
            let mut stream = Vec::new();
            for (i, e) in edges.iter().enumerate() {
                if i > 0 {
                    stream.push(vocab.sep());
                }
                stream.extend_from_slice(&e[..p]);
            }
            stream.push(vocab.eos());
            if edges.is_empty() {
                continue; // EOS needs an edge first; an empty draw cannot happen
            }
            let mut codec = Box::new(ProcCodec::new());
            let mut back = Box::new(ProcGraph::new(category));
            codec
                .decode(category, &stream, &mut back)
                .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", category.name()));
            assert_eq!(back.edges().len(), graph.edges().len());
            if category.is_plant() {
                // Every edge of a sampled plant reaches a new vertex.
                assert_eq!(
                    graph.nodes().len(),
                    graph.edges().len() + 1,
                    "{} seed {seed}",
                    category.name()
                );
            }
        }
    }
}

/// Format version 1 (before neighbours) still loads, as a plain prior:
/// the paper's design, kept as the ablation beside the shipped
/// retrieval-augmented cactus model (format 2).
#[test]
fn a_version_1_model_loads_as_a_plain_prior() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let plain = std::fs::read(format!("{root}/models/cactus/plain/model.pg3d")).unwrap();
    let model = Model::load(&plain, Some(Category::Cactus)).unwrap();
    assert_eq!(model.file.version, procgen3d_core::model::file::VERSION_1);
    assert!(!model.config().retrieves());
    let shipped = std::fs::read(format!("{root}/models/cactus/model.pg3d")).unwrap();
    let model = Model::load(&shipped, Some(Category::Cactus)).unwrap();
    assert_eq!(model.file.version, procgen3d_core::model::file::VERSION_2);
    assert!(model.config().retrieves());
}

/// Sibling edges computed in lanes leave exactly the states single pushes
/// leave (keys, values, scales and hidden state, every kernel), after an
/// image, a neighbour and a few edges, and the sequence where it was;
/// a restored lane then decodes as the pushed edge does. Lanes refuse, and
/// change nothing, where a single push would fail. The same for a model
/// with aligned neighbour inputs and the copy head, which every sibling
/// reads at its shared decision.
#[test]
fn lanes_leave_the_states_single_pushes_leave() {
    for aligned in [false, true] {
        lanes_leave_single_push_states(Config {
            neighbours: 12,
            aligned,
            ..small(24)
        });
    }
}

fn lanes_leave_single_push_states(config: Config) {
    use procgen3d_core::model::{LaneSizes, Lanes, StateSizes, MAX_LANES};
    let category = Category::Bridge;
    let bytes = random_model_bytes(category, config, 21);
    let model = Model::load(&bytes, Some(category)).unwrap();
    let img = image(category, 9604);
    let g = procgen3d::generators::sample(category, 5).unwrap();
    let stream = procgen3d::token_io::tokenize(&g, category.default_order()).unwrap();
    let near = procgen3d::token_io::tokenize(
        &procgen3d::generators::sample(category, 6).unwrap(),
        category.default_order(),
    )
    .unwrap();
    let p = category.schema().tokens_per_edge();
    let truth: Vec<&[Token]> = stream.chunks(p + 1).map(|c| &c[..p]).collect();
    let (ss, ls) = (StateSizes::of(&config), LaneSizes::of(&config));
    // Siblings: the next edges of this and other samples (any in-range edge
    // is a sibling the decoder can read).
    let siblings: Vec<Token> = (0..5u64)
        .flat_map(|s| {
            let o = procgen3d::token_io::tokenize(
                &procgen3d::generators::sample(category, 40 + s).unwrap(),
                category.default_order(),
            )
            .unwrap();
            o[3 * (p + 1)..3 * (p + 1) + p].to_vec()
        })
        .collect();
    let count = siblings.len() / p;
    // Three and five edges in: shared positions a multiple of eight and
    // not (the AVX2 lanes attend eight shared positions at a time).
    let kernels = [Kernel::Scalar].into_iter().chain(procgen3d_tests::simd_kernels());
    // Twelve in: past the neighbour's end, where an aligned model reads none.
    for (kernel, pushed) in kernels.flat_map(|k| [(k, 3usize), (k, 5), (k, 12)]) {
        let mut ws = OwnedWorkspace::new(&config, category);
        let mut dec = Decoder::new(&model, ws.view(), kernel).unwrap();
        dec.encode(&img, &near).unwrap();
        for e in &truth[..pushed] {
            dec.push_edge(e).unwrap();
        }
        dec.mark();
        // One by one.
        let mut single = (
            vec![0i8; count * ss.kv],
            vec![0f32; count * ss.scales],
            vec![0f32; count * ss.hidden],
        );
        for k in 0..count {
            dec.push_edge(&siblings[k * p..(k + 1) * p]).unwrap();
            dec.save_last(
                &mut single.0[k * ss.kv..],
                &mut single.1[k * ss.scales..],
                &mut single.2[k * ss.hidden..],
            )
            .unwrap();
            dec.rollback();
        }
        // In lanes.
        let (mut lf, mut li) = (vec![0f32; MAX_LANES * ls.f32s], vec![0i8; MAX_LANES * ls.i8s]);
        let mut lanes = Lanes {
            f32s: &mut lf,
            i8s: &mut li,
        };
        let mut laned = (
            vec![0i8; count * ss.kv],
            vec![0f32; count * ss.scales],
            vec![0f32; count * ss.hidden],
        );
        let len = dec.len();
        assert_eq!(
            dec.push_lanes(&siblings, &mut lanes, &mut laned.0, &mut laned.1, &mut laned.2),
            Ok(count)
        );
        assert_eq!(dec.len(), len, "lanes moved the sequence");
        assert_eq!(laned.0, single.0, "{}: keys and values", kernel.name());
        assert_eq!(laned.1, single.1, "{}: scales", kernel.name());
        assert_eq!(
            laned.2.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            single.2.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            "{}: hidden states",
            kernel.name()
        );
        // A restored lane decodes the next edge as the pushed edge does.
        let k = count - 1;
        let mut logits = [[0f32; 160]; 2];
        dec.push_edge(&siblings[k * p..]).unwrap();
        dec.push_edge(truth[pushed]).unwrap();
        dec.slot_logits(0, &[], &mut logits[0]).unwrap();
        dec.rollback();
        dec.restore_edge(
            &laned.0[k * ss.kv..],
            &laned.1[k * ss.scales..],
            &laned.2[k * ss.hidden..],
        )
        .unwrap();
        dec.push_edge(truth[pushed]).unwrap();
        dec.slot_logits(0, &[], &mut logits[1]).unwrap();
        assert_eq!(logits[0].map(f32::to_bits), logits[1].map(f32::to_bits));
        dec.rollback();
        // Too many lanes, or an edge out of range: refused.
        let mut few = Lanes {
            f32s: &mut lf[..ls.f32s],
            i8s: &mut li[..ls.i8s],
        };
        assert!(dec
            .push_lanes(&siblings, &mut few, &mut laned.0, &mut laned.1, &mut laned.2)
            .is_err());
        let mut bad = siblings.clone();
        bad[p] = 60_000;
        let mut lanes = Lanes {
            f32s: &mut lf,
            i8s: &mut li,
        };
        assert!(dec
            .push_lanes(&bad, &mut lanes, &mut laned.0, &mut laned.1, &mut laned.2)
            .is_err());
        assert_eq!(dec.len(), len);
    }
    // A full sequence: lanes fail as a push does.
    let mut ws = OwnedWorkspace::new(&config, category);
    let mut dec = Decoder::new(&model, ws.view(), Kernel::Scalar).unwrap();
    dec.encode(&img, &[]).unwrap();
    while dec.push_edge(truth[0]).is_ok() {}
    let (mut lf, mut li) = (vec![0f32; MAX_LANES * ls.f32s], vec![0i8; MAX_LANES * ls.i8s]);
    let mut lanes = Lanes {
        f32s: &mut lf,
        i8s: &mut li,
    };
    let mut out = (vec![0i8; ss.kv], vec![0f32; ss.scales], vec![0f32; ss.hidden]);
    assert_eq!(
        dec.push_lanes(truth[1], &mut lanes, &mut out.0, &mut out.1, &mut out.2),
        Err(ModelError::SequenceFull)
    );
}

/// A decoder that ran two edges past a prefix and is rewound to it with a
/// saved position of another edge ([`Decoder::restore_edge_at`]) is the
/// decoder that pushed that edge after the prefix: the next edge's logits
/// bit for bit, committed (a rollback returns there), every kernel. A
/// rewind past the end changes nothing.
#[test]
fn a_rewound_decoder_is_the_one_that_pushed() {
    use procgen3d_core::model::StateSizes;
    let category = Category::Pine;
    let config = Config {
        neighbours: 8,
        ..small(24)
    };
    let bytes = random_model_bytes(category, config, 23);
    let model = Model::load(&bytes, Some(category)).unwrap();
    let img = image(category, 9605);
    let g = procgen3d::generators::sample(category, 7).unwrap();
    let stream = procgen3d::token_io::tokenize(&g, category.default_order()).unwrap();
    let p = category.schema().tokens_per_edge();
    let edges: Vec<&[Token]> = stream.chunks(p + 1).map(|c| &c[..p]).collect();
    let ss = StateSizes::of(&config);
    for kernel in [Kernel::Scalar].into_iter().chain(procgen3d_tests::simd_kernels()) {
        let logits_after = |dec: &mut Decoder<'_, '_>| {
            let mut out = [0f32; 1024];
            dec.push_edge(edges[6]).unwrap();
            dec.slot_logits(0, &[], &mut out).unwrap();
            dec.rollback();
            out.map(f32::to_bits)
        };
        // The reference: the prefix, then edge 5.
        let mut ws = OwnedWorkspace::new(&config, category);
        let mut dec = Decoder::new(&model, ws.view(), kernel).unwrap();
        dec.encode(&img, &stream).unwrap();
        for e in &edges[..3] {
            dec.push_edge(e).unwrap();
        }
        dec.push_edge(edges[5]).unwrap();
        let mut saved = (vec![0i8; ss.kv], vec![0f32; ss.scales], vec![0f32; ss.hidden]);
        dec.save_last(&mut saved.0, &mut saved.1, &mut saved.2).unwrap();
        dec.mark();
        let want = logits_after(&mut dec);
        // Another decoder runs edges 3 and 4 past the prefix, commits them,
        // and is rewound to the prefix with edge 5's saved position.
        let mut ws2 = OwnedWorkspace::new(&config, category);
        let mut other = Decoder::new(&model, ws2.view(), kernel).unwrap();
        other.encode(&img, &stream).unwrap();
        for e in &edges[..5] {
            other.push_edge(e).unwrap();
        }
        other.mark();
        assert_eq!(
            other.restore_edge_at(9, &saved.0, &saved.1, &saved.2),
            Err(ModelError::PastEnd { edges: 9, held: 5 })
        );
        assert_eq!(other.edges(), 5);
        other.restore_edge_at(3, &saved.0, &saved.1, &saved.2).unwrap();
        assert_eq!((other.edges(), other.committed_edges()), (4, 4));
        assert_eq!(logits_after(&mut other), want, "{}", kernel.name());
        // Committed: scratch pushed past it rolls back to it.
        other.push_edge(edges[1]).unwrap();
        other.rollback();
        assert_eq!(logits_after(&mut other), want, "{} after a rollback", kernel.name());
    }
}

/// Draws sharing a slot memo are the draws without it: many draws from one
/// state (as a search's expansion makes), after several graph prefixes, in
/// every category, the same edges, ends and random stream; and the memo
/// is used (its entries outlive the first draw).
#[test]
fn a_slot_memo_changes_no_draw() {
    use procgen3d_core::sample::{sample_edge_memo, SlotMemo};
    for category in Category::ALL {
        let bytes = random_model_bytes(category, small(32), 17);
        let model = Model::load(&bytes, Some(category)).unwrap();
        let mut ws = OwnedWorkspace::new(&small(32), category);
        let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).unwrap();
        dec.encode_image(&image(category, 9607)).unwrap();
        let mut graph = Box::new(ProcGraph::new(category));
        let p = category.schema().tokens_per_edge();
        let mut memo = SlotMemo::new();
        let (mut a, mut b) = (Rng::new(4), Rng::new(4));
        for _ in 0..6 {
            memo.clear();
            for _ in 0..12 {
                let plain = sample_edge(&mut dec, &graph, &SamplerConfig::SEARCH, &mut a).unwrap();
                let memoised = sample_edge_memo(&mut dec, &graph, &SamplerConfig::SEARCH, &mut b, &mut memo).unwrap();
                assert_eq!(plain, memoised, "{}", category.name());
                assert_eq!(a.next_u32(), b.next_u32());
            }
            assert!(!memo.is_empty(), "{}: nothing memoised", category.name());
            // One step on: a sampled edge into the graph and the decoder.
            let next = sample_edge(&mut dec, &graph, &SamplerConfig::SEARCH, &mut Rng::new(9)).unwrap();
            let Drawn::Edge(t) = next else { break };
            if append_edge(&mut graph, &t[..p]).is_err() || dec.push_edge(&t[..p]).is_err() {
                break;
            }
        }
    }
}

/// Misuse of the decoder gets an error that names it: a picture of the
/// wrong size is `BadImage` with its length in the message, and an edge
/// (pushed, restored, in lanes or saved) before any picture is
/// `NotEncoded`, not a full sequence.
#[test]
fn decoder_errors_name_the_failure() {
    use procgen3d_core::model::{LaneSizes, Lanes, StateSizes};
    let config = small(8);
    let bytes = random_model_bytes(Category::Cactus, config, 3);
    let model = Model::load(&bytes, Some(Category::Cactus)).unwrap();
    let mut ws = OwnedWorkspace::new(&config, Category::Cactus);
    let mut dec = Decoder::new(&model, ws.view(), Kernel::Scalar).unwrap();
    let short = vec![0u8; 100];
    let err = dec.encode(&short, &[]).unwrap_err();
    assert_eq!(err, ModelError::BadImage { bytes: 100 });
    assert!(err.to_string().contains("100 bytes"), "{err}");
    let edge = [0 as Token; 8];
    assert_eq!(dec.push_edge(&edge), Err(ModelError::NotEncoded));
    let (ss, ls) = (StateSizes::of(&config), LaneSizes::of(&config));
    let (mut kv, mut sc, mut hd) = (vec![0i8; ss.kv], vec![0f32; ss.scales], vec![0f32; ss.hidden]);
    assert_eq!(dec.save_last(&mut kv, &mut sc, &mut hd), Err(ModelError::NotEncoded));
    assert_eq!(dec.restore_edge(&kv, &sc, &hd), Err(ModelError::NotEncoded));
    let (mut lf, mut li) = (vec![0f32; 2 * ls.f32s], vec![0i8; 2 * ls.i8s]);
    let mut lanes = Lanes {
        f32s: &mut lf,
        i8s: &mut li,
    };
    assert_eq!(
        dec.push_lanes(&edge, &mut lanes, &mut kv, &mut sc, &mut hd),
        Err(ModelError::NotEncoded)
    );
    assert!(ModelError::NotEncoded.to_string().contains("no picture"));
    // Encoded, the same edge goes in.
    dec.encode_image(&image(Category::Cactus, 9600)).unwrap();
    let range = |j| {
        procgen3d_core::tokens::grammar::slot_range(Category::Cactus.schema(), j)
            .unwrap()
            .start
    };
    let edge: Vec<Token> = (0..8).map(range).collect();
    dec.push_edge(&edge).unwrap();
}

/// The shipped models have the sizes of the one table the trainer and the
/// bench read (`Config::for_category`), up to the neighbour capacity a
/// retrieval-augmented model adds.
#[test]
fn shipped_models_have_the_tables_sizes() {
    use procgen3d_core::model::{Config, Model};
    for (dir, category) in [
        ("cactus", Category::Cactus),
        ("tree", Category::Tree),
        ("pine", Category::Pine),
        ("bridge", Category::Bridge),
    ] {
        let bytes = std::fs::read(procgen3d_tests::root().join(format!("models/{dir}/model.pg3d"))).unwrap();
        let model = Model::load(&bytes, Some(category)).unwrap();
        let shipped = Config {
            neighbours: 0,
            canvas: false,
            aligned: false,
            ..*model.config()
        };
        assert_eq!(shipped, Config::for_category(category), "{dir}");
    }
}
