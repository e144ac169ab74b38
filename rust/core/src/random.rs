//! The random number generator behind every seeded function.
//!
//! ChaCha8 (`rand_chacha::ChaCha8Rng`): fast, statistically strong, and it has
//! independent streams, so a parallel kernel gives chunk `c` stream `c` and the
//! result does not depend on the number of threads. `seed_from_u64(seed)` sets
//! the key. Versions of rand and rand_chacha are pinned in Cargo.lock, so a seed
//! gives the same numbers on every machine.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub type Generator = ChaCha8Rng;

/// The generator for `seed`, on stream `stream` (0 for serial work).
pub fn generator(seed: u64, stream: u64) -> Generator {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}
