//! Silhouette fit (DESIGN §8): a reconstruction's vertices nudged, a few
//! quantisation bins at a time, in the picture's plane until its silhouette
//! matches the input mask as well as such moves allow.
//!
//! The prior and the search choose a graph's *structure* — how many arms,
//! where branches fork, which bank sample to copy — and their coordinates
//! come from the prior's bins or from another object (a copied neighbour).
//! The fit keeps the structure and moves only what the silhouette measures
//! directly, along x and y: a branch (a vertex whose parent has another
//! child, with everything hanging off it) rigidly, a plant's tip (its last
//! segment stretches), a bridge's vertex, a cactus vertex's radius. Inner
//! chain vertices never move alone (that kinks an arm), and depth (z),
//! which one picture does not show, stays as the prior left it — but for
//! one move: the whole graph mirrored in depth (z → −z), tried first for
//! bridges, whose copied neighbour may be the picture's bridge turned the
//! other way (the two silhouettes differ only by perspective and the
//! camera's elevation). Which moves each category gets was measured on
//! validation seeds (docs/results.md).
//!
//! The rule, deterministic for a graph and a mask: coordinate descent over
//! the vertices in index order, each trying its moves at a step of 4, then
//! 2, then 1 bins (trees: 16, 8, 4); a move stays when it raises the
//! silhouette IoU by more than [`FitConfig::min_gain`], and a step repeats
//! while a pass improves (at most [`FitConfig::passes`]);
//! [`FitConfig::max_trials`] bounds the silhouettes drawn. A move is refused without drawing when it would push
//! a vertex past the end bins, change which vertex is lowest (the root the
//! drawer and the decoders grow from), or give a vertex another's quantised
//! key (they would become one when tokenised). Bridge supports stay on
//! their footings. Coordinates stay on bin centres, as decoded graphs have
//! them.
//!
//! Nothing allocates: the graph is edited in place; the masks and the
//! drawer are the search's [`Buffers`] (free once the search is done).
//!
//! *Two drawers.* Almost every trial fails (a cactus keeps 66 of 679), so
//! while the fit draws one trial a [`Helper`] — the host's second core —
//! draws the trial that comes after it should it fail ([`fit_helped`]).
//! When it does fail the helper's IoU is the fit's next, two trials for
//! the time of one; when it stays, the helper's work is dropped and the
//! walk goes on from the kept move. A trial's IoU depends only on the
//! graph it moves (coordinates on bin centres, the drawer's derived
//! radii and tree those of the graph before the moves), so the graph and
//! every figure are the one-drawer fit's, bit for bit.

use crate::graph::{dequantize, dequantize_coord, quantize, quantize_coord, Category, Graph, BINS};
use crate::mcts::{mask_from_image, Buffers, MASK_SIDE};
use crate::model::ModelError;
use crate::raster::{Bitmask, Overlap, RadiusRules, Silhouette};

/// How hard the fit tries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// Steps in bins, coarse to fine (0 ends the list).
    pub steps: [u8; 3],
    /// Passes over the vertices per step at most.
    pub passes: u8,
    /// The IoU gain a move must exceed to stay.
    pub min_gain: f32,
    /// Silhouettes drawn at most (bounds the time on large graphs).
    pub max_trials: u32,
    /// Which moves are tried: [`FitConfig::SUBTREE`], [`FitConfig::VERTEX`],
    /// [`FitConfig::RADIUS`], [`FitConfig::MIRROR`] or'd together.
    pub moves: u8,
    /// Bank samples to choose the neighbour from (the nearest masks, ranked
    /// by [`FitConfig::rank`], see [`crate::reconstruct::retrieve_fitted`]);
    /// 1: the nearest mask.
    pub candidates: u8,
    /// How the candidates are ranked.
    pub rank: Rank,
    /// For [`Rank::Fitted`]: how much higher than the nearest mask's its
    /// fitted IoU a farther candidate's must be to be chosen instead (0:
    /// any higher). The silhouette cannot see depth, so a swap on a small
    /// difference risks a shape that is worse in 3D.
    pub swap_margin: f32,
    /// Whether the neighbour is chosen among the bank samples of the
    /// family the prior decodes for the picture ([`crate::family`], see
    /// [`crate::reconstruct::prior_family`]); false: among all.
    pub family: bool,
    /// The share of each vertex's depth offset from the root the fit keeps
    /// (1: all). A picture from one side fixes where a vertex is across and
    /// up, not how far in front or behind: that the copied neighbour
    /// guesses, and the silhouette cannot check it. Under a squared
    /// distance the best guess of an offset that is only partly right is a
    /// shorter one (the posterior mean lies nearer the middle than the
    /// sample), so cacti pull their copied depths a quarter of the way in —
    /// measured on validation and training pictures, docs/results.md; the
    /// bridge's and the pine's depths, set by their structure, are kept.
    pub depth: f32,
    /// The share of its moves the fit keeps (1: all): each vertex ends at
    /// where it stood before the moves plus this share of how far they took
    /// it across and up, and its radius likewise (the mirror and the depth
    /// share stay whole). The moves chase the silhouette, which is the
    /// truth's plus what the picture leaves open (depth, overlap); taking a
    /// part of each is the shrunken estimate that errs less in 3D on
    /// average (docs/results.md). The ranking fit of the candidates
    /// ([`FitConfig::quick`]) keeps its moves whole.
    pub share: f32,
}

impl FitConfig {
    /// Translate a vertex with everything hanging off it (plants).
    pub const SUBTREE: u8 = 1;
    /// Translate one vertex.
    pub const VERTEX: u8 = 2;
    /// Change a vertex's radius (cacti).
    pub const RADIUS: u8 = 4;
    /// First try the whole graph mirrored in depth (z → −z): the same
    /// object seen from the other side, whose silhouette differs only by
    /// perspective and the camera's elevation (bridges).
    pub const MIRROR: u8 = 8;

    /// No fit at all.
    pub const OFF: FitConfig = FitConfig {
        steps: [0; 3],
        passes: 0,
        min_gain: 0.0,
        max_trials: 0,
        moves: 0,
        candidates: 1,
        rank: Rank::Fitted,
        swap_margin: 0.0,
        family: false,
        depth: 1.0,
        share: 1.0,
    };

    /// The shipped settings for `category`, host and firmware alike: cacti
    /// copy the medoid of the shapes of the 16 nearest masks of the prior's
    /// family and move branches and radii (single-vertex moves made arms
    /// zigzag); trees and pines move branches and tips (trees 16, 8 then 4
    /// bins at a time, up to 6,000 silhouettes), and pines copy the
    /// medoid of the 16 nearest masks' shapes; bridges try the mirror in
    /// depth, move single vertices and choose their neighbour among the 4
    /// nearest masks by fitted IoU (the nearest unless another's is 0.01
    /// higher); pines keep half of their moves, bridges three quarters.
    pub const fn for_category(category: Category) -> FitConfig {
        // What every category shares; each arm says how it differs.
        let base = FitConfig {
            steps: [4, 2, 1],
            passes: 3,
            min_gain: 1e-4,
            max_trials: 3_000,
            ..FitConfig::OFF
        };
        let plant = FitConfig::SUBTREE | FitConfig::VERTEX;
        match category {
            Category::Cactus => FitConfig {
                moves: FitConfig::SUBTREE | FitConfig::RADIUS,
                max_trials: 4_000,
                candidates: 16,
                rank: Rank::Medoid,
                family: true,
                depth: 0.75,
                ..base
            },
            // A tree's branches are long and its copied or decoded ones
            // often far from the picture's: coarser steps move them there
            // (docs/results.md, session 18).
            Category::Tree | Category::LeafyTree => FitConfig {
                steps: [16, 8, 4],
                max_trials: 6_000,
                moves: plant,
                ..base
            },
            // Pines and bridges keep a part of their moves (`share`): better
            // on validation and training pictures alike, where cacti and
            // trees lose (docs/results.md, session 25).
            Category::Pine => FitConfig {
                moves: plant,
                candidates: 16,
                rank: Rank::Medoid,
                share: 0.5,
                ..base
            },
            // A bridge's candidates differ most in depth, which their
            // silhouettes barely show: the nearest mask stays unless
            // another fits 0.01 better (validation and training pictures,
            // docs/results.md, session 20).
            Category::Bridge => FitConfig {
                moves: FitConfig::VERTEX | FitConfig::MIRROR,
                candidates: 4,
                swap_margin: 0.01,
                share: 0.75,
                ..base
            },
        }
    }

    /// The lighter fit that ranks a neighbour's candidates: the first two
    /// steps, one pass each, a quarter of the budget.
    pub const fn quick(&self) -> FitConfig {
        FitConfig {
            steps: [self.steps[0], self.steps[1], 0],
            passes: 1,
            max_trials: self.max_trials / 4,
            share: 1.0,
            ..*self
        }
    }

    /// Whether the neighbour is chosen otherwise than as the nearest mask
    /// (several fitted candidates, or the prior's family).
    pub fn chooses_neighbour(&self) -> bool {
        !self.is_off() && (self.candidates > 1 || self.family)
    }

    /// Whether the fit does anything.
    pub fn is_off(&self) -> bool {
        self.passes == 0 || self.max_trials == 0 || self.steps[0] == 0
    }
}

/// How [`crate::reconstruct::retrieve_fitted`] ranks the neighbour's
/// candidates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rank {
    /// The best silhouette IoU after a quick fit of each
    /// ([`FitConfig::quick`]).
    Fitted,
    /// The medoid of their shapes ([`crate::retrieval::Bank::medoid`]):
    /// no fit, and the guess that errs least on average in 3D when the
    /// mask admits them all.
    Medoid,
}

/// What a fit did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FitStats {
    /// Silhouettes drawn.
    pub trials: u32,
    /// Moves kept.
    pub moves: u32,
    /// IoU before the fit.
    pub iou_before: f32,
    /// IoU after it.
    pub iou_after: f32,
}

/// One candidate move of vertex `v`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Move {
    /// Translate `v` and its descendants along an axis (0 x, 1 y) by bins.
    Subtree(u8, i8),
    /// Translate `v` alone.
    Vertex(u8, i8),
    /// Change `v`'s radius by bins (cacti).
    Radius(i8),
}

/// The moves tried for a vertex of `category` at step `s`, in order.
fn moves(category: Category, set: u8, s: i8, out: &mut [Move; 10]) -> usize {
    let mut n = 0;
    let mut push = |m: Move| {
        out[n] = m;
        n += 1;
    };
    for axis in 0..2u8 {
        for d in [s, -s] {
            if category.is_plant() && set & FitConfig::SUBTREE != 0 {
                push(Move::Subtree(axis, d));
            }
            if set & FitConfig::VERTEX != 0 {
                push(Move::Vertex(axis, d));
            }
        }
    }
    if category == Category::Cactus && set & FitConfig::RADIUS != 0 {
        push(Move::Radius(s));
        push(Move::Radius(-s));
    }
    n
}

/// Fits `graph` to the mask of `image` (a model input, 128×128×4; channel 3
/// is the mask) in place, drawing with `buffers`' drawer into its scratch
/// masks. A graph without vertices, or an `OFF` config, is left as it is.
pub fn fit<const N: usize, const M: usize>(
    image: &[u8],
    graph: &mut Graph<N, M>,
    cfg: &FitConfig,
    buffers: &mut Buffers<'_, N>,
) -> Result<FitStats, ModelError> {
    fit_helped(image, graph, cfg, buffers, &mut Alone)
}

/// [`fit`] with a second drawer (module docs, *Two drawers*): while this
/// one draws a trial, `helper` draws the trial that comes next should this
/// one fail. The graph and the figures are [`fit`]'s bit for bit.
pub fn fit_helped<const N: usize, const M: usize, H: Helper<N, M> + ?Sized>(
    image: &[u8],
    graph: &mut Graph<N, M>,
    cfg: &FitConfig,
    buffers: &mut Buffers<'_, N>,
    helper: &mut H,
) -> Result<FitStats, ModelError> {
    let mut lane = Lane::new(image, buffers)?;
    let mut best = lane.draw(graph);
    let mut stats = FitStats {
        trials: 1,
        moves: 0,
        iou_before: best,
        iou_after: best,
    };
    let n = graph.nodes().len().min(N);
    if cfg.is_off() || n == 0 {
        return Ok(stats);
    }
    let root = lowest(graph);
    if cfg.moves & FitConfig::MIRROR != 0 {
        mirror(graph);
        stats.trials += 1;
        let s = lane.draw(graph);
        if s > best + cfg.min_gain {
            best = s;
            stats.moves += 1;
        } else {
            mirror(graph);
            // Redraw: the drawer's derived depths must be the kept graph's.
            stats.trials += 1;
            lane.draw(graph);
        }
    }
    if cfg.depth != 1.0 {
        shrink_depth(graph, root, cfg.depth);
        stats.trials += 1;
        best = lane.draw(graph);
    }
    // Where every vertex stands before the moves, across and up, and its
    // radius, for the share of the moves kept at the end.
    let mut start = [[0.0f32; 3]; N];
    for (s, node) in start.iter_mut().zip(graph.nodes()) {
        *s = [node.pos[0], node.pos[1], node.radius];
    }
    let helped = helper.show(graph, lane.drawer.rules);
    let plan = Plan { cfg, n, root };
    let mut cursor = Cursor::START;
    while let Some(first) = cursor.next(&plan, graph, &mut lane, stats.trials) {
        // The trial after `first`, should `first` fail, to the helper.
        let mut after = cursor;
        let second = match helped && helper.ready() {
            true => after
                .next(&plan, graph, &mut lane, stats.trials + 1)
                .filter(|&t| helper.start(t)),
            false => None,
        };
        stats.trials += 1;
        let s = lane.trial(graph, first);
        // A started trial's answer is always collected.
        let answered = second.map(|t| (t, helper.finish()));
        let kept = if s > best + cfg.min_gain {
            best = s;
            Some(first)
        } else if let Some((t, iou)) = answered {
            // `first` failed, so the helper's trial is the fit's next (drawn
            // here where the helper could not).
            let s2 = iou.unwrap_or_else(|| lane.trial(graph, t));
            stats.trials += 1;
            cursor = after;
            (s2 > best + cfg.min_gain).then(|| {
                best = s2;
                t
            })
        } else {
            None
        };
        if let Some(t) = kept {
            lane.keep(graph, t);
            if helped {
                helper.keep(t);
            }
            stats.moves += 1;
            cursor.improved = true;
        }
    }
    if cfg.share != 1.0 && stats.moves > 0 {
        let share = cfg.share;
        for (node, s) in graph.nodes_mut().iter_mut().zip(&start) {
            node.pos[0] = s[0] + share * (node.pos[0] - s[0]);
            node.pos[1] = s[1] + share * (node.pos[1] - s[1]);
            node.radius = s[2] + share * (node.radius - s[2]);
        }
        stats.trials += 1;
        best = lane.draw(graph);
    }
    stats.iou_after = best;
    Ok(stats)
}

/// A move the fit tries: vertex `v` with `mv`. Opaque outside the fit; a
/// [`Helper`] hands it to its own [`Lane`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Trial {
    v: usize,
    mv: Move,
}

/// A second drawer for [`fit_helped`]: it holds a copy of the graph being
/// fitted and a [`Lane`] of its own, draws one trial at a time
/// ([`Lane::trial`]) and takes every kept move ([`Lane::keep`]). The host
/// runs one on another thread; [`Alone`] is none. Whatever a helper does,
/// the fit is the same: a trial it cannot draw the fit draws itself.
pub trait Helper<const N: usize, const M: usize> {
    /// The graph the moves start from, drawn with `rules`: copy it and draw
    /// it whole once ([`Lane::draw`]), so that the copy's drawer derives
    /// what the fit's has. False: this helper takes none of the fit's
    /// trials.
    fn show(&mut self, graph: &Graph<N, M>, rules: RadiusRules) -> bool;
    /// Whether to offer it the next trial (false: the fit does not look
    /// for one, and draws alone for now).
    fn ready(&self) -> bool;
    /// Starts drawing `trial` of the copy; false where it cannot.
    fn start(&mut self, trial: Trial) -> bool;
    /// The started trial's IoU ([`Lane::trial`]); `None` where the helper
    /// failed to draw it.
    fn finish(&mut self) -> Option<f32>;
    /// `trial` stays: the copy takes it too.
    fn keep(&mut self, trial: Trial);
}

/// No helper: the fit draws every trial itself.
pub struct Alone;

impl<const N: usize, const M: usize> Helper<N, M> for Alone {
    fn show(&mut self, _: &Graph<N, M>, _: RadiusRules) -> bool {
        false
    }
    fn ready(&self) -> bool {
        false
    }
    fn start(&mut self, _: Trial) -> bool {
        false
    }
    fn finish(&mut self) -> Option<f32> {
        None
    }
    fn keep(&mut self, _: Trial) {}
}

/// What draws a fit's silhouettes: the picture's mask, a scratch mask and a
/// drawer, borrowed from the search's [`Buffers`], and which vertices hang
/// off the two branch vertices last asked about.
pub struct Lane<'b, const N: usize> {
    target: Bitmask<'b>,
    target_count: u32,
    drawn: Bitmask<'b>,
    drawer: &'b mut Silhouette<N>,
    hanging: [Hanging<N>; 2],
    /// The vertices by their x bin, for the cursor's key checks.
    index: ByColumn<N>,
}

/// A graph's vertices sorted by the bin of their x coordinate (a counting
/// sort), as they stood when last built: a moved vertex's new key can only
/// equal that of a vertex in its own x bin, so [`collides`] looks there
/// instead of at every vertex — the same answer, in a bin's few vertices
/// instead of hundreds (a pine's trunk moved with everything above it).
#[derive(Clone, Copy)]
struct ByColumn<const N: usize> {
    /// Where each bin's vertices start in `order` (and end: the next's).
    start: [u16; BINS as usize + 1],
    order: [u16; N],
    /// Whether it holds the graph as it stands (cleared by every move kept
    /// and every graph drawn whole).
    built: bool,
}

impl<const N: usize> ByColumn<N> {
    const EMPTY: ByColumn<N> = ByColumn {
        start: [0; BINS as usize + 1],
        order: [0; N],
        built: false,
    };

    /// Sorts `graph`'s first `N` vertices by x bin.
    fn build<const M: usize>(&mut self, graph: &Graph<N, M>) {
        let nodes = &graph.nodes()[..graph.nodes().len().min(N)];
        self.start = [0; BINS as usize + 1];
        for node in nodes {
            self.start[quantize_coord(node.pos[0]) as usize + 1] += 1;
        }
        for b in 0..BINS as usize {
            self.start[b + 1] += self.start[b];
        }
        let mut next = [0u16; BINS as usize];
        next.copy_from_slice(&self.start[..BINS as usize]);
        for (i, node) in nodes.iter().enumerate() {
            let b = quantize_coord(node.pos[0]) as usize;
            self.order[next[b] as usize] = i as u16;
            next[b] += 1;
        }
        self.built = true;
    }

    /// The vertices in x bin `b`, as built.
    fn column(&self, b: u8) -> &[u16] {
        let b = (b as usize).min(BINS as usize - 1);
        &self.order[self.start[b] as usize..self.start[b + 1] as usize]
    }
}

/// The vertices that hang off `v` (itself included), [`hanging_off`].
#[derive(Clone, Copy)]
struct Hanging<const N: usize> {
    v: usize,
    flags: [bool; N],
}

impl<'b, const N: usize> Lane<'b, N> {
    /// A lane for the mask of `image` (channel 3 of a model input) over
    /// `buffers`' target and scratch masks and drawer.
    pub fn new(image: &[u8], buffers: &'b mut Buffers<'_, N>) -> Result<Self, ModelError> {
        let bad = ModelError::Mask;
        let mut target = Bitmask::new(&mut *buffers.target, MASK_SIDE).map_err(bad)?;
        mask_from_image(image, &mut target);
        let target_count = target.count();
        let drawn = Bitmask::new(&mut *buffers.scratch, MASK_SIDE).map_err(bad)?;
        let none = Hanging {
            v: usize::MAX,
            flags: [false; N],
        };
        Ok(Lane {
            target,
            target_count,
            drawn,
            drawer: &mut *buffers.silhouette,
            hanging: [none; 2],
            index: ByColumn::EMPTY,
        })
    }

    /// Draws with `rules` from now on (a helper's lane takes the fit's).
    pub fn set_rules(&mut self, rules: RadiusRules) {
        self.drawer.rules = rules;
    }

    /// The silhouette IoU of `graph` drawn whole, deriving the drawer's
    /// radii, depths and tree afresh.
    pub fn draw<const M: usize>(&mut self, graph: &Graph<N, M>) -> f32 {
        // The tree may be another graph's: what hangs where, asked afresh.
        for h in &mut self.hanging {
            h.v = usize::MAX;
        }
        self.index.built = false;
        self.score(graph, false)
    }

    /// The silhouette IoU of `graph` with `trial` applied, `graph` as it
    /// was afterwards (−∞ for a trial that does not apply). Positions
    /// moved, nothing else (but a cactus's radii, redrawn whole), so the
    /// drawer keeps what it derived at the last [`Lane::draw`].
    pub fn trial<const M: usize>(&mut self, graph: &mut Graph<N, M>, trial: Trial) -> f32 {
        let (v, mv) = (trial.v, trial.mv);
        let n = graph.nodes().len();
        if !apply(graph, self.hanging(n, v, mv), v, mv, 1) {
            return f32::NEG_INFINITY;
        }
        let s = self.score(graph, true);
        apply(graph, self.hanging(n, v, mv), v, mv, -1);
        s
    }

    /// Applies `trial` to `graph` for good.
    pub fn keep<const M: usize>(&mut self, graph: &mut Graph<N, M>, trial: Trial) {
        let (v, mv) = (trial.v, trial.mv);
        apply(graph, self.hanging(graph.nodes().len(), v, mv), v, mv, 1);
        self.index.built = false;
    }

    /// Whether `mv` of `v`, applied to `graph`, gives a moved vertex the key
    /// of one that did not move ([`collides`]), looked up by x bin in the
    /// index of `graph` as it stood before the move.
    fn collides<const M: usize>(&mut self, graph: &Graph<N, M>, n: usize, v: usize, mv: Move) -> bool {
        let hanging = hanging_of(&mut self.hanging, self.drawer, n, v, mv);
        collides(graph, hanging, v, mv, graph.schema(), &self.index)
    }

    /// What a move `mv` of `v` carries with it (see [`moved`]): for a
    /// subtree move the vertices hanging off `v`, found once per vertex
    /// and kept for the last two asked about (the fit asks about the
    /// vertex it draws and the one its helper draws).
    fn hanging(&mut self, n: usize, v: usize, mv: Move) -> &[bool] {
        hanging_of(&mut self.hanging, self.drawer, n, v, mv)
    }

    /// The silhouette IoU of `graph`, drawn into the scratch mask. With
    /// `prepared`, the drawer's derived radii and depths are those of the
    /// last graph it drew: true while only positions moved, for every
    /// category but the cactus, whose pad planes follow its vertices. Never
    /// inlined: a draw's cost dwarfs a call's, and each inlined copy of the
    /// drawer costs the firmware's flash kilobytes.
    #[inline(never)]
    fn score<const M: usize>(&mut self, graph: &Graph<N, M>, prepared: bool) -> f32 {
        self.drawn.clear();
        if prepared && graph.category() != Category::Cactus {
            for i in 0..graph.edges().len() {
                self.drawer.draw_edge(graph, i, &mut self.drawn);
            }
        } else {
            self.drawer.reset();
            self.drawer.draw_graph(graph, &mut self.drawn);
        }
        Overlap::with_target_count(&self.target, self.target_count, &self.drawn).iou()
    }
}

/// [`Lane::hanging`] over the lane's two cached vertices and its drawer's
/// tree (fields apart, so a caller can hold the flags beside the lane's
/// other parts).
fn hanging_of<'h, const N: usize>(
    cache: &'h mut [Hanging<N>; 2],
    drawer: &Silhouette<N>,
    n: usize,
    v: usize,
    mv: Move,
) -> &'h [bool] {
    if !matches!(mv, Move::Subtree(..)) {
        return &[];
    }
    if cache[0].v != v {
        cache.swap(0, 1);
        if cache[0].v != v {
            hanging_off(drawer, n, v, &mut cache[0].flags);
            cache[0].v = v;
        }
    }
    &cache[0].flags
}

/// What every trial of one fit shares: its settings, the vertex count and
/// the root, which no move may change.
struct Plan<'c> {
    cfg: &'c FitConfig,
    n: usize,
    root: usize,
}

/// Where the fit's coordinate descent stands: the step, the pass over the
/// vertices, the vertex and its next move, and whether the pass has kept a
/// move. A copy walks on as if the trials before it failed, which is what
/// the helper's trial is.
#[derive(Clone, Copy)]
struct Cursor {
    step: usize,
    pass: u8,
    v: usize,
    /// The next of the vertex's moves; 0: the vertex not yet looked at.
    m: usize,
    improved: bool,
    /// Whether the vertex starts a branch, and whether it may move alone.
    branch: bool,
    single: bool,
}

impl Cursor {
    const START: Cursor = Cursor {
        step: 0,
        pass: 0,
        v: 0,
        m: 0,
        improved: false,
        branch: false,
        single: false,
    };

    /// The next trial, the coordinate descent's (module docs) from here,
    /// `trials` silhouettes drawn before it: each vertex in index order
    /// tries its moves, a move refused without drawing when it would leave
    /// the bins, move the root or merge two vertices' keys; a step's passes
    /// repeat while one keeps a move. `None` at the end, or at the budget.
    /// `graph` is as it was afterwards (the refusals applied and undone).
    fn next<const N: usize, const M: usize>(
        &mut self,
        plan: &Plan<'_>,
        graph: &mut Graph<N, M>,
        lane: &mut Lane<'_, N>,
        trials: u32,
    ) -> Option<Trial> {
        let cfg = plan.cfg;
        let category = graph.category();
        let mut list = [Move::Radius(0); 10];
        if !lane.index.built {
            // The graph as the trials move it from (none applied now; no
            // move is kept before this walk returns).
            lane.index.build(graph);
        }
        loop {
            let step = *cfg.steps.get(self.step)?;
            if step == 0 {
                return None;
            }
            if self.pass >= cfg.passes {
                *self = Cursor {
                    step: self.step + 1,
                    ..Cursor::START
                };
                continue;
            }
            if self.v >= plan.n {
                // A pass that kept nothing ends its step.
                *self = match self.improved {
                    true => Cursor {
                        step: self.step,
                        pass: self.pass + 1,
                        ..Cursor::START
                    },
                    false => Cursor {
                        step: self.step + 1,
                        ..Cursor::START
                    },
                };
                continue;
            }
            let v = self.v;
            if self.m == 0 {
                if category == Category::Bridge && graph.nodes()[v].is_support() {
                    self.v += 1;
                    continue;
                }
                self.branch = starts_branch(lane.drawer, plan.n, v);
                // Plants move single vertices only at their tips: an inner
                // chain vertex moved alone would kink the chain.
                self.single = !category.is_plant() || is_tip(lane.drawer, plan.n, v);
            }
            let count = moves(category, cfg.moves, step as i8, &mut list);
            if self.m >= count {
                self.v += 1;
                self.m = 0;
                continue;
            }
            let mv = list[self.m];
            self.m += 1;
            if trials >= cfg.max_trials {
                return None;
            }
            let whole = match mv {
                Move::Subtree(..) => self.branch,
                Move::Vertex(..) => self.single,
                Move::Radius(_) => true,
            };
            if !whole || !apply(graph, lane.hanging(plan.n, v, mv), v, mv, 1) {
                continue;
            }
            let refused = lowest(graph) != plan.root || lane.collides(graph, plan.n, v, mv);
            apply(graph, lane.hanging(plan.n, v, mv), v, mv, -1);
            if !refused {
                return Some(Trial { v, mv });
            }
        }
    }
}

/// Mirrors `graph` in depth about z = 0. Negation is exact, so this is its
/// own inverse, and a bin centre's negation lies at the centre of the
/// mirrored bin (`BINS − 1 − b`): a decoded graph stays on its bins.
fn mirror<const N: usize, const M: usize>(graph: &mut Graph<N, M>) {
    for node in graph.nodes_mut() {
        node.pos[2] = -node.pos[2];
    }
}

/// Scales every vertex's depth offset from vertex `root`'s by `share`
/// ([`FitConfig::depth`]).
fn shrink_depth<const N: usize, const M: usize>(graph: &mut Graph<N, M>, root: usize, share: f32) {
    let Some(z0) = graph.nodes().get(root).map(|n| n.pos[2]) else {
        return;
    };
    for node in graph.nodes_mut() {
        node.pos[2] = z0 + share * (node.pos[2] - z0);
    }
}

/// The lowest vertex (smallest y, then index): the root plants grow from.
fn lowest<const N: usize, const M: usize>(graph: &Graph<N, M>) -> usize {
    let nodes = graph.nodes();
    (0..nodes.len())
        .min_by(|&a, &b| nodes[a].pos[1].total_cmp(&nodes[b].pos[1]).then(a.cmp(&b)))
        .unwrap_or(0)
}

/// Whether `v` starts a branch: its parent has another child, so moving `v`
/// with what hangs off it moves a whole arm rigidly (a chain's inner vertex
/// would bend the chain instead).
fn starts_branch<const N: usize>(tree: &Silhouette<N>, n: usize, v: usize) -> bool {
    let Some(p) = tree.parent(v) else { return false };
    (0..n).any(|u| u != v && tree.parent(u) == Some(p))
}

/// Whether nothing hangs off `v`.
fn is_tip<const N: usize>(tree: &Silhouette<N>, n: usize, v: usize) -> bool {
    tree.parent(v).is_some() && !(0..n).any(|u| tree.parent(u) == Some(v))
}

/// Flags in `flags` every vertex of the first `n` that is `v` or hangs off
/// it in `tree`:
/// each vertex's way up is walked until it meets `v` (yes), the root (no)
/// or a vertex already settled (its answer), then every vertex on the way
/// is settled with that answer — each settled once, where a walk to the
/// root for each vertex would cost the tree's depth every time.
fn hanging_off<const N: usize>(tree: &Silhouette<N>, n: usize, v: usize, flags: &mut [bool; N]) {
    let mut known = [false; N];
    for u in 0..n.min(N) {
        // A tree's depth is below its vertex count; the bound also ends
        // cycles, whose vertices then do not hang off `v`.
        let mut w = u;
        let mut answer = false;
        for _ in 0..=N {
            if known[w] {
                answer = flags[w];
                break;
            }
            if w == v {
                answer = true;
                break;
            }
            match tree.parent(w) {
                Some(p) if p < N => w = p,
                _ => break,
            }
        }
        let mut w = u;
        for _ in 0..=N {
            if known[w] {
                break;
            }
            known[w] = true;
            flags[w] = answer;
            if w == v {
                break;
            }
            match tree.parent(w) {
                Some(p) if p < N => w = p,
                _ => break,
            }
        }
    }
}

/// Whether vertex `u` moves under `mv` of `v`, `hanging` flagging `v` and
/// the vertices that hang off it ([`hanging_off`]).
fn moved(hanging: &[bool], u: usize, v: usize, mv: Move) -> bool {
    match mv {
        Move::Subtree(..) => hanging.get(u).copied().unwrap_or(false),
        Move::Vertex(..) | Move::Radius(_) => u == v,
    }
}

/// Applies `mv` of `v` times `sign` (1 to do, −1 to undo). Returns false,
/// changing nothing, when a moved attribute would leave its bins.
fn apply<const N: usize, const M: usize>(
    graph: &mut Graph<N, M>,
    hanging: &[bool],
    v: usize,
    mv: Move,
    sign: i8,
) -> bool {
    let radius_max = graph.schema().radius_max;
    let n = graph.nodes().len();
    let in_range = |b: i32| (0..BINS as i32).contains(&b);
    let shifted = |bin: u8, d: i8| bin as i32 + d as i32 * sign as i32;
    // Check every moved attribute first, then write.
    for u in 0..n {
        if !moved(hanging, u, v, mv) {
            continue;
        }
        let node = &graph.nodes()[u];
        let ok = match mv {
            Move::Subtree(axis, d) | Move::Vertex(axis, d) => {
                in_range(shifted(quantize_coord(node.pos[axis as usize]), d))
            }
            Move::Radius(d) => in_range(shifted(quantize(node.radius, 0.0, radius_max), d)) && radius_max > 0.0,
        };
        if !ok {
            return false;
        }
    }
    for u in 0..n {
        if !moved(hanging, u, v, mv) {
            continue;
        }
        let node = &mut graph.nodes_mut()[u];
        match mv {
            Move::Subtree(axis, d) | Move::Vertex(axis, d) => {
                let a = axis as usize;
                node.pos[a] = dequantize_coord(shifted(quantize_coord(node.pos[a]), d) as u8);
            }
            Move::Radius(d) => {
                node.radius = dequantize(
                    shifted(quantize(node.radius, 0.0, radius_max), d) as u8,
                    0.0,
                    radius_max,
                );
            }
        }
    }
    true
}

/// Whether a vertex moved by `mv` of `v` now has the key of one that did not
/// move (vertices that moved together kept their distinct keys). `index`
/// holds the graph as it stood before the move: a vertex that did not move
/// is still in its x bin there, and a key names its x bin, so only that
/// bin's vertices can match.
fn collides<const N: usize, const M: usize>(
    graph: &Graph<N, M>,
    hanging: &[bool],
    v: usize,
    mv: Move,
    schema: &crate::graph::Schema,
    index: &ByColumn<N>,
) -> bool {
    let nodes = graph.nodes();
    (0..nodes.len()).filter(|&u| moved(hanging, u, v, mv)).any(|u| {
        let key = nodes[u].key(schema);
        index.column(key[0]).iter().any(|&w| {
            let w = w as usize;
            !moved(hanging, w, v, mv) && nodes.get(w).is_some_and(|other| other.has_key(schema, &key))
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::{Edge, Node};
    use crate::mcts::{Node as SearchNode, States, MASK_WORDS};
    use crate::model::Lanes;
    use std::boxed::Box;
    use std::vec;
    use std::vec::Vec;

    type G = Graph<64, 64>;

    /// A vertex at bin centres `(x, y, z)` with radius bin `r`.
    fn node(x: u8, y: u8, z: u8, r: u8, category: Category) -> Node {
        Node::from_key([x, y, z, r], category.schema())
    }

    /// A trunk of five vertices up the middle with a two-vertex branch off
    /// its third, in `category`; the branch shifted by `dx` bins.
    fn plant(category: Category, dx: i8) -> G {
        let mut g = G::new(category);
        let r = 10;
        for i in 0..5u8 {
            g.push_node(node(64, 30 + 14 * i, 64, r, category)).unwrap();
        }
        let bx = |x: u8| (x as i16 + dx as i16) as u8;
        g.push_node(node(bx(80), 62, 64, r, category)).unwrap();
        g.push_node(node(bx(92), 76, 64, r, category)).unwrap();
        for (a, b) in [(0, 1), (1, 2), (2, 3), (3, 4), (2, 5), (5, 6)] {
            g.push_edge(Edge {
                a,
                b,
                ..Edge::default()
            })
            .unwrap();
        }
        g
    }

    struct Owned {
        arena: Vec<SearchNode>,
        masks: [Vec<u64>; 3],
        drawer: Box<Silhouette<64>>,
    }

    impl Owned {
        fn new() -> Owned {
            Owned {
                arena: vec![SearchNode::EMPTY; 2],
                masks: [vec![0; MASK_WORDS], vec![0; MASK_WORDS], vec![0; MASK_WORDS]],
                drawer: Box::new(Silhouette::new()),
            }
        }

        fn view(&mut self) -> Buffers<'_, 64> {
            let [t, b, s] = &mut self.masks;
            Buffers {
                nodes: &mut self.arena,
                target: t,
                base: b,
                scratch: s,
                silhouette: &mut self.drawer,
                states: States::none(),
                lanes: Lanes::none(),
                keys: &mut [],
            }
        }
    }

    /// A model input whose mask is `graph`'s silhouette.
    fn picture_of(graph: &G) -> Vec<u8> {
        let mut words = vec![0u64; MASK_WORDS];
        let mut mask = Bitmask::new(&mut words, MASK_SIDE).unwrap();
        let mut drawer = Box::new(Silhouette::<64>::new());
        drawer.draw_graph(graph, &mut mask);
        let side = MASK_SIDE as usize;
        let mut image = vec![0u8; side * side * 4];
        for y in 0..side {
            for x in 0..side {
                if mask.get(x as u32, y as u32) {
                    image[(y * side + x) * 4 + 3] = 255;
                }
            }
        }
        image
    }

    /// The key check through the x-bin index ([`ByColumn`]) answers as a
    /// scan of every vertex does, on crowded vertices moved in random sets.
    #[test]
    fn the_column_index_finds_the_collisions_a_scan_finds() {
        let category = Category::Cactus;
        let schema = category.schema();
        let mut g = G::new(category);
        let mut rng = crate::rng::Rng::new(7);
        while g.nodes().len() < 48 {
            let n = node(
                60 + rng.range(0, 12) as u8,
                60 + rng.range(0, 10) as u8,
                64,
                10,
                category,
            );
            if !g.nodes().iter().any(|o| o.has_key(schema, &n.key(schema))) {
                g.push_node(n).unwrap();
            }
        }
        let mut index = ByColumn::<64>::EMPTY;
        index.build(&g);
        let (mut collisions, mut free) = (0, 0);
        for _ in 0..400 {
            let mut flags = [false; 64];
            for f in flags.iter_mut().take(g.nodes().len()) {
                *f = rng.chance(0.06);
            }
            let (axis, d) = (rng.range(0, 2) as u8, [1i8, -1, 2, -2][rng.range(0, 4) as usize]);
            let mv = Move::Subtree(axis, d);
            let mut moved = g.clone();
            if !apply(&mut moved, &flags, 0, mv, 1) {
                continue;
            }
            let scan = (0..moved.nodes().len()).filter(|&u| flags[u]).any(|u| {
                let key = moved.nodes()[u].key(schema);
                (0..moved.nodes().len()).any(|w| !flags[w] && moved.nodes()[w].has_key(schema, &key))
            });
            assert_eq!(collides(&moved, &flags, 0, mv, schema, &index), scan);
            collisions += usize::from(scan);
            free += usize::from(!scan);
        }
        assert!(collisions > 20 && free > 20, "{collisions} / {free}");
    }

    #[test]
    fn a_shifted_branch_moves_back() {
        for category in [Category::Tree, Category::Pine, Category::Cactus] {
            // The moves at the fine steps (trees ship coarser ones, below),
            // all of them kept (pines ship a share, below).
            let cfg = FitConfig {
                steps: [4, 2, 1],
                share: 1.0,
                ..FitConfig::for_category(category)
            };
            let truth = plant(category, 0);
            let image = picture_of(&truth);
            let mut g = plant(category, 5);
            let mut owned = Owned::new();
            let stats = fit(&image, &mut g, &cfg, &mut owned.view()).unwrap();
            assert!(stats.moves > 0, "{category:?}");
            assert!(stats.iou_after > stats.iou_before + 0.05, "{category:?}: {stats:?}");
            assert!(stats.iou_after > 0.85, "{category:?}: {stats:?}");
            // The trunk never moved and the branch came back to within a
            // bin where it starts (a thin tip may stop a few bins short:
            // the greedy descent's local optimum).
            assert_eq!(g.nodes()[..5], truth.nodes()[..5], "{category:?}");
            let (got, want) = (g.nodes()[5].key(g.schema()), truth.nodes()[5].key(g.schema()));
            assert!(
                got.iter().zip(want).all(|(a, b)| a.abs_diff(b) <= 1),
                "{category:?}: {got:?} {want:?}"
            );
            assert_eq!(g.edges(), truth.edges());
        }
    }

    /// The tree's shipped steps (16, 8, 4 bins) bring a branch 20 bins off
    /// back to where it starts, trunk untouched; on this two-segment toy
    /// the lone tip then settles in a coarse step's local optimum, which
    /// is why the exact recovery above is tested at the fine steps.
    #[test]
    fn a_tree_branch_far_off_comes_back_in_coarse_steps() {
        let cfg = FitConfig::for_category(Category::Tree);
        assert_eq!(cfg.steps, [16, 8, 4]);
        let truth = plant(Category::Tree, 0);
        let image = picture_of(&truth);
        let mut g = plant(Category::Tree, 20);
        let mut owned = Owned::new();
        let stats = fit(&image, &mut g, &cfg, &mut owned.view()).unwrap();
        assert!(stats.iou_after > stats.iou_before + 0.3, "{stats:?}");
        assert_eq!(g.nodes()[..5], truth.nodes()[..5]);
        assert_eq!(g.nodes()[5].key(g.schema()), truth.nodes()[5].key(g.schema()));
        assert_eq!(g.edges(), truth.edges());
    }

    /// A cactus's depth offsets from its root come out a quarter shorter
    /// (and the fit then works across and up as before); depth 1 keeps them.
    #[test]
    fn a_cactus_pulls_its_depth_in() {
        let category = Category::Cactus;
        let mut truth = plant(category, 0);
        for (i, n) in truth.nodes_mut().iter_mut().enumerate() {
            n.pos[2] = dequantize_coord(64 + 4 * i as u8);
        }
        let image = picture_of(&truth);
        let cfg = FitConfig::for_category(category);
        assert_eq!(cfg.depth, 0.75);
        let mut g = truth.clone();
        fit(&image, &mut g, &cfg, &mut Owned::new().view()).unwrap();
        let z0 = truth.nodes()[0].pos[2];
        for (got, want) in g.nodes().iter().zip(truth.nodes()) {
            assert_eq!(got.pos[2], z0 + 0.75 * (want.pos[2] - z0));
        }
        assert_ne!(g.nodes()[6].pos[2], truth.nodes()[6].pos[2]);
        let mut kept = truth.clone();
        fit(
            &image,
            &mut kept,
            &FitConfig { depth: 1.0, ..cfg },
            &mut Owned::new().view(),
        )
        .unwrap();
        for (got, want) in kept.nodes().iter().zip(truth.nodes()) {
            assert_eq!(got.pos[2], want.pos[2]);
        }
    }

    /// With a share, every vertex ends at its start plus that share of
    /// what the whole fit moved it across and up (radii likewise), depths
    /// and edges untouched, and the reported IoU is the kept graph's; the
    /// shipped shares are the pine's half and the bridge's three quarters.
    #[test]
    fn a_share_keeps_that_part_of_each_move() {
        assert_eq!(FitConfig::for_category(Category::Pine).share, 0.5);
        assert_eq!(FitConfig::for_category(Category::Bridge).share, 0.75);
        for category in [Category::Cactus, Category::Tree, Category::LeafyTree] {
            assert_eq!(FitConfig::for_category(category).share, 1.0, "{category:?}");
        }
        let category = Category::Pine;
        let image = picture_of(&plant(category, 0));
        let start = plant(category, 5);
        let cfg = FitConfig::for_category(category);
        let mut whole = start.clone();
        let all = fit(
            &image,
            &mut whole,
            &FitConfig { share: 1.0, ..cfg },
            &mut Owned::new().view(),
        )
        .unwrap();
        let mut half = start.clone();
        let part = fit(&image, &mut half, &cfg, &mut Owned::new().view()).unwrap();
        assert!(all.moves > 0 && part.moves == all.moves);
        for ((h, w), s) in half.nodes().iter().zip(whole.nodes()).zip(start.nodes()) {
            for k in 0..2 {
                assert_eq!(h.pos[k], s.pos[k] + 0.5 * (w.pos[k] - s.pos[k]));
            }
            assert_eq!(h.pos[2], s.pos[2]);
            assert_eq!(h.radius, s.radius + 0.5 * (w.radius - s.radius));
        }
        assert_ne!(half.nodes()[5].pos[0], whole.nodes()[5].pos[0]);
        assert_eq!(half.edges(), start.edges());
        // Half way back, the IoU lies between the start's and the whole fit's.
        assert!(
            part.iou_after > part.iou_before && part.iou_after < all.iou_after,
            "{part:?} {all:?}"
        );
    }

    #[test]
    fn the_fit_keeps_structure_root_and_distinct_keys() {
        let category = Category::Tree;
        let image = picture_of(&plant(category, -9));
        let mut g = plant(category, 6);
        let before = g.clone();
        let mut owned = Owned::new();
        let cfg = FitConfig::for_category(category);
        let stats = fit(&image, &mut g, &cfg, &mut owned.view()).unwrap();
        assert!(stats.iou_after >= stats.iou_before);
        assert_eq!(g.edges(), before.edges());
        assert_eq!(g.nodes().len(), before.nodes().len());
        assert_eq!(lowest(&g), lowest(&before));
        let schema = g.schema();
        for (i, a) in g.nodes().iter().enumerate() {
            assert_eq!(a.pos[2], before.nodes()[i].pos[2], "depth moved");
            for b in &g.nodes()[i + 1..] {
                assert_ne!(a.key(schema), b.key(schema));
            }
        }
        // Deterministic: the same graph and picture give the same result.
        let mut again = before.clone();
        let stats2 = fit(&image, &mut again, &cfg, &mut Owned::new().view()).unwrap();
        assert_eq!(again, g);
        assert_eq!(stats2, stats);
    }

    #[test]
    fn off_or_capped_does_nothing_more() {
        let image = picture_of(&plant(Category::Tree, 0));
        let mut g = plant(Category::Tree, 5);
        let before = g.clone();
        let stats = fit(&image, &mut g, &FitConfig::OFF, &mut Owned::new().view()).unwrap();
        assert_eq!(g, before);
        assert_eq!((stats.trials, stats.moves), (1, 0));
        let capped = FitConfig {
            max_trials: 3,
            ..FitConfig::for_category(Category::Tree)
        };
        let stats = fit(&image, &mut g, &capped, &mut Owned::new().view()).unwrap();
        assert!(stats.trials <= 3);
        // An empty graph and an empty mask are no error.
        let mut empty = G::new(Category::Tree);
        fit(&image, &mut empty, &capped, &mut Owned::new().view()).unwrap();
        let blank = vec![0u8; image.len()];
        fit(&blank, &mut g, &capped, &mut Owned::new().view()).unwrap();
    }

    /// A span of two abutments and a deck vertex between them, at bins
    /// `(x, y, z)`.
    fn span(vertices: [(u8, u8, u8); 3]) -> G {
        use crate::graph::NodeType;
        let category = Category::Bridge;
        let mut g = G::new(category);
        let kinds = [NodeType::Abutment, NodeType::Deck, NodeType::Abutment];
        for ((x, y, z), kind) in vertices.into_iter().zip(kinds) {
            let mut n = Node::from_key([x, y, z, kind as u8], category.schema());
            n.kind = kind as u8;
            g.push_node(n).unwrap();
        }
        for (a, b) in [(0, 1), (1, 2)] {
            g.push_edge(Edge {
                a,
                b,
                ..Edge::default()
            })
            .unwrap();
        }
        g
    }

    #[test]
    fn bridge_supports_stay_put() {
        let category = Category::Bridge;
        let mut g = span([(20, 50, 64), (64, 50, 64), (108, 50, 64)]);
        let mut truth = g.clone();
        truth.nodes_mut()[1].pos[1] = dequantize_coord(58);
        let image = picture_of(&truth);
        // The moves whole; with the shipped share the deck vertex stops
        // three quarters of the way.
        let cfg = FitConfig::for_category(category);
        let mut part = g.clone();
        let stats = fit(
            &image,
            &mut g,
            &FitConfig { share: 1.0, ..cfg },
            &mut Owned::new().view(),
        )
        .unwrap();
        assert!(stats.moves > 0);
        assert_eq!(g.nodes()[0], truth.nodes()[0]);
        assert_eq!(g.nodes()[2], truth.nodes()[2]);
        assert_eq!(quantize_coord(g.nodes()[1].pos[1]), 58);
        fit(&image, &mut part, &cfg, &mut Owned::new().view()).unwrap();
        assert_eq!(part.nodes()[0], truth.nodes()[0]);
        assert_eq!(part.nodes()[2], truth.nodes()[2]);
        let (from, to) = (dequantize_coord(50), g.nodes()[1].pos[1]);
        assert_eq!(part.nodes()[1].pos[1], from + 0.75 * (to - from));
    }

    #[test]
    fn a_bridge_turned_the_other_way_is_mirrored_back() {
        let category = Category::Bridge;
        // A span from the far left to the near right: seen from 15° above,
        // the near end sits lower in the picture than the far one.
        let truth = span([(20, 50, 24), (64, 60, 64), (108, 50, 104)]);
        let image = picture_of(&truth);
        let mut g = truth.clone();
        mirror(&mut g);
        assert_eq!(quantize_coord(g.nodes()[0].pos[2]), 103);
        let cfg = FitConfig::for_category(category);
        let stats = fit(&image, &mut g, &cfg, &mut Owned::new().view()).unwrap();
        assert!(stats.iou_after > stats.iou_before + 0.05, "{stats:?}");
        for (got, want) in g.nodes().iter().zip(truth.nodes()) {
            assert_eq!(got.pos[2], want.pos[2]);
        }
        // Without the mirror move, depth stays; the true bridge stays put.
        let mut kept = truth.clone();
        mirror(&mut kept);
        let plain = FitConfig {
            moves: FitConfig::VERTEX,
            ..cfg
        };
        fit(&image, &mut kept, &plain, &mut Owned::new().view()).unwrap();
        assert_eq!(kept.nodes()[2].pos[2], -truth.nodes()[2].pos[2]);
        let mut same = truth.clone();
        let stats = fit(&image, &mut same, &cfg, &mut Owned::new().view()).unwrap();
        assert_eq!(same, truth, "{stats:?}");
    }

    /// A helper on the fit's own thread: a copy of the graph and a lane of
    /// its own, drawing each started trial when asked for its IoU.
    struct Twin {
        owned: Owned,
        graph: G,
        image: Vec<u8>,
        started: Option<Trial>,
        drew: u32,
        kept: u32,
    }

    impl Helper<64, 64> for Twin {
        fn show(&mut self, graph: &G, rules: RadiusRules) -> bool {
            self.graph = graph.clone();
            let mut buffers = self.owned.view();
            let mut lane = Lane::new(&self.image, &mut buffers).unwrap();
            lane.set_rules(rules);
            lane.draw(&self.graph);
            true
        }
        fn ready(&self) -> bool {
            true
        }
        fn start(&mut self, trial: Trial) -> bool {
            assert!(self.started.replace(trial).is_none(), "one trial at a time");
            true
        }
        fn finish(&mut self) -> Option<f32> {
            let trial = self.started.take().expect("a started trial");
            self.drew += 1;
            // Every third trial fails to be drawn here: the fit draws it.
            if self.drew.is_multiple_of(3) {
                return None;
            }
            let mut buffers = self.owned.view();
            Some(Lane::new(&self.image, &mut buffers).ok()?.trial(&mut self.graph, trial))
        }
        fn keep(&mut self, trial: Trial) {
            let mut buffers = self.owned.view();
            Lane::new(&self.image, &mut buffers)
                .unwrap()
                .keep(&mut self.graph, trial);
            self.kept += 1;
        }
    }

    #[test]
    fn a_helper_changes_nothing_but_who_draws() {
        let bridge = span([(20, 50, 64), (64, 50, 64), (108, 50, 64)]);
        let mut bridge_truth = bridge.clone();
        bridge_truth.nodes_mut()[1].pos[1] = dequantize_coord(58);
        for pos in bridge_truth.nodes_mut() {
            pos.pos[2] = -pos.pos[2];
        }
        let mut cases = vec![(bridge, bridge_truth, FitConfig::for_category(Category::Bridge))];
        for category in [Category::Tree, Category::Pine, Category::Cactus, Category::LeafyTree] {
            for dx in [5, -9] {
                cases.push((
                    plant(category, dx),
                    plant(category, 0),
                    FitConfig::for_category(category),
                ));
            }
        }
        // Budgets that end at the fit's trial and at the helper's.
        let (g, t, cfg) = cases[1].clone();
        for max_trials in [11, 12] {
            cases.push((g.clone(), t.clone(), FitConfig { max_trials, ..cfg }));
        }
        for (start, truth, cfg) in cases {
            let image = picture_of(&truth);
            let mut alone = start.clone();
            let want = fit(&image, &mut alone, &cfg, &mut Owned::new().view()).unwrap();
            let mut twin = Twin {
                owned: Owned::new(),
                graph: G::new(start.category()),
                image: image.clone(),
                started: None,
                drew: 0,
                kept: 0,
            };
            let mut helped = start.clone();
            let got = fit_helped(&image, &mut helped, &cfg, &mut Owned::new().view(), &mut twin).unwrap();
            let what = (start.category(), cfg.max_trials);
            assert_eq!(got, want, "{what:?}");
            assert_eq!(helped, alone, "{what:?}");
            assert!(twin.drew > 0, "{what:?}");
            if cfg.max_trials > 100 {
                assert!(
                    want.moves > 0 && twin.kept > 0,
                    "{what:?}: {want:?}, the helper kept {}",
                    twin.kept
                );
            }
        }
    }
}
