//! The silhouette fit on two cores: `reconstruct --threads 2` draws a
//! fit's trials on a second thread too ([`procgen3d_core::fit::Helper`]).
//!
//! The second thread holds a copy of the graph being fitted and a lane of
//! its own (a drawer and masks over its own buffers). While this thread
//! draws a trial, it draws the one that comes next should this one fail;
//! it takes every kept move, so its copy stays the fitted graph. A trial's
//! IoU depends only on the graph it moves, so the fit — the neighbour's
//! ranking of its candidates and the fit after the search alike — is the
//! one-thread fit, bit for bit, whichever thread drew what. Where the
//! second core is busy elsewhere and its answers keep this thread waiting
//! longer than its own draws take, the fit goes on alone
//! (`reconstruct::wait::Lateness`).

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::time::{Duration, Instant};

use anyhow::Result;
use procgen3d_core::fit::{Alone, Helper, Lane, Trial};
use procgen3d_core::graph::{ProcGraph, MAX_EDGES, MAX_NODES};
use procgen3d_core::raster::RadiusRules;

use super::ahead::spawn_second;
use super::wait::{recv_soon, Lateness};
use super::OwnedSearch;

/// What this thread asks of the second.
enum Order {
    /// Fit this graph from now on, drawn with these rules (one allocation
    /// per fit, not per trial).
    Show(Box<ProcGraph>, RadiusRules),
    /// Draw this trial of the copy and answer its IoU.
    Draw(Trial),
    /// This trial stays: the copy takes it.
    Keep(Trial),
}

/// The fit's end of the second thread ([`with_second_drawer`]).
pub struct SecondDrawer {
    orders: SyncSender<Order>,
    answers: Receiver<Option<f32>>,
    drawn: u32,
    /// When the trial now drawn there was started (the fit's own draw
    /// runs from then until it asks for the answer).
    started: Option<Instant>,
    /// The waits for the answers against the fit's own draws, over every
    /// fit of this drawer: the fits draw alone once the waits outweigh
    /// them ([`Lateness`]).
    lateness: Lateness,
}

impl SecondDrawer {
    /// The trials the second thread has drawn so far.
    pub fn drawn(&self) -> u32 {
        self.drawn
    }
}

impl Helper<MAX_NODES, MAX_EDGES> for SecondDrawer {
    fn show(&mut self, graph: &ProcGraph, rules: RadiusRules) -> bool {
        self.orders.send(Order::Show(Box::new(graph.clone()), rules)).is_ok()
    }

    fn ready(&self) -> bool {
        !self.lateness.lagging()
    }

    fn start(&mut self, trial: Trial) -> bool {
        if self.orders.send(Order::Draw(trial)).is_err() {
            return false;
        }
        self.started = Some(Instant::now());
        true
    }

    fn finish(&mut self) -> Option<f32> {
        let own = self.started.take().map_or(Duration::ZERO, |t| t.elapsed());
        let waiting = Instant::now();
        // A thread that stopped answers nothing: the fit draws it itself.
        let iou = recv_soon(&self.answers).ok().flatten();
        self.lateness.note(own, waiting.elapsed());
        self.drawn += u32::from(iou.is_some());
        iou
    }

    fn keep(&mut self, trial: Trial) {
        // A thread that stopped takes no more trials (`start` fails).
        let _ = self.orders.send(Order::Keep(trial));
    }
}

/// Runs `body` with a fit helper for `input` (a model input, its mask in
/// channel 3): a second thread drawing trials ([`with_second_drawer`])
/// where `two`, else none ([`Alone`]). The fits are the same either way.
pub fn with_helper<R>(
    input: &[u8],
    two: bool,
    body: impl FnOnce(&mut dyn Helper<MAX_NODES, MAX_EDGES>) -> Result<R>,
) -> Result<R> {
    match two {
        true => with_second_drawer(input, |second| body(second)),
        false => body(&mut Alone),
    }
}

/// Runs `body` with a second thread drawing fit trials of `input` (a model
/// input, its mask in channel 3) for it; the thread ends with `body`.
pub fn with_second_drawer<R>(input: &[u8], body: impl FnOnce(&mut SecondDrawer) -> Result<R>) -> Result<R> {
    // One order in flight at a time, and a keep or a show beside it.
    let (orders, to_draw) = sync_channel::<Order>(4);
    let (answer, answers) = sync_channel::<Option<f32>>(1);
    std::thread::scope(|scope| {
        spawn_second(scope, "fit-drawer", move || draw_orders(input, to_draw, answer))?;
        // Returning drops this thread's ends, which ends the second.
        body(&mut SecondDrawer {
            orders,
            answers,
            drawn: 0,
            started: None,
            lateness: Lateness::default(),
        })
    })
}

/// The second thread: its own buffers and graph copy, obeying `orders`
/// until the fit hangs up.
fn draw_orders(input: &[u8], orders: Receiver<Order>, answer: SyncSender<Option<f32>>) {
    let mut owned = OwnedSearch::new(2);
    let mut view = owned.view();
    let mut lane = Lane::new(input, &mut view).ok();
    let mut graph: Option<Box<ProcGraph>> = None;
    // Orders come a draw apart (tens of microseconds): spin, then sleep.
    while let Ok(order) = recv_soon(&orders) {
        match order {
            Order::Show(shown, rules) => {
                let g = graph.insert(shown);
                if let Some(lane) = lane.as_mut() {
                    lane.set_rules(rules);
                    lane.draw(g);
                }
            }
            Order::Draw(trial) => {
                let iou = match (lane.as_mut(), graph.as_mut()) {
                    (Some(lane), Some(g)) => Some(lane.trial(g, trial)),
                    _ => None,
                };
                if answer.send(iou).is_err() {
                    return;
                }
            }
            Order::Keep(trial) => {
                if let (Some(lane), Some(g)) = (lane.as_mut(), graph.as_mut()) {
                    lane.keep(g, trial);
                }
            }
        }
    }
}
