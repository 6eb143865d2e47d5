//! Graph files: JSON in the schema of DESIGN §11, and postcard blobs (the
//! form the firmware embeds).
//!
//! ```json
//! {"category": "bridge",
//!  "nodes": [{"pos": [x, y, z], "radius": r, "type": "deck"}],
//!  "edges": [{"a": 0, "b": 1, "force": "tension", "type": "hanger", "cem": "trail"}],
//!  "meta": {}}
//! ```
//!
//! `radius` is required for cacti and optional elsewhere (a decoding hint the
//! tokens do not carry); `type`, `force` and `cem` are required for bridges
//! and refused elsewhere. Unknown fields are refused so that typos surface.
//! Every error names the file and the field (`nodes[3].pos`).

use std::fmt;
use std::path::Path;

use anyhow::{Context, Result};
use procgen3d_core::graph::{
    Category, CemType, Edge, EdgeType, ForceSign, Node, NodeType, ProcGraph, MAX_EDGES, MAX_NODES,
};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// A graph with the free-form `meta` object of its file.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphFile {
    /// The graph, boxed (it has fixed capacity and is about 20 KB).
    pub graph: Box<ProcGraph>,
    /// Provenance and other notes (`seed`, `generator`, …); kept as read.
    pub meta: Map<String, Value>,
}

impl GraphFile {
    /// A graph with empty `meta`.
    pub fn new(graph: Box<ProcGraph>) -> Self {
        GraphFile {
            graph,
            meta: Map::new(),
        }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GraphDoc {
    category: String,
    nodes: Vec<NodeDoc>,
    edges: Vec<EdgeDoc>,
    #[serde(default, skip_serializing_if = "Map::is_empty")]
    meta: Map<String, Value>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeDoc {
    pos: [f32; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    radius: Option<f32>,
    #[serde(rename = "type", default, skip_serializing_if = "Option::is_none")]
    kind: Option<String>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct EdgeDoc {
    a: u32,
    b: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    force: Option<String>,
    #[serde(rename = "type", default, skip_serializing_if = "Option::is_none")]
    kind: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cem: Option<String>,
}

/// A problem with one field of a graph document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Path of the field, e.g. `nodes[3].radius`; empty for the whole document.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "field `{}`: {}", self.field, self.message)
        }
    }
}

impl std::error::Error for FieldError {}

fn field_err(field: impl Into<String>, message: impl Into<String>) -> FieldError {
    FieldError {
        field: field.into(),
        message: message.into(),
    }
}

/// Parses graph JSON. Structural errors (types, missing fields) and semantic
/// ones (unknown category, missing radius, edge to a missing vertex, non-finite
/// value, capacity) all come back as a [`FieldError`].
pub fn parse_graph_json(json: &str) -> std::result::Result<GraphFile, FieldError> {
    let de = &mut serde_json::Deserializer::from_str(json);
    let doc: GraphDoc = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." { String::new() } else { path };
        field_err(field, e.into_inner().to_string())
    })?;
    doc_to_graph(doc)
}

fn doc_to_graph(doc: GraphDoc) -> std::result::Result<GraphFile, FieldError> {
    let names: Vec<&str> = Category::ALL.iter().map(|c| c.name()).collect();
    let category = Category::from_name(&doc.category).ok_or_else(|| {
        field_err(
            "category",
            format!(
                "unknown category `{}` (expected one of {})",
                doc.category,
                names.join(", ")
            ),
        )
    })?;
    let schema = category.schema();
    let mut graph = Box::new(ProcGraph::new(category));
    if doc.nodes.len() > MAX_NODES {
        return Err(field_err(
            "nodes",
            format!("{} vertices exceed the capacity of {MAX_NODES}", doc.nodes.len()),
        ));
    }
    if doc.edges.len() > MAX_EDGES {
        return Err(field_err(
            "edges",
            format!("{} edges exceed the capacity of {MAX_EDGES}", doc.edges.len()),
        ));
    }
    for (i, n) in doc.nodes.iter().enumerate() {
        let at = |f: &str| format!("nodes[{i}].{f}");
        if n.pos.iter().any(|v| !v.is_finite()) {
            return Err(field_err(
                at("pos"),
                "coordinates must be finite numbers within f32 range",
            ));
        }
        let radius = match n.radius {
            Some(r) if !r.is_finite() || r < 0.0 => {
                return Err(field_err(at("radius"), "must be a finite number >= 0"));
            }
            Some(r) => r,
            None if schema.has_radius() => {
                return Err(field_err(
                    at("radius"),
                    format!("missing: {} vertices need a radius", category.name()),
                ));
            }
            None => 0.0,
        };
        let kind = match (&n.kind, schema.has_node_type()) {
            (Some(name), true) => NodeType::from_name(name).ok_or_else(|| {
                field_err(
                    at("type"),
                    format!(
                        "unknown vertex type `{name}` (expected one of {})",
                        list(NodeType::ALL.iter().map(|t| t.name()))
                    ),
                )
            })? as u8,
            (None, true) => {
                return Err(field_err(
                    at("type"),
                    format!("missing: {} vertices need a type", category.name()),
                ))
            }
            (Some(_), false) => {
                return Err(field_err(
                    at("type"),
                    format!("{} vertices have no type", category.name()),
                ))
            }
            (None, false) => 0,
        };
        graph
            .push_node(Node {
                pos: n.pos,
                radius,
                kind,
            })
            .map_err(|e| field_err("nodes", e.to_string()))?;
    }
    let n_nodes = doc.nodes.len() as u32;
    for (i, e) in doc.edges.iter().enumerate() {
        let at = |f: &str| format!("edges[{i}].{f}");
        for (name, v) in [("a", e.a), ("b", e.b)] {
            if v >= n_nodes {
                return Err(field_err(
                    at(name),
                    format!("vertex {v} does not exist (the graph has {n_nodes})"),
                ));
            }
        }
        if e.a == e.b {
            return Err(field_err(at("b"), "an edge must join two different vertices"));
        }
        let mut edge = Edge {
            a: e.a as u16,
            b: e.b as u16,
            ..Edge::default()
        };
        if category.schema().has_edge_attrs() {
            edge.force = class(
                &at("force"),
                &e.force,
                ForceSign::from_name,
                ForceSign::ALL.iter().map(|t| t.name()),
            )? as u8;
            edge.kind = class(
                &at("type"),
                &e.kind,
                EdgeType::from_name,
                EdgeType::ALL.iter().map(|t| t.name()),
            )? as u8;
            edge.cem = class(
                &at("cem"),
                &e.cem,
                CemType::from_name,
                CemType::ALL.iter().map(|t| t.name()),
            )? as u8;
        } else {
            for (name, v) in [("force", &e.force), ("type", &e.kind), ("cem", &e.cem)] {
                if v.is_some() {
                    return Err(field_err(at(name), format!("{} edges have no {name}", category.name())));
                }
            }
        }
        graph.push_edge(edge).map_err(|e| field_err("edges", e.to_string()))?;
    }
    Ok(GraphFile { graph, meta: doc.meta })
}

fn class<T>(
    field: &str,
    value: &Option<String>,
    parse: fn(&str) -> Option<T>,
    names: impl Iterator<Item = &'static str>,
) -> std::result::Result<T, FieldError> {
    let Some(name) = value else {
        return Err(field_err(field, "missing: bridge edges need it"));
    };
    parse(name).ok_or_else(|| {
        field_err(
            field,
            format!("unknown value `{name}` (expected one of {})", list(names)),
        )
    })
}

fn list(names: impl Iterator<Item = &'static str>) -> String {
    names.collect::<Vec<_>>().join(", ")
}

/// The JSON document of a graph (pretty-printed, trailing newline).
pub fn graph_to_json(file: &GraphFile) -> String {
    let g = &file.graph;
    let schema = g.schema();
    let bridge = schema.has_edge_attrs();
    let doc = GraphDoc {
        category: g.category().name().to_string(),
        nodes: g
            .nodes()
            .iter()
            .map(|n| NodeDoc {
                pos: n.pos,
                radius: (schema.has_radius() || n.radius != 0.0).then_some(n.radius),
                kind: schema
                    .has_node_type()
                    .then(|| NodeType::from_index(n.kind).map_or("?", NodeType::name).to_string()),
            })
            .collect(),
        edges: g
            .edges()
            .iter()
            .map(|e| EdgeDoc {
                a: e.a as u32,
                b: e.b as u32,
                force: bridge.then(|| ForceSign::from_index(e.force).map_or("?", ForceSign::name).to_string()),
                kind: bridge.then(|| EdgeType::from_index(e.kind).map_or("?", EdgeType::name).to_string()),
                cem: bridge.then(|| CemType::from_index(e.cem).map_or("?", CemType::name).to_string()),
            })
            .collect(),
        meta: file.meta.clone(),
    };
    // Serialising plain data with string keys cannot fail.
    let mut s = serde_json::to_string_pretty(&doc).unwrap_or_default();
    s.push('\n');
    s
}

/// Reads a graph JSON file; errors name the file and the field.
pub fn read_graph(path: &Path) -> Result<GraphFile> {
    let json = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    parse_graph_json(&json).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Writes a graph JSON file atomically.
pub fn write_graph(path: &Path, file: &GraphFile) -> Result<()> {
    crate::fsio::write_atomic(path, graph_to_json(file).as_bytes())
}

/// The postcard bytes of a graph, as the firmware embeds them.
pub fn graph_to_postcard(graph: &ProcGraph) -> Vec<u8> {
    // Serialising into a Vec cannot fail for plain data.
    postcard::to_stdvec(graph).unwrap_or_default()
}

/// Reads postcard bytes back into a graph.
pub fn graph_from_postcard(bytes: &[u8]) -> Result<Box<ProcGraph>> {
    let g: ProcGraph = postcard::from_bytes(bytes).context("not a postcard graph")?;
    Ok(Box::new(g))
}
