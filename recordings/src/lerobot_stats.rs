//! Per-episode feature statistics as lerobot 0.6.x's recorder writes them into
//! `meta/episodes/…parquet`: for every feature, the ten `stats/<feature>/<stat>` columns
//! `min`, `max`, `mean`, `std`, `count`, `q01`, `q10`, `q50`, `q90`, `q99`
//! (`compute_stats.get_feature_stats`, flattened by `flatten_dict` with `/`), each a `list<double>`
//! of the feature's width, `count` a one-element `list<int64>` (`pa.Table.from_pydict` of
//! `.tolist()`s).
//!
//! The values follow lerobot's definitions over the stored values of the episode's frames:
//! min, max, mean and `count` (frames) as numpy's; `std` the population standard deviation
//! (`np.std`; lerobot's `RunningQuantileStats` computes `sqrt(E[x²] − E[x]²)`, the same
//! up to rounding); the quantiles by lerobot's histogram of 5000 bins from
//! `min − 1e-10` to `max + 1e-10`, interpolated within the bin where the cumulative count reaches
//! `q · n` (an episode of one frame has every quantile equal to its mean, as lerobot's
//! `_compute_basic_stats`). All arithmetic is in f64: for float32 and bool features lerobot
//! computes in float32, so its numbers can differ from these in float32's last digits.

use std::sync::Arc;

use arrow_array::ArrayRef;
use arrow_array::builder::{Float64Builder, Int64Builder, ListBuilder};

/// The statistics, in the order lerobot writes their columns.
pub const STAT_NAMES: [&str; 10] = ["min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"];
/// lerobot's `DEFAULT_QUANTILES`, named `q{int(q * 100):02d}`.
pub const QUANTILES: [f64; 5] = [0.01, 0.10, 0.50, 0.90, 0.99];
/// lerobot's `RunningQuantileStats.num_quantile_bins`.
pub const QUANTILE_BINS: usize = 5000;
/// The padding lerobot puts around `[min, max]` for the first histogram.
pub const HISTOGRAM_PAD: f64 = 1e-10;

/// One feature's statistics over one episode's frames; every vector has the feature's width.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureStats {
    /// Per dimension.
    pub min: Vec<f64>,
    /// Per dimension.
    pub max: Vec<f64>,
    /// Per dimension.
    pub mean: Vec<f64>,
    /// Per dimension, population (`ddof = 0`).
    pub std: Vec<f64>,
    /// Frames.
    pub count: i64,
    /// `q01`, `q10`, `q50`, `q90`, `q99`, each per dimension.
    pub quantiles: [Vec<f64>; 5],
}

impl FeatureStats {
    /// The statistics of `values`: rows of `width` values, row-major (frames × width).
    pub fn of(values: &[f64], width: usize) -> FeatureStats {
        let width = width.max(1);
        let n = values.len() / width;
        let column = |k: usize| -> Vec<f64> { (0..n).map(|r| values[r * width + k]).collect() };
        let mut s = FeatureStats {
            min: Vec::with_capacity(width),
            max: Vec::with_capacity(width),
            mean: Vec::with_capacity(width),
            std: Vec::with_capacity(width),
            count: i64::try_from(n).unwrap_or(i64::MAX),
            quantiles: Default::default(),
        };
        for k in 0..width {
            let mut c = column(k);
            let mean = c.iter().sum::<f64>() / n.max(1) as f64;
            let var = c.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n.max(1) as f64;
            c.sort_by(f64::total_cmp);
            let (min, max) = (c.first().copied().unwrap_or(0.0), c.last().copied().unwrap_or(0.0));
            let q = if n < 2 { [mean; 5] } else { histogram_quantiles(&c, min, max) };
            s.min.push(min);
            s.max.push(max);
            s.mean.push(mean);
            s.std.push(var.sqrt());
            for (out, v) in s.quantiles.iter_mut().zip(q) {
                out.push(v);
            }
        }
        s
    }

    /// The values of stat `name` (one of [`STAT_NAMES`] other than `count`).
    pub fn values(&self, name: &str) -> Option<&[f64]> {
        Some(match name {
            "min" => &self.min,
            "max" => &self.max,
            "mean" => &self.mean,
            "std" => &self.std,
            _ => &self.quantiles[STAT_NAMES[5..].iter().position(|q| *q == name)?],
        })
    }
}

/// `np.linspace(start, stop, QUANTILE_BINS + 1)` as numpy computes it (`i · step + start`, the
/// last edge exactly `stop`).
fn bin_edges(start: f64, stop: f64) -> Vec<f64> {
    let div = QUANTILE_BINS as f64;
    let delta = stop - start;
    let step = delta / div;
    let mut edges: Vec<f64> = (0..=QUANTILE_BINS)
        .map(|i| if step == 0.0 { i as f64 / div * delta + start } else { i as f64 * step + start })
        .collect();
    edges[QUANTILE_BINS] = stop;
    edges
}

/// lerobot's histogram quantiles of the sorted column `sorted` (at least two values).
fn histogram_quantiles(sorted: &[f64], min: f64, max: f64) -> [f64; 5] {
    let edges = bin_edges(min - HISTOGRAM_PAD, max + HISTOGRAM_PAD);
    // `np.histogram` with explicit edges: bin i holds edges[i] ≤ x < edges[i + 1], the last
    // bin also x = its right edge; cumsum[i] counts the values below edges[i + 1] (all values
    // are ≥ edges[0]).
    let below = |e: f64| sorted.partition_point(|v| *v < e) as f64;
    let mut cumsum: Vec<f64> = edges[1..].iter().map(|e| below(*e)).collect();
    cumsum[QUANTILE_BINS - 1] = sorted.partition_point(|v| *v <= edges[QUANTILE_BINS]) as f64;
    let n = sorted.len() as f64;
    QUANTILES.map(|q| {
        let target = q * n;
        let idx = cumsum.partition_point(|c| *c < target);
        if idx == 0 {
            return edges[0];
        }
        if idx >= cumsum.len() {
            return edges[QUANTILE_BINS];
        }
        let before = cumsum[idx - 1];
        let in_bin = cumsum[idx] - before;
        if in_bin == 0.0 {
            return edges[idx];
        }
        edges[idx] + (target - before) / in_bin * (edges[idx + 1] - edges[idx])
    })
}

/// The `stats/<feature>/<stat>` columns of an episodes file: `per_episode[e]` holds episode
/// e's statistics of each of `features` (same order), one row per episode.
pub fn stats_columns(features: &[&str], per_episode: &[Vec<FeatureStats>]) -> Vec<(String, ArrayRef)> {
    let mut out = Vec::with_capacity(features.len() * STAT_NAMES.len());
    for (f, name) in features.iter().enumerate() {
        for stat in STAT_NAMES {
            let column: ArrayRef = if stat == "count" {
                let mut b = ListBuilder::new(Int64Builder::new());
                for ep in per_episode {
                    b.values().append_value(ep[f].count);
                    b.append(true);
                }
                Arc::new(b.finish())
            } else {
                let mut b = ListBuilder::new(Float64Builder::new());
                for ep in per_episode {
                    b.values().append_slice(ep[f].values(stat).unwrap_or(&[]));
                    b.append(true);
                }
                Arc::new(b.finish())
            };
            out.push((format!("stats/{name}/{stat}"), column));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_max_mean_std_and_count_are_numpys_per_dimension() {
        // Two dimensions, four frames.
        let s = FeatureStats::of(&[1.0, 10.0, 2.0, 20.0, 3.0, 30.0, 6.0, 60.0], 2);
        assert_eq!((s.min.clone(), s.max.clone(), s.count), (vec![1.0, 10.0], vec![6.0, 60.0], 4));
        assert_eq!(s.mean, vec![3.0, 30.0]);
        // np.std([1, 2, 3, 6]) = sqrt(14 / 4).
        assert!((s.std[0] - 3.5f64.sqrt()).abs() < 1e-15 && (s.std[1] - 350f64.sqrt()).abs() < 1e-13);
    }

    #[test]
    fn quantiles_interpolate_lerobots_histogram() {
        // 0..=99: the bins are 99 / 5000 wide; the q-th quantile is reached in the bin of
        // value ceil(q·100) − 1 and interpolated within it.
        let values: Vec<f64> = (0..100).map(f64::from).collect();
        let s = FeatureStats::of(&values, 1);
        let edges = bin_edges(-HISTOGRAM_PAD, 99.0 + HISTOGRAM_PAD);
        let width = edges[1] - edges[0];
        // q50: target 50 is reached by the value 49 (the 50th), exactly at the top of its bin.
        let bin = edges.partition_point(|e| *e <= 49.0) - 1;
        assert!((s.quantiles[2][0] - (edges[bin] + width)).abs() < 1e-9, "{:?}", s.quantiles);
        // q01: target 1 is the first value's bin, bin 0: lerobot returns the first edge.
        assert_eq!(s.quantiles[0][0], -HISTOGRAM_PAD);
        for (q, got) in QUANTILES.iter().zip(&s.quantiles) {
            let k = (q * 100.0f64).ceil() - 1.0;
            assert!((got[0] - k).abs() <= width, "q{q}: {} vs {k}", got[0]);
        }
    }

    #[test]
    fn one_frame_has_every_quantile_at_its_mean_and_a_constant_column_stays_put() {
        let s = FeatureStats::of(&[4.0, 7.0], 2);
        assert!(s.quantiles.iter().all(|q| q == &vec![4.0, 7.0]) && s.std == vec![0.0, 0.0]);
        let s = FeatureStats::of(&[3.0; 50], 1);
        assert_eq!((s.min[0], s.max[0], s.mean[0], s.std[0]), (3.0, 3.0, 3.0, 0.0));
        assert!(s.quantiles.iter().all(|q| (q[0] - 3.0).abs() < 1e-9), "{:?}", s.quantiles);
    }

    #[test]
    fn columns_are_named_and_typed_as_lerobot_writes_them() {
        let eps = vec![vec![FeatureStats::of(&[1.0, 2.0, 3.0, 4.0], 2)], vec![FeatureStats::of(&[5.0, 6.0], 2)]];
        let cols = stats_columns(&["action"], &eps);
        let names: Vec<&str> = cols.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names[..5],
            ["stats/action/min", "stats/action/max", "stats/action/mean", "stats/action/std", "stats/action/count"]
        );
        assert_eq!(names.len(), 10);
        let item = |c: &ArrayRef| match c.data_type() {
            arrow_schema::DataType::List(f) => f.data_type().clone(),
            other => panic!("not a list: {other}"),
        };
        assert_eq!(item(&cols[4].1), arrow_schema::DataType::Int64);
        assert_eq!(item(&cols[0].1), arrow_schema::DataType::Float64);
        assert_eq!(cols[0].1.len(), 2);
    }
}
