//! Monte Carlo Tree Search over the learned prior (DESIGN §8, the paper's
//! §3.3): the search steers edge sampling towards graphs whose silhouette
//! overlaps the input mask.
//!
//! A *state* is a partial edge sequence; the *root* is the committed prefix.
//! For every committed edge the search runs the paper's four stages:
//!
//! 1. **selection** — from the root, descend by UCB
//!    `Q + c·sqrt(ln N(s) / (1 + N(s, s')))` (children never visited first);
//! 2. **expansion** — at a leaf visited before, draw `candidates` edges from
//!    the prior slot by slot (top-k / top-p) and keep the distinct ones
//!    (`<EOS>` is a candidate like any edge);
//! 3. **simulation** — roll the prior out for up to `rollout` edges, draw the
//!    graph's silhouette and score it against the mask with the overlap
//!    reward;
//! 4. **reward propagation** — add the reward to every state on the path.
//!
//! *Dynamic expansion*: the root's candidate count n sets the budget — n = 1
//! commits without simulating, otherwise n × `ratio` simulations. Then the
//! root child with the best mean reward is committed and the search starts
//! again from it.
//!
//! *Copy and edit* ([`MctsConfig::copy`]; issue 20 in docs/results.md): given a retrieved
//! neighbour graph, every expansion also offers the neighbour's next edge
//! the grammar allows (each state keeps a cursor into the neighbour's
//! stream; copying moves it on, a prior edge leaves it, so a prior edge is
//! an insertion; `<EOS>` is withheld while the neighbour has edges left,
//! since cuts raised the overlap by dropping real parts), and a
//! simulation completes its state
//! by copying the rest of the neighbour — the graph only, no decoder
//! pass — instead of rolling the prior out, so every candidate is scored
//! as a whole graph. The all-copy path is the retrieved graph itself, and
//! the search commits an edit only where it scores better. Past the
//! neighbour's end the search is the plain one.
//!
//! *Kept decoder states* ([`States`]): the first time a tree state's edge
//! goes through the decoder, the position it leaves (keys, values, hidden
//! state) is saved in the state's slot, and every later selection through
//! that state, and its commit, puts the saved position back instead of
//! recomputing it. The decoder is deterministic, so a restored position is
//! the recomputed one bit for bit and the search's graph does not depend
//! on how many slots the caller gives (none: every edge is recomputed).
//!
//! *Repeated completions*: in the copying search a state's first child is
//! the neighbour edge its own completion began with, so simulating that
//! child after the state's one simulation would copy the same graph and
//! score the same reward; the search adds that reward without pushing the
//! child, copying the neighbour or drawing the silhouette again (the
//! child's decoder position is computed when the search first goes
//! through it). Rewards, draws and
//! graphs are exactly those of simulating it.
//!
//! *Lazy positions*: following a state's edge appends it to the graph at
//! once (the copy, the reward and the grammar need it), but computes its
//! decoder position only when a draw from that state needs it (an
//! expansion, a rollout) or the edge is committed; a simulation that only
//! copies and scores never runs the decoder. Whether a push would fit is
//! checked when the edge is followed, so the search takes the same path.
//!
//! *Lanes* ([`Lanes`]): with two or more simulations per root child
//! (`ratio`), the search comes back to most of the root's children and
//! draws from them, so right after the root's expansion their positions —
//! siblings after the same prefix — are computed together with
//! [`Decoder::push_lanes`], each weight matrix read once for all of them,
//! and kept. Lanes give the same states as single pushes, so the graph does
//! not depend on them either. (Lanes gain 13–41% of a decoder step on the
//! AVX2 CPU measured, where two lanes share each weight's load and
//! magnitude: each lane's attention over the sequence is its own, and the
//! AVX2 dot products are bound by their arithmetic rather than by reading
//! the weights; BENCHMARKS.md.)
//!
//! *Key table* ([`KeyTable`]): a simulation's copy checks every neighbour
//! edge against the graph (its first endpoint must exist, a plant's second
//! must not), a scan of the vertices per edge — most of a pine's search.
//! Given slots ([`Buffers::keys`]), the copy builds a hash table of the
//! graph's vertices by key when it starts and looks each endpoint up in
//! it; a table too small for the graph is not used. The table only caches
//! what the scan finds, so the graph does not depend on it.
//!
//! *Kept subtree* ([`MctsConfig::keep_subtree`]): after a commit the
//! committed child's subtree can become the next search's tree instead of
//! an empty one — its nodes moved to the front of the arena in
//! breadth-first order with their statistics and kept decoder states
//! (staged in the free arena past the nodes in use first, so the arena
//! must hold twice the nodes a search may use; otherwise the tree is
//! reset) — and the new root's earlier visits count towards its budget of
//! `n × ratio` simulations. This changes the search, not only its work:
//! docs/results.md and BENCHMARKS.md give what it did on validation seeds.
//!
//! *A decision per prefix* ([`Searcher`]): each committed edge's search
//! draws from its own generator, [`Rng::derive`] of the seed and the number
//! of edges committed before it, so what it decides depends only on the
//! committed prefix, not on the searches before it (with a kept subtree it
//! also depends on the tree the last one left). A host can therefore run a
//! second searcher ahead on the edge the first will most likely commit
//! ([`Searcher::guess`]: the neighbour's next edge) and keep its decision
//! when that edge is committed, or rewind it when not
//! ([`Searcher::rewind_follow`]), the graph the one searcher's: host
//! `reconstruct --threads 2`. Decoder positions pass between searchers as
//! saved states ([`Saved`], [`Searcher::follow`]). (Until session 21 one
//! generator ran through the whole search; every graph changed once.)
//!
//! *Parts* ([`MctsConfig::parts`]): a decision's root children can be
//! dealt into parts — runs of them in the order drawn, as even as they go
//! — each searched on its own: its children's share of the budget
//! (`count × ratio` simulations), selection at the root among them only
//! (the log term counting their visits), a generator of its own derived
//! from the decision's, and an even share of the arena left after the
//! root's expansion. A part's statistics then depend on nothing another
//! part does, so a host can open the same root in two searchers, search
//! half the parts in each, copy one's root children into the other
//! ([`Searcher::root_child`], [`Searcher::set_root_child`]) and decide
//! ([`Searcher::conclude`]) exactly as one searcher running the parts in
//! turn does — host `reconstruct --threads 2`. One part is the plain
//! search; more change what the search does (fixed shares instead of UCB
//! across all the children), measured in docs/results.md.
//!
//! *Batched simulations* ([`MctsConfig::batch`]; issue 21): a round
//! gathers up to `batch` leaves one after another, each selected with the
//! leaves before it in the round counted as visits that scored 0 (virtual
//! loss: [`Node`]'s pending count, in the UCB mean and both counts), so
//! the round's leaves spread over the tree; expansions happen as they are
//! reached, drawing from the decision's generator in the order gathered.
//! Each leaf's rollout draws from a generator of its own, derived from the
//! decision's part seed and the simulation's number, so what a leaf scores
//! depends only on its path. The rewards are added at the round's end in
//! the order gathered. A host can therefore hand leaves of a round to a
//! second searcher at the same committed prefix ([`Helper`], [`Leaf`],
//! [`Searcher::play`]) while this one plays the rest: the same statistics
//! and graph as one searcher playing them all, whichever played which. A
//! batch of 1 is the plain search above, bit for bit; larger ones change
//! what the search does (measured in docs/results.md).
//!
//! Memory: the tree lives in a caller-provided arena of [`Node`]s, reset for
//! every committed edge (unless kept); when it is full the search commits
//! early (with what it has) instead of failing. Simulations use the
//! decoder's positions after the committed mark as scratch
//! ([`Decoder::mark`] / [`Decoder::rollback`]), truncate the graph back
//! with [`Graph::truncate`], and draw into a scratch copy of the committed
//! prefix's silhouette. The state slots, the lane scratch and the key table
//! are the caller's too ([`Buffers::states`], [`Buffers::lanes`],
//! [`Buffers::keys`]: any may be empty), and an expansion's draws share a
//! slot memo ([`crate::sample::SlotMemo`]) held in the search. Nothing
//! allocates; everything is deterministic for a seed.

use crate::graph::{Category, Graph};
use crate::model::{Decoder, LaneSizes, Lanes, ModelError, StateSizes, MAX_LANES};
use crate::raster::{Bitmask, Overlap, Silhouette};
use crate::rng::Rng;
use crate::sample::{sample_edge, sample_edge_memo, Drawn, SamplerConfig, SlotMemo, Stop};
use crate::tokens::builder::{append_edge, append_if_allowed, append_if_allowed_in, edge_allowed};
use crate::tokens::table::KeyTable;
use crate::tokens::{Token, MAX_TOKENS_PER_EDGE};

/// Edge `k` (p tokens) of a token stream whose edges are each followed by
/// a separator, if the stream has it: the neighbour edge the copy reads.
fn edge_of(stream: &[Token], p: usize, k: usize) -> Option<&[Token]> {
    stream.get(k * (p + 1)..)?.get(..p)
}

/// Every knob of the search, with the defaults of [`MctsConfig::DEFAULT`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MctsConfig {
    /// UCB exploration constant `c` (rewards lie in [0, 1]). Default 0.5.
    pub exploration: f32,
    /// Precision weight λ of the overlap reward. Default 0.3: recall counts
    /// more, since a partial graph's rollouts stop short of covering the
    /// object. Measured on 24 cactus test seeds (CD² ×10³ / IoU): λ 0.3
    /// 2.99 / 0.791, λ 0.5 4.99 / 0.802, λ 0.7 4.09 / 0.772; greedy
    /// decoding 4.05 / 0.676.
    pub lambda: f32,
    /// Rollout length L in edges. Default 10 (the paper's example).
    pub rollout: u16,
    /// Top-k of expansion and rollouts. Default 50.
    pub top_k: u16,
    /// Top-p of expansion and rollouts. Default 0.95.
    pub top_p: f32,
    /// Simulations per distinct root candidate. Default 2.
    pub ratio: u16,
    /// Draws per expansion, and so the most children a state can get.
    /// Default 8.
    pub candidates: u8,
    /// Most arena nodes used per committed edge (also bounded by the arena
    /// the caller gives). Default 256.
    pub nodes: u32,
    /// Seed of every draw of the search.
    pub seed: u64,
    /// Copy and edit the retrieved neighbour (module docs); without a
    /// neighbour the search is the plain one. Default false.
    pub copy: bool,
    /// How much better than copying (in mean reward) an edit must score
    /// to be committed instead. Default 0.
    pub edit_margin: f32,
    /// Add a repeated completion's known reward instead of recomputing it
    /// (module docs: the same graphs either way; `false` is the reference
    /// the shortcut is tested against). Default true.
    pub reuse_completions: bool,
    /// Keep the committed child's subtree as the next root's (module docs:
    /// its statistics count towards the next budget) instead of starting
    /// from an empty tree. Default false. Not with `parts` above 1 (each
    /// part's subtrees may live in another searcher's arena): the tree is
    /// then reset after every commit.
    pub keep_subtree: bool,
    /// Parts the root's children are dealt into (module docs, *parts*):
    /// each part is searched on its own — its children's share of the
    /// budget, selection at the root among them only, its own generator
    /// and its own share of the arena — so that parts can run on different
    /// cores with the graph of one searcher running them in turn. 1 (the
    /// default): one search over all the children.
    pub parts: u8,
    /// Simulations gathered per round (module docs, *batched
    /// simulations*): each leaf selected with the others of its round
    /// counted as visits with no reward yet (virtual loss), their rewards
    /// added at the round's end in the order gathered, each rollout drawing
    /// from a generator of its own — so a host can play leaves of a round
    /// on another core with the graph of one searcher playing them all. 1
    /// (the default): today's search, one simulation at a time; at most
    /// [`MAX_BATCH`].
    pub batch: u8,
}

impl MctsConfig {
    /// The documented defaults.
    pub const DEFAULT: MctsConfig = MctsConfig {
        exploration: 0.5,
        lambda: 0.3,
        rollout: 10,
        top_k: 50,
        top_p: 0.95,
        ratio: 2,
        candidates: 8,
        nodes: 256,
        seed: 0,
        copy: false,
        edit_margin: 0.0,
        reuse_completions: true,
        keep_subtree: false,
        parts: 1,
        batch: 1,
    };

    /// The settings for a category's search, shared by host and firmware:
    /// the defaults, with shorter rollouts for bridges and pines (longer
    /// graphs, so more commits, each simulated) to keep within their time
    /// budgets (BENCHMARKS.md); and copy and edit on, with the edit margin
    /// measured best on validation seeds 9500–9519 (docs/results.md, issue
    /// 20): 0.003 for trees, bridges and pines; for cacti no margin tried
    /// let an edit pay off in Chamfer distance, so a cactus is copied whole
    /// (margin 1: no edit beats copying) and only grown past its end.
    pub const fn for_category(category: Category) -> MctsConfig {
        let copying = MctsConfig {
            copy: true,
            edit_margin: 0.003,
            ..MctsConfig::DEFAULT
        };
        match category {
            Category::Bridge => MctsConfig { rollout: 6, ..copying },
            Category::Pine => MctsConfig {
                rollout: 6,
                ratio: 1,
                ..copying
            },
            Category::Cactus => MctsConfig {
                edit_margin: 1.0,
                ..copying
            },
            _ => copying,
        }
    }

    /// The defaults with another seed.
    pub const fn with_seed(self, seed: u64) -> MctsConfig {
        MctsConfig { seed, ..self }
    }

    /// The sampler of expansion and rollouts.
    pub fn sampler(&self) -> SamplerConfig {
        SamplerConfig {
            temperature: 1.0,
            top_k: self.top_k as usize,
            top_p: self.top_p,
        }
    }
}

impl Default for MctsConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

const NONE: u32 = u32::MAX;

/// One search state: the edge that leads to it from its parent (or
/// `<EOS>`), its children (contiguous in the arena) and its statistics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node {
    edge: [Token; MAX_TOKENS_PER_EDGE],
    end: bool,
    expanded: bool,
    children: u8,
    /// Neighbour edges this state has copied or passed (its cursor).
    cursor: u16,
    /// Whether the decoder position of this state's edge is kept in its
    /// [`States`] slot.
    cached: bool,
    /// Whether this state's reward so far is its copied completion's
    /// (its one simulation copied the rest of the neighbour).
    copied: bool,
    parent: u32,
    first: u32,
    visits: u32,
    total: f32,
    /// Simulations through this state gathered in the current round and
    /// not yet added (virtual visits, reward 0 until then).
    pending: u16,
}

impl Node {
    /// An unused arena slot (for initialising static arenas).
    pub const EMPTY: Node = Node {
        edge: [0; MAX_TOKENS_PER_EDGE],
        end: false,
        expanded: false,
        children: 0,
        cursor: 0,
        cached: false,
        copied: false,
        parent: NONE,
        first: NONE,
        visits: 0,
        total: 0.0,
        pending: 0,
    };

    /// Visits, the round's virtual ones included (selection's count).
    fn seen(&self) -> u32 {
        self.visits + self.pending as u32
    }

    fn mean(&self) -> f32 {
        if self.visits == 0 {
            0.0
        } else {
            self.total / self.visits as f32
        }
    }
}

impl Default for Node {
    fn default() -> Self {
        Node::EMPTY
    }
}

/// What a search did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MctsStats {
    /// Edges committed.
    pub commits: u32,
    /// Commits made without simulating (a single candidate).
    pub direct: u32,
    /// Commits made early because the arena was full.
    pub early: u32,
    /// Simulations run.
    pub simulations: u32,
    /// Edge positions computed one at a time (tree states when first
    /// needed, rollouts, commits).
    pub pushes: u32,
    /// Edges whose kept decoder position was put back instead ([`States`]).
    pub restores: u32,
    /// Positions computed in lanes ([`Lanes`]) and kept.
    pub lanes: u32,
    /// Simulations whose result was their parent's copied completion,
    /// neither recomputed (module docs).
    pub repeated: u32,
    /// Tree states carried over from one commit's search to the next
    /// ([`MctsConfig::keep_subtree`]), the new roots not counted.
    pub kept: u32,
    /// Commits of the neighbour's own next edge (copy and edit; the rest
    /// are the prior's edits and its edges past the neighbour's end).
    pub copies: u32,
    /// Simulations of batched rounds a [`Helper`] played (another core),
    /// counted among `simulations` too.
    pub helped: u32,
}

impl MctsStats {
    /// What was done since `earlier` (figures of this same search).
    pub fn since(&self, earlier: &MctsStats) -> MctsStats {
        let d = |now: u32, then: u32| now.wrapping_sub(then);
        MctsStats {
            commits: d(self.commits, earlier.commits),
            direct: d(self.direct, earlier.direct),
            early: d(self.early, earlier.early),
            simulations: d(self.simulations, earlier.simulations),
            pushes: d(self.pushes, earlier.pushes),
            restores: d(self.restores, earlier.restores),
            lanes: d(self.lanes, earlier.lanes),
            repeated: d(self.repeated, earlier.repeated),
            kept: d(self.kept, earlier.kept),
            copies: d(self.copies, earlier.copies),
            helped: d(self.helped, earlier.helped),
        }
    }

    /// Adds `other`'s figures (another part of the same search) to these.
    pub fn add(&mut self, other: &MctsStats) {
        let a = |x: &mut u32, y: u32| *x = x.saturating_add(y);
        a(&mut self.commits, other.commits);
        a(&mut self.direct, other.direct);
        a(&mut self.early, other.early);
        a(&mut self.simulations, other.simulations);
        a(&mut self.pushes, other.pushes);
        a(&mut self.restores, other.restores);
        a(&mut self.lanes, other.lanes);
        a(&mut self.repeated, other.repeated);
        a(&mut self.kept, other.kept);
        a(&mut self.copies, other.copies);
        a(&mut self.helped, other.helped);
    }
}

/// Caller-provided memory for kept decoder states (module docs): slot `i`
/// holds arena node `i`'s position, [`StateSizes`] of the model each; as
/// many slots as all three buffers hold (zero is fine: nothing is kept).
pub struct States<'a> {
    /// int8 keys and values, `slots × StateSizes::kv`.
    pub kv: &'a mut [i8],
    /// Their scales, `slots × StateSizes::scales`.
    pub scales: &'a mut [f32],
    /// Hidden states, `slots × StateSizes::hidden`.
    pub hidden: &'a mut [f32],
}

impl States<'static> {
    /// No slots: every selected edge is recomputed.
    pub fn none() -> States<'static> {
        States {
            kv: &mut [],
            scales: &mut [],
            hidden: &mut [],
        }
    }
}

impl States<'_> {
    /// How many node states fit, for a model of `sizes`.
    pub fn slots(&self, sizes: &StateSizes) -> usize {
        let fit = |len: usize, each: usize| len.checked_div(each).unwrap_or(0);
        fit(self.kv.len(), sizes.kv)
            .min(fit(self.scales.len(), sizes.scales))
            .min(fit(self.hidden.len(), sizes.hidden))
    }
}

/// Caller-provided memory of a search: the arena and three 128×128 masks
/// (the target, the committed prefix's silhouette, a simulation's scratch).
pub struct Buffers<'a, const N: usize> {
    /// The tree arena (its length bounds [`MctsConfig::nodes`]).
    pub nodes: &'a mut [Node],
    /// Target mask words ([`Bitmask::words_for`] of the mask side).
    pub target: &'a mut [u64],
    /// Committed silhouette words.
    pub base: &'a mut [u64],
    /// Scratch silhouette words.
    pub scratch: &'a mut [u64],
    /// The silhouette drawer.
    pub silhouette: &'a mut Silhouette<N>,
    /// Slots for kept decoder states ([`States::none`] for none).
    pub states: States<'a>,
    /// Scratch for computing the root's children in lanes ([`Lanes::none`]:
    /// one by one); lanes need states to keep their results in.
    pub lanes: Lanes<'a>,
    /// Slots of the key table a simulation's copy looks endpoints up in
    /// ([`KeyTable`]; at least twice the graph's vertices, else — or
    /// empty — the copy scans the vertices per edge; the graph is the same
    /// either way).
    pub keys: &'a mut [u16],
}

/// Side of the reward masks: the model's input side.
pub const MASK_SIDE: u32 = crate::model::config::IMAGE_SIDE as u32;

/// Words of one reward mask.
pub const MASK_WORDS: usize = Bitmask::words_for(MASK_SIDE);

/// The generator of the decision at `decoder`'s committed prefix: the
/// search's seed and the edges committed before it (each committed edge
/// is one decoder position), so that a decision depends only on the
/// prefix ([`Searcher`]).
fn decision_rng(cfg: &MctsConfig, decoder: &Decoder<'_, '_>) -> Rng {
    Rng::derive(cfg.seed, decoder.committed_edges() as u64)
}

/// Most path states waiting for their decoder positions; a longer path
/// computes them as it goes.
const PENDING: usize = 16;

/// Sets `target` from channel 3 (the mask) of a 128×128×4 model input.
pub fn mask_from_image(image: &[u8], target: &mut Bitmask<'_>) {
    target.clear();
    let side = target.size() as usize;
    for (i, px) in image.chunks_exact(4).enumerate().take(side * side) {
        if px[3] >= 128 {
            target.set((i % side) as u32, (i / side) as u32);
        }
    }
}

/// The overlap of `graph`'s whole silhouette with the mask of `image`,
/// drawn with the buffers' drawer (for reports: reward and IoU).
pub fn overlap<const N: usize, const M: usize>(
    image: &[u8],
    graph: &Graph<N, M>,
    buffers: &mut Buffers<'_, N>,
) -> Result<Overlap, ModelError> {
    let bad = ModelError::Mask;
    let mut target = Bitmask::new(&mut *buffers.target, MASK_SIDE).map_err(bad)?;
    mask_from_image(image, &mut target);
    let mut drawn = Bitmask::new(&mut *buffers.base, MASK_SIDE).map_err(bad)?;
    buffers.silhouette.reset();
    buffers.silhouette.draw_graph(graph, &mut drawn);
    Ok(Overlap::of(&target, &drawn))
}

/// Reconstructs a graph for `image` (128×128×4; channel 3 is the mask the
/// reward compares against) by MCTS over `decoder`'s prior (reading
/// `neighbour`, see [`Decoder::encode`]), into `graph`
/// (cleared first). Stops at `<EOS>`, at the model's edge limit, or when the
/// graph's capacity is reached. `watch` sees the figures after every
/// committed edge (a host's progress display; the search does not depend on
/// it). One [`Searcher`] deciding and committing edge after edge.
pub fn search<const N: usize, const M: usize>(
    decoder: &mut Decoder<'_, '_>,
    image: &[u8],
    neighbour: &[Token],
    graph: &mut Graph<N, M>,
    cfg: &MctsConfig,
    buffers: &mut Buffers<'_, N>,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<MctsStats, ModelError> {
    let mut s = Searcher::start(decoder, image, neighbour, graph, cfg, buffers)?;
    while let Decided::Edge(choice) = s.decide(decoder, graph, &mut || false)? {
        if !s.commit(&choice, decoder, graph)? {
            break;
        }
        watch(&s.stats());
    }
    Ok(s.stats())
}

/// An edge a search decided to commit (or guessed it would: [`Searcher::guess`])
/// and the neighbour cursor after it. Two choices are equal when their
/// edge and cursor are: the next search's start is then the same.
#[derive(Clone, Copy, Debug)]
pub struct Choice {
    /// The edge's tokens (the schema's p first).
    pub edge: [Token; MAX_TOKENS_PER_EDGE],
    /// Neighbour edges copied or passed once it is committed.
    pub cursor: u16,
    /// The arena node it was decided at (none for a guess).
    node: u32,
}

impl PartialEq for Choice {
    fn eq(&self, other: &Choice) -> bool {
        self.edge == other.edge && self.cursor == other.cursor
    }
}

impl Eq for Choice {}

/// Where a decision stands when [`Searcher::decide_watched`] calls its
/// watcher.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Moment {
    /// The root is expanded and its children's positions computed; the
    /// simulations are to come ([`Searcher::copy_child`]).
    Opened,
    /// One more of the decision's simulations is done, another to come
    /// ([`Searcher::favourite`]).
    Simulated,
}

/// What one search from the committed prefix decided ([`Searcher::decide`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decided {
    /// Commit this edge.
    Edge(Choice),
    /// The graph ends here (`<EOS>`, or nothing left to draw).
    End,
    /// The caller's `stop` asked the search to give up before deciding.
    Stopped,
}

/// A committed prefix a [`Searcher`] can be rewound to
/// ([`Searcher::prefix`], [`Searcher::rewind_follow`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Prefix {
    nodes: usize,
    edges: usize,
    cursor: u16,
    decoder_edges: usize,
}

/// A saved decoder position ([`Decoder::save_last`]'s three buffers) that
/// another search's decoder can take instead of computing it.
#[derive(Clone, Copy, Debug)]
pub struct Saved<'a> {
    /// int8 keys and values ([`StateSizes::kv`]).
    pub kv: &'a [i8],
    /// Their scales ([`StateSizes::scales`]).
    pub scales: &'a [f32],
    /// The hidden state ([`StateSizes::hidden`]).
    pub hidden: &'a [f32],
}

/// Most edges past the committed prefix a [`Leaf`] carries; a leaf deeper
/// in the tree is played by the searcher that gathered it.
pub const LEAF_EDGES: usize = 16;

/// Most simulations a batched round gathers ([`MctsConfig::batch`] is
/// clamped to it).
pub const MAX_BATCH: usize = 16;

/// Mixed into a decision's part seed for its batched rollouts' generators,
/// so they do not repeat a part's own generator.
const BATCH_SALT: u64 = 0xB47C_4ED5_1A7E_0001;

/// A leaf of a batched round, as another searcher at the same committed
/// prefix needs it to play it ([`Searcher::play`]): the edges the path
/// appended past the prefix, the leaf's neighbour cursor, whether it can
/// be simulated (not `<EOS>`, it fitted) and its rollout's generator.
/// Plain data, sent between threads by value.
#[derive(Clone, Debug)]
pub struct Leaf {
    edges: [[Token; MAX_TOKENS_PER_EDGE]; LEAF_EDGES],
    depth: u8,
    cursor: u16,
    live: bool,
    rng: Rng,
}

/// What playing a leaf gave: its reward, and whether it was a copied
/// completion of the neighbour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Played {
    reward: f32,
    completed: bool,
}

/// Somewhere else to play leaves of each batched round while the
/// searcher plays the others (a host's second core). Whoever plays a leaf,
/// the result is the same, so the search does not depend on the helper.
pub trait Helper {
    /// Starts playing `leaf` elsewhere; false where it cannot (the
    /// searcher then plays it itself). Asked for every leaf of a round
    /// that fits a [`Leaf`], in the order gathered.
    fn send(&mut self, leaf: &Leaf) -> bool;
    /// The result of the earliest leaf sent and not yet received: asked
    /// once for each leaf taken, in the order sent, at the round's end.
    fn receive(&mut self) -> Result<Played, ModelError>;
}

/// No helper: a searcher plays every leaf itself.
pub struct Alone;

impl Helper for Alone {
    fn send(&mut self, _: &Leaf) -> bool {
        false
    }
    fn receive(&mut self) -> Result<Played, ModelError> {
        Err(ModelError::Diverged)
    }
}

/// What a selection reached ([`Searcher::gather`]).
enum Gathered {
    /// A leaf to play (`live`: it can be simulated).
    Leaf { at: usize, live: bool },
    /// The simulation is added already (a repeated completion).
    Done,
}

/// Whether a batched search goes on after a round.
enum Flow {
    Go,
    Stopped,
    Full,
}

/// A search in progress over borrowed [`Buffers`], one committed edge at a
/// time: [`Searcher::decide`] searches from the committed prefix,
/// [`Searcher::commit`] commits what it decided. Each decision draws from
/// its own generator, seeded by the search's seed and the number of edges
/// committed before it, so a decision depends only on the committed prefix
/// (graph, decoder, neighbour cursor): two searchers over the same model,
/// picture and neighbour that hold the same prefix decide the same edge,
/// whichever of them got there and how ([`Searcher::follow`] takes an edge
/// another searcher decided, with its decoder position). A host can so run
/// one searcher ahead on the edge the other is likely to commit
/// ([`Searcher::guess`]) — both cores, the same graph as one searcher alone.
pub struct Searcher<'a, const N: usize> {
    cfg: MctsConfig,
    sampler: SamplerConfig,
    nodes: &'a mut [Node],
    cap: usize,
    /// The arena's end for the nodes being added now: `cap`, or the end of
    /// the part being searched's share of it.
    limit: usize,
    used: usize,
    /// The root children a part's selection keeps to (arena indices), or
    /// none: all of them.
    part: Option<(usize, usize)>,
    /// The seed every part of this decision derives its generator from.
    part_seed: u64,
    /// Simulations gathered so far in the part being searched in batched
    /// rounds (each rollout's generator is derived from its number).
    gathered: u32,
    target: Bitmask<'a>,
    target_count: u32,
    base: Bitmask<'a>,
    scratch: Bitmask<'a>,
    sil: &'a mut Silhouette<N>,
    rng: Rng,
    stats: MctsStats,
    /// Graph size at the committed prefix.
    committed: (usize, usize),
    /// Whether `base` (and the drawer's per-vertex state) is the committed
    /// prefix's silhouette ([`Searcher::draw_committed`]).
    drawn: bool,
    /// The neighbour stream to copy from (empty: no copying).
    neighbour: &'a [Token],
    /// Tokens per edge.
    p: usize,
    /// The committed prefix's neighbour cursor.
    cursor: u16,
    /// Kept decoder states, their sizes and how many nodes have a slot.
    states: States<'a>,
    sizes: StateSizes,
    slots: usize,
    lanes: Lanes<'a>,
    lane_count: usize,
    /// Arena nodes on the current path whose edges are in the graph but
    /// not yet in the decoder (its positions are computed only when a
    /// draw needs them).
    pending: [u32; PENDING],
    pending_len: usize,
    /// Slot logits shared by one expansion's draws.
    memo: SlotMemo,
    /// The copy's key table, if the caller gave slots.
    table: Option<KeyTable<'a>>,
    /// Whether the arena holds the committed child's subtree, its root at
    /// node 0 ([`Searcher::keep`]).
    kept: bool,
}

impl<'a, const N: usize> Searcher<'a, N> {
    /// Starts a search for `image` (see [`search`]): encodes it and
    /// `neighbour` in `decoder`, clears `graph` (its category kept) and
    /// takes `buffers` for the tree, the masks and the kept states.
    pub fn start<const M: usize>(
        decoder: &mut Decoder<'_, '_>,
        image: &[u8],
        neighbour: &'a [Token],
        graph: &mut Graph<N, M>,
        cfg: &MctsConfig,
        buffers: &'a mut Buffers<'_, N>,
    ) -> Result<Searcher<'a, N>, ModelError> {
        let cap = buffers.nodes.len().min(cfg.nodes as usize);
        if cap < 2 {
            return Err(ModelError::WorkspaceTooSmall);
        }
        // A model with aligned neighbour inputs needs nothing from the
        // search: its decoder reads them from the neighbour it encoded.
        if decoder.config().canvas {
            return Err(ModelError::NotSearchable);
        }
        let category: Category = graph.category();
        graph.reset(category);
        decoder.encode(image, neighbour)?;
        let sizes = StateSizes::of(decoder.config());
        // Slots for every arena node, those past `cap` too: a kept subtree is
        // staged there on its way to the front ([`Searcher::keep`]).
        let slots = buffers.states.slots(&sizes).min(buffers.nodes.len());
        let bad = ModelError::Mask;
        let mut target = Bitmask::new(&mut *buffers.target, MASK_SIDE).map_err(bad)?;
        mask_from_image(image, &mut target);
        let target_count = target.count();
        let s = Searcher {
            cfg: *cfg,
            sampler: cfg.sampler(),
            nodes: &mut *buffers.nodes,
            cap,
            limit: cap,
            used: 0,
            part: None,
            part_seed: 0,
            gathered: 0,
            target,
            target_count,
            base: Bitmask::new(&mut *buffers.base, MASK_SIDE).map_err(bad)?,
            scratch: Bitmask::new(&mut *buffers.scratch, MASK_SIDE).map_err(bad)?,
            sil: &mut *buffers.silhouette,
            rng: Rng::new(cfg.seed),
            stats: MctsStats::default(),
            committed: (0, 0),
            drawn: false,
            neighbour: if cfg.copy { neighbour } else { &[] },
            p: category.schema().tokens_per_edge(),
            cursor: 0,
            states: States {
                kv: &mut *buffers.states.kv,
                scales: &mut *buffers.states.scales,
                hidden: &mut *buffers.states.hidden,
            },
            sizes,
            slots,
            lane_count: buffers.lanes.count(&LaneSizes::of(decoder.config())),
            lanes: Lanes {
                f32s: &mut *buffers.lanes.f32s,
                i8s: &mut *buffers.lanes.i8s,
            },
            pending: [0; PENDING],
            pending_len: 0,
            memo: SlotMemo::new(),
            table: KeyTable::new(&mut *buffers.keys),
            kept: false,
        };
        s.sil.reset();
        Ok(s)
    }

    /// What the search has done so far: its own decisions and commits (an
    /// edge taken from another searcher, [`Searcher::follow`], adds a
    /// restore).
    pub fn stats(&self) -> MctsStats {
        self.stats
    }

    /// Runs one search from the committed prefix and says what to commit.
    /// `stop` is asked before every simulation; once it says yes the search
    /// gives up ([`Decided::Stopped`]) — a host cancelling a search that ran
    /// ahead on a wrong guess. The decoder and the graph are back at the
    /// committed prefix afterwards.
    pub fn decide<const M: usize>(
        &mut self,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
        stop: &mut dyn FnMut() -> bool,
    ) -> Result<Decided, ModelError> {
        self.decide_with(decoder, graph, stop, &mut Alone)
    }

    /// [`Searcher::decide`] with batched rounds' leaves offered to
    /// `helper` ([`MctsConfig::batch`], [`Helper`]): the same decision
    /// whether it plays them or not.
    pub fn decide_with<const M: usize>(
        &mut self,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
        stop: &mut dyn FnMut() -> bool,
        helper: &mut dyn Helper,
    ) -> Result<Decided, ModelError> {
        self.decide_watched(decoder, graph, stop, helper, &mut |_, _| {})
    }

    /// [`Searcher::decide_with`], calling `watch` at the decision's
    /// [`Moment`]s — once the root is expanded, before its simulations
    /// (where there is more than one candidate to search), and after each
    /// of them: a host's second searcher can take the open root's copying
    /// child from there ([`Searcher::copy_child`]), and then the edge the
    /// decision favours as it goes ([`Searcher::favourite`]). The same
    /// decision whatever `watch` does.
    pub fn decide_watched<const M: usize>(
        &mut self,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
        stop: &mut dyn FnMut() -> bool,
        helper: &mut dyn Helper,
        watch: &mut dyn FnMut(&Self, Moment),
    ) -> Result<Decided, ModelError> {
        // The root's expansion, every part in turn, then the pick; the
        // draws come from the generator of this prefix's depth (type docs).
        if self.open(decoder, graph)? > 1 {
            watch(self, Moment::Opened);
            for part in 0..self.parts() {
                if !self.search_part_watched(part, decoder, graph, stop, helper, watch)? {
                    return Ok(Decided::Stopped);
                }
            }
        }
        Ok(self.conclude())
    }

    /// Commits `choice` — this searcher's last decision (its decoder
    /// position kept or computed as the search left it), or any other
    /// edge the grammar allows here (pushed) — and makes it the committed
    /// prefix. False, changing nothing, where the graph or the decoder
    /// refuses it (full): the graph ends there.
    pub fn commit<const M: usize>(
        &mut self,
        choice: &Choice,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> Result<bool, ModelError> {
        let at = choice.node as usize;
        let (nodes, edges) = (graph.nodes().len(), graph.edges().len());
        let own = at < self.used && self.nodes[at].edge == choice.edge && self.nodes[at].cursor == choice.cursor;
        let followed = if own {
            self.apply_node(at, decoder, graph)?
        } else {
            self.apply(&choice.edge[..self.p], decoder, graph)
        };
        if !followed {
            graph.truncate(nodes, edges);
            decoder.rollback();
            return Ok(false);
        }
        self.stats.copies += u32::from(choice.cursor > self.cursor);
        self.stats.commits += 1;
        self.settle(choice.cursor, decoder, graph);
        self.kept = own && self.cfg.keep_subtree && self.cfg.parts <= 1 && self.keep(at);
        Ok(true)
    }

    /// Takes an edge another searcher committed at this same prefix, with
    /// the decoder position it saved right after ([`Decoder::save_last`]),
    /// so nothing is computed again; false, changing nothing, where the
    /// graph or the decoder is full. Counts a restore, not a commit (the
    /// searcher that decided it counts that).
    pub fn follow<const M: usize>(
        &mut self,
        choice: &Choice,
        saved: Saved<'_>,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> Result<bool, ModelError> {
        let (nodes, edges) = (graph.nodes().len(), graph.edges().len());
        if append_edge(graph, &choice.edge[..self.p]).is_err() {
            return Ok(false);
        }
        if decoder.restore_edge(saved.kv, saved.scales, saved.hidden).is_err() {
            graph.truncate(nodes, edges);
            return Ok(false);
        }
        self.stats.restores += 1;
        self.settle(choice.cursor, decoder, graph);
        Ok(true)
    }

    /// The committed prefix as it stands, to come back to with
    /// [`Searcher::rewind_follow`].
    pub fn prefix<const M: usize>(&self, decoder: &Decoder<'_, '_>, graph: &Graph<N, M>) -> Prefix {
        Prefix {
            nodes: graph.nodes().len(),
            edges: graph.edges().len(),
            cursor: self.cursor,
            decoder_edges: decoder.committed_edges(),
        }
    }

    /// Rewinds to `prefix` (an earlier committed prefix of this searcher)
    /// and [`Searcher::follow`]s `choice` from there: a searcher that ran
    /// ahead on a wrong guess takes the edge actually committed. The edge
    /// was committed at this prefix by a searcher over the same model,
    /// picture and neighbour, so it fits; where it does not, the two
    /// prefixes differ ([`ModelError::Diverged`], the searcher unusable).
    pub fn rewind_follow<const M: usize>(
        &mut self,
        prefix: &Prefix,
        choice: &Choice,
        saved: Saved<'_>,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> Result<(), ModelError> {
        if prefix.edges > graph.edges().len() || prefix.nodes > graph.nodes().len() {
            return Err(ModelError::Diverged);
        }
        decoder.restore_edge_at(prefix.decoder_edges, saved.kv, saved.scales, saved.hidden)?;
        graph.truncate(prefix.nodes, prefix.edges);
        if append_edge(graph, &choice.edge[..self.p]).is_err() {
            return Err(ModelError::Diverged);
        }
        self.stats.restores += 1;
        self.kept = false;
        self.settle(choice.cursor, decoder, graph);
        Ok(())
    }

    /// The edge this searcher's next decision is most likely to commit,
    /// which a second searcher can search past in the meantime: the
    /// neighbour's next edge the grammar allows (what a copying search
    /// offers first and commits most of the time), or past the
    /// neighbour's end (or with none) the prior's first draw of the next
    /// expansion (its first child, committed unless the simulations favour
    /// another), drawn from that decision's own generator at the decoder's
    /// committed position (which it leaves as it was). `None` where the
    /// prior would draw `<EOS>`, and with kept subtrees (the next decision
    /// then depends on this searcher's tree).
    pub fn guess<const M: usize>(
        &mut self,
        decoder: &mut Decoder<'_, '_>,
        graph: &Graph<N, M>,
    ) -> Result<Option<Choice>, ModelError> {
        if self.kept || self.cfg.keep_subtree {
            return Ok(None);
        }
        if let Some((edge, cursor)) = self.next_copy(self.cursor as usize, graph) {
            return Ok(Some(Choice {
                edge,
                cursor,
                node: NONE,
            }));
        }
        let mut rng = decision_rng(&self.cfg, decoder);
        self.memo.clear();
        Ok(
            match sample_edge_memo(decoder, graph, &self.sampler, &mut rng, &mut self.memo)? {
                Drawn::Edge(t) => Some(Choice {
                    edge: t,
                    cursor: self.cursor,
                    node: NONE,
                }),
                Drawn::End(_) => None,
            },
        )
    }

    /// The committed prefix is now the graph and decoder as they stand,
    /// with neighbour cursor `cursor`: the decoder marked, the committed
    /// silhouette to be redrawn by the next decision (a searcher that
    /// takes two edges in a row draws once).
    fn settle<const M: usize>(&mut self, cursor: u16, decoder: &mut Decoder<'_, '_>, graph: &Graph<N, M>) {
        self.cursor = cursor;
        decoder.mark();
        self.committed = (graph.nodes().len(), graph.edges().len());
        self.drawn = false;
    }

    /// Draws the committed prefix's silhouette, if it changed since it was
    /// last drawn. The pipe rule gives a vertex's radius from all the
    /// edges below it, so each commit redraws the whole graph.
    fn draw_committed<const M: usize>(&mut self, graph: &Graph<N, M>) {
        if !self.drawn {
            self.sil.reset();
            self.base.clear();
            self.sil.draw_graph(graph, &mut self.base);
            self.drawn = true;
        }
    }

    /// Makes arena node `chosen`'s subtree the arena's: its nodes in
    /// breadth-first order at `0..K` (each node's children stay
    /// contiguous), links and kept decoder states moved with them, `chosen`
    /// the root. The subtree is staged in the free arena past the nodes in
    /// use (and in those nodes' state slots) first, then copied to the
    /// front, so nothing is overwritten before it is read. False, leaving
    /// the nodes in use as they were, where the free arena is too small
    /// (the next search then starts from an empty tree).
    fn keep(&mut self, chosen: usize) -> bool {
        let (base, len) = (self.used, self.nodes.len());
        if chosen >= base || base >= len {
            return false;
        }
        self.stage(chosen, base);
        self.nodes[base].parent = NONE;
        // The staged prefix is the walk's queue: `head` walks it, `tail`
        // ends it.
        let (mut head, mut tail) = (0usize, 1usize);
        while head < tail {
            let node = self.nodes[base + head];
            if node.expanded && node.children > 0 {
                let (first, count) = (node.first as usize, node.children as usize);
                if base + tail + count > len {
                    return false;
                }
                for c in 0..count {
                    self.stage(first + c, base + tail + c);
                    self.nodes[base + tail + c].parent = head as u32;
                }
                self.nodes[base + head].first = tail as u32;
                tail += count;
            }
            head += 1;
        }
        self.nodes.copy_within(base..base + tail, 0);
        for i in 0..tail {
            if self.nodes[i].cached {
                self.move_state(base + i, i);
            }
        }
        self.used = tail;
        self.stats.kept += tail as u32 - 1;
        true
    }

    /// Copies arena node `from` to `to`, its kept decoder state with it
    /// where both have a slot (else `to` is not kept).
    fn stage(&mut self, from: usize, to: usize) {
        self.nodes[to] = self.nodes[from];
        let cached = self.nodes[from].cached && from < self.slots && to < self.slots;
        if cached {
            self.move_state(from, to);
        }
        self.nodes[to].cached = cached;
    }

    /// Copies state slot `from` to slot `to` (both below `slots`).
    fn move_state(&mut self, from: usize, to: usize) {
        let (kv, sc, hd) = (self.sizes.kv, self.sizes.scales, self.sizes.hidden);
        self.states.kv.copy_within(from * kv..(from + 1) * kv, to * kv);
        self.states.scales.copy_within(from * sc..(from + 1) * sc, to * sc);
        self.states.hidden.copy_within(from * hd..(from + 1) * hd, to * hd);
    }

    /// The first neighbour edge from cursor `k` on that the grammar allows
    /// after `graph`, and the cursor once it is copied.
    fn next_copy<const M: usize>(
        &self,
        mut k: usize,
        graph: &Graph<N, M>,
    ) -> Option<([Token; MAX_TOKENS_PER_EDGE], u16)> {
        while let Some(e) = self.neighbour_edge(k) {
            if edge_allowed(graph, e) {
                let mut edge = [0; MAX_TOKENS_PER_EDGE];
                edge[..self.p].copy_from_slice(e);
                return Some((edge, (k + 1).min(u16::MAX as usize) as u16));
            }
            k += 1;
        }
        None
    }

    /// Neighbour edge `k` (p tokens), if the stream has it.
    fn neighbour_edge(&self, k: usize) -> Option<&[Token]> {
        edge_of(self.neighbour, self.p, k)
    }

    /// How many parts a decision's root children are dealt into
    /// ([`MctsConfig::parts`], at least 1).
    pub fn parts(&self) -> u8 {
        self.cfg.parts.max(1)
    }

    /// Starts a decision at the committed prefix: draws the committed
    /// silhouette and expands the root (or takes the kept one). Returns the
    /// root's candidate count: 0, the graph ends; 1, it is committed
    /// without simulating; more, [`Searcher::search_part`] searches them.
    /// Two searchers at the same prefix open the same root.
    pub fn open<const M: usize>(
        &mut self,
        decoder: &mut Decoder<'_, '_>,
        graph: &Graph<N, M>,
    ) -> Result<u8, ModelError> {
        self.rng = decision_rng(&self.cfg, decoder);
        self.part = None;
        self.limit = self.cap;
        self.draw_committed(graph);
        if self.kept && self.nodes[0].expanded && self.nodes[0].children > 0 {
            // The kept root's children stand; those not yet computed are
            // computed together, as after an expansion.
            let (first, n) = (self.nodes[0].first as usize, self.nodes[0].children as usize);
            if self.cfg.ratio >= 2 {
                self.push_children_in_lanes(first, first + n, decoder);
            }
        } else {
            self.nodes[0] = Node {
                cursor: self.cursor,
                ..Node::EMPTY
            };
            self.used = 1;
            self.expand(0, decoder, graph)?;
        }
        self.kept = false;
        // What the parts derive their generators from: the same for every
        // searcher that opened this root.
        self.part_seed = self.rng.clone().next_u64();
        let n = self.nodes[0].children;
        if n == 1 {
            self.stats.direct += 1;
        }
        Ok(n)
    }

    /// The root children of `part` (indices among the root's children,
    /// `0..n`): the parts split them in order into runs as even as they
    /// go, the neighbour's edge (drawn first) in part 0.
    pub fn part_children(&self, part: u8) -> core::ops::Range<usize> {
        let (n, parts, p) = (self.nodes[0].children as usize, self.parts() as usize, part as usize);
        (p * n / parts).min(n)..((p + 1) * n / parts).min(n)
    }

    /// Runs `part`'s simulations of the decision [`Searcher::open`]
    /// started; false where `stop` said to give up. With one part this is
    /// the whole search: the root's `n × ratio` simulations (less a kept
    /// root's earlier visits) by UCB over all its children. With more, the
    /// part's children get their share, `count × ratio`, selection at the
    /// root keeps to them (its log term counts their visits only), the
    /// draws come from a generator of the part's own, and the nodes it adds
    /// from an even share of the arena left after the root's expansion —
    /// so a part searched in another searcher (which opened the same root)
    /// gives the same statistics, whatever the other parts did.
    pub fn search_part<const M: usize>(
        &mut self,
        part: u8,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
        stop: &mut dyn FnMut() -> bool,
    ) -> Result<bool, ModelError> {
        self.search_part_with(part, decoder, graph, stop, &mut Alone)
    }

    /// [`Searcher::search_part`] with batched rounds' leaves offered to
    /// `helper` ([`MctsConfig::batch`]): the same statistics whether it
    /// plays them or not.
    pub fn search_part_with<const M: usize>(
        &mut self,
        part: u8,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
        stop: &mut dyn FnMut() -> bool,
        helper: &mut dyn Helper,
    ) -> Result<bool, ModelError> {
        self.search_part_watched(part, decoder, graph, stop, helper, &mut |_, _| {})
    }

    /// [`Searcher::search_part_with`], calling `watch` after each
    /// simulation of a decision searched as one part
    /// ([`Moment::Simulated`]; not with parts or batches).
    fn search_part_watched<const M: usize>(
        &mut self,
        part: u8,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
        stop: &mut dyn FnMut() -> bool,
        helper: &mut dyn Helper,
        watch: &mut dyn FnMut(&Self, Moment),
    ) -> Result<bool, ModelError> {
        let root = self.nodes[0];
        let n = root.children as u32;
        if n < 2 || part >= self.parts() {
            return Ok(true);
        }
        let budget = if self.parts() == 1 {
            // A kept root's earlier visits count towards the budget.
            (n * self.cfg.ratio as u32).saturating_sub(root.visits)
        } else {
            let run = self.part_children(part);
            let first = root.first as usize;
            let (from, to) = (first + run.start, first + run.end);
            self.part = Some((from, to));
            self.rng = Rng::derive(self.part_seed, part as u64 + 1);
            // The arena left after the root's expansion, shared evenly.
            let opened = first + n as usize;
            let share = self.cap.saturating_sub(opened) / self.parts() as usize;
            self.limit = (self.used + share).min(self.cap);
            if self.cfg.ratio >= 2 {
                self.push_children_in_lanes(from, to, decoder);
            }
            let visits: u32 = self.nodes[from..to].iter().map(|c| c.visits).sum();
            ((to - from) as u32 * self.cfg.ratio as u32).saturating_sub(visits)
        };
        let mut searched = Ok(true);
        if self.cfg.batch >= 2 {
            // Each part numbers its simulations apart from the others'.
            self.gathered = (part as u32) << 24;
            let mut done = 0;
            while done < budget {
                match self.round((budget - done).min(self.cfg.batch as u32), decoder, graph, stop, helper) {
                    Ok((n, Flow::Go)) => done += n,
                    Ok((_, Flow::Full)) => break,
                    Ok((_, Flow::Stopped)) => {
                        searched = Ok(false);
                        break;
                    }
                    Err(e) => {
                        searched = Err(e);
                        break;
                    }
                }
            }
        } else {
            let watched = self.parts() == 1;
            for i in 0..budget {
                if i > 0 && watched {
                    watch(self, Moment::Simulated);
                }
                if stop() {
                    searched = Ok(false);
                    break;
                }
                if self.used >= self.limit {
                    self.stats.early += 1;
                    break;
                }
                if let Err(e) = self.simulate(decoder, graph) {
                    searched = Err(e);
                    break;
                }
            }
        }
        self.part = None;
        self.limit = self.cap;
        searched
    }

    /// The part of the root child `choice` was decided at
    /// ([`Searcher::conclude`]), if it is one of this decision's root
    /// children: which of the searchers that searched the parts holds its
    /// subtree (and its kept decoder position).
    pub fn part_of(&self, choice: &Choice) -> Option<u8> {
        let root = &self.nodes[0];
        let (first, at) = (root.first as usize, choice.node as usize);
        if !root.expanded || at < first || at >= first + root.children as usize {
            return None;
        }
        (0..self.parts()).find(|&p| self.part_children(p).contains(&(at - first)))
    }

    /// Root child `i`'s statistics (visits, total reward) in this decision,
    /// if the root has it: what a part searched here tells a searcher that
    /// searched the others ([`Searcher::set_root_child`]).
    pub fn root_child(&self, i: usize) -> Option<(u32, f32)> {
        let root = &self.nodes[0];
        (i < root.children as usize && root.expanded).then(|| {
            let c = &self.nodes[root.first as usize + i];
            (c.visits, c.total)
        })
    }

    /// The decision's root child that copies the neighbour's next edge,
    /// with its decoder position, once [`Searcher::open`] has computed it
    /// (one part: every root child's with two simulations or more per
    /// child, the copy's alone with one): a second searcher that takes
    /// that edge as its guess ([`Searcher::guess`]) follows it
    /// ([`Searcher::follow`]) instead of computing it. `None` without such
    /// a child or its position.
    pub fn copy_child(&self) -> Option<(Choice, Saved<'_>)> {
        let root = &self.nodes[0];
        if !root.expanded || root.children == 0 {
            return None;
        }
        let at = root.first as usize;
        let c = &self.nodes[at];
        if c.end || c.cursor <= root.cursor {
            return None;
        }
        let choice = Choice {
            edge: c.edge,
            cursor: c.cursor,
            node: at as u32,
        };
        Some((choice, self.kept_state(at)?))
    }

    /// The edge this decision would commit were its simulations to stop
    /// now ([`Searcher::conclude`]), with its decoder position where the
    /// root kept it: as a decision goes on ([`Moment::Simulated`]) a
    /// better and better guess of its commit — past the neighbour's end
    /// half way through already right five times in ten where
    /// [`Searcher::guess`] is one in eight (BENCHMARKS.md, issue 21,
    /// session 31). `None` for the end or a child without a kept
    /// position.
    pub fn favourite(&self) -> Option<(Choice, Saved<'_>)> {
        let Decided::Edge(choice) = self.conclude() else {
            return None;
        };
        let saved = self.kept_state(choice.node as usize)?;
        // Another searcher takes it as a guess: no node of its arena.
        Some((Choice { node: NONE, ..choice }, saved))
    }

    /// Arena node `at`'s kept decoder position (the position right after
    /// its edge), where it has one.
    fn kept_state(&self, at: usize) -> Option<Saved<'_>> {
        if !self.nodes.get(at)?.cached || at >= self.slots {
            return None;
        }
        let (kv, sc, hd) = (self.sizes.kv, self.sizes.scales, self.sizes.hidden);
        let slot = |each: usize| at * each..(at + 1) * each;
        Some(Saved {
            kv: self.states.kv.get(slot(kv))?,
            scales: self.states.scales.get(slot(sc))?,
            hidden: self.states.hidden.get(slot(hd))?,
        })
    }

    /// Sets root child `i`'s statistics to those a part searched in
    /// another searcher found ([`Searcher::root_child`]); false, changing
    /// nothing, where the root has no such child.
    pub fn set_root_child(&mut self, i: usize, visits: u32, total: f32) -> bool {
        let root = self.nodes[0];
        if i >= root.children as usize || !root.expanded {
            return false;
        }
        let c = &mut self.nodes[root.first as usize + i];
        c.visits = visits;
        c.total = total;
        true
    }

    /// What the decision comes to once every part is searched (here, or
    /// elsewhere and set with [`Searcher::set_root_child`]): the edge to
    /// commit, or the end.
    pub fn conclude(&self) -> Decided {
        let root = self.nodes[0];
        let n = root.children as usize;
        if n == 0 {
            return Decided::End;
        }
        // The child with the best mean (ties and the unvisited: the first
        // drawn, i.e. the prior's own choice).
        let first = root.first as usize;
        let mut best = first;
        for i in first..first + n {
            let (c, b) = (&self.nodes[i], &self.nodes[best]);
            if c.visits > 0 && (b.visits == 0 || c.mean() > b.mean()) {
                best = i;
            }
        }
        // The neighbour's edge (drawn first when offered) stands unless an
        // edit beats it by the margin.
        let copy = &self.nodes[first];
        let offered = copy.cursor > root.cursor && !copy.end;
        if offered && best != first && copy.visits > 0 && copy.mean() + self.cfg.edit_margin >= self.nodes[best].mean()
        {
            best = first;
        }
        let chosen = self.nodes[best];
        if chosen.end {
            Decided::End
        } else {
            Decided::Edge(Choice {
                edge: chosen.edge,
                cursor: chosen.cursor,
                node: best as u32,
            })
        }
    }

    /// Draws up to `candidates` edges at the decoder's current state and adds
    /// the distinct ones as children of `at`.
    fn expand<const M: usize>(
        &mut self,
        at: usize,
        decoder: &mut Decoder<'_, '_>,
        graph: &Graph<N, M>,
    ) -> Result<(), ModelError> {
        let first = self.used;
        let cursor = self.nodes[at].cursor;
        // The neighbour's next edge the grammar allows here, first.
        let (offered, copied) = self.add_copy_child(at, graph);
        self.memo.clear();
        let mut count = u8::from(copied.is_some());
        for _ in 0..self.cfg.candidates.max(1) {
            if self.used >= self.limit {
                break;
            }
            let drawn = sample_edge_memo(decoder, graph, &self.sampler, &mut self.rng, &mut self.memo)?;
            let (edge, end) = match drawn {
                Drawn::Edge(t) => (t, false),
                Drawn::End(_) => ([0; MAX_TOKENS_PER_EDGE], true),
            };
            // While the neighbour offers an edge, `<EOS>` (a cut) is no
            // candidate: cutting a retrieved graph to raise the overlap
            // loses real parts (docs/results.md, issue 20).
            let cut = end && offered;
            let seen = cut
                || self.nodes[first..first + count as usize]
                    .iter()
                    .any(|c| c.end == end && c.edge == edge);
            if !seen {
                self.nodes[self.used] = Node {
                    edge,
                    end,
                    cursor,
                    parent: at as u32,
                    ..Node::EMPTY
                };
                self.used += 1;
                count += 1;
            }
            // A full decoder or graph (drawn without touching the RNG) has
            // one child: the end.
            if drawn == Drawn::End(Stop::Full) {
                break;
            }
        }
        let node = &mut self.nodes[at];
        node.expanded = true;
        node.first = first as u32;
        node.children = count;
        // With two or more simulations per root child the search comes back
        // to most of them and draws from them, which needs their decoder
        // positions; with one, only the committed child's is ever needed.
        // In parts, each part computes its own children's (`search_part`).
        if at == 0 && self.cfg.ratio >= 2 && self.cfg.parts <= 1 {
            self.push_children_in_lanes(first, first + count as usize, decoder);
        } else if at == 0 && self.cfg.parts <= 1 && copied.is_some() {
            // With one simulation per child, the copy's position now: its
            // one simulation needs it anyway, and a second searcher that
            // takes the copy as its guess follows it from here
            // ([`Searcher::copy_child`]) instead of computing it again.
            self.push_children_in_lanes(first, first + 1, decoder);
        }
        Ok(())
    }

    /// Computes and keeps, in lanes, the positions of arena nodes
    /// `from..to` (siblings whose parent is the decoder's current state):
    /// runs of edge children that have slots, as many at a time as there
    /// are lanes. Where a batch fails (a full sequence), its nodes stay
    /// unkept and are pushed one by one if visited, failing there as before.
    fn push_children_in_lanes(&mut self, from: usize, to: usize, decoder: &mut Decoder<'_, '_>) {
        let p = self.p;
        let (kv, sc, hd) = (self.sizes.kv, self.sizes.scales, self.sizes.hidden);
        // `Lanes::count` is at most MAX_LANES; only kept nodes can take lanes.
        let (lanes, to) = (self.lane_count, to.min(self.slots));
        if lanes < 2 {
            return;
        }
        let mut i = from;
        while i < to {
            let node = &self.nodes[i];
            if node.end || node.cached {
                i += 1;
                continue;
            }
            // The run of edge children from `i`, up to the lanes there are.
            let mut n = 0;
            let mut edges = [0 as Token; MAX_LANES * MAX_TOKENS_PER_EDGE];
            while n < lanes && i + n < to && !self.nodes[i + n].end && !self.nodes[i + n].cached {
                edges[n * p..(n + 1) * p].copy_from_slice(&self.nodes[i + n].edge[..p]);
                n += 1;
            }
            let done = decoder.push_lanes(
                &edges[..n * p],
                &mut self.lanes,
                &mut self.states.kv[i * kv..(i + n) * kv],
                &mut self.states.scales[i * sc..(i + n) * sc],
                &mut self.states.hidden[i * hd..(i + n) * hd],
            );
            if done.is_ok() {
                self.stats.lanes += n as u32;
                for node in &mut self.nodes[i..i + n] {
                    node.cached = true;
                }
            }
            i += n;
        }
    }

    /// Adds, as the next arena node, a child of `at` holding the
    /// neighbour's next edge the grammar allows after `at`'s cursor.
    /// Returns whether the neighbour offers such an edge, and the child's
    /// index if there was room for it.
    fn add_copy_child<const M: usize>(&mut self, at: usize, graph: &Graph<N, M>) -> (bool, Option<usize>) {
        let Some((edge, cursor)) = self.next_copy(self.nodes[at].cursor as usize, graph) else {
            return (false, None);
        };
        if self.used >= self.limit {
            return (true, None);
        }
        self.nodes[self.used] = Node {
            edge,
            cursor,
            parent: at as u32,
            ..Node::EMPTY
        };
        self.used += 1;
        (true, Some(self.used - 1))
    }

    /// The child of `at` that UCB selects (an unvisited one first); at the
    /// root of a part, among the part's children, counting their visits.
    fn select(&self, at: usize) -> usize {
        let node = &self.nodes[at];
        let (first, end, visits) = match self.part {
            Some((from, to)) if at == 0 => (from, to, self.nodes[from..to].iter().map(Node::seen).sum()),
            _ => (
                node.first as usize,
                node.first as usize + node.children as usize,
                node.seen(),
            ),
        };
        let ln_n = libm::logf(visits.max(1) as f32);
        let mut best = first;
        let mut best_score = f32::NEG_INFINITY;
        for i in first..end {
            let c = &self.nodes[i];
            // Virtual visits count with no reward (virtual loss); outside
            // a batched round there are none and this is the plain UCB.
            let seen = c.seen();
            if seen == 0 {
                return i;
            }
            let mean = c.total / seen as f32;
            let score = mean + self.cfg.exploration * libm::sqrtf(ln_n / (1.0 + seen as f32));
            if score > best_score {
                best_score = score;
                best = i;
            }
        }
        best
    }

    /// Follows arena node `at`'s edge in the graph and the decoder now;
    /// false if the graph or the decoder is full.
    fn apply_node<const M: usize>(
        &mut self,
        at: usize,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> Result<bool, ModelError> {
        let followed = self.descend(at, decoder, graph)?;
        self.flush(decoder)?;
        Ok(followed)
    }

    /// Follows arena node `at`'s edge in the graph now and in the decoder
    /// when a draw needs it ([`Searcher::flush`]); false, as an immediate
    /// push would be, if the graph or the decoder (with the positions
    /// still pending) is full.
    fn descend<const M: usize>(
        &mut self,
        at: usize,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> Result<bool, ModelError> {
        let p = self.p;
        if append_edge(graph, &self.nodes[at].edge[..p]).is_err() || decoder.room() <= self.pending_len {
            return Ok(false);
        }
        if self.pending_len == PENDING {
            self.flush(decoder)?;
        }
        self.pending[self.pending_len] = at as u32;
        self.pending_len += 1;
        Ok(true)
    }

    /// Brings the decoder to the end of the current path: each pending
    /// state's position put back if kept, else computed (and kept, if the
    /// state has a slot).
    fn flush(&mut self, decoder: &mut Decoder<'_, '_>) -> Result<(), ModelError> {
        for i in 0..self.pending_len {
            let at = self.pending[i] as usize;
            if !self.put(at, decoder) {
                // `descend` checked the room, and tree edges are in range.
                self.pending_len = 0;
                return Err(ModelError::SequenceFull);
            }
        }
        self.pending_len = 0;
        Ok(())
    }

    /// Puts arena node `at`'s position in the decoder: restored if kept,
    /// else pushed and kept if the node has a slot; false if the decoder
    /// refuses it.
    fn put(&mut self, at: usize, decoder: &mut Decoder<'_, '_>) -> bool {
        let p = self.p;
        let edge = self.nodes[at].edge;
        let (kv, sc, hd) = (self.sizes.kv, self.sizes.scales, self.sizes.hidden);
        let slot = |i: usize, each: usize| i * each..(i + 1) * each;
        if self.nodes[at].cached {
            self.stats.restores += 1;
            return decoder
                .restore_edge(
                    &self.states.kv[slot(at, kv)],
                    &self.states.scales[slot(at, sc)],
                    &self.states.hidden[slot(at, hd)],
                )
                .is_ok();
        }
        self.stats.pushes += 1;
        if decoder.push_edge(&edge[..p]).is_err() {
            return false;
        }
        if at < self.slots {
            let saved = decoder.save_last(
                &mut self.states.kv[slot(at, kv)],
                &mut self.states.scales[slot(at, sc)],
                &mut self.states.hidden[slot(at, hd)],
            );
            self.nodes[at].cached = saved.is_ok();
        }
        true
    }

    /// Follows `edge` in the graph and the decoder; false if either is full.
    fn apply<const M: usize>(
        &mut self,
        edge: &[Token],
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> bool {
        let ok = append_edge(graph, edge).is_ok() && decoder.push_edge(edge).is_ok();
        self.stats.pushes += 1;
        ok
    }

    /// One selection–expansion–simulation–propagation round.
    fn simulate<const M: usize>(
        &mut self,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> Result<(), ModelError> {
        if let Gathered::Leaf { at, live } = self.gather(decoder, graph)? {
            let mut rng = self.rng.clone();
            let played = self.playout(at, live, &mut rng, decoder, graph);
            self.rng = rng;
            let played = played?;
            self.backup(at, played);
            self.back_to_committed(decoder, graph);
        }
        Ok(())
    }

    /// Selection and expansion: follows UCB from the root to a leaf
    /// (expanding a leaf seen before and moving to its first child), the
    /// graph and the decoder left there. A first child that only repeats
    /// its parent's completion is added at once ([`Searcher::repeats_parent`])
    /// and the searcher is back at the committed prefix.
    fn gather<const M: usize>(
        &mut self,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> Result<Gathered, ModelError> {
        let mut at = 0;
        let mut live = true;
        // Selection.
        while self.nodes[at].expanded && self.nodes[at].children > 0 {
            at = self.select(at);
            if self.nodes[at].end {
                live = false;
                break;
            }
            if !self.descend(at, decoder, graph)? {
                live = false;
                break;
            }
        }
        // Expansion of a leaf seen before; the simulation starts from its
        // first child.
        if live && self.nodes[at].visits > 0 && !self.nodes[at].expanded {
            self.flush(decoder)?;
            self.expand(at, decoder, graph)?;
            if self.nodes[at].children > 0 {
                let parent = at;
                at = self.nodes[at].first as usize;
                if self.repeats_parent(parent, at, decoder, graph) {
                    // Its completion is the parent's: the same graph, the
                    // same reward, so neither is recomputed (module docs).
                    let reward = self.nodes[parent].total;
                    self.nodes[at].copied = true;
                    self.stats.simulations += 1;
                    self.stats.repeated += 1;
                    self.propagate(at, reward);
                    self.back_to_committed(decoder, graph);
                    return Ok(Gathered::Done);
                }
                live = !self.nodes[at].end && self.descend(at, decoder, graph)?;
            }
        }
        Ok(Gathered::Leaf { at, live })
    }

    /// Simulation from the leaf [`Searcher::gather`] reached (graph and
    /// decoder there; `live` false where the leaf is `<EOS>` or did not
    /// fit): the rest of the neighbour copied (graph only), or the prior
    /// rolled out with `rng`; then the reward.
    fn playout<const M: usize>(
        &mut self,
        at: usize,
        live: bool,
        rng: &mut Rng,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> Result<Played, ModelError> {
        let p = graph.schema().tokens_per_edge();
        let mut k = self.nodes[at].cursor as usize;
        let completed = live && self.neighbour_edge(k).is_some();
        if completed {
            // The table holds the graph's vertices from here on; one too
            // small for them is not valid, and the copy then scans (the
            // same graph either way).
            let mut table = self.table.as_mut();
            if let Some(t) = table.as_deref_mut() {
                t.build(graph);
            }
            while let Some(e) = edge_of(self.neighbour, self.p, k) {
                let appended = match table.as_deref_mut() {
                    Some(t) => append_if_allowed_in(graph, t, e),
                    None => append_if_allowed(graph, e),
                };
                if appended.is_err() {
                    break;
                }
                k += 1;
            }
        } else if live {
            self.flush(decoder)?;
            for _ in 0..self.cfg.rollout {
                match sample_edge(decoder, graph, &self.sampler, rng)? {
                    Drawn::End(_) => break,
                    Drawn::Edge(t) => {
                        if !self.apply(&t[..p], decoder, graph) {
                            break;
                        }
                    }
                }
            }
        }
        Ok(Played {
            reward: self.reward(graph, completed),
            completed,
        })
    }

    /// Adds a played leaf's reward to it and every state above it.
    fn backup(&mut self, at: usize, played: Played) {
        self.stats.simulations += 1;
        self.nodes[at].copied = played.completed && self.nodes[at].visits == 0;
        self.propagate(at, played.reward);
    }

    /// Counts (`hold`) or uncounts a virtual visit of `at` and every
    /// state above it: a gathered leaf whose reward is not added yet.
    fn hold(&mut self, at: usize, hold: bool) {
        let mut i = at as u32;
        while i != NONE {
            let node = &mut self.nodes[i as usize];
            node.pending = if hold {
                node.pending.saturating_add(1)
            } else {
                node.pending.saturating_sub(1)
            };
            i = node.parent;
        }
    }

    /// The leaf [`Searcher::gather`] left the graph at, for another
    /// searcher to play ([`Searcher::play`]): the edges the graph holds
    /// past the committed prefix, the leaf's cursor and liveness and the
    /// rollout's generator. None where the path is longer than a
    /// [`Leaf`] holds (the leaf is then played here).
    fn leaf_of<const M: usize>(&self, at: usize, live: bool, rng: &Rng, graph: &Graph<N, M>) -> Option<Leaf> {
        let depth = graph.edges().len().checked_sub(self.committed.1)?;
        if depth > LEAF_EDGES {
            return None;
        }
        let mut leaf = Leaf {
            edges: [[0; MAX_TOKENS_PER_EDGE]; LEAF_EDGES],
            depth: depth as u8,
            cursor: self.nodes[at].cursor,
            live,
            rng: rng.clone(),
        };
        // The appended edges are the path's, `at` itself only if it went
        // into the graph (a leaf that did not fit, or `<EOS>`, did not: the
        // path is then one longer than the graph's part past the prefix).
        let mut i = at as u32;
        if self.path_len(at) > depth {
            i = self.nodes[at].parent;
        }
        for d in (0..depth).rev() {
            if i == NONE || i == 0 {
                return None;
            }
            leaf.edges[d] = self.nodes[i as usize].edge;
            i = self.nodes[i as usize].parent;
        }
        (i == 0).then_some(leaf)
    }

    /// States on the path from the root to `at`, the root not counted.
    fn path_len(&self, at: usize) -> usize {
        let (mut n, mut i) = (0, at as u32);
        while i != NONE && i != 0 {
            n += 1;
            i = self.nodes[i as usize].parent;
        }
        n
    }

    /// One batched round of up to `count` simulations (module docs):
    /// leaves gathered one after another, each with the ones before it
    /// held as virtual visits; each whose path fits a [`Leaf`] is offered
    /// to `helper`, and those it does not take are played here as they are
    /// gathered; then every reward is added in the order gathered. Returns
    /// the simulations gathered and whether the search goes on.
    fn round<const M: usize>(
        &mut self,
        count: u32,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
        stop: &mut dyn FnMut() -> bool,
        helper: &mut dyn Helper,
    ) -> Result<(u32, Flow), ModelError> {
        // Each gathered leaf: its node, and its result if played here.
        let mut leaves = [(0usize, None::<Played>); MAX_BATCH];
        let (mut gathered, mut held, mut sent) = (0u32, 0usize, 0u32);
        let mut flow = Flow::Go;
        let mut failed = None;
        while gathered < count.min(MAX_BATCH as u32) {
            if stop() {
                flow = Flow::Stopped;
                break;
            }
            if self.used >= self.limit {
                self.stats.early += 1;
                flow = Flow::Full;
                break;
            }
            let mut rng = Rng::derive(self.part_seed ^ BATCH_SALT, self.gathered as u64);
            self.gathered += 1;
            gathered += 1;
            let (at, live) = match self.gather(decoder, graph) {
                Ok(Gathered::Leaf { at, live }) => (at, live),
                Ok(Gathered::Done) => continue,
                Err(e) => {
                    failed = Some(e);
                    break;
                }
            };
            let away = self
                .leaf_of(at, live, &rng, graph)
                .is_some_and(|leaf| helper.send(&leaf));
            sent += u32::from(away);
            let played = if away {
                None
            } else {
                match self.playout(at, live, &mut rng, decoder, graph) {
                    Ok(p) => Some(p),
                    Err(e) => {
                        failed = Some(e);
                        break;
                    }
                }
            };
            self.back_to_committed(decoder, graph);
            self.hold(at, true);
            leaves[held] = (at, played);
            held += 1;
        }
        self.stats.helped += sent;
        if let Some(e) = failed {
            // The leaves sent away are waited for, so that the helper is
            // ready for the next round.
            for _ in 0..sent {
                helper.receive()?;
            }
            self.back_to_committed(decoder, graph);
            return Err(e);
        }
        // The helper answers in the order the leaves were sent.
        for &(at, played) in &leaves[..held] {
            self.hold(at, false);
            let played = match played {
                Some(p) => p,
                None => helper.receive()?,
            };
            self.backup(at, played);
        }
        Ok((gathered, flow))
    }

    /// Plays a leaf another searcher at the same committed prefix (same
    /// model, picture, neighbour and setting) gathered in a batched round
    /// ([`Helper`]): its edges followed, then the copy or the rollout and
    /// the reward, exactly as that searcher would play it; this searcher's
    /// arena holds the path meanwhile (its next decision starts afresh).
    /// The decoder and the graph are back at the committed prefix after.
    pub fn play<const M: usize>(
        &mut self,
        leaf: &Leaf,
        decoder: &mut Decoder<'_, '_>,
        graph: &mut Graph<N, M>,
    ) -> Result<Played, ModelError> {
        let depth = leaf.depth as usize;
        if depth > LEAF_EDGES || depth + 1 > self.nodes.len() {
            return Err(ModelError::WorkspaceTooSmall);
        }
        self.draw_committed(graph);
        self.kept = false;
        self.nodes[0] = Node {
            cursor: self.cursor,
            ..Node::EMPTY
        };
        for d in 0..depth {
            self.nodes[d + 1] = Node {
                edge: leaf.edges[d],
                cursor: leaf.cursor,
                parent: d as u32,
                ..Node::EMPTY
            };
        }
        self.used = depth + 1;
        let mut descended = Ok(true);
        for d in 1..=depth {
            descended = self.descend(d, decoder, graph);
            if !matches!(descended, Ok(true)) {
                break;
            }
        }
        let mut rng = leaf.rng.clone();
        let played = match descended {
            Ok(_) => self.playout(depth, leaf.live, &mut rng, decoder, graph),
            Err(e) => Err(e),
        };
        self.back_to_committed(decoder, graph);
        played
    }

    /// Back to the committed prefix after a simulation: no pending
    /// positions, the decoder rolled back, the graph and the drawer's
    /// per-vertex state truncated.
    fn back_to_committed<const M: usize>(&mut self, decoder: &mut Decoder<'_, '_>, graph: &mut Graph<N, M>) {
        self.pending_len = 0;
        decoder.rollback();
        graph.truncate(self.committed.0, self.committed.1);
        self.sil.forget_from(self.committed.0);
    }

    /// Reward propagation: `reward` added to `at` and every state above it.
    fn propagate(&mut self, at: usize, reward: f32) {
        let mut i = at as u32;
        while i != NONE {
            let node = &mut self.nodes[i as usize];
            node.visits += 1;
            node.total += reward;
            i = node.parent;
        }
    }

    /// Whether simulating `child`, the first child of `parent` just
    /// expanded, would only repeat `parent`'s one simulation: `parent`'s
    /// reward is its copied completion, `child` is the neighbour edge that
    /// completion began with, and the rest of the neighbour is still there
    /// to copy after it — then `child`'s completed graph is `parent`'s, edge
    /// for edge. Also requires that the decoder and the graph have room for
    /// `child`, as its own simulation would need.
    fn repeats_parent<const M: usize>(
        &self,
        parent: usize,
        child: usize,
        decoder: &Decoder<'_, '_>,
        graph: &Graph<N, M>,
    ) -> bool {
        let (x, c) = (&self.nodes[parent], &self.nodes[child]);
        self.cfg.reuse_completions
            && x.copied
            && x.visits == 1
            && !c.end
            && c.cursor > x.cursor
            && self.neighbour_edge(c.cursor as usize).is_some()
            && decoder.room() > 0
            && graph.edges().len() < M
            && graph.nodes().len() + 2 <= N
    }

    /// The overlap reward of the graph as it stands (committed prefix drawn
    /// in `base`, the rest drawn now): for a graph `completed` by copying
    /// the neighbour, its IoU — the candidates are whole graphs, and the
    /// linear reward would prefer a precise stub to a whole tree — else the
    /// λ-weighted reward of a partial graph.
    fn reward<const M: usize>(&mut self, graph: &Graph<N, M>, completed: bool) -> f32 {
        if self.scratch.copy_from(&self.base).is_err() {
            return 0.0;
        }
        for i in self.committed.1..graph.edges().len() {
            self.sil.draw_edge(graph, i, &mut self.scratch);
        }
        let overlap = Overlap::with_target_count(&self.target, self.target_count, &self.scratch);
        if completed {
            overlap.iou()
        } else {
            overlap.reward(self.cfg.lambda)
        }
    }
}
