//! Probe: how a copy-head prior's greedy decode lines up with the
//! neighbour it reads. Per picture, the decoded stream against the
//! neighbour's: how many edges equal the neighbour's edge of the same
//! index, of an index up to 4 away, or any of its edges, and where the
//! first unequal edge falls. A decode that copies a run of edges and then
//! drifts by an insertion shows equal edges at an offset after the drift.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin align_probe -- CATEGORY FIRST_SEED SEEDS MODEL`
use anyhow::{anyhow, Result};
use procgen3d::nn::OwnedWorkspace;
use procgen3d::reconstruct::{mcts_config, neighbour_on};
use procgen3d_core::fit::FitConfig;
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::{take_edge, Method};
use procgen3d_core::rng::Rng;
use procgen3d_core::sample::SamplerConfig;
use procgen3d_core::sample::{sample_edge, Drawn};
use procgen3d_core::tokens::Token;
use procgen3d_lab::{seed_args, shipped_bank, Picture};

/// The greedy decode as `reconstruct` runs it, keeping the stream of
/// edges it takes (each edge's tokens and a separator).
fn decode(
    decoder: &mut Decoder<'_, '_>,
    input: &[u8],
    neighbour: &[Token],
    graph: &mut ProcGraph,
) -> Result<Vec<Token>> {
    let category = graph.category();
    graph.reset(category);
    decoder.encode(input, neighbour).map_err(|e| anyhow!("{e}"))?;
    let p = category.schema().tokens_per_edge();
    let mut rng = Rng::new(0);
    let mut out = Vec::new();
    loop {
        let tokens = match sample_edge(decoder, graph, &SamplerConfig::GREEDY, &mut rng).map_err(|e| anyhow!("{e}"))? {
            Drawn::Edge(t) => t,
            Drawn::End(_) => return Ok(out),
        };
        if !take_edge(decoder, graph, &tokens[..p], None) {
            return Ok(out);
        }
        out.extend_from_slice(&tokens[..p]);
        out.push(0);
    }
}

fn main() -> Result<()> {
    let (category, first, seeds, rest) = seed_args("align_probe CATEGORY FIRST_SEED SEEDS MODEL", 1)?;
    let bank_bytes = shipped_bank(category)?;
    let bank = bank_bytes.parse(category)?;
    let model_bytes = std::fs::read(&rest[0])?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let method = Method::Mcts(mcts_config(category));
    let cfg = FitConfig::for_category(category);
    let mut ws = OwnedWorkspace::new(model.config(), category);
    let mut decoder = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(|e| anyhow!("{e}"))?;
    let mut graph = Box::new(ProcGraph::new(category));
    let p = category.schema().tokens_per_edge();
    let mut tot = [0usize; 6];
    for seed in first..first + seeds {
        let pic = Picture::of(category, seed)?;
        let neighbour = neighbour_on(&model, Some(&bank), &pic.input, &method, Some(&cfg), 1)?;
        let ours = decode(&mut decoder, &pic.input, &neighbour, &mut graph)?;
        let edges = |s: &[Token]| -> Vec<Vec<Token>> {
            s.chunks(p + 1)
                .filter(|c| c.len() > p)
                .map(|c| c[..p].to_vec())
                .collect()
        };
        let (a, b) = (edges(&ours), edges(&neighbour));
        let same = a.iter().enumerate().filter(|(i, e)| b.get(*i) == Some(e)).count();
        let near = a
            .iter()
            .enumerate()
            .filter(|(i, e)| (i.saturating_sub(4)..(i + 5).min(b.len())).any(|j| &b[j] == *e))
            .count();
        let any = a.iter().filter(|e| b.contains(e)).count();
        let first_diff = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
        println!(
            "{seed}: ours {} nb {} same {same} within4 {near} any {any} first_diff {first_diff}",
            a.len(),
            b.len()
        );
        for (t, v) in tot.iter_mut().zip([a.len(), b.len(), same, near, any, first_diff]) {
            *t += v;
        }
    }
    println!(
        "total: ours {} nb {} same {} within4 {} any {} first_diff {}",
        tot[0], tot[1], tot[2], tot[3], tot[4], tot[5]
    );
    Ok(())
}
