//! The medoid neighbour on two cores: `reconstruct --threads 2` weighs
//! the pairs of a pine's or a cactus's candidates on both.
//!
//! The medoid ([`Bank::medoid`]) sums, for each of the 16 nearest masks,
//! its vertex Chamfer distance to every other, each weighted by the other's
//! mask IoU⁸: 120 distances, each read off two token streams — a tenth of
//! a pine's reconstruction, all on one thread before. Here a second thread
//! computes the odd-numbered pairs while this one computes the even ones
//! ([`Bank::pair_distances`]); the core then adds them up in its one order
//! ([`Bank::medoid_of`]), so the choice is the one-thread medoid's, bit
//! for bit. Waiting for the second thread is a join, not a spin: on a busy
//! machine it costs at most the second half's time.

use anyhow::Result;
use procgen3d_core::retrieval::{Bank, Match, MAX_PAIRS};

use super::ahead::spawn_second;

/// [`Bank::medoid`] of `near`, its pairs' distances on two threads.
pub fn medoid_on_two_threads(bank: &Bank<'_>, near: &[Match]) -> Result<Option<Match>> {
    let mut even = [0.0f32; MAX_PAIRS];
    let mut odd = [0.0f32; MAX_PAIRS];
    std::thread::scope(|scope| {
        let odd = &mut odd;
        spawn_second(scope, "medoid", move || bank.pair_distances(near, 1, 2, odd))?;
        bank.pair_distances(near, 0, 2, &mut even);
        anyhow::Ok(())
    })?;
    for i in (1..MAX_PAIRS).step_by(2) {
        even[i] = odd[i];
    }
    Ok(bank.medoid_of(near, &even))
}
