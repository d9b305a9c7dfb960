//! Deterministic random streams keyed by work item.
//!
//! Every random quantity in porelab comes from a [`Rng`] created from the
//! experiment seed and a *stream key* that names the work item (a layer index,
//! a particle id, a purpose tag), never from a thread. The same seed therefore
//! gives the same sample for any thread count. The generator is xoshiro256++
//! (Blackman & Vigna 2019) seeded through SplitMix64.

/// Stream tags, so that independent purposes never share a stream.
pub mod stream {
    /// Particle sizes drawn from the sieve curve.
    pub const PSD: u64 = 1;
    /// Horizontal arrangement of a deposition layer (combined with the layer index).
    pub const LAYER: u64 = 2;
    /// Random start positions of a benchmark bed.
    pub const BED: u64 = 3;
}

/// xoshiro256++ pseudo-random generator.
#[derive(Clone, Debug)]
pub struct Rng {
    s: [u64; 4],
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A stream for `seed` and work item `key` (e.g. `stream::LAYER << 32 | layer`).
    pub fn new(seed: u64, key: u64) -> Self {
        let mut x = seed ^ splitmix64(&mut key.wrapping_mul(0xD1B5_4A32_D192_ED03).clone());
        let s = [
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
        ];
        Rng { s }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in [0, n).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n.saturating_sub(1))
    }

    /// Fisher–Yates shuffle.
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.below(i + 1);
            v.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| Rng::new(7, 1).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let mut r1 = Rng::new(7, 1);
        let mut r2 = Rng::new(7, 2);
        assert_ne!(r1.next_u64(), r2.next_u64());
    }

    #[test]
    fn uniform_mean_is_one_half() {
        // Mean of U(0,1) is 1/2 with standard error 1/sqrt(12 n) = 9e-4 at n = 1e5.
        let mut r = Rng::new(3, 0);
        let n = 100_000;
        let m: f64 = (0..n).map(|_| r.uniform()).sum::<f64>() / n as f64;
        assert!((m - 0.5).abs() < 5e-3, "mean {m}");
    }
}
