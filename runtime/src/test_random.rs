//! A small deterministic generator for the unit tests (xorshift64).

/// Numbers uniform in `[-0.5, 0.5)` from `seed` (non-zero).
pub(crate) fn centred_uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}
