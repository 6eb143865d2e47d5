//! One search's batched rounds on two cores: `reconstruct --threads 2`
//! for a search that gathers several simulations a round
//! ([`MctsConfig::batch`]).
//!
//! This thread owns the tree and does all the gathering. Each leaf it
//! gathers goes to the second thread if that one has no leaf left to
//! play, else this thread plays it at once; the second thread, whose
//! searcher holds the same committed prefix, plays its leaves
//! ([`procgen3d_core::mcts::Searcher::play`]: the path's edges followed,
//! the copy or rollout from the leaf's own generator, the reward) and
//! answers what they scored. A leaf's score depends only on its path and
//! generator and the rewards are added in the order gathered, so the
//! tree, the decisions and the graph are those of one searcher playing
//! every leaf — the search core's own single-thread path — whichever
//! thread played which. After each commit the second thread takes the
//! committed edge with its decoder position
//! ([`procgen3d_core::mcts::Searcher::follow`]).
//!
//! The figures ([`MctsStats`]) are this thread's: the simulations the
//! second thread played are counted here, where their rewards are added;
//! the decoder positions it computed for its leaves' paths are not
//! (bookkeeping of the split, like the positions passed over).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

use anyhow::{anyhow, Result};
use procgen3d_core::graph::{Category, ProcGraph};
use procgen3d_core::mcts::{Choice, Decided, Helper, Leaf, MctsConfig, MctsStats, Played};
use procgen3d_core::model::{Model, ModelError, StateSizes};
use procgen3d_core::quant::Kernel;
use procgen3d_core::tokens::Token;

use super::ahead::{spawn_second, with_own_searcher, with_searcher, Job, Position};
use super::wait::recv_soon;

/// Position buffers the second thread hands back at most at a time.
const SPARES: usize = 4;

/// What this thread asks of the second. A [`Leaf`] travels by value on
/// purpose: the channel's slots are allocated once, where a box would be
/// allocated every round.
#[allow(clippy::large_enum_variant)]
enum Order {
    /// Play this leaf and answer what it scored.
    Play(Leaf),
    /// Take this edge, committed here, with its decoder position; no
    /// answer unless it fails.
    Follow(Choice, Position),
}

/// [`procgen3d_core::mcts::search`] of `input` into `graph` with batched
/// rounds' leaves played on a second thread too (module docs):
/// the same graph and simulations as on one, `watch` called after every
/// committed edge.
pub fn search_batched_two_threads(
    model: &Model<'_>,
    input: &[u8],
    neighbour: &[Token],
    graph: &mut ProcGraph,
    cfg: &MctsConfig,
    kernel: Kernel,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<MctsStats> {
    let job = Job::new(model, input, neighbour, cfg, kernel);
    let category = graph.category();
    let (order, orders) = sync_channel::<Order>(procgen3d_core::mcts::MAX_BATCH);
    let (answer, answers) = sync_channel::<Result<Played, ModelError>>(procgen3d_core::mcts::MAX_BATCH);
    // Position buffers come back once followed, so commits reuse them.
    let (spare, spares) = sync_channel::<Position>(SPARES);
    let queued = AtomicUsize::new(0);
    let queued = &queued;
    std::thread::scope(|scope| {
        spawn_second(scope, "search-batch", move || {
            run_second(job, category, orders, answer, spare, queued)
        })?;
        // Returning drops this thread's ends, which ends the second.
        drive(job, graph, order, answers, spares, queued, watch)
    })
}

/// The second thread: plays leaves and follows commits as told, until
/// this thread hangs up or a step fails (the failure is its last answer).
fn run_second(
    job: Job<'_, '_>,
    category: Category,
    orders: Receiver<Order>,
    answers: SyncSender<Result<Played, ModelError>>,
    spare: SyncSender<Position>,
    queued: &AtomicUsize,
) {
    let started = with_own_searcher(job, category, |decoder, searcher, graph| {
        while let Ok(order) = recv_soon(&orders) {
            let answer = match order {
                Order::Play(leaf) => {
                    let played = searcher.play(&leaf, decoder, graph);
                    queued.fetch_sub(1, Ordering::AcqRel);
                    played
                }
                Order::Follow(choice, pos) => {
                    let taken = searcher.follow(&choice, pos.saved(), decoder, graph);
                    // Back for reuse; a full return channel drops it.
                    let _ = spare.try_send(pos);
                    match taken {
                        Ok(true) => continue,
                        Ok(false) => Err(ModelError::Diverged),
                        Err(e) => Err(e),
                    }
                }
            };
            let failed = answer.is_err();
            if answers.send(answer).is_err() || failed {
                return;
            }
        }
    });
    if let Err(e) = started {
        let _ = answers.send(Err(e));
    }
}

/// The second thread as the search's [`Helper`]: a leaf sent is played
/// there while this thread plays the rest of the round.
struct Second<'c> {
    order: &'c SyncSender<Order>,
    answers: &'c Receiver<Result<Played, ModelError>>,
    /// Leaves sent and not yet played there.
    queued: &'c AtomicUsize,
}

impl Helper for Second<'_> {
    /// Takes a leaf only while the second thread has none left to play:
    /// a leaf's cost varies a hundredfold (a copy against a rollout), so
    /// the leaves go wherever a core is free, which does not change what
    /// they score.
    fn send(&mut self, leaf: &Leaf) -> bool {
        if self.queued.load(Ordering::Acquire) > 0 {
            return false;
        }
        self.queued.fetch_add(1, Ordering::AcqRel);
        let sent = self.order.send(Order::Play(leaf.clone())).is_ok();
        if !sent {
            self.queued.fetch_sub(1, Ordering::AcqRel);
        }
        sent
    }

    fn receive(&mut self) -> Result<Played, ModelError> {
        // A second thread that stopped answered its failure last, or
        // could not start (its searcher's error).
        recv_soon(self.answers).unwrap_or(Err(ModelError::Diverged))
    }
}

/// This thread's loop: decide with the second thread's help, commit,
/// pass the edge over, until the graph ends.
fn drive(
    job: Job<'_, '_>,
    graph: &mut ProcGraph,
    order: SyncSender<Order>,
    answers: Receiver<Result<Played, ModelError>>,
    spares: Receiver<Position>,
    queued: &AtomicUsize,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<MctsStats> {
    let sizes = StateSizes::of(job.model.config());
    with_searcher(job, graph, |decoder, searcher, graph| -> Result<MctsStats> {
        let mut second = Second {
            order: &order,
            answers: &answers,
            queued,
        };
        loop {
            let choice = match searcher.decide_with(decoder, graph, &mut || false, &mut second)? {
                Decided::Edge(choice) => choice,
                Decided::End | Decided::Stopped => return Ok(searcher.stats()),
            };
            if !searcher.commit(&choice, decoder, graph)? {
                return Ok(searcher.stats());
            }
            let mut pos = spares.try_recv().unwrap_or_else(|_| Position::new(&sizes));
            pos.save(decoder)?;
            order
                .send(Order::Follow(choice, pos))
                .map_err(|_| anyhow!("the second search thread stopped"))?;
            watch(&searcher.stats());
        }
    })?
}
