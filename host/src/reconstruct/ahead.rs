//! One search on two cores: `reconstruct --threads 2`. The two searchers
//! leapfrog.
//!
//! At any time one thread *leads* — it decides the first edge not yet
//! committed, from the committed prefix — and the other *runs ahead*: it
//! takes the edge the leader will most likely commit ([`Searcher::guess`])
//! as committed and decides the edges after it, one after another, for as
//! long as the leader is busy. When the leader commits the guessed edge,
//! every edge the runner has decided is committed with it, the runner's
//! decision in progress becomes the lead, and the old leader takes the
//! committed edges (copying their decoder positions) and runs ahead of the
//! new one. When it commits another edge, the runner is stopped, takes the
//! committed edges and runs ahead again.
//!
//! Most edges a copying search commits are the neighbour's own next edge
//! (`MctsStats::copies`: every cactus commit, 99.6% of a pine's, about 80%
//! of a tree's or a bridge's), which is the first guess. Past the
//! neighbour's end, where a tree spends three quarters of its search, the
//! prior's first draw is the commit only one time in eight, so the runner
//! follows the leader's decision as it goes: after each simulation the
//! leader publishes the edge it favours then ([`Searcher::favourite`],
//! with its decoder position) where that changed, and a run on another
//! guess is withdrawn and goes onto the favourite. The last favourite is
//! the commit, so a run all but never guesses wrong; what it gains is the
//! time since the favourite last changed (a tree's search on two threads
//! 1.2× one → 1.4–1.8×; BENCHMARKS.md, session 31). Nobody waits for the
//! other's decision: sessions 21–26 ran the two in rounds (this thread
//! deciding edge t while the other took the guess and decided t + 1, then
//! both waiting for the slower), which lost the difference wherever
//! decisions vary in length (a cactus's take 0.1 to 1 ms; BENCHMARKS.md,
//! session 27), and on a busy machine a thread waited for a descheduled
//! one a time slice at a time. Here a runner whose core is taken elsewhere
//! only leaves the leader deciding alone, and a leader so delayed leaves
//! the runner deciding on. Each
//! decision depends on the committed prefix only, so the committed edges
//! and every decision's figures ([`MctsStats`]) are those of
//! [`procgen3d_core::mcts::search`] on one thread, bit for bit, and so is
//! the graph. A thread takes the other's edge by copying its decoder
//! position ([`Saved`]), which is bookkeeping, not the search's work, and a
//! run on a wrong guess is not counted. The threads share the model and
//! the committed edges (with their positions) and the runner's claim under
//! one lock, held only to read and write them; each has its own decoder,
//! arena and masks.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard};

use anyhow::{anyhow, Result};
use procgen3d_core::graph::{Category, ProcGraph, MAX_NODES};
use procgen3d_core::mcts::{Alone, Choice, Decided, MctsConfig, MctsStats, Moment, Prefix, Saved, Searcher};
use procgen3d_core::model::{Decoder, Model, ModelError, StateSizes};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_core::tokens::builder::append_edge;
use procgen3d_core::tokens::Token;

use super::OwnedSearch;
use crate::nn::OwnedWorkspace;

/// One decoder position saved for the other thread.
pub(super) struct Position {
    kv: Vec<i8>,
    scales: Vec<f32>,
    hidden: Vec<f32>,
}

impl Position {
    pub(super) fn new(sizes: &StateSizes) -> Position {
        Position {
            kv: vec![0; sizes.kv],
            scales: vec![0.0; sizes.scales],
            hidden: vec![0.0; sizes.hidden],
        }
    }

    /// The decoder's last position, saved here.
    pub(super) fn save(&mut self, decoder: &Decoder<'_, '_>) -> Result<(), ModelError> {
        decoder.save_last(&mut self.kv, &mut self.scales, &mut self.hidden)
    }

    /// A copy of `saved` (another searcher's position).
    fn copy_from(&mut self, saved: &Saved<'_>) {
        self.kv.copy_from_slice(saved.kv);
        self.scales.copy_from_slice(saved.scales);
        self.hidden.copy_from_slice(saved.hidden);
    }

    pub(super) fn saved(&self) -> Saved<'_> {
        Saved {
            kv: &self.kv,
            scales: &self.scales,
            hidden: &self.hidden,
        }
    }
}

/// What both threads search: one model, picture, neighbour and setting.
#[derive(Clone, Copy)]
pub(super) struct Job<'a, 'm> {
    pub(super) model: &'a Model<'m>,
    pub(super) input: &'a [u8],
    pub(super) neighbour: &'a [Token],
    pub(super) cfg: &'a MctsConfig,
    pub(super) kernel: Kernel,
}

impl<'a, 'm> Job<'a, 'm> {
    pub(super) fn new(
        model: &'a Model<'m>,
        input: &'a [u8],
        neighbour: &'a [Token],
        cfg: &'a MctsConfig,
        kernel: Kernel,
    ) -> Job<'a, 'm> {
        Job {
            model,
            input,
            neighbour,
            cfg,
            kernel,
        }
    }
}

/// One thread's own memory for a [`Job`]: its decoder's workspace and its
/// search buffers.
struct Memory {
    ws: OwnedWorkspace,
    search: OwnedSearch,
}

impl Memory {
    fn new(job: &Job<'_, '_>, category: Category) -> Memory {
        Memory {
            ws: OwnedWorkspace::new(job.model.config(), category),
            search: OwnedSearch::for_method(&Method::Mcts(*job.cfg), job.model.config()),
        }
    }
}

/// Runs `body` with a searcher for `job` over `graph` — its own decoder
/// and search buffers over the shared model, started at the picture — or
/// says why it could not start.
pub(super) fn with_searcher<R>(
    job: Job<'_, '_>,
    graph: &mut ProcGraph,
    body: impl FnOnce(&mut Decoder<'_, '_>, &mut Searcher<'_, MAX_NODES>, &mut ProcGraph) -> R,
) -> Result<R, ModelError> {
    let mut memory = Memory::new(&job, graph.category());
    let mut view = memory.search.view();
    let mut decoder = Decoder::new(job.model, memory.ws.view(), job.kernel)?;
    let mut searcher = Searcher::start(&mut decoder, job.input, job.neighbour, graph, job.cfg, &mut view)?;
    Ok(body(&mut decoder, &mut searcher, graph))
}

/// [`with_searcher`] over a graph of its own: a second thread's.
pub(super) fn with_own_searcher<R>(
    job: Job<'_, '_>,
    category: Category,
    body: impl FnOnce(&mut Decoder<'_, '_>, &mut Searcher<'_, MAX_NODES>, &mut ProcGraph) -> R,
) -> Result<R, ModelError> {
    with_searcher(job, &mut Box::new(ProcGraph::new(category)), body)
}

/// Starts the second search thread of a two-thread driver, named `name`,
/// running `body` within `scope`.
pub(super) fn spawn_second<'scope>(
    scope: &'scope std::thread::Scope<'scope, '_>,
    name: &str,
    body: impl FnOnce() + Send + 'scope,
) -> Result<()> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn_scoped(scope, body)
        .map(|_| ())
        .map_err(|e| anyhow!("cannot start the second search thread: {e}"))
}

/// How the runs of a search on two threads went: each run ahead on a guess
/// ended with the guess committed (a hit: the run's edges committed with
/// it) or not (a miss: its work lost), and edges were committed with no
/// run beside them (the prior would draw `<EOS>` first, so there was no
/// guess, or the runner was catching up).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Runs {
    /// Runs whose guess was the committed edge.
    pub hits: u32,
    /// Runs whose guess was not.
    pub misses: u32,
    /// Edges the leader committed with no run beside it.
    pub alone: u32,
    /// Runs withdrawn during the leader's decision, whose favourite became
    /// another edge than their guess (the runner then runs on the
    /// favourite).
    pub redirects: u32,
}

/// A committed edge: the choice, the decoder position right after it and
/// the figures of the decision that chose it.
struct Entry {
    choice: Choice,
    pos: Position,
    stats: MctsStats,
}

/// What one decision gave: an edge, or the end of the graph (with the
/// decision's figures).
enum Outcome {
    Edge(Entry),
    End(MctsStats),
}

/// The runner's claim: it took `guess` as edge `at` and has decided
/// `chain` after it (edges `at + 1` on, the last perhaps the end).
struct Run {
    at: usize,
    guess: Choice,
    chain: Vec<Outcome>,
}

/// A decision's copying root child, published when the decision opens: a
/// thread that runs ahead on that edge follows it instead of pushing it.
struct Opened {
    edge: usize,
    choice: Choice,
    pos: Position,
}

/// What the two threads share.
struct State {
    committed: Vec<Entry>,
    /// The graph's end, with the figures of the decision that ended it.
    ended: Option<MctsStats>,
    /// Which thread leads (0 is the caller's).
    leader: usize,
    run: Option<Run>,
    runs: Runs,
    /// Each thread's decision in progress, as far as a runner can use it:
    /// its edge, and the root child that copies the neighbour with that
    /// child's decoder position ([`Searcher::copy_child`]).
    opened: [Option<Opened>; 2],
    /// Each thread's decision in progress as it goes: the edge it favours
    /// after its simulations so far ([`Searcher::favourite`]), with its
    /// decoder position — past the neighbour's end a far better guess of
    /// the commit than the first draw (BENCHMARKS.md, session 31).
    favourite: [Option<Opened>; 2],
    /// A thread failed (the second thread's failure, for the caller): both
    /// stop.
    failed: Option<Option<anyhow::Error>>,
}

impl State {
    fn done(&self) -> bool {
        self.ended.is_some() || self.failed.is_some()
    }
}

/// The shared state, the signal for a thread that has nothing to do, and
/// each thread's flag that stops its decision as a runner (one for each:
/// a runner promoted mid-decision decides on as the leader, whatever is
/// done to the other's run).
struct Shared {
    state: Mutex<State>,
    changed: Condvar,
    stop: [AtomicBool; 2],
}

impl Shared {
    fn lock(&self) -> Result<MutexGuard<'_, State>> {
        self.state.lock().map_err(|_| anyhow!("the other search thread failed"))
    }
}

/// Where one thread's searcher stands against the committed edges.
struct Local {
    /// Committed edges its searcher holds (as committed, not as a guess).
    held: usize,
    /// Its run: the prefix before the guess, to rewind to when the guess
    /// proves wrong.
    run: Option<Prefix>,
}

/// [`procgen3d_core::mcts::search`] of `input` into `graph` on two threads
/// that leapfrog (module docs): the same graph and decisions, `watch`
/// called with the search's figures as edges are committed; also how the
/// runs went (a hit: the guess committed; a miss: not; alone: no guess).
#[allow(clippy::too_many_arguments)]
pub fn search_two_threads(
    model: &Model<'_>,
    input: &[u8],
    neighbour: &[Token],
    graph: &mut ProcGraph,
    cfg: &MctsConfig,
    kernel: Kernel,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<(MctsStats, Runs)> {
    let job = Job::new(model, input, neighbour, cfg, kernel);
    let category = graph.category();
    let shared = Shared {
        state: Mutex::new(State {
            committed: Vec::new(),
            ended: None,
            leader: 0,
            run: None,
            runs: Runs::default(),
            opened: [None, None],
            favourite: [None, None],
            failed: None,
        }),
        changed: Condvar::new(),
        stop: [AtomicBool::new(false), AtomicBool::new(false)],
    };
    let shared = &shared;
    std::thread::scope(|scope| {
        spawn_second(scope, "search-ahead", move || {
            let ran = with_own_searcher(job, category, |decoder, searcher, graph| {
                work(1, job, shared, decoder, searcher, graph, &mut |_| {})
            });
            if let Err(e) = ran.map_err(anyhow::Error::from).and_then(|r| r) {
                fail(shared, Some(e));
            }
        })?;
        let ran = with_searcher(job, graph, |decoder, searcher, graph| {
            work(0, job, shared, decoder, searcher, graph, watch)
        });
        let ran = ran.map_err(anyhow::Error::from).and_then(|r| r);
        if ran.is_err() {
            fail(shared, None);
        }
        ran
    })?;
    let mut state = shared.lock()?;
    if let Some(failed) = state.failed.take() {
        return Err(failed.unwrap_or_else(|| anyhow!("the second search thread stopped")));
    }
    let mut total = MctsStats::default();
    for e in &state.committed {
        total.add(&e.stats);
    }
    if let Some(s) = &state.ended {
        total.add(s);
    }
    Ok((total, state.runs))
}

/// Marks the search failed, with the second thread's `error`, and stops
/// and wakes the other thread.
fn fail(shared: &Shared, error: Option<anyhow::Error>) {
    if let Ok(mut s) = shared.state.lock() {
        s.failed.get_or_insert(error);
    }
    for stop in &shared.stop {
        stop.store(true, Ordering::Relaxed);
    }
    shared.changed.notify_all();
}

/// One thread's part (module docs) until the graph ends; thread 0 leaves
/// `graph` holding the committed edges.
fn work(
    me: usize,
    job: Job<'_, '_>,
    shared: &Shared,
    decoder: &mut Decoder<'_, '_>,
    searcher: &mut Searcher<'_, MAX_NODES>,
    graph: &mut ProcGraph,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<()> {
    let sizes = StateSizes::of(job.model.config());
    let mut local = Local { held: 0, run: None };
    let mut reported = Reported::default();
    // Where a guess's position given by the leader is copied.
    let mut spare = Position::new(&sizes);
    loop {
        let mut state = shared.lock()?;
        reported.catch_up(&state, me, watch);
        if state.done() {
            break;
        }
        if state.leader == me {
            // Lead: decide the first edge not committed.
            let k = state.committed.len();
            state.favourite[me] = None;
            drop(state);
            if hold(searcher, decoder, graph, &mut local, shared)?.is_some() {
                return Err(ModelError::Diverged.into());
            }
            let outcome = decide(me, k, shared, searcher, decoder, graph, &sizes, &|| false)?;
            let Some(outcome) = outcome else {
                return Err(ModelError::Diverged.into());
            };
            let mut state = shared.lock()?;
            led(me, k, outcome, &mut state, &mut local, shared)?;
            reported.catch_up(&state, me, watch);
            shared.changed.notify_all();
            continue;
        }
        // Run ahead of the leader's edge m, if there is a guess for it.
        let m = state.committed.len();
        drop(state);
        // Where the leader withdrew this thread's run for its favourite,
        // `hold` has put the searcher on that (the run's prefix kept).
        let redirected = hold(searcher, decoder, graph, &mut local, shared)?;
        let own = match redirected {
            Some(_) => None,
            None => searcher.guess(decoder, &*graph)?,
        };
        let prefix = searcher.prefix(decoder, graph);
        // The leader's position for the guess, if its decision favours
        // it now or has opened with it as its copying child.
        let mut given = false;
        let guess = {
            let mut state = shared.lock()?;
            if state.done() || state.leader == me || state.committed.len() != m {
                continue; // stale: the leader moved on meanwhile
            }
            let favoured = state.favourite[state.leader].as_ref().filter(|f| f.edge == m);
            let guess = match (redirected, favoured, own) {
                (Some(g), _, _) => g,
                (None, Some(f), _) => {
                    spare.copy_from(&f.pos.saved());
                    given = true;
                    f.choice
                }
                (None, None, Some(g)) => {
                    if let Some(o) = state.opened[1 - me].as_ref().filter(|o| o.edge == m && o.choice == g) {
                        spare.copy_from(&o.pos.saved());
                        given = true;
                    }
                    g
                }
                (None, None, None) => {
                    drop(state);
                    idle(shared, m, me)?;
                    continue;
                }
            };
            state.run = Some(Run {
                at: m,
                guess,
                chain: Vec::new(),
            });
            // What this thread published for an earlier prefix is no use.
            state.opened[me] = None;
            state.favourite[me] = None;
            shared.stop[me].store(false, Ordering::Relaxed);
            guess
        };
        if redirected.is_none() {
            let taken = match given {
                true => searcher.follow(&guess, spare.saved(), decoder, graph)?,
                false => searcher.commit(&guess, decoder, graph)?,
            };
            if !taken {
                // The guess does not fit: nor can the leader commit it.
                let mut state = shared.lock()?;
                state.run = None;
                drop(state);
                idle(shared, m, me)?;
                continue;
            }
            local.run = Some(prefix);
        }
        // Decide edge after edge on the guess until promoted, stopped or
        // at the graph's end.
        let mut edge = m + 1;
        loop {
            let stop = || shared.stop[me].load(Ordering::Relaxed);
            let outcome = decide(me, edge, shared, searcher, decoder, graph, &sizes, &stop)?;
            edge += 1;
            let mut state = shared.lock()?;
            if state.done() {
                break;
            }
            if state.leader == me {
                // Promoted while deciding: the guess and this run's edges
                // are committed (the searcher holds them), and this was
                // the lead decision.
                let Some(outcome) = outcome else {
                    return Err(ModelError::Diverged.into());
                };
                let k = state.committed.len();
                local.run = None;
                local.held = k;
                led(me, k, outcome, &mut state, &mut local, shared)?;
                reported.catch_up(&state, me, watch);
                shared.changed.notify_all();
                break;
            }
            let Some(run) = state.run.as_mut() else {
                break; // the guess proved wrong: resynchronised above
            };
            let Some(outcome) = outcome else {
                break; // stopped, then the run withdrawn: as above
            };
            let end = matches!(outcome, Outcome::End(_));
            run.chain.push(outcome);
            // The next decision's favourite is yet to come.
            state.favourite[me] = None;
            if end {
                // Nothing more to decide: wait to be told how it went.
                while !state.done() && state.leader != me && state.run.is_some() {
                    state = shared
                        .changed
                        .wait(state)
                        .map_err(|_| anyhow!("the other search thread failed"))?;
                }
                break;
            }
        }
    }
    if me == 0 {
        // The graph of the committed edges (this searcher may have run
        // ahead past the end).
        let state = shared.lock()?;
        reported.catch_up(&state, me, watch);
        let p = graph.category().schema().tokens_per_edge();
        graph.reset(graph.category());
        for e in &state.committed {
            append_edge(graph, &e.choice.edge[..p]).map_err(|_| ModelError::Diverged)?;
        }
    }
    Ok(())
}

/// The leader `me` decided edge `k` as `outcome`: commits it, and the
/// runner's edges with it where the runner guessed it (then `me` runs
/// next), or stops the runner.
fn led(me: usize, k: usize, outcome: Outcome, state: &mut State, local: &mut Local, shared: &Shared) -> Result<()> {
    if state.committed.len() != k {
        return Err(ModelError::Diverged.into());
    }
    let run = state.run.take().filter(|r| r.at == k);
    match outcome {
        Outcome::End(stats) => {
            if run.is_some() {
                state.runs.misses += 1;
                shared.stop[1 - me].store(true, Ordering::Relaxed);
            }
            state.ended = Some(stats);
        }
        Outcome::Edge(entry) => {
            local.held = k + 1;
            let hit = run.as_ref().is_some_and(|r| r.guess == entry.choice);
            state.committed.push(entry);
            match run {
                Some(r) if hit => {
                    state.runs.hits += 1;
                    for o in r.chain {
                        match o {
                            Outcome::Edge(e) => state.committed.push(e),
                            Outcome::End(stats) => state.ended = Some(stats),
                        }
                    }
                    // The runner's decision in progress is now the lead.
                    state.leader = 1 - me;
                }
                Some(_) => {
                    state.runs.misses += 1;
                    shared.stop[1 - me].store(true, Ordering::Relaxed);
                }
                None => state.runs.alone += 1,
            }
        }
    }
    Ok(())
}

/// One decision from where `searcher` stands, its edge committed and its
/// position saved; `None` where `stop` gave it up.
#[allow(clippy::too_many_arguments)]
fn decide(
    me: usize,
    edge: usize,
    shared: &Shared,
    searcher: &mut Searcher<'_, MAX_NODES>,
    decoder: &mut Decoder<'_, '_>,
    graph: &mut ProcGraph,
    sizes: &StateSizes,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Outcome>> {
    let start = searcher.stats();
    // The open root's copy published between its expansion and its
    // simulations.
    let mut published = Ok(());
    // The favourite last published: a change is published again.
    let mut favoured = None;
    let decided = searcher.decide_watched(decoder, graph, &mut || stop(), &mut Alone, &mut |s, moment| {
        let told = match moment {
            Moment::Opened => publish(me, edge, shared, s, sizes),
            Moment::Simulated => favour(me, edge, shared, s, sizes, &mut favoured),
        };
        if published.is_ok() {
            published = told;
        }
    })?;
    published?;
    Ok(Some(match decided {
        Decided::Stopped => return Ok(None),
        Decided::End => Outcome::End(searcher.stats().since(&start)),
        Decided::Edge(choice) => {
            if searcher.commit(&choice, decoder, graph)? {
                let mut pos = Position::new(sizes);
                pos.save(decoder)?;
                Outcome::Edge(Entry {
                    choice,
                    pos,
                    stats: searcher.stats().since(&start),
                })
            } else {
                Outcome::End(searcher.stats().since(&start))
            }
        }
    }))
}

/// Publishes the copying root child of the decision `me` just opened at
/// `edge`, or that it has none.
fn publish(
    me: usize,
    edge: usize,
    shared: &Shared,
    searcher: &Searcher<'_, MAX_NODES>,
    sizes: &StateSizes,
) -> Result<()> {
    let mut state = shared.lock()?;
    match searcher.copy_child() {
        Some((choice, saved)) => stash(&mut state.opened[me], edge, choice, saved, sizes),
        None => state.opened[me] = None,
    }
    Ok(())
}

/// Puts `choice` at `edge` with its position `saved` into `slot`, reusing
/// the buffer of what the slot held.
fn stash(slot: &mut Option<Opened>, edge: usize, choice: Choice, saved: Saved<'_>, sizes: &StateSizes) {
    let mut pos = slot.take().map_or_else(|| Position::new(sizes), |o| o.pos);
    pos.copy_from(&saved);
    *slot = Some(Opened { edge, choice, pos });
}

/// Publishes what the decision `me` is making at `edge` favours now, where
/// that is not `last` (what it published before, then updated); where
/// `me` leads there, a run on another guess is withdrawn (its runner goes
/// onto the favourite), and a runner with no guess is woken to take it.
fn favour(
    me: usize,
    edge: usize,
    shared: &Shared,
    searcher: &Searcher<'_, MAX_NODES>,
    sizes: &StateSizes,
    last: &mut Option<Choice>,
) -> Result<()> {
    let Some((choice, saved)) = searcher.favourite() else {
        return Ok(());
    };
    if *last == Some(choice) {
        return Ok(());
    }
    *last = Some(choice);
    let mut state = shared.lock()?;
    stash(&mut state.favourite[me], edge, choice, saved, sizes);
    if state.leader == me && state.committed.len() == edge {
        if state.run.as_ref().is_some_and(|r| r.at == edge && r.guess != choice) {
            state.run = None;
            state.runs.redirects += 1;
            shared.stop[1 - me].store(true, Ordering::Relaxed);
        }
        shared.changed.notify_all();
    }
    Ok(())
}

/// Brings `searcher` to the committed edges: back from a run whose guess
/// proved wrong (to the prefix before it, then the edge committed there),
/// then every committed edge it lacks, taken with its saved position. A
/// run the leader withdrew for its favourite before committing anything
/// there goes back to its prefix and onto that favourite instead: then
/// the favourite, on which the searcher stands as on a guess (its prefix
/// kept in `local` for the next rewind).
fn hold(
    searcher: &mut Searcher<'_, MAX_NODES>,
    decoder: &mut Decoder<'_, '_>,
    graph: &mut ProcGraph,
    local: &mut Local,
    shared: &Shared,
) -> Result<Option<Choice>> {
    let state = shared.lock()?;
    if let Some(prefix) = local.run.take() {
        let at = local.held;
        match state.committed.get(at) {
            Some(e) => {
                searcher.rewind_follow(&prefix, &e.choice, e.pos.saved(), decoder, graph)?;
                local.held = at + 1;
            }
            // The leader ended the graph at the guess: nothing more to hold.
            None if state.done() => return Ok(None),
            None => {
                // Withdrawn during the leader's decision for its
                // favourite, which stands until it commits or changes.
                let Some(f) = state.favourite[state.leader].as_ref().filter(|f| f.edge == at) else {
                    return Err(ModelError::Diverged.into());
                };
                searcher.rewind_follow(&prefix, &f.choice, f.pos.saved(), decoder, graph)?;
                local.run = Some(prefix);
                return Ok(Some(f.choice));
            }
        }
    }
    while let Some(e) = state.committed.get(local.held) {
        if !searcher.follow(&e.choice, e.pos.saved(), decoder, graph)? {
            return Err(ModelError::Diverged.into());
        }
        local.held += 1;
    }
    Ok(None)
}

/// Waits until the committed edges pass `m`, the lead changes or the
/// leader favours an edge `m`: a runner with no guess has nothing to do.
fn idle(shared: &Shared, m: usize, me: usize) -> Result<()> {
    let mut state = shared.lock()?;
    while !state.done()
        && state.committed.len() == m
        && state.leader != me
        && state.favourite[state.leader].as_ref().is_none_or(|f| f.edge != m)
    {
        state = shared
            .changed
            .wait(state)
            .map_err(|_| anyhow!("the other search thread failed"))?;
    }
    Ok(())
}

/// What thread 0 has reported to the caller's watcher: every committed
/// edge in turn, each with the figures of the decisions up to it.
#[derive(Default)]
struct Reported {
    edges: usize,
    total: MctsStats,
}

impl Reported {
    /// Reports the edges committed since the last call (thread 0 only).
    fn catch_up(&mut self, state: &State, me: usize, watch: &mut dyn FnMut(&MctsStats)) {
        if me != 0 {
            return;
        }
        for e in state.committed.iter().skip(self.edges) {
            self.total.add(&e.stats);
            self.edges += 1;
            watch(&self.total);
        }
    }
}
