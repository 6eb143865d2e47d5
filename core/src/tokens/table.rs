//! A hash table from vertex keys to a graph's vertices, over a slice the
//! caller lends.
//!
//! The copying search completes a simulated state by copying the rest of
//! the neighbour, hundreds of edges, each checked against the graph's
//! vertices (the first endpoint must exist, a plant's second must not):
//! with a scan that is O(vertices) per edge, and it was most of a pine's
//! search. The table answers each look-up in O(1) instead. It is a cache
//! of the graph and holds nothing the graph does not: a vertex is entered
//! by index, and a probe confirms it with [`Node::has_key`], so a look-up
//! is the scan's answer (the first vertex of that key) by construction.
//!
//! Open addressing with linear probing, kept at most half full; slot value
//! 0 is empty, `v + 1` is vertex `v`.

use crate::graph::{Graph, Key, Node};

/// The table, borrowed from the caller (at most 32,768 slots are used).
pub struct KeyTable<'a> {
    slots: &'a mut [u16],
    /// log2 of the slots in use.
    bits: u32,
    /// Vertices entered.
    count: usize,
    /// Whether it holds every vertex of the graph last built or entered
    /// (false after a refused entry).
    valid: bool,
}

impl<'a> KeyTable<'a> {
    /// A table over the largest power-of-two prefix of `slots` (at most
    /// 2¹⁵), or `None` where that is fewer than 16 slots.
    pub fn new(slots: &'a mut [u16]) -> Option<KeyTable<'a>> {
        let len = slots.len().min(1 << 15);
        if len < 16 {
            return None;
        }
        let bits = usize::BITS - 1 - len.leading_zeros();
        Some(KeyTable {
            slots,
            bits,
            count: 0,
            valid: false,
        })
    }

    /// Slots in use.
    fn len(&self) -> usize {
        1 << self.bits
    }

    /// Where the probe for `key` starts (Fibonacci hashing of its bytes).
    fn home(&self, key: &Key) -> usize {
        (u32::from_le_bytes(*key).wrapping_mul(0x9E37_79B1) >> (32 - self.bits)) as usize
    }

    /// Empties the table and enters every vertex of `graph` in order (the
    /// first of a repeated key stands for it, as in a scan). False — the
    /// table then answers nothing — where the vertices would fill more
    /// than half of it.
    pub fn build<const N: usize, const M: usize>(&mut self, graph: &Graph<N, M>) -> bool {
        let len = self.len();
        self.slots[..len].fill(0);
        self.count = 0;
        self.valid = true;
        (0..graph.nodes().len()).all(|v| self.insert(graph, v))
    }

    /// Whether the table holds every vertex entered since the last
    /// [`KeyTable::build`] (false once one was refused, and before any
    /// build).
    pub fn is_valid(&self) -> bool {
        self.valid
    }

    /// The first vertex of `graph` with `key`, among those entered.
    pub fn find<const N: usize, const M: usize>(&self, graph: &Graph<N, M>, key: &Key) -> Option<usize> {
        let (schema, nodes, mask) = (graph.schema(), graph.nodes(), self.len() - 1);
        let mut at = self.home(key);
        for _ in 0..self.len() {
            let v = (*self.slots.get(at)? as usize).checked_sub(1)?;
            if nodes.get(v).is_some_and(|n: &Node| n.has_key(schema, key)) {
                return Some(v);
            }
            at = (at + 1) & mask;
        }
        None
    }

    /// Enters vertex `v` of `graph` unless a vertex of its key is in
    /// already. False where the table would be more than half full (or `v`
    /// is no vertex, or too large an index): it can then no longer stand in
    /// for a scan.
    pub fn insert<const N: usize, const M: usize>(&mut self, graph: &Graph<N, M>, v: usize) -> bool {
        let Some(node) = graph.nodes().get(v) else {
            self.valid = false;
            return false;
        };
        if 2 * (self.count + 1) > self.len() || v >= u16::MAX as usize {
            self.valid = false;
            return false;
        }
        let (schema, mask) = (graph.schema(), self.len() - 1);
        let key = node.key(schema);
        let mut at = self.home(&key);
        loop {
            match self.slots[at] {
                0 => {
                    self.slots[at] = v as u16 + 1;
                    self.count += 1;
                    return true;
                }
                s if graph.nodes()[s as usize - 1].has_key(schema, &key) => return true,
                _ => at = (at + 1) & mask,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Category;
    use crate::rng::Rng;

    /// Every key's look-up is the scan's, for vertices present and absent
    /// and with repeated keys.
    #[test]
    fn a_look_up_is_the_scan() {
        let mut rng = Rng::new(9);
        for category in [Category::Pine, Category::Bridge, Category::Cactus] {
            let mut g: Graph<200, 200> = Graph::new(category);
            let schema = g.schema();
            let mut slots = [0u16; 256];
            let mut table = KeyTable::new(&mut slots).unwrap();
            assert!(table.build(&g));
            for v in 0..200usize {
                // Coarse keys, so that many repeat.
                let key = [rng.range(0, 6) as u8, rng.range(60, 64) as u8, 64, 0];
                g.push_node(Node::from_key(key, schema)).unwrap();
                assert!(table.insert(&g, v), "vertex {v}");
                for probe in 0..40 {
                    let key = [rng.range(0, 7) as u8, rng.range(59, 65) as u8, 64, 0];
                    let scan = g.nodes().iter().position(|n| n.has_key(schema, &key));
                    assert_eq!(table.find(&g, &key), scan, "{category:?}, probe {probe} after {v}");
                }
            }
            let mut rebuilt = [0u16; 64];
            let mut again = KeyTable::new(&mut rebuilt).unwrap();
            assert!(again.build(&g));
            assert_eq!(again.count, table.count);
        }
        let mut few = [0u16; 15];
        assert!(KeyTable::new(&mut few).is_none());
    }

    /// Distinct keys fill the table to half and no further; `build` says
    /// so for a graph with more.
    #[test]
    fn the_table_stays_at_most_half_full() {
        let mut g: Graph<100, 10> = Graph::new(Category::Pine);
        let schema = g.schema();
        for x in 0..40u8 {
            g.push_node(Node::from_key([x, 1, 2, 0], schema)).unwrap();
        }
        let mut slots = [0u16; 70]; // 64 in use
        let mut table = KeyTable::new(&mut slots).unwrap();
        assert!(!table.build(&g));
        assert_eq!(table.count, 32);
        let mut slots = [0u16; 128];
        let mut table = KeyTable::new(&mut slots).unwrap();
        assert!(table.build(&g));
        assert!(!table.insert(&g, 40));
    }
}
