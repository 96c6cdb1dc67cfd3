//! SplitMix64 (Steele, Lea, Flood 2014; Vigna's `splitmix64.c`): a small seedable generator with
//! the same sequence on every machine (sensor noise, benchmark data, test inputs). Not for
//! cryptography.

/// The SplitMix64 generator: 64 bits of state, one output per [`SplitMix64::next_u64`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator started from `seed` (any value, 0 included).
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 uniformly distributed bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), on the grid of multiples of 2^-53 (the top 53 bits of one output).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in (0, 1]: never 0, so that its logarithm is finite.
    pub fn next_f64_nonzero(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [`lo`, `hi`).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// A standard normal sample (Box-Muller, the cosine one of the pair; uses two outputs).
    pub fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.next_f64_nonzero(), self.next_f64_nonzero());
        (-2.0 * u1.ln()).sqrt() * (core::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::SplitMix64;

    #[test]
    fn matches_the_reference_sequence() {
        // First outputs for seed 1234567 from the reference C implementation (Vigna's splitmix64.c).
        let mut r = SplitMix64::new(1234567);
        assert_eq!(r.next_u64(), 6457827717110365317);
        assert_eq!(r.next_u64(), 3203168211198807973);
        assert_eq!(r.next_u64(), 9817491932198370423);
    }

    #[test]
    fn floats_are_the_top_53_bits_of_one_output() {
        let step = 1.0 / (1u64 << 53) as f64;
        let mut bits = SplitMix64::new(42);
        let (mut a, mut b, mut c) = (bits.clone(), bits.clone(), bits.clone());
        for _ in 0..10_000 {
            let top = (bits.next_u64() >> 11) as f64;
            let (x, y) = (a.next_f64(), b.next_f64_nonzero());
            assert_eq!(x, top * step);
            assert_eq!(y, (top + 1.0) * step);
            assert!((0.0..1.0).contains(&x) && y > 0.0 && y <= 1.0, "{x} {y}");
            let w = c.uniform(-2.0, 3.0);
            assert_eq!(w, -2.0 + 5.0 * x);
        }
    }
}
