//! One search on two cores: `reconstruct --threads 2`.
//!
//! Most edges a copying search commits are the neighbour's own next edge
//! (`MctsStats::copies`: every cactus commit, 99.6% of a pine's, about 80%
//! of a tree's or a bridge's). So while this thread searches edge t from
//! the committed prefix, a second thread takes that likely edge as
//! committed ([`Searcher::guess`]) and searches edge t + 1 from there.
//! When the first search commits the guessed edge, the second's decision
//! is the one a single searcher would have made next — each decision draws
//! from its own generator, seeded by the prefix's depth, and depends only
//! on the prefix ([`Searcher`]) — and two edges are committed for the time
//! of one. When it commits another edge, the second search is stopped and
//! rewound to the prefix, and takes the committed edge instead.
//!
//! The graph and the search's figures ([`MctsStats`]: the work of each
//! decision kept and of its commit) are those of
//! [`procgen3d_core::mcts::search`] on one thread, bit for bit: a thread
//! that takes the other's edge does so by copying its decoder position
//! ([`Saved`]), which is bookkeeping, not the search's work, and a search
//! run ahead on a wrong guess is not counted. The threads share the model;
//! each has its own decoder, arena and masks. Decoder positions travel in
//! a few buffers passed back and forth, so a round allocates nothing once
//! the first ones exist. Where both searches are short (a cactus), the
//! second thread's start and the handovers eat most of the gain
//! (BENCHMARKS.md). Where the second core is busy elsewhere and its
//! answers keep this thread waiting longer than its own searches take,
//! this thread goes on alone (`reconstruct::wait::Lateness`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::time::Instant;

use anyhow::{anyhow, Result};
use procgen3d_core::graph::{Category, ProcGraph, MAX_NODES};
use procgen3d_core::mcts::{Choice, Decided, MctsConfig, MctsStats, Prefix, Saved, Searcher};
use procgen3d_core::model::{Decoder, Model, ModelError, StateSizes};
use procgen3d_core::quant::Kernel;
use procgen3d_core::reconstruct::Method;
use procgen3d_core::tokens::Token;

use super::wait::{answer, recv_soon, Lateness};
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

    pub(super) fn saved(&self) -> Saved<'_> {
        Saved {
            kv: &self.kv,
            scales: &self.scales,
            hidden: &self.hidden,
        }
    }
}

/// What the searching thread asks of the one running ahead.
enum Ask {
    /// Commit the guessed edge and search the next, answering [`Ahead`]
    /// (with a spare position buffer to answer in, if the asker has one).
    Ahead(Choice, Option<Position>),
    /// Take this edge, committed at the same prefix (no guess was made);
    /// no answer.
    Follow(Choice, Position),
    /// The guess was wrong: back to the prefix before it, then take this
    /// edge; no answer.
    Rewind(Choice, Position),
}

/// What the thread running ahead answers to [`Ask::Ahead`] (or, after a
/// follow or a rewind that failed, the failure).
enum Ahead {
    /// It decided and committed this edge after the guess, with `stats`
    /// of work; the position is the edge's.
    Edge(Choice, Position, MctsStats),
    /// Its search decided the graph ends after the guess, or its commit
    /// did not fit (both end the graph there).
    End(MctsStats),
    /// Stopped: the guess was not committed.
    Stopped,
    /// The guess does not fit (a full graph or decoder): it is not what the
    /// asker commits either, and nothing changed.
    Refused,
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

/// The thread that runs ahead: its own decoder and search buffers over the
/// shared model, obeying `asks` until the asker hangs up or a step fails
/// (the failure is its last answer).
fn run_ahead(
    job: Job<'_, '_>,
    category: Category,
    stop: &AtomicBool,
    asks: Receiver<Ask>,
    answers: SyncSender<Result<Ahead, ModelError>>,
) {
    let started = with_own_searcher(job, category, |decoder, searcher, graph| {
        obey(job, stop, asks, &answers, decoder, searcher, graph)
    });
    if let Err(e) = started {
        let _ = answers.send(Err(e));
    }
}

/// [`run_ahead`]'s loop over the asks, with the thread's own searcher.
fn obey(
    job: Job<'_, '_>,
    stop: &AtomicBool,
    asks: Receiver<Ask>,
    answers: &SyncSender<Result<Ahead, ModelError>>,
    decoder: &mut Decoder<'_, '_>,
    searcher: &mut Searcher<'_, MAX_NODES>,
    graph: &mut ProcGraph,
) {
    let sizes = StateSizes::of(job.model.config());
    let mut spare: Vec<Position> = Vec::new();
    let mut before: Option<Prefix> = None;
    while let Ok(ask) = recv_soon(&asks) {
        let answer = match ask {
            Ask::Ahead(guess, buffer) => {
                spare.extend(buffer);
                before = Some(searcher.prefix(decoder, graph));
                ahead(searcher, decoder, graph, &guess, &mut spare, &sizes, stop)
            }
            Ask::Follow(choice, pos) => {
                let taken = searcher.follow(&choice, pos.saved(), decoder, graph);
                spare.push(pos);
                match taken {
                    Ok(true) => continue,
                    Ok(false) => Err(ModelError::Diverged),
                    Err(e) => Err(e),
                }
            }
            Ask::Rewind(choice, pos) => {
                let taken = match before.take() {
                    Some(prefix) => searcher.rewind_follow(&prefix, &choice, pos.saved(), decoder, graph),
                    None => Err(ModelError::Diverged),
                };
                spare.push(pos);
                match taken {
                    Ok(()) => continue,
                    Err(e) => Err(e),
                }
            }
        };
        let failed = answer.is_err();
        if answers.send(answer).is_err() || failed {
            return;
        }
    }
}

/// Commits `guess` and searches the next edge from there (see [`Ahead`]).
fn ahead(
    searcher: &mut Searcher<'_, MAX_NODES>,
    decoder: &mut Decoder<'_, '_>,
    graph: &mut ProcGraph,
    guess: &Choice,
    spare: &mut Vec<Position>,
    sizes: &StateSizes,
    stop: &AtomicBool,
) -> Result<Ahead, ModelError> {
    if !searcher.commit(guess, decoder, graph)? {
        return Ok(Ahead::Refused);
    }
    let start = searcher.stats();
    let decided = searcher.decide(decoder, graph, &mut || stop.load(Ordering::Relaxed))?;
    Ok(match decided {
        Decided::Stopped => Ahead::Stopped,
        Decided::End => Ahead::End(searcher.stats().since(&start)),
        Decided::Edge(choice) => {
            if searcher.commit(&choice, decoder, graph)? {
                let mut pos = spare.pop().unwrap_or_else(|| Position::new(sizes));
                pos.save(decoder)?;
                Ahead::Edge(choice, pos, searcher.stats().since(&start))
            } else {
                Ahead::End(searcher.stats().since(&start))
            }
        }
    })
}

/// How the rounds of a search on two threads went: each round the
/// searcher running ahead guessed right (two edges committed), wrong
/// (one), or had no guess (one, that searcher idle).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rounds {
    /// Rounds whose guess was the committed edge.
    pub hits: u32,
    /// Rounds whose guess was not.
    pub misses: u32,
    /// Rounds with no guess (the prior would draw `<EOS>` first, or this
    /// thread went on alone: `reconstruct::wait::Lateness`).
    pub alone: u32,
}

/// [`procgen3d_core::mcts::search`] of `input` into `graph` on two threads
/// (module docs): the same graph and decisions, `watch` called after every
/// committed edge with the search's figures so far; also how its rounds
/// went.
#[allow(clippy::too_many_arguments)]
pub fn search_two_threads(
    model: &Model<'_>,
    input: &[u8],
    neighbour: &[Token],
    graph: &mut ProcGraph,
    cfg: &MctsConfig,
    kernel: Kernel,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<(MctsStats, Rounds)> {
    let job = Job::new(model, input, neighbour, cfg, kernel);
    let category = graph.category();
    let stop = AtomicBool::new(false);
    let (ask, asks) = sync_channel::<Ask>(1);
    let (answer, answers) = sync_channel::<Result<Ahead, ModelError>>(1);
    std::thread::scope(|scope| {
        let stop = &stop;
        spawn_second(scope, "search-ahead", move || {
            run_ahead(job, category, stop, asks, answer)
        })?;
        let link = Link { ask, answers, stop };
        let searched = drive(job, graph, link, watch);
        // Whatever happened, the other thread stops searching (and ends once
        // `drive` has hung up).
        stop.store(true, Ordering::Relaxed);
        searched
    })
}

/// The searching thread's ends of the channels to the one running ahead.
struct Link<'s> {
    ask: SyncSender<Ask>,
    answers: Receiver<Result<Ahead, ModelError>>,
    stop: &'s AtomicBool,
}

impl Link<'_> {
    fn send(&self, ask: Ask) -> Result<()> {
        self.ask.send(ask).map_err(|_| self.gone())
    }

    fn receive(&self) -> Result<Ahead> {
        answer(&self.answers)
    }

    /// Stops the search running ahead and waits for its answer (the
    /// position buffer it holds, if it got that far).
    fn cancel(&self) -> Result<Option<Position>> {
        self.stop.store(true, Ordering::Relaxed);
        Ok(match self.receive()? {
            Ahead::Edge(_, pos, _) => Some(pos),
            _ => None,
        })
    }

    /// Sends the edge just committed, with its decoder position, as `ask`.
    fn pass_on(
        &self,
        ask: fn(Choice, Position) -> Ask,
        choice: Choice,
        decoder: &Decoder<'_, '_>,
        spare: &mut Vec<Position>,
        sizes: &StateSizes,
    ) -> Result<()> {
        let mut pos = spare.pop().unwrap_or_else(|| Position::new(sizes));
        pos.save(decoder)?;
        self.send(ask(choice, pos))
    }

    /// Why the other thread hung up: the failure it sent last, if any.
    fn gone(&self) -> anyhow::Error {
        match self.answers.try_recv() {
            Ok(Err(e)) => e.into(),
            _ => anyhow!("the second search thread stopped"),
        }
    }
}

/// The searching thread's loop (module docs); owns its ends of the
/// channels, so returning hangs up.
fn drive(
    job: Job<'_, '_>,
    graph: &mut ProcGraph,
    link: Link<'_>,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<(MctsStats, Rounds)> {
    with_searcher(job, graph, |decoder, searcher, graph| {
        lead(job, link, watch, decoder, searcher, graph)
    })?
}

/// [`drive`]'s loop, with this thread's searcher.
fn lead(
    job: Job<'_, '_>,
    link: Link<'_>,
    watch: &mut dyn FnMut(&MctsStats),
    decoder: &mut Decoder<'_, '_>,
    searcher: &mut Searcher<'_, MAX_NODES>,
    graph: &mut ProcGraph,
) -> Result<(MctsStats, Rounds)> {
    let sizes = StateSizes::of(job.model.config());
    let mut spare: Vec<Position> = Vec::new();
    let mut total = MctsStats::default();
    let mut rounds = Rounds::default();
    // Once waiting for the other thread outweighs this one's own searches
    // (its core busy elsewhere), this thread searches alone: the same
    // decisions.
    let (mut lateness, mut alone) = (Lateness::default(), false);
    loop {
        let guess = match alone {
            true => None,
            false => searcher.guess(decoder, &*graph)?,
        };
        if let Some(g) = guess {
            link.stop.store(false, Ordering::Relaxed);
            link.send(Ask::Ahead(g, spare.pop()))?;
        }
        let start = searcher.stats();
        let began = Instant::now();
        let decided = searcher.decide(decoder, graph, &mut || false)?;
        let own = began.elapsed();
        let committed = match decided {
            Decided::Edge(choice) => searcher.commit(&choice, decoder, graph)?.then_some(choice),
            Decided::End | Decided::Stopped => None,
        };
        total.add(&searcher.stats().since(&start));
        let Some(choice) = committed else {
            // The graph ends here; what ran ahead is not used.
            if guess.is_some() {
                link.cancel()?;
            }
            return Ok((total, rounds));
        };
        watch(&total);
        let waiting = Instant::now();
        match guess {
            Some(g) if g == choice => match link.receive()? {
                Ahead::Edge(next, pos, stats) => {
                    lateness.note(own, waiting.elapsed());
                    let taken = searcher.follow(&next, pos.saved(), decoder, graph)?;
                    spare.push(pos);
                    if !taken {
                        return Err(ModelError::Diverged.into());
                    }
                    total.add(&stats);
                    rounds.hits += 1;
                    watch(&total);
                }
                Ahead::End(stats) => {
                    total.add(&stats);
                    rounds.hits += 1;
                    return Ok((total, rounds));
                }
                // Stopped unasked, or refusing the edge just committed at
                // the same prefix: the two searchers differ.
                Ahead::Stopped | Ahead::Refused => return Err(ModelError::Diverged.into()),
            },
            Some(_) => {
                rounds.misses += 1;
                spare.extend(link.cancel()?);
                lateness.note(own, waiting.elapsed());
                link.pass_on(Ask::Rewind, choice, decoder, &mut spare, &sizes)?;
            }
            None => {
                rounds.alone += 1;
                if !alone {
                    link.pass_on(Ask::Follow, choice, decoder, &mut spare, &sizes)?;
                }
            }
        }
        alone |= lateness.lagging();
    }
}
