//! The silhouette fit on two threads (`reconstruct --threads 2`, host
//! `reconstruct::drawer`): the fit after the search and the fits that rank
//! a bridge's candidates give the one-thread graphs and figures, bit for
//! bit, with the second thread drawing trials in every category.

mod common;

use procgen3d::reconstruct::drawer::with_second_drawer;
use procgen3d::reconstruct::OwnedSearch;
use procgen3d_core::fit::{fit, fit_helped, FitConfig};
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::reconstruct::{retrieve_fitted, retrieve_fitted_helped};
use procgen3d_core::retrieval::{reduce_input, words_for, Bank, Match};
use procgen3d_core::tokens::Token;

#[test]
fn the_fit_on_two_threads_is_the_fit_on_one() {
    for category in Category::ALL {
        let bytes = common::bank_bytes(category);
        let bank = Bank::parse(&bytes, Some(category)).unwrap();
        let cfg = FitConfig::for_category(category);
        let mut query = vec![0u64; words_for(bank.side())];
        let mut near = [Match { index: 0, iou: 0.0 }; 2];
        let (mut drawn, mut moves) = (0, 0);
        for seed in 9600..9602 {
            let input = common::image(category, seed);
            reduce_input(&input, bank.side(), &mut query).unwrap();
            bank.nearest_k(&query, None, &mut near);
            // The nearest two samples: far enough off the picture to move.
            for m in near {
                let start = procgen3d::bank::graph(&bank, m.index).unwrap();
                let mut alone = start.clone();
                let want = fit(&input, &mut alone, &cfg, &mut OwnedSearch::new(2).view()).unwrap();
                let mut helped = start.clone();
                let (got, second) = with_second_drawer(&input, |second| {
                    let stats = fit_helped(&input, &mut helped, &cfg, &mut OwnedSearch::new(2).view(), second)?;
                    Ok((stats, second.drawn()))
                })
                .unwrap();
                let what = format!("{category:?} picture {seed}, sample {}", m.index);
                assert_eq!(got, want, "{what}");
                assert_eq!(helped, alone, "{what}");
                assert!(second > 0 && second < want.trials, "{what}: {second} of {want:?}");
                drawn += second;
                moves += want.moves;
            }
        }
        assert!(moves > 0 && drawn > 0, "{category:?}");
    }
}

#[test]
fn a_bridge_chooses_the_same_neighbour_on_two_threads() {
    let category = Category::Bridge;
    let bytes = common::bank_bytes(category);
    let bank = Bank::parse(&bytes, Some(category)).unwrap();
    let cfg = FitConfig::for_category(category);
    assert!(cfg.candidates > 1);
    let mut query = vec![0u64; words_for(bank.side())];
    let mut graph = Box::new(ProcGraph::new(category));
    let mut tokens = vec![0 as Token; 4096];
    for seed in 9600..9604 {
        let input = common::image(category, seed);
        let want = retrieve_fitted(
            &bank,
            &input,
            &mut query,
            &mut graph,
            &cfg,
            None,
            &mut OwnedSearch::new(2).view(),
            &mut tokens,
        )
        .unwrap();
        let (got, second) = with_second_drawer(&input, |second| {
            let (query, graph, tokens) = (&mut query, &mut *graph, &mut tokens);
            let mut owned = OwnedSearch::new(2);
            let buffers = &mut owned.view();
            let got = retrieve_fitted_helped(&bank, &input, query, graph, &cfg, None, buffers, tokens, second)?;
            Ok((got, second.drawn()))
        })
        .unwrap();
        assert_eq!(got, want, "picture {seed}");
        assert!(second > 0, "picture {seed}");
    }
}
