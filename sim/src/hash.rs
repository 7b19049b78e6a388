//! FNV-1a (64-bit), the one non-cryptographic hash the project uses: stable across platforms and
//! versions, so what it derives (a noise seed from a set's name, a digest of a demo's numbers)
//! is the same on every machine. Not for anything an adversary chooses.

/// FNV-1a's offset basis.
const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
/// FNV-1a's prime.
const PRIME: u64 = 0x0100_0000_01b3;

/// FNV-1a of a byte stream.
pub fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(OFFSET, |h, b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

/// FNV-1a of the bits of numbers (each `f64` as its 8 little-endian bytes): two lists digest
/// alike exactly when they hold the same numbers bit for bit.
pub fn fnv1a_f64<'a>(values: impl IntoIterator<Item = &'a f64>) -> u64 {
    fnv1a(values.into_iter().flat_map(|v| v.to_bits().to_le_bytes()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_published_test_vectors() {
        // From the FNV reference (draft-eastlake-fnv): "" and "a" and "foobar".
        assert_eq!(fnv1a(*b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(*b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(*b"foobar"), 0x8594_4171_f739_67e8);
        assert_eq!(fnv1a_f64(&[1.0]), fnv1a(1.0f64.to_bits().to_le_bytes()));
        assert_ne!(fnv1a_f64(&[0.0]), fnv1a_f64(&[-0.0]), "bits, not values");
    }
}
