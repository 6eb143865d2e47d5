//! Generating an asset with the library: a procedural generator makes a
//! graph, the mesh decoder turns it into a mesh, the exporter writes it, and
//! the tokeniser gives the edge sequence a model would predict for it.
//!
//! ```sh
//! cargo run --release -p procgen3d --example generate -- pine 7 pine.glb
//! ```

use std::path::PathBuf;

use anyhow::{anyhow, Result};
use procgen3d::generators;
use procgen3d::graph_io::{write_graph, GraphFile};
use procgen3d::mesh::{decode, export::write_mesh, DecodeOptions};
use procgen3d::token_io::tokenize;
use procgen3d_core::graph::Category;

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "tree".into());
    let category = Category::from_name(&name).ok_or_else(|| anyhow!("no category `{name}`"))?;
    let seed: u64 = args.next().map_or(Ok(0), |s| s.parse())?;
    let out = PathBuf::from(args.next().unwrap_or_else(|| format!("{name}.glb")));

    // The category's generator: the same seed gives the same graph.
    let graph = generators::sample(category, seed)?;
    // Its token sequence S(G), in the category's order.
    let tokens = tokenize(&graph, category.default_order())?;
    // The mesh (bark, leaves, needles, deck slabs … by category), exported.
    let mesh = decode(&graph, &DecodeOptions::auto());
    write_mesh(&out, &mesh)?;
    write_graph(&out.with_extension("json"), &GraphFile::new(graph.clone()))?;
    println!(
        "{name} seed {seed}: {} vertices, {} edges, {} tokens, {} triangles -> {}",
        graph.nodes().len(),
        graph.edges().len(),
        tokens.len(),
        mesh.triangle_count(),
        out.display()
    );
    Ok(())
}
