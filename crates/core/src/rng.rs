//! Seeded random streams.
//!
//! Every random draw in rpsa-rl comes from a generator derived from the user's
//! seed and a path of stream identifiers, e.g. `(seed, GENERATION, t, i)` for
//! the i-th candidate of generation t. Streams are independent of execution
//! order, so a rollout pool with any number of threads gives the same results.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The generator used throughout: ChaCha8, portable, serialisable (serde), fast.
pub type Rng = ChaCha8Rng;

/// SplitMix64 finaliser: a bijective 64-bit mixer.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed a component of a run takes from the run's `seed` and its
/// `stream` (the ES's, the networks' initialisation): a 64-bit seed of its
/// own, independent of the others'.
#[inline]
pub fn sub_seed(seed: u64, stream: u64) -> u64 {
    mix64(seed ^ mix64(stream))
}

/// Derives a 256-bit ChaCha key from a seed and a path of stream ids.
pub fn derive_seed(seed: u64, path: &[u64]) -> [u8; 32] {
    let mut h = mix64(seed ^ 0x5250_5341_2D52_4C00); // "RPSA-RL"
    for &p in path {
        h = mix64(h ^ mix64(p.wrapping_add(0x1234_5678_9ABC_DEF1)));
    }
    let mut key = [0u8; 32];
    let mut s = h;
    for chunk in key.chunks_exact_mut(8) {
        s = mix64(s);
        chunk.copy_from_slice(&s.to_le_bytes());
    }
    key
}

/// A generator for the stream `(seed, path...)`.
pub fn derive_rng(seed: u64, path: &[u64]) -> Rng {
    Rng::from_seed(derive_seed(seed, path))
}

/// Well-known first components of stream paths, so that unrelated parts of a
/// run never share a stream by accident.
pub mod streams {
    /// Initialisation of network weights.
    pub const NET_INIT: u64 = 1;
    /// ES sampling (per generation).
    pub const ES: u64 = 2;
    /// Environment resets (per episode).
    pub const ENV_RESET: u64 = 3;
    /// Replay-buffer sampling.
    pub const REPLAY: u64 = 4;
    /// Policy action noise (per episode).
    pub const POLICY: u64 = 5;
    /// Evaluation episodes.
    pub const EVAL: u64 = 6;
    /// Test-function noise.
    pub const FITNESS_NOISE: u64 = 7;
    /// Initial ES mean when drawn at random.
    pub const ES_INIT: u64 = 8;
    /// Selection episodes of an evaluation (held out from the `EVAL` test
    /// episodes that report it).
    pub const EVAL_SELECT: u64 = 9;
    /// SAC's uniformly random warm-up actions (SB3 draws them from the
    /// action space's own generator).
    pub const WARMUP: u64 = 10;
    /// Additive Gaussian noise on the training episodes' rewards
    /// (`reward_noise_std`; per episode, keyed by generation and slot).
    pub const REWARD_NOISE: u64 = 11;
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngCore;

    #[test]
    fn same_path_same_stream() {
        let mut a = derive_rng(7, &[2, 3, 4]);
        let mut b = derive_rng(7, &[2, 3, 4]);
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
    }

    #[test]
    fn different_paths_differ() {
        let firsts: Vec<u64> = [
            derive_rng(7, &[]).next_u64(),
            derive_rng(7, &[0]).next_u64(),
            derive_rng(7, &[1]).next_u64(),
            derive_rng(7, &[0, 1]).next_u64(),
            derive_rng(7, &[1, 0]).next_u64(),
            derive_rng(8, &[0, 1]).next_u64(),
        ]
        .to_vec();
        for i in 0..firsts.len() {
            for j in i + 1..firsts.len() {
                assert_ne!(firsts[i], firsts[j], "streams {i} and {j} collide");
            }
        }
    }

    #[test]
    fn rng_state_roundtrips_through_json() {
        let mut a = derive_rng(1, &[5]);
        a.next_u64();
        let json = serde_json::to_string(&a).unwrap();
        let mut b: Rng = serde_json::from_str(&json).unwrap();
        assert_eq!(a.next_u64(), b.next_u64());
    }
}
