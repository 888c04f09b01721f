//! Seed mixing: one independent random stream per `(seed, stream)` pair, so that every draw
//! of the planner (per iteration and candidate) and of the Monte Carlo (per draw) is the same
//! whatever the number of threads.

/// A 64-bit seed for stream `stream` of `seed` (SplitMix64 finaliser of a Weyl step).
#[inline]
pub fn mix(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
