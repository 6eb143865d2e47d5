//! Golden files: the token stream `S(G)` of every bundled example graph in
//! both orders, and the postcard bytes the firmware embeds.

use procgen3d::graph_io::{graph_to_postcard, read_graph};
use procgen3d::token_io::{stream_to_text, tokenize};
use procgen3d_core::graph::Category;
use procgen3d_core::tokens::{Order, Vocab};
use procgen3d_tests::{check_golden, example_graph};

#[test]
fn token_streams_of_the_examples() {
    for category in Category::ALL {
        let file = read_graph(&example_graph(category)).unwrap();
        for order in [Order::Dfs, Order::Bfs] {
            let stream = tokenize(&file.graph, order).unwrap();
            let text = stream_to_text(&Vocab::of_category(category), &stream);
            check_golden(
                &format!("tests/golden/{}.{}.tokens", category.name(), order.name()),
                text.as_bytes(),
            );
        }
    }
}

#[test]
fn firmware_assets_match_the_examples() {
    for category in Category::ALL {
        let file = read_graph(&example_graph(category)).unwrap();
        check_golden(
            &format!("firmware-sim/assets/{}.postcard", category.name()),
            &graph_to_postcard(&file.graph),
        );
    }
}
