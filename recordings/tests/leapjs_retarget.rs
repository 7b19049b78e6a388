//! Issue 3 on real data: the six vendored leapjs recordings (`recordings/fixtures/leapjs/`)
//! import and retarget with every target inside its limits and no NaN; mean finger flexion
//! follows the recorded grabStrength where it sweeps (grab, confidence-demo); the One-Euro
//! filter's jitter reduction and added lag, measured on the recordings and printed.

use std::path::PathBuf;

use retarget::{AdroitLimits, HandFrame, HandKind, LeftHand, Retargeter};

fn recordings_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/leapjs"))
}

fn all_recordings() -> Vec<PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(recordings_dir()).unwrap().map(|e| e.unwrap().path()).collect();
    v.sort();
    v
}

const FLEX: [&str; 12] =
    ["FFJ2", "FFJ1", "FFJ0", "MFJ2", "MFJ1", "MFJ0", "RFJ2", "RFJ1", "RFJ0", "LFJ2", "LFJ1", "LFJ0"];

struct Run {
    actions: Vec<[f64; 30]>,
    flexion: Vec<f64>,
    grab: Vec<f64>,
    tracked: Vec<bool>,
}

fn run(frames: &[HandFrame], filter: bool, mirror: bool) -> Run {
    let limits = AdroitLimits::DEFAULT;
    let mut r = Retargeter::new(limits.clone());
    if !filter {
        r = r.without_filter();
    }
    if mirror {
        r = r.with_left_hand(LeftHand::Mirror);
    }
    let mut out = Run { actions: vec![], flexion: vec![], grab: vec![], tracked: vec![] };
    for f in frames {
        let o = r.update(f);
        for (i, a) in o.action.iter().enumerate() {
            assert!(a.is_finite() && (-1.0..=1.0).contains(a), "action[{i}] = {a}");
            let [lo, hi] = limits.joint_range[i];
            let t = o.targets.0[i];
            assert!(t.is_finite() && t >= lo - 1e-9 && t <= hi + 1e-9, "target {i} = {t} outside [{lo}, {hi}]");
        }
        out.actions.push(o.action);
        out.flexion.push(FLEX.iter().map(|n| o.targets.get(n).unwrap()).sum::<f64>() / FLEX.len() as f64);
        let right = f.hands.iter().find(|h| h.kind == HandKind::Right);
        out.grab.push(right.map(|h| h.grab_strength).unwrap_or(f64::NAN));
        out.tracked.push(o.status == retarget::TrackStatus::Tracked && right.is_some());
    }
    out
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

/// RMS second difference over all action dimensions: frame-to-frame jitter.
fn jitter(actions: &[[f64; 30]]) -> f64 {
    let mut s = 0.0;
    let mut n = 0usize;
    for w in actions.windows(3) {
        for ((a, b), c) in w[0].iter().zip(&w[1]).zip(&w[2]) {
            s += (c - 2.0 * b + a).powi(2);
            n += 1;
        }
    }
    (s / n.max(1) as f64).sqrt()
}

/// The shift (frames) that best aligns `late` with `early` (cross-correlation of differences).
fn lag_frames(early: &[f64], late: &[f64], max: usize) -> usize {
    let d = |v: &[f64]| v.windows(2).map(|w| w[1] - w[0]).collect::<Vec<_>>();
    let (e, l) = (d(early), d(late));
    (0..=max)
        .max_by(|&a, &b| {
            let c = |k: usize| e.iter().zip(&l[k..]).map(|(x, y)| x * y).sum::<f64>();
            c(a).total_cmp(&c(b))
        })
        .unwrap_or(0)
}

#[test]
fn all_recordings_import_and_retarget_within_limits_and_flexion_follows_grab() {
    let files = all_recordings();
    assert_eq!(files.len(), 6, "{files:?}");
    let mut jitter_ratios = Vec::new();
    let mut lags_ms = Vec::new();
    let mut grab_checked = 0;
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let rec = recordings::import_leapjs_file(path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let frames = &rec.frames;
        assert!(!frames.is_empty(), "{name}");
        let filtered = run(frames, true, true);
        let raw = run(frames, false, true);
        let dt_ms = {
            let mut d: Vec<f64> =
                frames.windows(2).map(|w| (w[1].device_time_us - w[0].device_time_us) as f64 / 1e3).collect();
            d.sort_by(f64::total_cmp);
            d[d.len() / 2]
        };
        let (jf, jr) = (jitter(&filtered.actions), jitter(&raw.actions));
        if jr > 0.0 {
            jitter_ratios.push(jf / jr);
        }
        let lag = lag_frames(&raw.flexion, &filtered.flexion, 10) as f64 * dt_ms;
        lags_ms.push(lag);
        let grab_like = name.starts_with("grab")
            || name.starts_with("confidence-37")
            || name.starts_with("confidence-74")
            || name.starts_with("confidence-demo");
        if grab_like {
            let (f, g): (Vec<f64>, Vec<f64>) = filtered
                .flexion
                .iter()
                .zip(&filtered.grab)
                .zip(&filtered.tracked)
                .filter(|(_, t)| **t)
                .map(|((f, g), _)| (*f, *g))
                .unzip();
            let r = pearson(&f, &g);
            eprintln!("{name}: r(flexion, grabStrength) = {r:.3} over {} frames", f.len());
            assert!(r >= 0.8, "{name}: mean flexion should follow grabStrength, r = {r:.3}");
        }
        eprintln!("{name}: {} frames, jitter filtered/raw {:.3}, lag {lag:.1} ms", frames.len(), jf / jr.max(1e-12));
        grab_checked += grab_like as usize;
    }
    assert_eq!(grab_checked, 2, "grab and confidence-demo-eighth-res sweep grabStrength");
    jitter_ratios.sort_by(f64::total_cmp);
    lags_ms.sort_by(f64::total_cmp);
    let median = |v: &[f64]| v[v.len() / 2];
    eprintln!(
        "filter on {} recordings: jitter ratio median {:.3} (range {:.3}–{:.3}); lag median {:.1} ms, max {:.1} ms",
        files.len(),
        median(&jitter_ratios),
        jitter_ratios[0],
        jitter_ratios[jitter_ratios.len() - 1],
        median(&lags_ms),
        lags_ms[lags_ms.len() - 1]
    );
    assert!(median(&jitter_ratios) < 1.0, "the filter reduces jitter");
    assert!(median(&lags_ms) <= 30.0, "added lag {} ms", median(&lags_ms));
}
