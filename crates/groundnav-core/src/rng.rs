//! The project's one deterministic pseudo-random generator: xoshiro256** (Blackman and Vigna)
//! seeded by SplitMix64.
//!
//! Written here rather than taken from `rand` / `rand_xoshiro` so that the numbers for a seed
//! never change with a dependency's version: the simulator's scenes, the trained models and
//! the tests' inputs are all functions of seeds. The crates that need random numbers build
//! their distributions on [`Xoshiro256`] (the simulator's `Rng`, the learning crate's `Rng`,
//! the Hough transform's point order); each keeps the sampling methods its seeds were made
//! with. Not cryptographic.

use serde::{Deserialize, Serialize};

/// One SplitMix64 step (Steele, Lea and Flood): advances `state` and returns the next output.
/// Expands a 64-bit seed into [`Xoshiro256`]'s state; also a generator on its own.
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The xoshiro256** generator. The same seed gives the same sequence on every platform.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Xoshiro256 {
    s: [u64; 4],
}

impl Xoshiro256 {
    /// A generator whose state is four SplitMix64 outputs from `seed`.
    pub fn new(seed: u64) -> Self {
        let mut st = seed;
        Self {
            s: [
                splitmix64(&mut st),
                splitmix64(&mut st),
                splitmix64(&mut st),
                splitmix64(&mut st),
            ],
        }
    }

    /// A generator with the given state (all zeros is a fixed point: avoid it).
    pub fn from_state(s: [u64; 4]) -> Self {
        Self { s }
    }

    /// An independent generator for sub-stream `stream` of `seed` (e.g. one per scene).
    pub fn derive(seed: u64, stream: u64) -> Self {
        let mut st = seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
        Self::new(splitmix64(&mut st))
    }

    /// The next 64 uniformly distributed bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xoshiro_matches_the_reference_sequence() {
        // xoshiro256** from state {1, 2, 3, 4}: the reference C implementation's first values.
        let mut r = Xoshiro256::from_state([1, 2, 3, 4]);
        assert_eq!(r.next_u64(), 11520);
        assert_eq!(r.next_u64(), 0);
        assert_eq!(r.next_u64(), 1509978240);
        assert_eq!(r.next_u64(), 1215971899390074240);
    }

    #[test]
    fn splitmix_matches_the_reference() {
        // SplitMix64 from seed 0: first output 0xE220A8397B1DCDAF (reference implementation).
        let mut s = 0u64;
        assert_eq!(splitmix64(&mut s), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn same_seed_same_stream_and_derived_streams_differ() {
        let take = |mut r: Xoshiro256| (0..5).map(|_| r.next_u64()).collect::<Vec<_>>();
        assert_eq!(take(Xoshiro256::new(1)), take(Xoshiro256::new(1)));
        assert_ne!(take(Xoshiro256::new(1)), take(Xoshiro256::new(2)));
        assert_ne!(
            take(Xoshiro256::derive(1, 0)),
            take(Xoshiro256::derive(1, 1))
        );
    }
}
