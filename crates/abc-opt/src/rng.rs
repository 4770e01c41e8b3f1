//! Deterministic random streams: one per (seed, iteration, phase, bee), independent of threads.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The random stream for one unit of work; the same arguments always give the same stream.
pub fn stream(seed: u64, iteration: u64, phase: u64, index: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(
        seed ^ 0x9E37_79B9_7F4A_7C15u64.wrapping_mul(iteration.wrapping_add(1)),
    );
    r.set_stream(phase.wrapping_mul(1 << 32) ^ index);
    r
}
