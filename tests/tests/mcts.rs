//! MCTS: the search beats the prior on reward, is deterministic for a seed
//! and across kernels, commits early when its arena is full, and ends.

mod common;
use common::{image, random_model_bytes, small, PROVENANCE};

use procgen3d::nn::export::export;
use procgen3d::nn::{FloatModel, OwnedWorkspace};
use procgen3d::reconstruct::OwnedSearch;
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::mcts::{MctsConfig, MctsStats};
use procgen3d_core::model::config::Config;
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::{reconstruct, Method, Outcome};
use procgen3d_core::sample::SamplerConfig;

fn run(model: &Model<'_>, img: &[u8], method: &Method, seed: u64, kernel: Kernel) -> (Box<ProcGraph>, Outcome) {
    procgen3d::reconstruct::run_model(model, img, &[], model.category(), method, seed, kernel).unwrap()
}

/// The plain cactus prior (1.3 M parameters, `models/cactus/plain`, the
/// paper's design the shipped retrieval-augmented model was fine-tuned
/// from): the smallest prior that draws plausible cacti (a random one draws
/// blobs that cover everything), and the one these tests' figures were
/// measured on; the plain search reads no neighbour.
fn cactus_model() -> Vec<u8> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/cactus/plain/model.pg3d");
    std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The target is the silhouette of a graph the prior *samples* at
/// temperature one for another picture: reachable, but not always what the
/// prior ranks first. Where greedy decoding misses it (reward below 0.8) the
/// search, sampling the same prior but scoring silhouettes, must gain at
/// least 0.25 of reward and some IoU; where greedy already lands near it,
/// the search must not do worse on those targets' mean reward, nor lose
/// more than 0.05 on any one (a search samples: one draw of edges can land
/// a little below a greedy decode that is already close). Six targets, at
/// least two of each kind (so neither check can pass empty). Measured
/// (since each decision draws from its prefix's own generator): misses
/// 0.20 → 0.81, 0.38 → 0.87, 0.27 → 0.74; near 0.85 → 0.92, 0.93 → 0.90,
/// 0.980 → 0.986.
#[test]
fn search_beats_greedy_decoding_on_reward() {
    let bytes = cactus_model();
    let model = Model::load(&bytes, Some(Category::Cactus)).unwrap();
    let cfg = MctsConfig {
        ratio: 4,
        ..MctsConfig::DEFAULT
    };
    let (mut misses, mut near) = (0, 0);
    let (mut near_found, mut near_greedy) = (0.0, 0.0);
    for seed in 1..=6 {
        let mut img = image(Category::Cactus, 9600 + seed);
        let other = image(Category::Cactus, 9700 + seed);
        let (hidden, _) = run(
            &model,
            &other,
            &Method::Prior(SamplerConfig::SEARCH),
            seed,
            Kernel::detect(),
        );
        let mask = procgen3d::silhouette::silhouette(&hidden, 128).unwrap();
        for (px, &on) in img.chunks_exact_mut(4).zip(&mask) {
            px[3] = if on { 255 } else { 0 };
        }
        let (_, greedy) = run(&model, &img, &Method::Prior(SamplerConfig::GREEDY), 0, Kernel::detect());
        let (graph, found) = run(&model, &img, &Method::Mcts(cfg), seed, Kernel::detect());
        let stats = found.search.unwrap();
        assert!(stats.simulations > 0 && stats.commits as usize == graph.edges().len());
        let what = format!(
            "target {seed}: search reward {} IoU {} vs greedy reward {} IoU {}",
            found.reward, found.iou, greedy.reward, greedy.iou
        );
        println!("{what}");
        if greedy.reward < 0.8 {
            misses += 1;
            assert!(found.reward > greedy.reward + 0.25 && found.iou > greedy.iou, "{what}");
        } else {
            near += 1;
            near_found += found.reward;
            near_greedy += greedy.reward;
            assert!(found.reward >= greedy.reward - 0.05, "{what}");
        }
        // Every searched graph is a valid stream: it tokenises again.
        procgen3d::token_io::tokenize(&graph, Category::Cactus.default_order()).unwrap();
    }
    assert!(
        misses >= 2 && near >= 2,
        "{misses} targets greedy misses, {near} it lands near"
    );
    assert!(
        near_found >= near_greedy,
        "near targets: search reward {near_found} in all, greedy {near_greedy}"
    );
}

#[test]
fn search_is_deterministic_across_runs_and_kernels() {
    let bytes = random_model_bytes(Category::Tree, small(48), 12);
    let model = Model::load(&bytes, Some(Category::Tree)).unwrap();
    let img = image(Category::Tree, 9600);
    let method = Method::Mcts(MctsConfig::DEFAULT);
    let (a, oa) = run(&model, &img, &method, 5, Kernel::detect());
    let (b, ob) = run(&model, &img, &method, 5, Kernel::detect());
    let (c, oc) = run(&model, &img, &method, 5, Kernel::Scalar);
    assert_eq!(a, b);
    assert_eq!(oa, ob);
    assert_eq!(a, c, "scalar and {} kernels disagree", Kernel::detect().name());
    assert_eq!(oa, oc);
    for kernel in procgen3d_tests::simd_kernels() {
        assert_eq!(
            run(&model, &img, &method, 5, kernel),
            (c.clone(), oc),
            "{}",
            kernel.name()
        );
    }
    let (d, _) = run(&model, &img, &method, 6, Kernel::detect());
    assert_ne!(a, d, "another seed should search differently");
}

#[test]
fn a_full_arena_commits_early_instead_of_failing() {
    let bytes = random_model_bytes(Category::Bridge, small(48), 13);
    let model = Model::load(&bytes, Some(Category::Bridge)).unwrap();
    let img = image(Category::Bridge, 9600);
    let cfg = MctsConfig {
        nodes: 6,
        ..MctsConfig::DEFAULT
    };
    let (graph, outcome) = run(&model, &img, &Method::Mcts(cfg), 2, Kernel::detect());
    let stats = outcome.search.unwrap();
    assert!(stats.early > 0, "{stats:?}");
    assert!(!graph.edges().is_empty());
    assert!(graph.edges().len() <= small(48).max_edges as usize);
    procgen3d::token_io::tokenize(&graph, Category::Bridge.default_order()).unwrap();
}

#[test]
fn an_arena_too_small_or_an_empty_mask_is_not_a_panic() {
    let bytes = random_model_bytes(Category::Cactus, small(48), 14);
    let model = Model::load(&bytes, Some(Category::Cactus)).unwrap();
    let img = vec![0u8; 128 * 128 * 4];
    let mut ws = OwnedWorkspace::new(model.config(), Category::Cactus);
    let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).unwrap();
    let mut graph = Box::new(ProcGraph::new(Category::Cactus));
    let tiny = MctsConfig {
        nodes: 1,
        ..MctsConfig::DEFAULT
    };
    let mut search = OwnedSearch::new(1);
    assert!(reconstruct(
        &mut dec,
        &img,
        &[],
        &mut graph,
        &Method::Mcts(tiny),
        0,
        &mut search.view()
    )
    .is_err());
    // A mask buffer too short for the 128×128 reward mask is named as such.
    let mut roomy = OwnedSearch::new(64);
    let mut short = [0u64; 10];
    let mut view = roomy.view();
    view.target = &mut short;
    let err = reconstruct(
        &mut dec,
        &img,
        &[],
        &mut graph,
        &Method::Mcts(MctsConfig::DEFAULT),
        0,
        &mut view,
    )
    .unwrap_err();
    assert_eq!(
        err,
        procgen3d_core::model::ModelError::Mask(procgen3d_core::Error::MaskBuffer { side: 128, words: 10 })
    );
    assert_eq!(
        err.to_string(),
        "mask buffer: a 128×128 mask needs 256 words; its buffer has 10"
    );
    // Nothing to overlap: every reward is 0, the search still ends.
    let (graph, outcome) = run(&model, &img, &Method::Mcts(MctsConfig::DEFAULT), 0, Kernel::detect());
    assert_eq!(outcome.iou, 0.0);
    assert!(graph.edges().len() <= small(48).max_edges as usize);
}

/// Every bridge the product reconstructs is a bridge: one connected
/// structure on at least two supports, every member's force and CEM role
/// admitted by its type. Checked on the shipped bridge prior (greedy and
/// with the search, with and without the retrieved sample, as drawn and
/// silhouette-fitted) for four test pictures, and on a random prior whose
/// `<EOS>` bias is pinned high, which would end each decode as early as the
/// grammar lets it: it must still stand on two supports.
#[test]
fn every_reconstructed_bridge_stands_on_two_supports() {
    use procgen3d_core::graph::BridgeStructure;
    use procgen3d_core::model::config::Role;
    use procgen3d_core::sample::Stop;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/bridge/model.pg3d");
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let model = Model::load(&bytes, Some(Category::Bridge)).unwrap();
    let bank = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/bridge/bridge.pgbk");
    let bank = std::fs::read(bank).unwrap_or_else(|e| panic!("{bank}: {e}"));
    let bank = procgen3d_core::retrieval::Bank::parse(&bank, Some(Category::Bridge)).unwrap();
    let mcts = Method::Mcts(MctsConfig::for_category(Category::Bridge));
    for seed in 9600..9604 {
        let img = image(Category::Bridge, seed);
        // As shipped: the model reads, and the search copies and edits, the
        // retrieved sample; and without it.
        for method in [Method::Prior(SamplerConfig::GREEDY), mcts] {
            let shipped = procgen3d_core::fit::FitConfig::for_category(Category::Bridge);
            let near =
                procgen3d::reconstruct::neighbour_of(&model, Some(&bank), &img, &method, Some(&shipped)).unwrap();
            assert!(!near.is_empty());
            for neighbour in [&near[..], &[]] {
                // As drawn, and after the silhouette fit `reconstruct` runs.
                let fit = procgen3d_core::fit::FitConfig::for_category(Category::Bridge);
                let mut ious = Vec::new();
                for fit in [None, Some(&fit)] {
                    let (graph, outcome) = procgen3d::reconstruct::run_model_watched(
                        &model,
                        &img,
                        neighbour,
                        Category::Bridge,
                        &method,
                        1,
                        Kernel::detect(),
                        fit,
                        &mut |_| {},
                    )
                    .unwrap();
                    let s = BridgeStructure::of(&graph);
                    assert!(s.is_valid(), "seed {seed} {method:?} fit {fit:?}: {s:?}, {outcome:?}");
                    ious.push(outcome.iou);
                }
                assert!(ious[1] >= ious[0], "seed {seed}: the fit lowered the IoU {ious:?}");
            }
        }
    }
    let mut eager = FloatModel::random(Category::Bridge, small(64), 21);
    *eager.get_mut(Role::OutB(0)).last_mut().unwrap() = 40.0;
    let bytes = export(&eager, PROVENANCE).unwrap();
    let model = Model::load(&bytes, Some(Category::Bridge)).unwrap();
    for seed in 9600..9603 {
        let img = image(Category::Bridge, seed);
        let (graph, outcome) = run(&model, &img, &Method::Prior(SamplerConfig::GREEDY), 0, Kernel::detect());
        let s = BridgeStructure::of(&graph);
        assert_eq!(outcome.stop, Some(Stop::Eos), "seed {seed}");
        assert!(s.is_valid() && s.supports == 2, "seed {seed}: {s:?}");
    }
}

/// Copy and edit: with an edit margin no edit can meet, the search commits
/// the retrieved neighbour's edges one by one, so its graph begins with the
/// neighbour's edges in order (after them the search is the plain one);
/// with a margin of zero it edits where that scores better (some graph
/// differs); with no neighbour, turning copying on changes nothing.
#[test]
fn the_copying_search_keeps_the_neighbour_unless_an_edit_scores_better() {
    use procgen3d_core::graph::Graph;
    let bytes = cactus_model();
    let model = Model::load(&bytes, Some(Category::Cactus)).unwrap();
    let keys = |g: &ProcGraph, i: usize| {
        let (e, s) = (g.edges()[i], g.schema());
        (g.nodes()[e.a as usize].key(s), g.nodes()[e.b as usize].key(s))
    };
    let mut edited = 0;
    for seed in 1..=3u64 {
        let img = image(Category::Cactus, 9600 + seed);
        let near = procgen3d::generators::sample(Category::Cactus, 40 + seed).unwrap();
        let stream = procgen3d::token_io::tokenize(&near, Category::Cactus.default_order()).unwrap();
        let near: Box<ProcGraph> = procgen3d::token_io::detokenize(Category::Cactus, &stream).unwrap();
        let search = |margin: f32| {
            let cfg = MctsConfig {
                copy: true,
                edit_margin: margin,
                ..MctsConfig::for_category(Category::Cactus)
            };
            procgen3d::reconstruct::run_model(
                &model,
                &img,
                &stream,
                Category::Cactus,
                &Method::Mcts(cfg),
                seed,
                Kernel::detect(),
            )
            .unwrap()
            .0
        };
        let kept = search(2.0);
        let m = Graph::edges(&*near).len();
        assert!(kept.edges().len() >= m, "seed {seed}: the neighbour was cut");
        for i in 0..m {
            assert_eq!(
                keys(&kept, i),
                keys(&near, i),
                "seed {seed}: edge {i} is not the neighbour's"
            );
        }
        edited += usize::from(search(0.0).edges() != kept.edges());
    }
    assert!(edited > 0, "a zero margin never edited");
    let img = image(Category::Cactus, 9605);
    let plain = MctsConfig::for_category(Category::Cactus);
    let copying = MctsConfig { copy: true, ..plain };
    let (a, _) = run(&model, &img, &Method::Mcts(plain), 3, Kernel::detect());
    let (b, _) = run(&model, &img, &Method::Mcts(copying), 3, Kernel::detect());
    assert_eq!(a, b, "copying without a neighbour must be the plain search");
}

/// The copy-and-edit search over a retrieval-augmented model, reading a
/// neighbour, is as deterministic as the plain one: the same graph run to
/// run and on every kernel.
#[test]
fn the_copying_search_is_deterministic_across_kernels() {
    for aligned in [false, true] {
        copying_search_across_kernels(Config {
            neighbours: 48,
            aligned,
            ..small(48)
        });
    }
}

fn copying_search_across_kernels(config: Config) {
    let bytes = random_model_bytes(Category::Tree, config, 13);
    let model = Model::load(&bytes, Some(Category::Tree)).unwrap();
    let img = image(Category::Tree, 9601);
    let near = procgen3d::generators::sample(Category::Tree, 77).unwrap();
    let near = procgen3d::token_io::tokenize(&near, Category::Tree.default_order()).unwrap();
    let method = Method::Mcts(MctsConfig {
        copy: true,
        ..MctsConfig::for_category(Category::Tree)
    });
    let go =
        |kernel| procgen3d::reconstruct::run_model(&model, &img, &near, Category::Tree, &method, 5, kernel).unwrap();
    let reference = go(Kernel::Scalar);
    assert_eq!(go(Kernel::Scalar), reference);
    for kernel in procgen3d_tests::simd_kernels() {
        assert_eq!(go(kernel), reference, "{}", kernel.name());
    }
    assert!(reference.1.search.unwrap().simulations > 0);
}

/// Kept decoder states and lanes change nothing but the work: with no
/// slots, with slots for a few arena nodes, and with one for every node,
/// with and without lanes for the root's children, the search
/// (plain, and copying a neighbour) returns the same graph after the same
/// simulations, every kernel alike, each followed edge either recomputed
/// or restored (and some restored wherever there are slots). The same for
/// a model with aligned neighbour inputs and the copy head, whose decoder
/// reads the aligned edge of whatever position it is restored to.
#[test]
fn kept_decoder_states_change_only_the_pushes() {
    kept_states_change_only_the_pushes(&cactus_model());
    let aligned = Config {
        neighbours: 48,
        aligned: true,
        ..small(48)
    };
    kept_states_change_only_the_pushes(&random_model_bytes(Category::Cactus, aligned, 17));
}

fn kept_states_change_only_the_pushes(bytes: &[u8]) {
    use procgen3d_core::mcts::{search, Buffers, Node, States, MASK_WORDS};
    use procgen3d_core::model::{LaneSizes, Lanes, StateSizes, MAX_LANES};
    use procgen3d_core::raster::Silhouette;
    let model = Model::load(bytes, Some(Category::Cactus)).unwrap();
    let sizes = StateSizes::of(model.config());
    let img = image(Category::Cactus, 9603);
    let near = procgen3d::generators::sample(Category::Cactus, 41).unwrap();
    let stream = procgen3d::token_io::tokenize(&near, Category::Cactus.default_order()).unwrap();
    for (copy, keep_subtree) in [(false, false), (true, false), (false, true), (true, true)] {
        let cfg = MctsConfig {
            copy,
            edit_margin: 0.0,
            keep_subtree,
            ..MctsConfig::for_category(Category::Cactus).with_seed(7)
        };
        let nodes = cfg.nodes as usize;
        let go = |slots: usize, lanes: usize, kernel: Kernel, keys: usize| {
            let mut ws = OwnedWorkspace::new(model.config(), Category::Cactus);
            let mut dec = Decoder::new(&model, ws.view(), kernel).unwrap();
            // Room past the arena's budget to stage a kept subtree in.
            let mut arena = vec![Node::EMPTY; 2 * nodes];
            let (mut t, mut b, mut s) = (vec![0; MASK_WORDS], vec![0; MASK_WORDS], vec![0; MASK_WORDS]);
            let mut sil = Box::new(Silhouette::new());
            let (mut kv, mut sc, mut hd) = (
                vec![0i8; slots * sizes.kv],
                vec![0f32; slots * sizes.scales],
                vec![0f32; slots * sizes.hidden],
            );
            let mut buffers = Buffers {
                nodes: &mut arena,
                target: &mut t,
                base: &mut b,
                scratch: &mut s,
                silhouette: &mut sil,
                states: States {
                    kv: &mut kv,
                    scales: &mut sc,
                    hidden: &mut hd,
                },
                lanes: Lanes::none(),
                keys: &mut [],
            };
            let mut key_slots = vec![0u16; keys];
            buffers.keys = &mut key_slots;
            let ls = LaneSizes::of(model.config());
            let (mut lf, mut li) = (vec![0f32; lanes * ls.f32s], vec![0i8; lanes * ls.i8s]);
            buffers.lanes = Lanes {
                f32s: &mut lf,
                i8s: &mut li,
            };
            let mut graph = Box::new(ProcGraph::new(Category::Cactus));
            // The watcher sees every commit, in order.
            let mut seen = 0;
            let mut watch = |s: &MctsStats| {
                seen += 1;
                assert_eq!(s.commits, seen);
            };
            let stats = search(&mut dec, &img, &stream, &mut graph, &cfg, &mut buffers, &mut watch).unwrap();
            assert_eq!(seen, stats.commits);
            (graph, stats)
        };
        let (none, none_stats) = go(0, 0, Kernel::Scalar, 0);
        assert_eq!(none_stats.restores, 0);
        assert!(none_stats.simulations > 0);
        assert_eq!(none_stats.kept > 0, keep_subtree, "copy {copy}");
        for kernel in [Kernel::Scalar].into_iter().chain(procgen3d_tests::simd_kernels()) {
            // Key tables: none, one too small to hold the graph (the copy
            // scans), one that does.
            for (slots, lanes, keys) in [
                (0, 0, 0),
                (5, 0, 32),
                (nodes, 0, 256),
                (nodes, MAX_LANES, 256),
                (2 * nodes, MAX_LANES, 256),
                (5, 3, 0),
            ] {
                let (graph, stats) = go(slots, lanes, kernel, keys);
                assert_eq!(graph, none, "copy {copy}, {slots} slots, {}", kernel.name());
                assert_eq!(stats.simulations, none_stats.simulations);
                assert_eq!(stats.commits, none_stats.commits);
                // Every edge followed is either recomputed or restored,
                // and whatever lanes computed was restored but for (at
                // most) the children of the root where the search ended.
                assert_eq!(stats.pushes + stats.restores, none_stats.pushes);
                assert!(
                    stats.lanes <= stats.restores + u32::from(cfg.candidates),
                    "copy {copy} keep {keep_subtree} {slots} slots {lanes} lanes: {stats:?}"
                );
                assert_eq!(stats.lanes > 0, lanes > 1 && slots > 0, "{slots} slots, {lanes} lanes");
                if slots > 0 {
                    assert!(stats.restores > 0);
                }
            }
        }
    }
}

/// A repeated completion's reward added without recomputing it
/// (`MctsConfig::reuse_completions`) gives the graphs, simulation counts
/// and commits that recomputing gives, for copying searches that edit
/// (margin 0) on cacti and bridges; and it does repeat: at least a tenth of
/// the simulations are repeats.
#[test]
fn reused_completions_change_only_the_work() {
    let cases = [
        (Category::Cactus, cactus_model()),
        (Category::Bridge, {
            let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/bridge/plain/model.pg3d");
            std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"))
        }),
    ];
    for (category, bytes) in cases {
        let model = Model::load(&bytes, Some(category)).unwrap();
        let img = image(category, 9606);
        let near = procgen3d::generators::sample(category, 45).unwrap();
        let stream = procgen3d::token_io::tokenize(&near, category.default_order()).unwrap();
        let go = |reuse: bool| {
            let cfg = MctsConfig {
                edit_margin: 0.0,
                reuse_completions: reuse,
                ..MctsConfig::for_category(category).with_seed(9)
            };
            procgen3d::reconstruct::run_model(&model, &img, &stream, category, &Method::Mcts(cfg), 9, Kernel::detect())
                .unwrap()
        };
        let ((a, ao), (b, bo)) = (go(true), go(false));
        assert_eq!(a, b, "{}", category.name());
        let (sa, sb) = (ao.search.unwrap(), bo.search.unwrap());
        assert_eq!((sa.simulations, sa.commits), (sb.simulations, sb.commits));
        assert_eq!(sb.repeated, 0);
        assert!(10 * sa.repeated >= sa.simulations, "{}: {sa:?}", category.name());
        assert_eq!(ao.iou, bo.iou);
    }
}

/// The plain bridge prior (`models/bridge/plain`): a copying search with
/// no edit margin edits about one bridge edge in five, so a search that
/// runs ahead on the neighbour's next edge guesses wrong now and then.
fn bridge_model() -> Vec<u8> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/bridge/plain/model.pg3d");
    std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// What [`ahead_in_turns`] saw: rounds whose guess held, was wrong, was
/// stopped, or had no guess.
#[derive(Debug, Default)]
struct Turns {
    hits: u32,
    misses: u32,
    stopped: u32,
    alone: u32,
}

/// Two searchers taking turns on one thread, as `reconstruct --threads 2`
/// runs them on two (host `reconstruct::ahead`): `b` commits `a`'s guess
/// and decides the edge after it; `a` decides the edge at the prefix; a
/// right guess gives `a` `b`'s edge with its saved position, a wrong one
/// rewinds `b` to the prefix with `a`'s. Every `stop_every`-th round, `b`
/// is stopped after its first simulation (then it rewinds, as after a
/// wrong guess); every `alone_every`-th round `a` makes no guess and `b`
/// takes `a`'s edge. Decoder positions move only as saved states.
fn ahead_in_turns(
    model: &Model<'_>,
    img: &[u8],
    stream: &[procgen3d_core::tokens::Token],
    cfg: &MctsConfig,
    (stop_every, alone_every): (u32, u32),
) -> (Box<ProcGraph>, MctsStats, Turns) {
    use procgen3d_core::mcts::{Decided, Saved, Searcher};
    use procgen3d_core::model::StateSizes;
    let category = model.category();
    let method = Method::Mcts(*cfg);
    let (mut wa, mut wb) = (
        OwnedWorkspace::new(model.config(), category),
        OwnedWorkspace::new(model.config(), category),
    );
    let mut da = Decoder::new(model, wa.view(), Kernel::detect()).unwrap();
    let mut db = Decoder::new(model, wb.view(), Kernel::detect()).unwrap();
    let (mut ba, mut bb) = (
        OwnedSearch::for_method(&method, model.config()),
        OwnedSearch::for_method(&method, model.config()),
    );
    let (mut va, mut vb) = (ba.view(), bb.view());
    let (mut ga, mut gb) = (Box::new(ProcGraph::new(category)), Box::new(ProcGraph::new(category)));
    let mut a = Searcher::start(&mut da, img, stream, &mut *ga, cfg, &mut va).unwrap();
    let mut b = Searcher::start(&mut db, img, stream, &mut *gb, cfg, &mut vb).unwrap();
    let ss = StateSizes::of(model.config());
    let slot = || (vec![0i8; ss.kv], vec![0f32; ss.scales], vec![0f32; ss.hidden]);
    let (mut pa, mut pb) = (slot(), slot());
    fn saved(p: &(Vec<i8>, Vec<f32>, Vec<f32>)) -> Saved<'_> {
        Saved {
            kv: &p.0,
            scales: &p.1,
            hidden: &p.2,
        }
    }
    let (mut total, mut turns) = (MctsStats::default(), Turns::default());
    for round in 1.. {
        let alone = alone_every > 0 && round % alone_every == 0;
        let guess = if alone { None } else { a.guess(&mut da, &*ga).unwrap() };
        // `b` runs ahead (before `a` here; on two threads, beside it).
        let ahead = guess.map(|g| {
            let before = b.prefix(&db, &*gb);
            if !b.commit(&g, &mut db, &mut gb).unwrap() {
                // A guess that does not fit is not what `a` commits.
                return (before, None, MctsStats::default());
            }
            let start = b.stats();
            let stopping = stop_every > 0 && round % stop_every == 0;
            let mut asked = 0;
            let decided = b
                .decide(&mut db, &mut gb, &mut || {
                    asked += 1;
                    stopping && asked > 1
                })
                .unwrap();
            let next = match decided {
                Decided::Edge(e) if b.commit(&e, &mut db, &mut gb).unwrap() => {
                    db.save_last(&mut pb.0, &mut pb.1, &mut pb.2).unwrap();
                    Some(Some(e))
                }
                Decided::Edge(_) | Decided::End => Some(None),
                Decided::Stopped => None,
            };
            (before, next, b.stats().since(&start))
        });
        let start = a.stats();
        let decided = a.decide(&mut da, &mut ga, &mut || false).unwrap();
        let committed = match decided {
            Decided::Edge(c) => a.commit(&c, &mut da, &mut ga).unwrap().then_some(c),
            _ => None,
        };
        total.add(&a.stats().since(&start));
        let Some(c) = committed else { break };
        da.save_last(&mut pa.0, &mut pa.1, &mut pa.2).unwrap();
        match ahead {
            Some((_, Some(Some(next)), work)) if guess == Some(c) => {
                assert!(a.follow(&next, saved(&pb), &mut da, &mut ga).unwrap());
                total.add(&work);
                turns.hits += 1;
            }
            Some((_, Some(None), work)) if guess == Some(c) => {
                // The graph ends after the guess.
                total.add(&work);
                turns.hits += 1;
                break;
            }
            Some((before, next, _)) => {
                b.rewind_follow(&before, &c, saved(&pa), &mut db, &mut gb).unwrap();
                if next.is_none() {
                    turns.stopped += 1;
                } else {
                    turns.misses += 1;
                }
            }
            None => {
                assert!(b.follow(&c, saved(&pa), &mut db, &mut gb).unwrap());
                turns.alone += 1;
            }
        }
    }
    (ga, total, turns)
}

/// A search split between two searchers that run ahead of each other on
/// the likely next edge — right guesses, wrong ones, searches stopped
/// halfway, rounds with no guess — gives the graph and the figures of one
/// searcher alone (`mcts::search`): each decision depends only on the
/// committed prefix. Cacti (nearly every guess right), bridges with no
/// edit margin (some wrong) and a neighbour cut short (past its end the
/// guess is the prior's first draw).
#[test]
fn searchers_that_run_ahead_give_one_searchers_graph() {
    let cactus = cactus_model();
    let bridge = bridge_model();
    let cases = [
        (Category::Cactus, &cactus, 45, 0.003, 0usize),
        (Category::Bridge, &bridge, 45, 0.0, 0),
        (Category::Bridge, &bridge, 46, 0.0, 3),
    ];
    for (category, bytes, near_seed, margin, cut) in cases {
        let model = Model::load(bytes, Some(category)).unwrap();
        let img = image(category, 9606);
        let near = procgen3d::generators::sample(category, near_seed).unwrap();
        let mut stream = procgen3d::token_io::tokenize(&near, category.default_order()).unwrap();
        if cut > 0 {
            // Only the first `cut` edges: the search goes on alone past them.
            stream.truncate(cut * (category.schema().tokens_per_edge() + 1));
        }
        let cfg = MctsConfig {
            edit_margin: margin,
            ..MctsConfig::for_category(category).with_seed(3)
        };
        let (one, one_stats) =
            procgen3d::reconstruct::run_model(&model, &img, &stream, category, &Method::Mcts(cfg), 3, Kernel::detect())
                .unwrap();
        let one_stats = one_stats.search.unwrap();
        for every in [(0, 0), (3, 0), (0, 4)] {
            let (two, stats, turns) = ahead_in_turns(&model, &img, &stream, &cfg, every);
            let what = format!(
                "{} (neighbour {near_seed}, cut {cut}, stop and alone every {every:?}): {turns:?}",
                category.name()
            );
            assert_eq!(two, one, "{what}");
            assert_eq!(stats, one_stats, "{what}");
            assert!(turns.hits > 0, "{what}");
            assert_eq!(turns.stopped > 0, every.0 > 0, "{what}");
            assert_eq!(turns.alone > 0, every.1 > 0, "{what}");
            if category == Category::Bridge {
                assert!(turns.misses > 0, "{what}");
            }
        }
    }
}

/// The bridge test picture 9607 reconstructed with `cfg` on `threads`
/// threads, reading bridge sample 47 as its neighbour; the watcher is
/// checked to see every commit, in order.
fn bridge_on_threads(model: &Model<'_>, cfg: MctsConfig, threads: usize) -> (Box<ProcGraph>, Outcome) {
    let img = image(Category::Bridge, 9607);
    let near = procgen3d::generators::sample(Category::Bridge, 47).unwrap();
    let stream = procgen3d::token_io::tokenize(&near, Category::Bridge.default_order()).unwrap();
    let mut commits = 0;
    let got = procgen3d::reconstruct::run_model_on(
        model,
        &img,
        &stream,
        Category::Bridge,
        &Method::Mcts(cfg),
        5,
        Kernel::detect(),
        None,
        threads,
        &mut |s| {
            commits += 1;
            assert_eq!(s.commits, commits);
        },
    )
    .unwrap();
    assert_eq!(got.1.search.unwrap().commits, commits);
    got
}

/// `reconstruct --threads 2` (host `reconstruct::ahead`, the searcher
/// that runs ahead on a second thread) gives the graph, the IoU and the
/// search's figures of one thread, on a picture with right and
/// wrong guesses; a search that keeps subtrees runs on one thread.
#[test]
fn two_threads_give_the_one_thread_graph() {
    let bytes = bridge_model();
    let model = Model::load(&bytes, Some(Category::Bridge)).unwrap();
    for keep_subtree in [false, true] {
        let cfg = MctsConfig {
            edit_margin: 0.0,
            keep_subtree,
            ..MctsConfig::for_category(Category::Bridge)
        };
        let ((a, ao), (b, bo)) = (bridge_on_threads(&model, cfg, 1), bridge_on_threads(&model, cfg, 2));
        assert_eq!(a, b, "keep_subtree {keep_subtree}");
        assert_eq!(ao.iou, bo.iou);
        let (sa, sb) = (ao.search.unwrap(), bo.search.unwrap());
        assert_eq!(sa, sb, "keep_subtree {keep_subtree}");
        assert!(sa.copies > 0 && sa.copies < sa.commits, "{sa:?}");
    }
}

/// A runner that follows the leader's favourite as the leader's decision
/// goes (host `reconstruct::ahead`: its run withdrawn when the favourite
/// moves off its guess) still gives one thread's graph and decisions —
/// on a picture where the favourite does move, and almost every run then
/// guesses right.
#[test]
fn runs_redirected_to_the_leaders_favourite_give_the_one_thread_graph() {
    let bytes = bridge_model();
    let model = Model::load(&bytes, Some(Category::Bridge)).unwrap();
    let cfg = MctsConfig {
        edit_margin: 0.0,
        ..MctsConfig::for_category(Category::Bridge)
    }
    .with_seed(5);
    let (one, one_outcome) = bridge_on_threads(&model, cfg, 1);
    let img = image(Category::Bridge, 9607);
    let near = procgen3d::generators::sample(Category::Bridge, 47).unwrap();
    let stream = procgen3d::token_io::tokenize(&near, Category::Bridge.default_order()).unwrap();
    let mut two = Box::new(ProcGraph::new(Category::Bridge));
    let (stats, runs) = procgen3d::reconstruct::ahead::search_two_threads(
        &model,
        &img,
        &stream,
        &mut two,
        &cfg,
        Kernel::detect(),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(one, two);
    let decisions = |s: &MctsStats| (s.commits, s.simulations, s.copies, s.repeated, s.direct, s.early);
    assert_eq!(decisions(&one_outcome.search.unwrap()), decisions(&stats));
    assert!(runs.redirects > 0, "{runs:?}");
    assert!(runs.hits > 4 * runs.misses, "{runs:?}");
}

/// The bridge searched with `cfg` on one thread and on two: the same
/// graph, IoU and decisions' figures (pushes and restores count where
/// each position was computed); both threads' figures.
fn same_on_one_and_two_threads(model: &Model<'_>, cfg: MctsConfig, what: &str) -> (MctsStats, MctsStats) {
    let ((a, ao), (b, bo)) = (bridge_on_threads(model, cfg, 1), bridge_on_threads(model, cfg, 2));
    assert_eq!(a, b, "{what}");
    assert_eq!(ao.iou, bo.iou, "{what}");
    let (sa, sb) = (ao.search.unwrap(), bo.search.unwrap());
    let decisions = |s: &MctsStats| (s.commits, s.simulations, s.copies, s.repeated, s.direct, s.early);
    assert_eq!(decisions(&sa), decisions(&sb), "{what}");
    assert!(sa.copies > 0 && sa.copies < sa.commits, "{what}: {sa:?}");
    (sa, sb)
}

/// A search whose decisions are dealt into parts gives, with the parts
/// spread over two threads (`reconstruct::parts`), one thread's graph and
/// simulations — two parts and three (the second thread then searching
/// one of three), with edits chosen in more than one part.
#[test]
fn parts_on_two_threads_give_the_one_thread_graph() {
    let bytes = bridge_model();
    let model = Model::load(&bytes, Some(Category::Bridge)).unwrap();
    let whole = MctsConfig {
        edit_margin: 0.0,
        ..MctsConfig::for_category(Category::Bridge)
    };
    for parts in [2, 3] {
        same_on_one_and_two_threads(&model, MctsConfig { parts, ..whole }, &format!("parts {parts}"));
    }
}

/// A search that gathers several simulations a round gives, with leaves
/// of its rounds played on a second thread (`reconstruct::batch`), one
/// thread's graph and simulations — rounds of 2 and 3, the second thread
/// playing leaves in every setting and none on one thread.
#[test]
fn batches_on_two_threads_give_the_one_thread_graph() {
    let bytes = bridge_model();
    let model = Model::load(&bytes, Some(Category::Bridge)).unwrap();
    let plain = MctsConfig {
        edit_margin: 0.0,
        ..MctsConfig::for_category(Category::Bridge)
    };
    for batch in [2, 3] {
        let (sa, sb) = same_on_one_and_two_threads(&model, MctsConfig { batch, ..plain }, &format!("batch {batch}"));
        assert_eq!(sa.helped, 0);
        assert!(sb.helped > 0 && sb.helped < sb.simulations, "{sb:?}");
    }
}
