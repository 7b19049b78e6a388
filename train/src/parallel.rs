//! Deterministic data parallelism for the numeric passes: work is cut into fixed-size chunks of
//! rows (independent of the thread count), each chunk is computed by one thread, and partial sums
//! are added in chunk order. Results are therefore bit-identical for 1, 2 or 64 threads.

/// Rows per chunk for batched passes over samples.
pub const CHUNK_ROWS: usize = 1024;

/// The row ranges of `n` rows in chunks of [`CHUNK_ROWS`].
pub fn chunks(n: usize) -> Vec<std::ops::Range<usize>> {
    (0..n.div_ceil(CHUNK_ROWS)).map(|c| c * CHUNK_ROWS..((c + 1) * CHUNK_ROWS).min(n)).collect()
}

/// Computes `f(i)` for `i in 0..n` on up to `threads` threads; results in index order (the
/// scheduling is `sim::rollout::map_with`'s).
pub fn map_indexed<T: Send>(n: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    sim::rollout::map_with(n, threads, || (), |_, i| f(i), || {})
}

/// Sums equal-length vectors in the order given.
pub fn sum_in_order(parts: Vec<Vec<f64>>, len: usize) -> Vec<f64> {
    let mut total = vec![0.0; len];
    for p in parts {
        crate::mlp::axpy(1.0, &p, &mut total);
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_every_row_once() {
        let c = chunks(2 * CHUNK_ROWS + 5);
        assert_eq!(c.len(), 3);
        assert_eq!(c[2], 2 * CHUNK_ROWS..2 * CHUNK_ROWS + 5);
        assert!(chunks(0).is_empty());
    }

    #[test]
    fn map_keeps_order_for_any_thread_count() {
        let one = map_indexed(37, 1, |i| i * i);
        assert_eq!(one, map_indexed(37, 3, |i| i * i));
        assert_eq!(one[36], 36 * 36);
    }
}
