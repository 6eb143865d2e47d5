//! One decision's parts on two cores: `reconstruct --threads 2` for a
//! search whose root children are dealt into parts
//! ([`MctsConfig::parts`]).
//!
//! Each decision opens the same root in both searchers (the expansion's
//! draws come from the prefix's generator, so the two roots are equal),
//! then this thread searches the even parts and the second thread the odd
//! ones, each in its own arena with its own decoder. A part's statistics
//! do not depend on the other parts (its own generator, budget and share
//! of the arena, selection at the root among its own children), so the
//! second thread's root children, copied into this thread's root
//! ([`Searcher::set_root_child`]), give the very decision one searcher
//! running every part in turn makes ([`Searcher::conclude`]). The
//! searcher whose part holds the chosen child commits it (its decoder
//! position is kept there) and the other takes it with that position
//! ([`Searcher::follow`]). Unlike running ahead ([`super::ahead`]), both
//! threads work on every decision with two or more candidates, the
//! expensive ones included; decisions with one candidate run on this
//! thread while the other waits.
//!
//! The graph is the one searcher's bit for bit, and so are the search's
//! simulations; the figures count each part's work where it ran and the
//! commit where it was made, not the second root expansion or the
//! positions passed over.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

use anyhow::{anyhow, Result};
use procgen3d_core::graph::{Category, ProcGraph, MAX_NODES};
use procgen3d_core::mcts::{Choice, Decided, MctsConfig, MctsStats, Searcher};
use procgen3d_core::model::{Decoder, Model, ModelError, StateSizes};
use procgen3d_core::quant::Kernel;
use procgen3d_core::tokens::Token;

use super::ahead::{spawn_second, with_own_searcher, with_searcher, Job, Position};
use super::wait::{answer, recv_soon};

/// Most root children a decision has (a node's child count is a `u8`).
const MAX_CHILDREN: usize = 256;

/// The second thread's report on the root both opened: its parts' root
/// children (visits, total reward; the other entries unused) and the work
/// searching them took. Sent by value: the channel's one slot holds it, so
/// a round allocates nothing.
struct Parts {
    children: [(u32, f32); MAX_CHILDREN],
    stats: MctsStats,
}

/// What this thread tells the second once a decision is made.
enum Order {
    /// The chosen child is in your parts: commit it and answer
    /// [`Answer::Committed`] (in the position buffer given, if any).
    Commit(Choice, Option<Position>),
    /// Take this edge, committed here, with its decoder position.
    Follow(Choice, Position),
}

/// What the second thread answers. [`Parts`] travels by value on purpose:
/// the channel's one slot is allocated once, where a box would be
/// allocated every round.
#[allow(clippy::large_enum_variant)]
enum Answer {
    /// Its parts of the decision just opened.
    Parts(Parts),
    /// It committed the chosen edge: its decoder position and the commit's
    /// work.
    Committed(Position, MctsStats),
    /// The chosen edge did not fit (a full graph or decoder): the graph
    /// ends, as it would here.
    Refused,
}

/// [`procgen3d_core::mcts::search`] of `input` into `graph` with the
/// decision's parts spread over two threads (module docs): the same graph
/// and simulations as on one, `watch` called after every committed edge.
pub fn search_parts_two_threads(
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
    let (order, orders) = sync_channel::<Order>(1);
    let (answer, answers) = sync_channel::<Result<Answer, ModelError>>(1);
    std::thread::scope(|scope| {
        spawn_second(scope, "search-parts", move || run_second(job, category, orders, answer))?;
        // Returning drops this thread's ends, which ends the second.
        drive(job, graph, order, answers, watch)
    })
}

/// Whether the thread numbered `thread` (0 here, 1 the second) searches
/// `part`.
fn searches(thread: u8, part: u8) -> bool {
    part % 2 == thread
}

/// The second thread: opens every decision's root, searches the odd
/// parts, reports them, then commits or follows as told, until this
/// thread hangs up or a step fails (the failure is its last answer).
fn run_second(
    job: Job<'_, '_>,
    category: Category,
    orders: Receiver<Order>,
    answers: SyncSender<Result<Answer, ModelError>>,
) {
    let started = with_own_searcher(job, category, |decoder, searcher, graph| {
        second(job, orders, &answers, decoder, searcher, graph)
    });
    if let Err(e) = started {
        let _ = answers.send(Err(e));
    }
}

/// [`run_second`]'s loop, with the thread's own searcher.
fn second(
    job: Job<'_, '_>,
    orders: Receiver<Order>,
    answers: &SyncSender<Result<Answer, ModelError>>,
    decoder: &mut Decoder<'_, '_>,
    searcher: &mut Searcher<'_, MAX_NODES>,
    graph: &mut ProcGraph,
) {
    let sizes = StateSizes::of(job.model.config());
    let mut spare: Vec<Position> = Vec::new();
    loop {
        let parts = search_own(searcher, decoder, graph, 1).map(|stats| {
            let mut children = [(0, 0.0); MAX_CHILDREN];
            for part in (0..searcher.parts()).filter(|&p| searches(1, p)) {
                for i in searcher.part_children(part) {
                    if let (Some(found), Some(slot)) = (searcher.root_child(i), children.get_mut(i)) {
                        *slot = found;
                    }
                }
            }
            Answer::Parts(Parts { children, stats })
        });
        let failed = parts.is_err();
        if answers.send(parts).is_err() || failed {
            return;
        }
        let answer = match recv_soon(&orders) {
            Err(_) => return,
            Ok(Order::Commit(choice, buffer)) => {
                spare.extend(buffer);
                let before = searcher.stats();
                match searcher.commit(&choice, decoder, graph) {
                    Ok(true) => {
                        let mut pos = spare.pop().unwrap_or_else(|| Position::new(&sizes));
                        pos.save(decoder)
                            .map(|()| Answer::Committed(pos, searcher.stats().since(&before)))
                    }
                    Ok(false) => Ok(Answer::Refused),
                    Err(e) => Err(e),
                }
            }
            Ok(Order::Follow(choice, pos)) => {
                let taken = searcher.follow(&choice, pos.saved(), decoder, graph);
                spare.push(pos);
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
}

/// Opens the decision at the committed prefix and searches the parts of
/// thread `thread`; the work the parts took (the opening not counted).
fn search_own(
    searcher: &mut Searcher<'_, MAX_NODES>,
    decoder: &mut Decoder<'_, '_>,
    graph: &mut ProcGraph,
    thread: u8,
) -> Result<MctsStats, ModelError> {
    let n = searcher.open(decoder, graph)?;
    let before = searcher.stats();
    if n > 1 {
        for part in (0..searcher.parts()).filter(|&p| searches(thread, p)) {
            searcher.search_part(part, decoder, graph, &mut || false)?;
        }
    }
    Ok(searcher.stats().since(&before))
}

/// This thread's loop: open, search the even parts, take the second
/// thread's, decide, commit (here or there), until the graph ends.
fn drive(
    job: Job<'_, '_>,
    graph: &mut ProcGraph,
    order: SyncSender<Order>,
    answers: Receiver<Result<Answer, ModelError>>,
    watch: &mut dyn FnMut(&MctsStats),
) -> Result<MctsStats> {
    with_searcher(job, graph, |decoder, searcher, graph| {
        lead(job, order, answers, watch, decoder, searcher, graph)
    })?
}

/// [`drive`]'s loop, with this thread's searcher.
fn lead(
    job: Job<'_, '_>,
    order: SyncSender<Order>,
    answers: Receiver<Result<Answer, ModelError>>,
    watch: &mut dyn FnMut(&MctsStats),
    decoder: &mut Decoder<'_, '_>,
    searcher: &mut Searcher<'_, MAX_NODES>,
    graph: &mut ProcGraph,
) -> Result<MctsStats> {
    let sizes = StateSizes::of(job.model.config());
    let receive = || answer(&answers);
    let send = |o: Order| order.send(o).map_err(|_| anyhow!("the second search thread stopped"));
    let mut spare: Vec<Position> = Vec::new();
    let mut total = MctsStats::default();
    loop {
        // This thread's work counts its opening too (a commit without
        // simulating is counted there).
        let start = searcher.stats();
        search_own(searcher, decoder, graph, 0)?;
        total.add(&searcher.stats().since(&start));
        let Answer::Parts(theirs) = receive()? else {
            return Err(ModelError::Diverged.into());
        };
        for part in (0..searcher.parts()).filter(|&p| searches(1, p)) {
            for i in searcher.part_children(part) {
                if let Some(&(visits, sum)) = theirs.children.get(i) {
                    searcher.set_root_child(i, visits, sum);
                }
            }
        }
        total.add(&theirs.stats);
        let choice = match searcher.conclude() {
            Decided::Edge(choice) => choice,
            Decided::End | Decided::Stopped => return Ok(total),
        };
        let theirs = searcher.part_of(&choice).is_some_and(|p| searches(1, p));
        if theirs {
            send(Order::Commit(choice, spare.pop()))?;
            match receive()? {
                Answer::Committed(pos, stats) => {
                    let taken = searcher.follow(&choice, pos.saved(), decoder, graph)?;
                    spare.push(pos);
                    if !taken {
                        return Err(ModelError::Diverged.into());
                    }
                    total.add(&stats);
                }
                Answer::Refused => return Ok(total),
                Answer::Parts(_) => return Err(ModelError::Diverged.into()),
            }
        } else {
            let before = searcher.stats();
            if !searcher.commit(&choice, decoder, graph)? {
                return Ok(total);
            }
            total.add(&searcher.stats().since(&before));
            let mut pos = spare.pop().unwrap_or_else(|| Position::new(&sizes));
            pos.save(decoder)?;
            send(Order::Follow(choice, pos))?;
        }
        watch(&total);
    }
}
