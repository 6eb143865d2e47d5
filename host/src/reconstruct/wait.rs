//! Waiting for the other search thread: the handovers between the two
//! threads of `reconstruct --threads 2` come within a decision's or a
//! simulation's time (microseconds to milliseconds), sooner than a
//! sleeping thread wakes on a virtual machine, so a waiting thread spins
//! a while before it sleeps.

use std::sync::mpsc::{Receiver, RecvError, TryRecvError};
use std::time::{Duration, Instant};

/// How long a thread waiting for the other spins before it sleeps: a
/// round's handover comes within a simulation's time (tens to hundreds of
/// microseconds), sooner than a sleeping thread wakes on a virtual
/// machine.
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

