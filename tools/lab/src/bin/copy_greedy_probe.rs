//! Probe: the decode without search that copies its neighbour unless the
//! prior disagrees. At each edge the prior's greedy edge (slot by slot, the
//! most likely legal token) and the neighbour's next edge the grammar
//! allows are scored by the prior (the sum of their slots' log-probabilities
//! among the legal tokens); the neighbour's is taken unless the greedy
//! edge is more likely by more than a margin (nats). Margin ∞: the
//! neighbour whole, then the prior. The neighbour is the shipped one
//! (`neighbour_on`, as `reconstruct --mcts` chooses it).
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin copy_greedy_probe -- CATEGORY FIRST_SEED SEEDS`
//! (CD² ×10³ over 4,000 surface samples each side, and the core
//! silhouette's IoU with the input mask; seeds outside the bank).
use anyhow::{anyhow, Result};
use procgen3d::nn::OwnedWorkspace;
use procgen3d::reconstruct::{mcts_config, neighbour_on, OwnedSearch};
use procgen3d_core::fit::{fit, FitConfig};
use procgen3d_core::graph::ProcGraph;
use procgen3d_core::model::{Decoder, Model};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_core::sample::MAX_OUTPUTS;
use procgen3d_core::tokens::builder::{append_edge, edge_allowed, edge_legal, eos_legal, fill_mask};
use procgen3d_core::tokens::grammar::slot_range;
use procgen3d_core::tokens::{Token, MAX_TOKENS_PER_EDGE};
use procgen3d_lab::{seed_args, shipped_bank, shipped_model, Picture, Tally};

/// Log-softmax of `logits[i]` among the legal entries.
fn log_prob(logits: &[f32], legal: &[bool], i: usize) -> f64 {
    let max = logits
        .iter()
        .zip(legal)
        .filter(|(_, &ok)| ok)
        .map(|(&l, _)| l as f64)
        .fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = logits
        .iter()
        .zip(legal)
        .filter(|(_, &ok)| ok)
        .map(|(&l, _)| (l as f64 - max).exp())
        .sum();
    logits[i] as f64 - max - sum.ln()
}

/// One edge scored slot by slot: with `fixed`, those tokens; otherwise the
/// most likely legal token at each slot (`None` for `<EOS>` at slot 0).
fn score(
    decoder: &mut Decoder<'_, '_>,
    graph: &ProcGraph,
    fixed: Option<&[Token]>,
) -> Result<(Option<[Token; MAX_TOKENS_PER_EDGE]>, f64)> {
    let schema = graph.category().schema();
    let p = schema.tokens_per_edge();
    let mut tokens = [0 as Token; MAX_TOKENS_PER_EDGE];
    let mut logits = [0.0f32; MAX_OUTPUTS];
    let mut legal = [false; MAX_OUTPUTS];
    let mut total = 0.0;
    for j in 0..p {
        let range = slot_range(schema, j).ok_or_else(|| anyhow!("slot"))?;
        let size = (range.end - range.start) as usize;
        let outputs = decoder
            .slot_logits(j, &tokens[..j], &mut logits)
            .map_err(|e| anyhow!("{e}"))?;
        legal[..outputs].fill(false);
        fill_mask(graph, &tokens[..j], j, &mut legal[..size]);
        if j == 0 {
            legal[size] = eos_legal(graph);
        }
        let i = match fixed {
            Some(f) => (f[j] - range.start) as usize,
            None => (0..outputs)
                .filter(|&i| legal[i])
                .max_by(|&a, &b| logits[a].total_cmp(&logits[b]).then(b.cmp(&a)))
                .ok_or_else(|| anyhow!("stuck"))?,
        };
        if !legal[i] {
            return Ok((None, f64::NEG_INFINITY));
        }
        total += log_prob(&logits[..outputs], &legal[..outputs], i);
        if j == 0 && i == size {
            return Ok((None, total));
        }
        tokens[j] = range.start + i as Token;
    }
    Ok((Some(tokens), total))
}

/// The copying greedy decode with `margin` (module docs).
fn decode(
    decoder: &mut Decoder<'_, '_>,
    input: &[u8],
    neighbour: &[Token],
    graph: &mut ProcGraph,
    margin: f64,
) -> Result<u32> {
    graph.reset(graph.category());
    decoder.encode(input, neighbour).map_err(|e| anyhow!("{e}"))?;
    let p = graph.category().schema().tokens_per_edge();
    let (mut k, mut copies) = (0usize, 0u32);
    loop {
        if decoder.room() == 0 || !edge_legal(graph) {
            return Ok(copies);
        }
        // The neighbour's next edge the grammar allows.
        let mut copy = None;
        while let Some(e) = neighbour.get(k * (p + 1)..).and_then(|s| s.get(..p)) {
            if edge_allowed(graph, e) {
                copy = Some(e);
                break;
            }
            k += 1;
        }
        let (greedy, g) = score(decoder, graph, None)?;
        let chosen = match copy {
            Some(c) => {
                let (_, lc) = score(decoder, graph, Some(c))?;
                if lc >= g - margin {
                    k += 1;
                    copies += 1;
                    let mut t = [0 as Token; MAX_TOKENS_PER_EDGE];
                    t[..p].copy_from_slice(c);
                    Some(t)
                } else {
                    greedy
                }
            }
            None => greedy,
        };
        let Some(t) = chosen else { return Ok(copies) };
        let (nodes, edges) = (graph.nodes().len(), graph.edges().len());
        if append_edge(graph, &t[..p]).is_err() || decoder.push_edge(&t[..p]).is_err() {
            graph.truncate(nodes, edges);
            return Ok(copies);
        }
    }
}

fn main() -> Result<()> {
    let (category, first, seeds, _) = seed_args("copy_greedy_probe CATEGORY FIRST_SEED SEEDS", 0)?;
    let bank_bytes = shipped_bank(category)?;
    let bank = bank_bytes.parse(category)?;
    let model_bytes = shipped_model(category)?;
    let model = Model::load(&model_bytes, Some(category)).map_err(|e| anyhow!("{e}"))?;
    let method = Method::Mcts(mcts_config(category));
    let cfg = FitConfig::for_category(category);
    let margins = [0.0f64, 1.0, 2.0, 4.0, 8.0, f64::INFINITY];
    let mut cds = Tally::new(margins.len() + 2, 0);
    let mut ious = vec![0.0f64; margins.len() + 2];
    let mut ws = OwnedWorkspace::new(model.config(), category);
    let mut decoder = Decoder::new(&model, ws.view(), Kernel::detect()).map_err(|e| anyhow!("{e}"))?;
    let mut search = OwnedSearch::new(2);
    let mut graph = Box::new(ProcGraph::new(category));
    for seed in first..first + seeds {
        let pic = Picture::of(category, seed)?;
        let input = pic.input.clone();
        let cd = |g: &ProcGraph| pic.cd(g);
        let mut iou = |g: &ProcGraph| -> Result<f64> {
            let mut g = g.clone();
            Ok(fit(&input, &mut g, &FitConfig::OFF, &mut search.view())
                .map_err(|e| anyhow!("{e}"))?
                .iou_before as f64)
        };
        let neighbour = neighbour_on(&model, Some(&bank), &input, &method, Some(&cfg), 1)?;
        let nearest = procgen3d::bank::nearest(&bank, &input, None).ok_or_else(|| anyhow!("empty bank"))?;
        let nearest = procgen3d::bank::graph(&bank, nearest.index)?;
        let mut row = vec![cd(&nearest)];
        let mut row_iou = vec![iou(&nearest)?];
        // The plain greedy decode: margin −∞.
        let mut line = String::new();
        for &m in std::iter::once(&f64::NEG_INFINITY).chain(&margins) {
            let copies = decode(&mut decoder, &input, &neighbour, &mut graph, m)?;
            row.push(cd(&graph));
            row_iou.push(iou(&graph)?);
            line += &format!(" {copies}/{}", graph.edges().len());
        }
        println!("{seed}: copies{line}");
        for (t, v) in ious.iter_mut().zip(&row_iou) {
            *t += v;
        }
        cds.add(seed, &row);
    }
    let names: Vec<String> = ["retrieval (nearest mask)".to_string(), "greedy".to_string()]
        .into_iter()
        .chain(margins.iter().map(|m| format!("copy unless {m} nats less likely")))
        .collect();
    let names: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    cds.print(&names, "retrieval");
    for (n, v) in names.iter().zip(&ious) {
        println!("{n}: IoU {:.3}", v / seeds as f64);
    }
    Ok(())
}
