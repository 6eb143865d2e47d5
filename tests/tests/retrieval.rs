//! Choosing the neighbour: the bank's nearest masks in order, of the
//! prior's family, and among them the sample whose graph fits the picture
//! best or the medoid of their shapes (`retrieve_fitted`).

mod common;

use procgen3d::reconstruct::medoid::medoid_on_two_threads;
use procgen3d::reconstruct::{neighbour_on, OwnedSearch};
use procgen3d_core::family::Family;
use procgen3d_core::fit::{fit, FitConfig, Rank};
use procgen3d_core::graph::{quantize_coord, Category, ProcGraph};
use procgen3d_core::mcts::MctsConfig;
use procgen3d_core::model::Model;
use procgen3d_core::reconstruct::{retrieve, retrieve_fitted, Method};
use procgen3d_core::retrieval::{reduce_input, words_for, Bank, Match, MAX_PAIRS};
use procgen3d_core::tokens::Token;

/// The scratch `retrieve_fitted` works in, owned once per test.
struct Chooser {
    search: OwnedSearch,
    graph: Box<ProcGraph>,
    query: Vec<u64>,
    tokens: Vec<Token>,
}

impl Chooser {
    fn new(bank: &Bank<'_>) -> Chooser {
        Chooser {
            search: OwnedSearch::new(2),
            graph: Box::new(ProcGraph::new(bank.category())),
            query: vec![0u64; words_for(bank.side())],
            tokens: vec![0 as Token; 4096],
        }
    }

    /// The neighbour `retrieve_fitted` chooses, and its stream.
    fn choose(
        &mut self,
        bank: &Bank<'_>,
        input: &[u8],
        cfg: &FitConfig,
        family: Option<Family>,
    ) -> (Match, Vec<Token>) {
        let (m, n) = retrieve_fitted(
            bank,
            input,
            &mut self.query,
            &mut self.graph,
            cfg,
            family,
            &mut self.search.view(),
            &mut self.tokens,
        )
        .unwrap()
        .unwrap();
        (m, self.tokens[..n].to_vec())
    }
}

#[test]
fn nearest_k_ranks_like_nearest_and_sorts_by_iou() {
    let bytes = common::bank_bytes(Category::Cactus);
    let bank = Bank::parse(&bytes, Some(Category::Cactus)).unwrap();
    let input = common::image(Category::Cactus, 9600);
    let mut query = vec![0u64; words_for(bank.side())];
    reduce_input(&input, bank.side(), &mut query).unwrap();
    let mut out = [Match { index: 0, iou: 0.0 }; 6];
    assert_eq!(bank.nearest_k(&query, None, &mut out), 6);
    assert_eq!(out[0], bank.nearest(&query, None).unwrap());
    for w in out.windows(2) {
        assert!(w[0].iou >= w[1].iou, "{out:?}");
        assert_ne!(w[0].index, w[1].index);
    }
    // Leaving the best out moves the rest up.
    let mut rest = [Match { index: 0, iou: 0.0 }; 5];
    bank.nearest_k(&query, Some(out[0].index), &mut rest);
    assert_eq!(rest[..], out[1..]);
    // More than the bank holds: all of it; a wrong query: nothing.
    let mut all = [Match { index: 0, iou: 0.0 }; 16];
    assert_eq!(bank.nearest_k(&query, None, &mut all), 16);
    assert_eq!(bank.nearest_k(&query[1..], None, &mut all), 0);
}

#[test]
fn the_fitted_choice_is_the_candidate_that_fits_best() {
    let category = Category::Bridge;
    let bytes = common::bank_bytes(category);
    let bank = Bank::parse(&bytes, Some(category)).unwrap();
    let cfg = FitConfig::for_category(category);
    assert!(cfg.candidates > 1);
    let mut chooser = Chooser::new(&bank);
    let mut search = OwnedSearch::new(2);
    let mut query = vec![0u64; words_for(bank.side())];
    let mut tokens = vec![0 as Token; 4096];
    let mut changed = 0;
    for seed in 9600..9606 {
        let input = common::image(category, seed);
        let (m, stream) = chooser.choose(&bank, &input, &cfg, None);
        assert_eq!(stream, procgen3d::bank::stream(&bank, m.index));
        // By hand: each of the nearest masks fitted with the ranking fit.
        reduce_input(&input, bank.side(), &mut query).unwrap();
        let mut near = vec![Match { index: 0, iou: 0.0 }; cfg.candidates as usize];
        bank.nearest_k(&query, None, &mut near);
        let fitted: Vec<f32> = near
            .iter()
            .map(|c| {
                let mut g = procgen3d::bank::graph(&bank, c.index).unwrap();
                fit(&input, &mut g, &cfg.quick(), &mut search.view()).unwrap().iou_after
            })
            .collect();
        // The nearest mask keeps its place unless beaten by the swap
        // margin: the shipped one, none, and one no IoU can beat.
        for margin in [cfg.swap_margin, 0.0, 1.0] {
            let with = FitConfig {
                swap_margin: margin,
                ..cfg
            };
            let score = |i: usize| if i == 0 { fitted[0] + margin } else { fitted[i] };
            let best = (0..near.len()).fold(0, |b, i| if score(i) > score(b) { i } else { b });
            let (m, _) = chooser.choose(&bank, &input, &with, None);
            assert_eq!(m.index, near[best].index, "seed {seed}, margin {margin}: {fitted:?}");
            if margin == 0.0 {
                changed += usize::from(best != 0);
            }
            if margin == 1.0 {
                assert_eq!(best, 0);
            }
        }
        // One candidate is plain retrieval.
        let one = FitConfig { candidates: 1, ..cfg };
        let (a, _) = chooser.choose(&bank, &input, &one, None);
        let (b, _) = retrieve(&bank, &input, &mut query, &mut tokens).unwrap().unwrap();
        assert_eq!(a, b);
    }
    assert!(changed > 0, "the fit never chose another than the nearest mask");
}

/// The medoid choice (pines) is, of the nearest masks, the sample whose
/// decoded graph's edge endpoints lie nearest the others' by their masks'
/// IoU⁸ — worked out here from the graphs, not the streams.
#[test]
fn the_medoid_choice_is_the_shape_nearest_the_others() {
    let category = Category::Pine;
    let bytes = common::bank_bytes(category);
    let bank = Bank::parse(&bytes, Some(category)).unwrap();
    let cfg = FitConfig::for_category(category);
    assert_eq!(cfg.rank, Rank::Medoid);
    let k = cfg.candidates as usize;
    let endpoints = |i: usize| -> Vec<[i32; 3]> {
        let g = procgen3d::bank::graph(&bank, i).unwrap();
        let bins = |v: u16| g.nodes()[v as usize].pos.map(|c| quantize_coord(c) as i32);
        g.edges().iter().flat_map(|e| [bins(e.a), bins(e.b)]).collect()
    };
    let mean_nearest = |a: &[[i32; 3]], b: &[[i32; 3]]| {
        let d = |p: &[i32; 3], q: &[i32; 3]| (0..3).map(|i| (p[i] - q[i]).pow(2)).sum::<i32>();
        a.iter()
            .map(|p| b.iter().map(|q| d(p, q)).min().unwrap() as f64)
            .sum::<f64>()
            / a.len() as f64
    };
    let mut chooser = Chooser::new(&bank);
    let mut query = vec![0u64; words_for(bank.side())];
    let mut changed = 0;
    for seed in 9600..9606 {
        let input = common::image(category, seed);
        let (m, stream) = chooser.choose(&bank, &input, &cfg, None);
        assert_eq!(stream, procgen3d::bank::stream(&bank, m.index));
        reduce_input(&input, bank.side(), &mut query).unwrap();
        let mut near = vec![Match { index: 0, iou: 0.0 }; k];
        assert_eq!(bank.nearest_k(&query, None, &mut near), k);
        let points: Vec<_> = near.iter().map(|c| endpoints(c.index)).collect();
        let risk = |a: usize| -> f64 {
            (0..k)
                .filter(|&b| b != a)
                .map(|b| {
                    (near[b].iou as f64).powi(8)
                        * (mean_nearest(&points[a], &points[b]) + mean_nearest(&points[b], &points[a]))
                })
                .sum()
        };
        let best = (0..k).fold(0, |b, a| if risk(a) < risk(b) { a } else { b });
        assert_eq!(m.index, near[best].index, "seed {seed}");
        changed += usize::from(best != 0);
    }
    assert!(changed > 0, "the medoid was always the nearest mask");
}

/// `Bank::vertex_distance` skips repeated endpoints; its figure is still,
/// to the bit, the one every pair of the decoded graphs' edge endpoints
/// gives — for every category's streams, bridges' cycles included.
#[test]
fn the_vertex_distance_is_the_all_pairs_one() {
    for category in Category::ALL {
        let bytes = common::bank_bytes(category);
        let bank = Bank::parse(&bytes, Some(category)).unwrap();
        let endpoints = |i: usize| -> Vec<[i32; 3]> {
            let g = procgen3d::bank::graph(&bank, i).unwrap();
            let bins = |v: u16| g.nodes()[v as usize].pos.map(|c| quantize_coord(c) as i32);
            g.edges().iter().flat_map(|e| [bins(e.a), bins(e.b)]).collect()
        };
        let mean_nearest = |a: &[[i32; 3]], b: &[[i32; 3]]| -> f32 {
            let d = |p: &[i32; 3], q: &[i32; 3]| (0..3).map(|i| (p[i] - q[i]).pow(2)).sum::<i32>();
            let sum: u64 = a.iter().map(|p| b.iter().map(|q| d(p, q)).min().unwrap() as u64).sum();
            sum as f32 / a.len() as f32
        };
        let points: Vec<_> = (0..8).map(endpoints).collect();
        for a in 0..8 {
            for b in 0..8 {
                let all_pairs = mean_nearest(&points[a], &points[b]) + mean_nearest(&points[b], &points[a]);
                let got = bank.vertex_distance(a, b);
                assert_eq!(got.to_bits(), all_pairs.to_bits(), "{category:?} samples {a} and {b}");
            }
            assert_eq!(bank.vertex_distance(a, a), 0.0);
        }
    }
}

/// A bank sample decoded in place (`Bank::graph_into`, what the fitted
/// choice scores) is the graph the stream's decoder gives.
#[test]
fn a_sample_decoded_in_place_is_the_detokenised_graph() {
    for category in Category::ALL {
        let bytes = common::bank_bytes(category);
        let bank = Bank::parse(&bytes, Some(category)).unwrap();
        let mut graph = Box::new(ProcGraph::new(category));
        for i in 0..bank.len() {
            bank.graph_into(i, &mut *graph).unwrap();
            assert_eq!(
                *graph,
                *procgen3d::bank::graph(&bank, i).unwrap(),
                "{category:?} sample {i}"
            );
        }
    }
}

/// A bank built in the other order (`bank --order`, for a model trained in
/// it) holds the same masks, and each sample's stream in that order.
#[test]
fn a_bank_in_the_other_order_holds_the_same_masks() {
    use procgen3d_core::tokens::Order;
    let (category, n) = (Category::Tree, 6);
    let dfs_bytes = procgen3d::bank::build(category, n, 32).unwrap();
    let bfs_bytes = procgen3d::bank::build_in(category, n, 32, Order::Bfs).unwrap();
    let (dfs, bfs) = (
        Bank::parse(&dfs_bytes, Some(category)).unwrap(),
        Bank::parse(&bfs_bytes, Some(category)).unwrap(),
    );
    assert_eq!(bfs.len(), n);
    let mut differ = 0;
    for i in 0..n {
        for w in 0..words_for(32) {
            assert_eq!(dfs.mask_word(i, w), bfs.mask_word(i, w), "sample {i}");
        }
        let graph = procgen3d::generators::sample(category, i as u64).unwrap();
        let stream = procgen3d::token_io::tokenize(&graph, Order::Bfs).unwrap();
        let stored: Vec<Token> = bfs.tokens(i).iter().map(|&t| t as Token).collect();
        assert_eq!(stored, stream, "sample {i}");
        differ += usize::from(bfs.tokens(i) != dfs.tokens(i));
    }
    assert!(differ > 0);
}

/// With a family and one candidate, the neighbour is the nearest mask among
/// the bank samples of that family (and plain retrieval when the bank has
/// none of it); with the shipped medoid of eight, a sample of it.
#[test]
fn the_neighbour_of_a_family_is_its_nearest_mask() {
    let category = Category::Cactus;
    let bytes = procgen3d::bank::build(category, 60, 32).unwrap();
    let bank = Bank::parse(&bytes, Some(category)).unwrap();
    // The nearest mask of the family: one candidate (the shipped eight are
    // ranked by their medoid, the test above; here they must be of it).
    let shipped = FitConfig::for_category(category);
    let cfg = FitConfig {
        candidates: 1,
        ..shipped
    };
    assert!(cfg.family && cfg.chooses_neighbour());
    let families: Vec<Family> = (0..bank.len())
        .map(|i| Family::of(&*procgen3d::bank::graph(&bank, i).unwrap()))
        .collect();
    let mut chooser = Chooser::new(&bank);
    let mut query = vec![0u64; words_for(bank.side())];
    let mut moved = 0;
    for seed in 9600..9604 {
        let input = common::image(category, seed);
        reduce_input(&input, bank.side(), &mut query).unwrap();
        let mut all = vec![Match { index: 0, iou: 0.0 }; 16];
        bank.nearest_k(&query, None, &mut all);
        let nearest = all[0];
        for family in [Family::Columnar, Family::Globular, Family::PricklyPear] {
            assert!(families.contains(&family), "the test bank lacks {family:?}");
            // By hand: the best IoU of the family, the lower index on ties.
            let want = (0..bank.len())
                .filter(|&i| families[i] == family)
                .max_by(|&a, &b| {
                    let iou = |i: usize| {
                        let (mut inter, mut union) = (0u32, 0u32);
                        for (w, q) in query.iter().enumerate() {
                            inter += (bank.mask_word(i, w) & q).count_ones();
                            union += (bank.mask_word(i, w) | q).count_ones();
                        }
                        inter as f64 / union.max(1) as f64
                    };
                    iou(a).total_cmp(&iou(b)).then(b.cmp(&a))
                })
                .unwrap();
            let (m, stream) = chooser.choose(&bank, &input, &cfg, Some(family));
            assert_eq!(m.index, want, "seed {seed}, {family:?}");
            assert_eq!(stream, procgen3d::bank::stream(&bank, m.index));
            moved += usize::from(m.index != nearest.index);
            let (medoid, _) = chooser.choose(&bank, &input, &shipped, Some(family));
            assert_eq!(families[medoid.index], family, "seed {seed}");
        }
        // A family the bank lacks: the nearest mask.
        let (m, _) = chooser.choose(&bank, &input, &cfg, Some(Family::Single));
        assert_eq!(m, nearest);
    }
    assert!(moved > 0);
}

#[test]
fn the_medoid_on_two_threads_is_the_medoid_on_one() {
    // Pines and cacti choose the medoid (cacti of the prior's family, which
    // `neighbour_on` asks a model for).
    for category in [Category::Pine, Category::Cactus] {
        let bytes = common::bank_bytes(category);
        let bank = Bank::parse(&bytes, Some(category)).unwrap();
        let cfg = FitConfig::for_category(category);
        assert_eq!(cfg.rank, Rank::Medoid, "{category:?}");
        let model_bytes = common::random_model_bytes(category, common::small(48), 5);
        let model = Model::load(&model_bytes, Some(category)).unwrap();
        let method = Method::Mcts(MctsConfig::for_category(category));
        let mut query = vec![0u64; words_for(bank.side())];
        let mut chosen = Vec::new();
        for seed in 9600..9606 {
            let input = common::image(category, seed);
            reduce_input(&input, bank.side(), &mut query).unwrap();
            let mut near = [Match { index: 0, iou: 0.0 }; 16];
            let found = bank.nearest_k(&query, None, &mut near);
            for n in [found, 5, 2, 1, 0] {
                let want = bank.medoid(&near[..n]);
                assert_eq!(
                    medoid_on_two_threads(&bank, &near[..n]).unwrap(),
                    want,
                    "{category:?} {seed}, {n}"
                );
            }
            // Every pair dealt out to three parts: the distances of one.
            let (mut one, mut three) = ([0.0f32; MAX_PAIRS], [0.0f32; MAX_PAIRS]);
            bank.pair_distances(&near[..found], 0, 1, &mut one);
            for part in 0..3 {
                bank.pair_distances(&near[..found], part, 3, &mut three);
            }
            assert_eq!(one, three, "{category:?} {seed}");
            // And the whole neighbour, as `reconstruct` chooses it.
            let alone = neighbour_on(&model, Some(&bank), &input, &method, Some(&cfg), 1).unwrap();
            let both = neighbour_on(&model, Some(&bank), &input, &method, Some(&cfg), 2).unwrap();
            assert_eq!(alone, both, "{category:?} {seed}");
            chosen.push(alone);
        }
        // The pictures do not all choose one sample.
        assert!(chosen.iter().any(|c| *c != chosen[0]), "{category:?}");
    }
}
