//! Reused f32 buffers for the trainer's temporaries. A sequence's forward
//! keeps megabytes of activations; allocated fresh, each large buffer comes
//! from new pages (page faults and kernel zeroing were ≈ 7% of a training
//! step). A [`Buf`] returns its memory to a per-thread pool when dropped, and
//! [`zeros`] hands it out again, so after the first sequence a thread reuses
//! the same memory.

use std::cell::RefCell;
use std::ops::{Deref, DerefMut};

/// Buffers a thread keeps for reuse (the trainer's live set per sequence is
/// about 80 for a 4-layer model).
const POOL_CAP: usize = 256;

thread_local! {
    static POOL: RefCell<Vec<Vec<f32>>> = const { RefCell::new(Vec::new()) };
}

/// A zero-initialised f32 buffer whose memory goes back to the thread's pool
/// when it is dropped.
#[derive(Debug, Default)]
pub struct Buf(Vec<f32>);

/// `n` zeros, in the smallest pooled buffer that holds them (or a new one).
pub fn zeros(n: usize) -> Buf {
    let mut b = scratch(n);
    b.fill(0.0);
    b
}

/// `n` values of unspecified (but initialised) content, for outputs that are
/// written in full before they are read: the zeroing of [`zeros`] skipped.
pub fn scratch(n: usize) -> Buf {
    let reused = POOL
        .try_with(|pool| {
            let mut pool = pool.borrow_mut();
            let best = pool
                .iter()
                .enumerate()
                .filter(|(_, v)| v.capacity() >= n)
                .min_by_key(|(_, v)| v.capacity())
                .map(|(i, _)| i);
            best.map(|i| pool.swap_remove(i))
        })
        .ok()
        .flatten();
    let mut v = reused.unwrap_or_default();
    v.resize(n, 0.0);
    Buf(v)
}

/// A pooled copy of `src`.
pub fn copy(src: &[f32]) -> Buf {
    let mut b = zeros(src.len());
    b.copy_from_slice(src);
    b
}

impl Drop for Buf {
    fn drop(&mut self) {
        let v = std::mem::take(&mut self.0);
        if v.capacity() == 0 {
            return;
        }
        // During thread teardown the pool may be gone: then the memory is freed.
        let _ = POOL.try_with(|pool| {
            let mut pool = pool.borrow_mut();
            if pool.len() < POOL_CAP {
                pool.push(v);
            }
        });
    }
}

impl Deref for Buf {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        &self.0
    }
}

impl DerefMut for Buf {
    fn deref_mut(&mut self) -> &mut [f32] {
        &mut self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reused_buffers_come_back_zeroed_and_sized() {
        let mut a = zeros(1000);
        a.fill(7.0);
        let ptr = a.as_ptr();
        drop(a);
        let b = zeros(500);
        assert_eq!(b.as_ptr(), ptr, "the dropped buffer is reused");
        assert_eq!(b.len(), 500);
        assert!(b.iter().all(|&v| v == 0.0));
        let mut s = scratch(300);
        s.fill(1.0);
        drop(s);
        assert_eq!(scratch(400).len(), 400);
        let c = copy(&[1.0, 2.0]);
        assert_eq!(&*c, &[1.0, 2.0]);
    }
}
