//! The unit tests' random numbers: Marsaglia's xorshift64, seeded per test
//! so every run draws the same volumes and rays (a failure reproduces).

/// xorshift64 from `seed` (nonzero): 64 random bits a call.
pub(crate) fn xorshift(mut seed: u64) -> impl FnMut() -> u64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    }
}

/// Uniform in [0, 1) from the top 53 bits of `xorshift(seed)`.
pub(crate) fn unit(seed: u64) -> impl FnMut() -> f64 {
    let mut bits = xorshift(seed);
    move || (bits() >> 11) as f64 / (1u64 << 53) as f64
}
