//! Graph ⇄ stream conversion over fixed scratch.
//!
//! **Encoding** quantises every vertex to its [`Key`]; vertices with equal
//! keys become one (the first by index stands for all), and edges that become
//! self-loops or repeat a pair are dropped, so encoding is a projection:
//! `encode(decode(encode(G))) == encode(G)`. Edges are then emitted in
//! traversal order from the root:
//!
//! * plants: the lowest vertex (smallest y bin, then x, z);
//! * bridges: the leftmost support (bearing, abutment or anchor; smallest x
//!   bin, then y, z), or the leftmost vertex if none is a support.
//!
//! At each vertex `u` the unemitted edges are taken in a fixed child order:
//! by the size of the branch behind the neighbour (vertices reachable from it
//! without passing through `u`; for trees, exactly its subtree size), smaller
//! first, so side branches close before the main axis continues; then by the
//! azimuth of the neighbour around `u` (angle of (dx, dz) from +x towards +z,
//! compared exactly on integer bins); then by key. Every rule reads only
//! quantised data, so a decoded graph encodes to the same stream. An edge is
//! emitted as `(u, v)` with `u` the vertex the traversal stands on, so every
//! edge after the first starts at a vertex an earlier edge reached.
//!
//! **Decoding** reads the stream slot by slot against the grammar, merges
//! endpoints with equal keys into one vertex (first appearance gives the
//! index), and checks that the result is connected.

use core::cmp::Ordering;

use super::{class_token, grammar, Order, Token, Vocab, MAX_TOKENS_PER_EDGE};
use crate::error::{Capacity, Error, Result};
use crate::graph::{Attr, Category, Edge, Graph, Key, Node, NodeType, Schema};

/// One half-edge in the adjacency table.
#[derive(Clone, Copy, Default)]
struct Half {
    /// Neighbour (a representative vertex).
    to: u16,
    /// Index of the edge in the graph.
    edge: u16,
    /// Branch size behind `to`, filled when the owner is expanded.
    branch: u16,
}

/// Scratch for encoding and decoding graphs of capacity `N` vertices and `M`
/// edges: keys, an adjacency table and traversal state, about
/// `12·N + 14·M` bytes. Build one (it is `const`), keep it, reuse it; no call
/// allocates.
pub struct Codec<const N: usize, const M: usize> {
    keys: [Key; N],
    /// Representative of each vertex: the first vertex with the same key.
    rep: [u16; N],
    start: [u16; N],
    degree: [u16; N],
    /// Two half-edges per edge, flattened.
    halves: [[Half; 2]; M],
    emitted: [bool; M],
    /// Vertices the traversal (or connectivity check) has reached.
    visited: [bool; N],
    /// Stamps of the branch counter: `mark[v] == stamp` means counted.
    mark: [u32; N],
    stamp: u32,
    /// Queue of the branch counter and of the connectivity check.
    queue: [u16; N],
    /// DFS stack of (vertex, next adjacency cursor); the BFS order uses the
    /// first field as its queue.
    stack: [(u16, u16); N],
}

impl<const N: usize, const M: usize> Default for Codec<N, M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const M: usize> Codec<N, M> {
    /// Fresh scratch.
    pub const fn new() -> Self {
        const H: Half = Half {
            to: 0,
            edge: 0,
            branch: 0,
        };
        Codec {
            keys: [[0; 4]; N],
            rep: [0; N],
            start: [0; N],
            degree: [0; N],
            halves: [[H; 2]; M],
            emitted: [false; M],
            visited: [false; N],
            mark: [0; N],
            stamp: 0,
            queue: [0; N],
            stack: [(0, 0); N],
        }
    }

    /// Calls `emit` with the `p` tokens of each edge of `graph`, in `order`.
    /// Returns the number of edges emitted.
    pub fn for_each_edge<F>(&mut self, graph: &Graph<N, M>, order: Order, mut emit: F) -> Result<usize>
    where
        F: FnMut(&[Token]) -> Result<()>,
    {
        graph.validate()?;
        let schema = graph.schema();
        self.prepare(graph);
        let root = self.root(graph)?;
        let mut count = 0usize;
        let mut buf = [0 as Token; MAX_TOKENS_PER_EDGE];
        let p = schema.tokens_per_edge();
        let mut on_edge = |codec: &Self, u: u16, v: u16, e: u16| -> Result<()> {
            codec.edge_tokens(schema, graph.edges()[e as usize], u, v, &mut buf);
            count += 1;
            emit(&buf[..p])
        };
        self.emitted[..graph.edges().len()].fill(false);
        self.visited[..graph.nodes().len()].fill(false);
        self.visited[root as usize] = true;
        match order {
            Order::Dfs => {
                self.expand(root);
                self.stack[0] = (root, 0);
                let mut depth = 1usize;
                while depth > 0 {
                    let (u, cursor) = self.stack[depth - 1];
                    if cursor >= self.degree[u as usize] {
                        depth -= 1;
                        continue;
                    }
                    self.stack[depth - 1].1 = cursor + 1;
                    let h = self.half(u, cursor);
                    if self.emitted[h.edge as usize] {
                        continue;
                    }
                    self.emitted[h.edge as usize] = true;
                    on_edge(self, u, h.to, h.edge)?;
                    if !self.visited[h.to as usize] {
                        self.visited[h.to as usize] = true;
                        self.expand(h.to);
                        // Each vertex enters the stack once: depth <= N.
                        self.stack[depth] = (h.to, 0);
                        depth += 1;
                    }
                }
            }
            Order::Bfs => {
                let (mut head, mut tail) = (0usize, 1usize);
                self.stack[0].0 = root;
                while head < tail {
                    let u = self.stack[head].0;
                    head += 1;
                    self.expand(u);
                    for cursor in 0..self.degree[u as usize] {
                        let h = self.half(u, cursor);
                        if self.emitted[h.edge as usize] {
                            continue;
                        }
                        self.emitted[h.edge as usize] = true;
                        on_edge(self, u, h.to, h.edge)?;
                        if !self.visited[h.to as usize] {
                            self.visited[h.to as usize] = true;
                            // Each vertex is queued once: tail <= N.
                            self.stack[tail].0 = h.to;
                            tail += 1;
                        }
                    }
                }
            }
        }
        self.check_reached(graph)?;
        Ok(count)
    }

    /// Writes `S(G) = e1 <&> e2 … e_m <EOS>` into `out`; returns its length.
    pub fn encode(&mut self, graph: &Graph<N, M>, order: Order, out: &mut [Token]) -> Result<usize> {
        let vocab = Vocab::of(graph.schema());
        let mut len = 0usize;
        let full = Error::CapacityExceeded {
            what: Capacity::Tokens,
            limit: out.len() as u32,
        };
        self.for_each_edge(graph, order, |edge| {
            let need = len + usize::from(len > 0) + edge.len();
            if need > out.len() {
                return Err(full);
            }
            if len > 0 {
                out[len] = vocab.sep();
                len += 1;
            }
            out[len..len + edge.len()].copy_from_slice(edge);
            len += edge.len();
            Ok(())
        })?;
        if len >= out.len() {
            return Err(full);
        }
        out[len] = vocab.eos();
        Ok(len + 1)
    }

    /// Reads a stream of `category` into `out` (cleared first). On error `out`
    /// holds what was read so far and should be discarded.
    pub fn decode(&mut self, category: Category, stream: &[Token], out: &mut Graph<N, M>) -> Result<()> {
        out.reset(category);
        let schema = category.schema();
        let vocab = Vocab::of(schema);
        let p = vocab.tokens_per_edge;
        let n_attrs = schema.node_attrs.len();
        let mut at = 0usize;
        loop {
            if at >= stream.len() {
                return Err(if at == 0 {
                    Error::MissingEos
                } else {
                    Error::TruncatedEdge { at: at as u32 }
                });
            }
            if out.edges().is_empty() && stream[at] == vocab.eos() {
                return Err(Error::EmptyGraph);
            }
            let mut edge = [0 as Token; MAX_TOKENS_PER_EDGE];
            for (slot, t) in edge.iter_mut().enumerate().take(p) {
                let pos = at + slot;
                let Some(&tok) = stream.get(pos) else {
                    return Err(Error::TruncatedEdge { at: pos as u32 });
                };
                if vocab.is_special(tok) {
                    return Err(Error::TruncatedEdge { at: pos as u32 });
                }
                if !grammar::is_legal(schema, slot, tok) {
                    return Err(Error::IllegalToken {
                        at: pos as u32,
                        slot: slot as u8,
                        token: tok,
                    });
                }
                *t = tok;
            }
            let index = out.edges().len() as u16;
            let a = node_of(out, schema, &edge[..n_attrs])?;
            let b = node_of(out, schema, &edge[n_attrs..2 * n_attrs])?;
            if a == b {
                return Err(Error::SelfLoop { edge: index });
            }
            if out.edges().iter().any(|e| (e.a, e.b) == (a, b) || (e.a, e.b) == (b, a)) {
                return Err(Error::DuplicateEdge { edge: index });
            }
            let mut e = Edge {
                a,
                b,
                ..Edge::default()
            };
            for (i, attr) in schema.edge_attrs.iter().enumerate() {
                let class = class_of(edge[2 * n_attrs + i]);
                match attr {
                    Attr::ForceSign => e.force = class,
                    Attr::EdgeType => e.kind = class,
                    Attr::CemType => e.cem = class,
                    _ => {}
                }
            }
            out.push_edge(e)?;
            at += p;
            let Some(&sep) = stream.get(at) else {
                return Err(Error::MissingEos);
            };
            if sep == vocab.eos() {
                at += 1;
                break;
            }
            if sep != vocab.sep() {
                return Err(Error::IllegalToken {
                    at: at as u32,
                    slot: p as u8,
                    token: sep,
                });
            }
            at += 1;
        }
        if at < stream.len() {
            return Err(Error::TrailingTokens { at: at as u32 });
        }
        self.check_connected(out)
    }

    /// Checks that every vertex of `graph` is reachable from its first one
    /// (vertices with equal keys count as one).
    pub fn check_connected(&mut self, graph: &Graph<N, M>) -> Result<()> {
        graph.validate()?;
        self.prepare(graph);
        let root = self.rep[graph.edges()[0].a as usize];
        self.visited[..graph.nodes().len()].fill(false);
        self.visited[root as usize] = true;
        self.queue[0] = root;
        let (mut head, mut tail) = (0usize, 1usize);
        while head < tail {
            let u = self.queue[head];
            head += 1;
            for cursor in 0..self.degree[u as usize] {
                let v = self.half(u, cursor).to;
                if !self.visited[v as usize] {
                    self.visited[v as usize] = true;
                    self.queue[tail] = v;
                    tail += 1;
                }
            }
        }
        self.check_reached(graph)
    }

    /// Keys, representatives and the adjacency table of `graph` (which has
    /// passed `validate`). Self-loops and repeated pairs after merging are
    /// left out.
    fn prepare(&mut self, graph: &Graph<N, M>) {
        let schema = graph.schema();
        let nodes = graph.nodes();
        for (i, node) in nodes.iter().enumerate() {
            let key = node.key(schema);
            self.keys[i] = key;
            self.rep[i] = match self.keys[..i].iter().position(|k| *k == key) {
                Some(j) => self.rep[j],
                None => i as u16,
            };
        }
        let n = nodes.len();
        self.degree[..n].fill(0);
        for e in graph.edges() {
            let (a, b) = (self.rep[e.a as usize], self.rep[e.b as usize]);
            if a != b {
                self.degree[a as usize] += 1;
                self.degree[b as usize] += 1;
            }
        }
        let mut offset = 0u16;
        for i in 0..n {
            self.start[i] = offset;
            offset += self.degree[i];
            self.degree[i] = 0;
        }
        for (ei, e) in graph.edges().iter().enumerate() {
            let (a, b) = (self.rep[e.a as usize], self.rep[e.b as usize]);
            if a == b {
                continue;
            }
            if (0..self.degree[a as usize]).any(|c| self.half(a, c).to == b) {
                continue;
            }
            for (from, to) in [(a, b), (b, a)] {
                let slot = (self.start[from as usize] + self.degree[from as usize]) as usize;
                let h = Half {
                    to,
                    edge: ei as u16,
                    branch: 0,
                };
                set_half(&mut self.halves, slot, h);
                self.degree[from as usize] += 1;
            }
        }
    }

    fn half(&self, u: u16, cursor: u16) -> Half {
        let slot = (self.start[u as usize] + cursor) as usize;
        self.halves[slot / 2][slot % 2]
    }

    fn next_stamp(&mut self) -> u32 {
        if self.stamp == u32::MAX {
            self.mark.fill(0);
            self.stamp = 0;
        }
        self.stamp += 1;
        self.stamp
    }

    /// The root of the traversal (see the module docs).
    fn root(&self, graph: &Graph<N, M>) -> Result<u16> {
        let plant = graph.category().is_plant();
        let mut best: Option<(u16, bool)> = None;
        for i in 0..graph.nodes().len() {
            if self.rep[i] as usize != i || self.degree[i] == 0 {
                continue;
            }
            let k = self.keys[i];
            let support = !plant && NodeType::from_index(k[3]).is_some_and(NodeType::is_support);
            let better = match best {
                None => true,
                Some((j, js)) => {
                    let kj = self.keys[j as usize];
                    if plant {
                        (k[1], k[0], k[2], k[3]) < (kj[1], kj[0], kj[2], kj[3])
                    } else {
                        (!support, k) < (!js, kj)
                    }
                }
            };
            if better {
                best = Some((i as u16, support));
            }
        }
        best.map(|(i, _)| i).ok_or(Error::EmptyGraph)
    }

    /// Counts the branches behind `u`'s neighbours and sorts `u`'s unemitted
    /// half-edges into child order.
    fn expand(&mut self, u: u16) {
        let (start, deg) = (self.start[u as usize] as usize, self.degree[u as usize] as usize);
        for c in 0..deg {
            let mut h = self.halves[(start + c) / 2][(start + c) % 2];
            h.branch = if self.emitted[h.edge as usize] {
                0
            } else {
                self.branch_size(h.to, u)
            };
            set_half(&mut self.halves, start + c, h);
        }
        // Insertion sort: stable, allocation-free and panic-free; degrees are small.
        for i in 1..deg {
            let mut j = i;
            while j > 0 {
                let (x, y) = (
                    self.halves[(start + j - 1) / 2][(start + j - 1) % 2],
                    self.halves[(start + j) / 2][(start + j) % 2],
                );
                if self.child_cmp(u, &x, &y) != Ordering::Greater {
                    break;
                }
                set_half(&mut self.halves, start + j - 1, y);
                set_half(&mut self.halves, start + j, x);
                j -= 1;
            }
        }
    }

    /// Vertices reachable from `v` without passing through `u` (saturating).
    fn branch_size(&mut self, v: u16, u: u16) -> u16 {
        let seen = self.next_stamp();
        self.mark[u as usize] = seen;
        self.mark[v as usize] = seen;
        self.queue[0] = v;
        let (mut head, mut tail) = (0usize, 1usize);
        while head < tail {
            let w = self.queue[head];
            head += 1;
            for c in 0..self.degree[w as usize] {
                let x = self.half(w, c).to;
                if self.mark[x as usize] != seen {
                    self.mark[x as usize] = seen;
                    self.queue[tail] = x;
                    tail += 1;
                }
            }
        }
        // `u` was marked to block the way back; it is not part of the branch.
        tail as u16
    }

    fn child_cmp(&self, u: u16, x: &Half, y: &Half) -> Ordering {
        x.branch
            .cmp(&y.branch)
            .then_with(|| {
                let ku = self.keys[u as usize];
                let (kx, ky) = (self.keys[x.to as usize], self.keys[y.to as usize]);
                let d = |k: Key| (k[0] as i32 - ku[0] as i32, k[2] as i32 - ku[2] as i32);
                azimuth_cmp(d(kx), d(ky))
            })
            .then_with(|| self.keys[x.to as usize].cmp(&self.keys[y.to as usize]))
    }

    fn check_reached(&self, graph: &Graph<N, M>) -> Result<()> {
        for i in 0..graph.nodes().len() {
            if !self.visited[self.rep[i] as usize] {
                return Err(Error::Disconnected { node: i as u16 });
            }
        }
        Ok(())
    }

    fn edge_tokens(&self, schema: &Schema, e: Edge, u: u16, v: u16, out: &mut [Token; MAX_TOKENS_PER_EDGE]) {
        let n = schema.node_attrs.len();
        for (side, w) in [u, v].into_iter().enumerate() {
            let k = self.keys[w as usize];
            for (i, attr) in schema.node_attrs.iter().enumerate() {
                out[side * n + i] = match attr {
                    Attr::X => k[0] as Token,
                    Attr::Y => k[1] as Token,
                    Attr::Z => k[2] as Token,
                    Attr::Radius => k[3] as Token,
                    _ => class_token(k[3]),
                };
            }
        }
        for (i, attr) in schema.edge_attrs.iter().enumerate() {
            out[2 * n + i] = class_token(match attr {
                Attr::ForceSign => e.force,
                Attr::EdgeType => e.kind,
                _ => e.cem,
            });
        }
    }
}

fn set_half<const M: usize>(halves: &mut [[Half; 2]; M], slot: usize, h: Half) {
    halves[slot / 2][slot % 2] = h;
}

/// Finds the vertex with the key spelt by `attrs` (one edge endpoint's
/// tokens), appending it if new.
fn node_of<const N: usize, const M: usize>(g: &mut Graph<N, M>, schema: &Schema, attrs: &[Token]) -> Result<u16> {
    let mut key: Key = [0; 4];
    for (attr, &t) in schema.node_attrs.iter().zip(attrs) {
        match attr {
            Attr::X => key[0] = t as u8,
            Attr::Y => key[1] = t as u8,
            Attr::Z => key[2] = t as u8,
            Attr::Radius => key[3] = t as u8,
            _ => key[3] = class_of(t),
        }
    }
    if let Some(i) = g.nodes().iter().position(|n| n.has_key(schema, &key)) {
        return Ok(i as u16);
    }
    g.push_node(Node::from_key(key, schema))
}

fn class_of(t: Token) -> u8 {
    t.saturating_sub(class_token(0)) as u8
}

/// Exact comparison of the angles of `a` and `b` measured from +x towards +z;
/// the zero vector comes first.
fn azimuth_cmp(a: (i32, i32), b: (i32, i32)) -> Ordering {
    fn half(v: (i32, i32)) -> i32 {
        match v {
            (0, 0) => -1,
            (x, z) if z > 0 || (z == 0 && x > 0) => 0,
            _ => 1,
        }
    }
    half(a).cmp(&half(b)).then_with(|| {
        let cross = a.0 as i64 * b.1 as i64 - a.1 as i64 * b.0 as i64;
        0.cmp(&cross)
    })
}
