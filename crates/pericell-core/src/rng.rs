//! Seeded random streams: xoshiro256++ with one `jump()` per independent
//! task, so that each task draws the same numbers whatever the thread count
//! or the order in which tasks run.

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// The independent streams of a run. Each has a fixed index so that adding a
/// stream never changes the numbers another one draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Initial particle positions of a generated packing.
    Positions = 0,
    /// Particle radii of a polydisperse packing.
    Radii = 1,
    /// Initial velocities or perturbations of a dynamic run.
    Perturbation = 2,
    /// Optimizers and samplers of studies.
    Study = 3,
}

/// A random stream: `seed` expanded by SplitMix64, jumped `index` times by
/// 2¹²⁸ so streams never overlap.
pub struct RandomStream {
    rng: Xoshiro256PlusPlus,
}

impl RandomStream {
    /// The named stream of a seed.
    pub fn new(seed: u64, stream: Stream) -> Self {
        Self::indexed(seed, stream as u64)
    }

    /// Stream number `index` of a seed (e.g. one per member of a sweep).
    pub fn indexed(seed: u64, index: u64) -> Self {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        for _ in 0..index {
            rng.jump();
        }
        Self { rng }
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[a, b)`.
    pub fn uniform_in(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A raw 64-bit draw.
    pub fn next_u64(&mut self) -> u64 {
        self.rng.next_u64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<f64> = {
            let mut s = RandomStream::new(7, Stream::Positions);
            (0..4).map(|_| s.uniform()).collect()
        };
        let b: Vec<f64> = {
            let mut s = RandomStream::new(7, Stream::Positions);
            (0..4).map(|_| s.uniform()).collect()
        };
        let c: Vec<f64> = {
            let mut s = RandomStream::new(7, Stream::Radii);
            (0..4).map(|_| s.uniform()).collect()
        };
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!(a.iter().all(|v| (0.0..1.0).contains(v)));
    }

    #[test]
    fn uniform_has_the_right_mean() {
        let mut s = RandomStream::new(1, Stream::Study);
        let n = 100_000;
        let m: f64 = (0..n).map(|_| s.uniform()).sum::<f64>() / n as f64;
        assert!((m - 0.5).abs() < 0.005, "mean {m}");
    }
}
