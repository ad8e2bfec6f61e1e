//! Stable seed derivation: the same labels give the same seed on every machine and version.

/// Mixes `parent` with `label` into a new seed (FNV-1a over the label, then SplitMix64).
/// Used for per-(method, trial) seeds and per-stage seeds, so one trial re-runs alone.
pub fn derive_seed(parent: u64, label: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in label.as_bytes() {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    splitmix64(parent ^ splitmix64(h))
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_stable_and_distinct() {
        assert_eq!(derive_seed(1, "random/0"), derive_seed(1, "random/0"));
        assert_ne!(derive_seed(1, "random/0"), derive_seed(1, "random/1"));
        assert_ne!(derive_seed(1, "random/0"), derive_seed(2, "random/0"));
        // pinned so that a change to the derivation is noticed: it would change every result
        assert_eq!(derive_seed(1, "root-centric/0"), 15683900177029508945);
    }
}
