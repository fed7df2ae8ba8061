//! Seeded random test data: the project's one SplitMix64 generator (toptrack-rt's, also behind
//! the simulated robot's fault injection) and the ranges the tests draw from.

pub use toptrack_rt::sim::SplitMix64;

/// Uniform draws from ranges.
pub trait Draw {
    /// Uniform in [lo, hi).
    fn range(&mut self, lo: f64, hi: f64) -> f64;
    /// Uniform integer in [lo, hi] (inclusive).
    fn int(&mut self, lo: usize, hi: usize) -> usize;
}

impl Draw for SplitMix64 {
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }
}
