//! Waiting for the other search thread: the handovers between the two
//! threads of `reconstruct --threads 2` come within a decision's or a
//! simulation's time (microseconds to milliseconds), and a sleeping
//! thread's wake-up on a virtual machine is a fair part of that, so a
//! waiting thread spins a while before it sleeps (a few percent on two
//! threads, trees 7%: BENCHMARKS.md, session 24).

use std::sync::mpsc::{Receiver, RecvError, TryRecvError};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Result};
use procgen3d_core::model::ModelError;

/// How long a thread waiting for the other spins before it sleeps: about
/// the other's whole decision (a pine's is about 1 ms), which is what it
/// waits for.
const SPIN: Duration = Duration::from_millis(2);

/// `rx.recv()`, spinning for up to [`SPIN`] first (module docs).
pub(super) fn recv_soon<T>(rx: &Receiver<T>) -> Result<T, RecvError> {
    let start = Instant::now();
    loop {
        for _ in 0..64 {
            match rx.try_recv() {
                Ok(t) => return Ok(t),
                Err(TryRecvError::Disconnected) => return Err(RecvError),
                Err(TryRecvError::Empty) => std::hint::spin_loop(),
            }
        }
        if start.elapsed() >= SPIN {
            return rx.recv();
        }
    }
}

/// The other thread's next answer, or its failure; an error too where it
/// hung up without one.
pub(super) fn answer<T>(rx: &Receiver<Result<T, ModelError>>) -> Result<T> {
    match recv_soon(rx) {
        Ok(answer) => Ok(answer?),
        Err(_) => Err(anyhow!("the second search thread stopped")),
    }
}
