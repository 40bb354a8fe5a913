//! Seeded randomness. One seed per scenario; each use draws from its own ChaCha
//! stream so that, for example, changing the controller never changes the initial
//! states or the switching sequence.

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};

/// Independent streams of one scenario seed.
#[derive(Clone, Copy, Debug)]
pub enum Stream {
    InitialStates = 1,
    Switching = 2,
    // 3: the random spanning tree of `generate.rs` (its own constant there).
    /// Seeded draws of a campaign's `uniform` values (`campaign.rs`), from the campaign
    /// file's own seed.
    Campaign = 4,
    /// The modem channel's draws (`modem.rs`): ALOHA send times, loss chains, PER.
    Channel = 5,
}

#[derive(Clone, Debug)]
pub struct Rng(ChaCha8Rng);

impl Rng {
    pub fn new(seed: u64, stream: Stream) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(stream as u64);
        Self(r)
    }

    /// Uniform on [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on [lo, hi].
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Exponential with the given rate (1/s), by inversion; 1 − U avoids ln 0.
    pub fn exponential(&mut self, rate: f64) -> f64 {
        -(1.0 - self.uniform()).ln() / rate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<f64> = (0..4)
            .map({
                let mut r = Rng::new(7, Stream::Switching);
                move |_| r.uniform()
            })
            .collect();
        let b: Vec<f64> = (0..4)
            .map({
                let mut r = Rng::new(7, Stream::Switching);
                move |_| r.uniform()
            })
            .collect();
        let c: Vec<f64> = (0..4)
            .map({
                let mut r = Rng::new(7, Stream::InitialStates);
                move |_| r.uniform()
            })
            .collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn exponential_has_the_right_mean() {
        let mut r = Rng::new(1, Stream::Switching);
        let n = 200_000;
        let mean = (0..n).map(|_| r.exponential(0.5)).sum::<f64>() / n as f64;
        // Standard error of the mean: 2/√n ≈ 0.0045.
        assert!((mean - 2.0).abs() < 0.02, "{mean}");
    }
}
