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
        // On a busy machine the thread waited for may be waiting for this
        // core: offer it (at once back here when nothing else runs).
        std::thread::yield_now();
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

/// How long this thread waited for the other's answers against how long
/// its own share of the same work took. Two threads gain while the waits
/// are shorter than the work (each answer is the other's share, done
/// meanwhile); on a machine whose other core is busy elsewhere (a build,
/// another reconstruction) a thread waiting for a descheduled one waits a
/// time slice at a time, and two threads become slower than one. Once
/// the waits outweigh the work ([`Lateness::lagging`]) a driver goes on
/// alone, which changes who computes, not what: the graph is the same.
///
/// The fit's drawer weighs its waits so (`reconstruct::drawer`): its two
/// threads draw alike trials, so on an idle machine the waits stay well
/// under the work. (The search's two threads weighed theirs so too while
/// they ran in rounds, and there the rule sent a cactus or a pine on alone
/// now and then on an idle machine, for the whole picture: a round's wait
/// is the other's longer share, as long as the work where decisions are
/// short, and the first also waits for the other thread's start. The
/// searchers now leapfrog and never wait: BENCHMARKS.md, session 27.)
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Lateness {
    answers: u32,
    own: Duration,
    waited: Duration,
}

impl Lateness {
    /// An answer waited for `waited` after this thread's own work of `own`.
    pub(super) fn note(&mut self, own: Duration, waited: Duration) {
        self.answers += 1;
        self.own += own;
        self.waited += waited;
    }

    /// Whether, over 4 answers or more, the waits took longer than the work.
    pub(super) fn lagging(&self) -> bool {
        self.answers >= 4 && self.waited > self.own
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waits_longer_than_the_work_make_a_driver_lag() {
        let ms = Duration::from_millis;
        let mut quick = Lateness::default();
        for _ in 0..100 {
            quick.note(ms(2), ms(1));
        }
        assert!(!quick.lagging(), "waits shorter than the work");
        let mut slow = Lateness::default();
        for _ in 0..3 {
            slow.note(ms(1), ms(5));
        }
        assert!(!slow.lagging(), "too few answers to tell");
        slow.note(ms(1), ms(5));
        assert!(slow.lagging());
        // A late start that the quick answers after it make up for.
        let mut mixed = Lateness::default();
        mixed.note(ms(1), ms(6));
        for _ in 0..10 {
            mixed.note(ms(1), Duration::ZERO);
        }
        assert!(!mixed.lagging());
    }
}
