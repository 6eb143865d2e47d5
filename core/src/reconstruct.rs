//! Image in, graph out: the entry point that binds a model, its workspace
//! and a graph buffer and decodes a procedural graph for one input picture.
//! This is the search-free path (greedy or sampled prior); MCTS builds on it.
//! Nothing allocates; every failure is a [`ModelError`] or a graph error.

use crate::graph::Graph;
use crate::model::{Decoder, ModelError};
use crate::rng::Rng;
use crate::sample::{sample_edge, Drawn, SamplerConfig};
use crate::tokens::builder::append_edge;

/// Decodes a graph for `image` (128×128×4, see
/// [`Decoder::encode_image`]) into `graph` (cleared first), drawing each
/// edge with `cfg`. Stops at `<EOS>`, at the model's edge limit, or when the
/// graph's capacity is reached. Returns the number of edges.
pub fn decode_graph<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    image: &[u8],
    graph: &mut Graph<N, M>,
    cfg: &SamplerConfig,
    seed: u64,
) -> Result<usize, ModelError> {
    let category = graph.category();
    graph.reset(category);
    decoder.encode_image(image)?;
    let p = category.schema().tokens_per_edge();
    let mut rng = Rng::new(seed);
    while let Drawn::Edge(tokens) = sample_edge(decoder, graph, cfg, &mut rng)? {
        if append_edge(graph, &tokens[..p]).is_err() || decoder.push_edge(&tokens[..p]).is_err() {
            break;
        }
    }
    Ok(graph.edges().len())
}
