//! The `procgen3d` command line (DESIGN §11). Each subcommand is a thin shell
//! over the library: parse arguments, read inputs, call, write outputs
//! atomically. Errors name the input and exit non-zero.

use std::path::PathBuf;

use anyhow::{anyhow, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use procgen3d_core::graph::Category;
use procgen3d_core::tokens::{Order, Vocab};

use crate::graph_io::{self, GraphFile};
use crate::token_io;

/// Image-to-3D reconstruction through procedural graphs.
#[derive(Debug, Parser)]
#[command(name = "procgen3d", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the token stream S(G) of a graph.
    Tokenize {
        /// Graph JSON file.
        graph: PathBuf,
        /// Edge order (default: dfs for plants, bfs for bridges).
        #[arg(long, value_enum)]
        order: Option<OrderArg>,
        /// Write the stream to this file instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Turn a token stream back into a graph.
    Detokenize {
        /// Token stream in text form (as printed by `tokenize`).
        tokens: PathBuf,
        /// Category of the stream.
        #[arg(long, value_enum)]
        category: CategoryArg,
        /// Output graph JSON file.
        #[arg(long)]
        out: PathBuf,
    },
}

/// `--order` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum OrderArg {
    /// Depth-first.
    Dfs,
    /// Breadth-first.
    Bfs,
}

impl From<OrderArg> for Order {
    fn from(o: OrderArg) -> Order {
        match o {
            OrderArg::Dfs => Order::Dfs,
            OrderArg::Bfs => Order::Bfs,
        }
    }
}

/// `--category` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum CategoryArg {
    /// Cacti.
    Cactus,
    /// Bare trees.
    Tree,
    /// Leafy trees.
    #[value(name = "leafy_tree", alias = "leafy-tree")]
    LeafyTree,
    /// Pine trees.
    Pine,
    /// Bridges.
    Bridge,
}

impl From<CategoryArg> for Category {
    fn from(c: CategoryArg) -> Category {
        match c {
            CategoryArg::Cactus => Category::Cactus,
            CategoryArg::Tree => Category::Tree,
            CategoryArg::LeafyTree => Category::LeafyTree,
            CategoryArg::Pine => Category::Pine,
            CategoryArg::Bridge => Category::Bridge,
        }
    }
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Tokenize { graph, order, out } => {
            let file = graph_io::read_graph(&graph)?;
            let order = order.map_or(file.graph.category().default_order(), Order::from);
            let stream = token_io::tokenize(&file.graph, order).map_err(|e| anyhow!("{}: {e}", graph.display()))?;
            let text = token_io::stream_to_text(&Vocab::of(file.graph.schema()), &stream);
            match out {
                Some(path) => crate::fsio::write_atomic(&path, text.as_bytes())?,
                None => print!("{text}"),
            }
            Ok(())
        }
        Command::Detokenize { tokens, category, out } => {
            let category = Category::from(category);
            let stream = token_io::read_stream(&Vocab::of_category(category), &tokens)?;
            let graph = token_io::detokenize(category, &stream).map_err(|e| anyhow!("{}: {e}", tokens.display()))?;
            graph_io::write_graph(&out, &GraphFile::new(graph)).context("detokenize")
        }
    }
}
