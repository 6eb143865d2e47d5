//! The hot path never allocates: a counting global allocator watches the
//! decoder encode an image, push edges, compute slot logits and sample, the
//! silhouette rasterizer draw and score, and a whole reconstruction with
//! and without MCTS, and its silhouette fit. Allocations are counted per thread, so tests running
//! side by side do not see each other's.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

mod common;
use common::{random_model_bytes, small};
use procgen3d::nn::OwnedWorkspace;
use procgen3d::reconstruct::OwnedSearch;
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::{Category, ProcGraph, MAX_NODES};
use procgen3d_core::mcts::MctsConfig;
use procgen3d_core::model::config::Config;
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::raster::{Bitmask, Overlap, Silhouette};
use procgen3d_core::reconstruct::{reconstruct, refine, retrieve, Method};
use procgen3d_core::retrieval::Bank;
use procgen3d_core::rng::Rng;
use procgen3d_core::sample::{sample_edge, Drawn, SamplerConfig};
use procgen3d_core::tokens::builder::append_edge;

struct Counting;

thread_local! {
    // `const` initialisation: reading it never allocates.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 64]);
    assert_eq!(allocations() - before, 1);
    drop(v);
}

// SAFETY: forwards to the system allocator unchanged, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // `try_with`: the slot may be gone while a thread shuts down.
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn decoding_and_rasterizing_allocate_nothing() {
    let config = small(64);
    let bytes = random_model_bytes(Category::Cactus, config, 3);
    let image = vec![100u8; 128 * 128 * 4];
    let mut ws = OwnedWorkspace::new(&config, Category::Cactus);
    let mut graph = Box::new(ProcGraph::new(Category::Cactus));
    let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
    let (mut wt, mut wd) = (vec![0u64; Bitmask::words_for(128)], vec![0u64; Bitmask::words_for(128)]);
    let mut rng = Rng::new(1);

    let before = allocations();
    let model = Model::load(&bytes, Some(Category::Cactus)).unwrap();
    let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).unwrap();
    dec.encode_image(&image).unwrap();
    let mut target = Bitmask::new(&mut wt, 128).unwrap();
    target.fill_span(64, 10, 100);
    let mut drawn = Bitmask::new(&mut wd, 128).unwrap();
    let mut reward = 0.0;
    for _ in 0..20 {
        match sample_edge(&mut dec, &graph, &SamplerConfig::SEARCH, &mut rng).unwrap() {
            Drawn::Edge(t) => {
                append_edge(&mut graph, &t[..8]).unwrap();
                dec.push_edge(&t[..8]).unwrap();
                drawer.draw_edge(&graph, graph.edges().len() - 1, &mut drawn);
                reward = Overlap::of(&target, &drawn).reward(0.5);
            }
            Drawn::End(_) => break,
        }
    }
    dec.mark();
    dec.rollback();
    let after = allocations();
    assert_eq!(after - before, 0, "the hot path allocated {} times", after - before);
    assert!(reward.is_finite());
    assert!(!graph.edges().is_empty());
}

/// A retrieval-augmented model too, retrieving its neighbour from a bank
/// inside the counted window.
#[test]
fn reconstruction_with_and_without_search_allocates_nothing() {
    let cases = [
        (Category::Cactus, 0),
        (Category::Tree, 0),
        (Category::Bridge, 0),
        (Category::Cactus, 40),
        (Category::Bridge, 40),
    ];
    for (category, neighbours) in cases {
        let config = Config {
            neighbours,
            ..small(40)
        };
        let bank_bytes = procgen3d::bank::build(category, 6, 32).unwrap();
        let (mut query, mut stream) = (vec![0u64; 256], vec![0u16; 8192]);
        let bytes = random_model_bytes(category, config, 4);
        let mut image = vec![0u8; 128 * 128 * 4];
        for (i, px) in image.chunks_exact_mut(4).enumerate() {
            let (x, y) = (i % 128, i / 128);
            if (50..78).contains(&x) && y > 10 {
                px.copy_from_slice(&[40, 160, 60, 255]);
            }
        }
        let mut ws = OwnedWorkspace::new(&config, category);
        let mut graph = Box::new(ProcGraph::new(category));
        let mut search = OwnedSearch::new(MctsConfig::DEFAULT.nodes as usize).with_states(&config);
        let methods = [
            Method::Prior(SamplerConfig::GREEDY),
            Method::Prior(SamplerConfig::SEARCH),
            Method::Mcts(MctsConfig::DEFAULT),
            Method::Mcts(MctsConfig {
                parts: 2,
                ..MctsConfig::DEFAULT
            }),
            Method::Mcts(MctsConfig {
                batch: 3,
                ..MctsConfig::DEFAULT
            }),
        ];
        let model = Model::load(&bytes, Some(category)).unwrap();
        let mut dec = Decoder::new(&model, ws.view(), Kernel::detect()).unwrap();
        for method in &methods {
            let before = allocations();
            let bank = Bank::parse(&bank_bytes, Some(category)).unwrap();
            let n = match neighbours {
                0 => 0,
                _ => retrieve(&bank, &image, &mut query, &mut stream).unwrap().unwrap().1,
            };
            let mut outcome = reconstruct(
                &mut dec,
                &image,
                &stream[..n],
                &mut graph,
                method,
                3,
                &mut search.view(),
            )
            .unwrap();
            let fit = FitConfig::for_category(category);
            refine(&image, &mut graph, method, &fit, &mut search.view(), &mut outcome).unwrap();
            assert!(outcome.fit.is_some());
            assert_eq!(dec.neighbour_edges() > 0, neighbours > 0);
            let after = allocations();
            assert_eq!(
                after - before,
                0,
                "{category:?} {method:?} allocated {} times",
                after - before
            );
            assert!(outcome.edges > 0 && outcome.reward.is_finite());
        }
    }
}

/// Retrieval allocates nothing either: parsing a bank file, reducing a
/// model input's mask and finding the nearest sample work on borrowed bytes
/// and caller buffers.
#[test]
fn retrieval_allocates_nothing() {
    use procgen3d_core::retrieval::{reduce_input, words_for};
    let bytes = procgen3d::bank::build(Category::Cactus, 8, 32).unwrap();
    let input = common::image(Category::Cactus, 9600);
    let mut query = [0u64; 256];
    let before = allocations();
    let bank = Bank::parse(&bytes, Some(Category::Cactus)).unwrap();
    let words = reduce_input(&input, bank.side(), &mut query).unwrap();
    assert_eq!(words, words_for(32));
    let m = bank.nearest(&query[..words], None).unwrap();
    let mut tokens = [0; 1024];
    let n = bank.copy_tokens(m.index, &mut tokens).unwrap();
    assert_eq!(allocations() - before, 0);
    assert!(n > 0 && m.iou > 0.0);
}
