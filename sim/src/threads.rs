//! How many threads parallel work uses, resolved once from what the user asked: `--threads N`,
//! or every core. Results never depend on it (every parallel pass here is deterministic).

/// Every core of this machine (at least 1).
pub fn all_cores() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// Every core but one, at least 1: for work beside the capture daemon's real-time loop and web
/// side.
pub fn all_but_one() -> usize {
    all_cores().saturating_sub(1).max(1)
}

/// The thread count of a `--threads` flag: `n`, or every core when it is absent or 0.
pub fn from_flag(flag: Option<usize>) -> usize {
    match flag {
        Some(n) if n > 0 => n,
        _ => all_cores(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flag_wins_and_absent_or_zero_means_every_core() {
        assert_eq!(from_flag(Some(3)), 3);
        assert_eq!(from_flag(None), all_cores());
        assert_eq!(from_flag(Some(0)), all_cores());
        assert!(all_but_one() >= 1 && all_but_one() <= all_cores());
    }
}
