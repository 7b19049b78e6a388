//! Where every random number in training comes from: one documented [`sim::Rng`] stream per use,
//! derived from the run's seed, so a run is reproducible from its seed alone and a resumed run
//! draws exactly what an uninterrupted one would.
//!
//! | use | stream |
//! | --- | --- |
//! | policy initialisation | `Rng::substream(seed ^ POLICY_INIT, 0)` |
//! | value-baseline initialisation | `Rng::substream(seed ^ BASELINE_INIT, 0)` |
//! | behaviour-cloning minibatches | `Rng::substream(seed ^ BC_MINIBATCH, 0)` |
//! | sampled trajectory t of the run (t = iteration · T + i) | `Rng::substream(seed, t)`: initial state first, then action noise |
//! | value-fit shuffling at iteration k | `Rng::substream(seed ^ BASELINE_FIT, k)` |
//! | evaluation initial states | `InitSpace::sample_n(episodes, eval seed)` |

use sim::Rng;

/// Tag for the policy's initial weights.
pub const POLICY_INIT: u64 = 0x706f_6c69_6379_0001;
/// Tag for the value baseline's initial weights.
pub const BASELINE_INIT: u64 = 0x6261_7365_6c69_0002;
/// Tag for behaviour-cloning minibatch indices.
pub const BC_MINIBATCH: u64 = 0x6263_6d69_6e69_0003;
/// Tag for the value baseline's per-iteration shuffles.
pub const BASELINE_FIT: u64 = 0x6261_7365_6669_0004;

/// Uniform in [−bound, bound).
pub(crate) fn uniform_sym(rng: &mut Rng, bound: f64) -> f64 {
    rng.uniform(-bound, bound)
}

/// Uniform index in `0..n` (`n > 0`).
pub(crate) fn index_below(rng: &mut Rng, n: usize) -> usize {
    ((rng.next_f64() * n as f64) as usize).min(n - 1)
}

/// A uniformly random permutation of `0..n` (Fisher–Yates, last position first).
pub(crate) fn permutation(rng: &mut Rng, n: usize) -> Vec<usize> {
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        p.swap(i, index_below(rng, i + 1));
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutation_is_a_permutation_and_depends_on_the_stream() {
        let a = permutation(&mut Rng::seed_from(1), 100);
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..100).collect::<Vec<_>>());
        assert_ne!(a, (0..100).collect::<Vec<_>>());
        assert_ne!(a, permutation(&mut Rng::seed_from(2), 100));
        assert_eq!(a, permutation(&mut Rng::seed_from(1), 100));
    }

    #[test]
    fn index_below_covers_the_range() {
        let mut r = Rng::seed_from(3);
        let mut seen = [0usize; 7];
        for _ in 0..7000 {
            seen[index_below(&mut r, 7)] += 1;
        }
        assert!(seen.iter().all(|&c| (800..1200).contains(&c)), "{seen:?}");
    }
}
