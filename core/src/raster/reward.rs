//! The overlap reward of MCTS (DESIGN §7, the paper's Eq. 3):
//! `r = λ·|M_I ∩ M_G| / |M_G| + (1 − λ)·|M_I ∩ M_G| / |M_I|`, a blend of
//! precision (how much of the drawn silhouette lies on the object) and
//! recall (how much of the object is covered), from popcounts.
//!
//! Empty cases: a term whose denominator is zero is 0 — nothing drawn has no
//! precision, an empty target has no recall — so the reward is always in
//! [0, 1] and never NaN.

use super::bitmask::Bitmask;

/// Counts of one comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Overlap {
    /// Pixels of the target mask `M_I`.
    pub target: u32,
    /// Pixels drawn `M_G`.
    pub drawn: u32,
    /// Pixels in both.
    pub both: u32,
}

impl Overlap {
    /// Counts `target` against `drawn` in one pass (0s if sizes differ).
    pub fn of(target: &Bitmask<'_>, drawn: &Bitmask<'_>) -> Overlap {
        if target.size() != drawn.size() {
            return Overlap {
                target: 0,
                drawn: 0,
                both: 0,
            };
        }
        let (mut t, mut d, mut b) = (0u32, 0u32, 0u32);
        for (x, y) in target.words().iter().zip(drawn.words()) {
            t += x.count_ones();
            d += y.count_ones();
            b += (x & y).count_ones();
        }
        Overlap {
            target: t,
            drawn: d,
            both: b,
        }
    }

    /// Counts with a precomputed target count (the target never changes
    /// during a search, so its popcount is paid once).
    pub fn with_target_count(target: &Bitmask<'_>, target_count: u32, drawn: &Bitmask<'_>) -> Overlap {
        if target.size() != drawn.size() {
            return Overlap {
                target: 0,
                drawn: 0,
                both: 0,
            };
        }
        let (mut d, mut b) = (0u32, 0u32);
        for (x, y) in target.words().iter().zip(drawn.words()) {
            d += y.count_ones();
            b += (x & y).count_ones();
        }
        Overlap {
            target: target_count,
            drawn: d,
            both: b,
        }
    }

    /// The reward with precision weight `lambda` (clamped to [0, 1]).
    pub fn reward(&self, lambda: f32) -> f32 {
        let lambda = if lambda.is_nan() { 0.5 } else { lambda.clamp(0.0, 1.0) };
        let precision = if self.drawn == 0 {
            0.0
        } else {
            self.both as f32 / self.drawn as f32
        };
        let recall = if self.target == 0 {
            0.0
        } else {
            self.both as f32 / self.target as f32
        };
        lambda * precision + (1.0 - lambda) * recall
    }

    /// Intersection over union (0 when both are empty).
    pub fn iou(&self) -> f32 {
        let union = self.target + self.drawn - self.both;
        if union == 0 {
            0.0
        } else {
            self.both as f32 / union as f32
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reward_cases() {
        let (mut a, mut b) = ([0u64; 64], [0u64; 64]);
        let mut t = Bitmask::new(&mut a, 64).unwrap();
        let mut d = Bitmask::new(&mut b, 64).unwrap();
        assert_eq!(Overlap::of(&t, &d).reward(0.5), 0.0);
        t.fill_span(0, 0, 9); // 10 target pixels
        assert_eq!(Overlap::of(&t, &d).reward(0.5), 0.0);
        d.fill_span(0, 5, 24); // 20 drawn, 5 shared
        let o = Overlap::of(&t, &d);
        assert_eq!(
            o,
            Overlap {
                target: 10,
                drawn: 20,
                both: 5
            }
        );
        assert!((o.reward(1.0) - 0.25).abs() < 1e-6);
        assert!((o.reward(0.0) - 0.5).abs() < 1e-6);
        assert!((o.reward(0.5) - 0.375).abs() < 1e-6);
        assert!((o.iou() - 5.0 / 25.0).abs() < 1e-6);
        assert_eq!(Overlap::with_target_count(&t, 10, &d), o);
        assert!(o.reward(f32::NAN).is_finite());
    }
}
