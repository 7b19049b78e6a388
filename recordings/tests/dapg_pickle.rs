//! DAPG demo pickles: Rust round trip, Python + numpy loading what we write, reading what numpy
//! writes (a committed fixture and fresh ones in several protocols), and refusal of malformed
//! pickles.
//!
//! The committed fixture `tests/fixtures/dapg_tiny_p3.pickle` was made with numpy 2.4.6 by
//! `/tmp/mjpy/bin/python tests/fixtures/make_dapg_fixture.py 3 tests/fixtures/dapg_tiny_p3.pickle --numpy-core`
//! (run from `recordings/`; any Python with numpy works).

mod common;

use common::{python_with_numpy, run_python, sample_episode};
use recordings::StepStateExt;
use recordings::pickle::{Encoder, LoadProblem, NdArrayError};
use recordings::{
    DapgDemo, DapgError, dapg_pickle_bytes, demos_from_episodes, read_dapg_pickle, write_dapg_pickle,
    write_dapg_pickle_file,
};
use sim::EnvState;

const FIXTURE: &[u8] = include_bytes!("fixtures/dapg_tiny_p3.pickle");
const MAKE_FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/make_dapg_fixture.py");

/// The demos `make_dapg_fixture.py` writes, computed with the same float operations.
fn fixture_demo(k: usize) -> DapgDemo {
    let kf = k as f64;
    let t_len = 3 + k;
    let hand_qpos: Vec<f64> = (0..30).map(|j| 0.02 * j as f64).collect();
    let mut qpos = hand_qpos.clone();
    qpos.extend([0.0; 6]);
    DapgDemo {
        observations: (0..t_len).map(|t| (0..39).map(|j| kf + 0.5 * t as f64 + 0.001 * j as f64).collect()).collect(),
        actions: (0..t_len).map(|t| (0..30).map(|j| 0.01 * j as f64 - 0.1 * t as f64 + kf).collect()).collect(),
        rewards: (0..t_len).map(|t| -0.25 * t as f64 + kf).collect(),
        init_state: recordings::StepState::Relocate(EnvState {
            hand_qpos,
            obj_pos: [0.1, -0.05 + 0.01 * kf, 0.035],
            target_pos: [-0.1, 0.12, 0.25],
            palm_pos: [0.0, -0.2, 0.3],
            qpos,
            qvel: (0..36).map(|j| 0.001 * j as f64).collect(),
        }),
    }
}

#[test]
fn committed_numpy_fixture_reads_exactly() {
    assert!(FIXTURE.len() < 20_000);
    let demos = read_dapg_pickle(FIXTURE).unwrap();
    assert_eq!(demos, vec![fixture_demo(0), fixture_demo(1)]);
}

#[test]
fn episodes_become_demos_and_round_trip() {
    let eps = [sample_episode(7), sample_episode(12)];
    let demos = demos_from_episodes(&eps).unwrap();
    assert_eq!(demos[0].len(), 7);
    assert_eq!(demos[1].observations[0].to_vec(), eps[1].steps[0].obs, "first observation = reset observation");
    assert_eq!(demos[1].actions[11].to_vec(), eps[1].steps[11].action);
    assert_eq!(demos[1].rewards[5], eps[1].steps[5].reward, "rewards[t] is the reward of step t");
    assert_eq!(demos[0].init_state, eps[0].steps[0].state, "init_state_dict = state at reset");
    let bytes = dapg_pickle_bytes(&demos).unwrap();
    assert_eq!(read_dapg_pickle(&bytes).unwrap(), demos);
    let mut out = Vec::new();
    write_dapg_pickle(&demos, &mut out).unwrap();
    assert_eq!(out, bytes);

    let mut empty = sample_episode(3);
    empty.steps.clear();
    let err = demos_from_episodes(&[sample_episode(2), empty]).unwrap_err();
    assert_eq!(err.to_string(), "episodes[1]: has no steps");
}

#[test]
fn python_and_numpy_load_what_we_write() {
    let Some(py) = python_with_numpy() else {
        eprintln!("NOTICE: no Python with numpy here; skipping the Python cross-check");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("demos.pickle");
    let demos = demos_from_episodes(&[sample_episode(7), sample_episode(12)]).unwrap();
    let size = write_dapg_pickle_file(&demos, &path).unwrap();
    assert_eq!(size, std::fs::metadata(&path).unwrap().len());
    let script = r#"
import json, pickle, sys, warnings
import numpy as np
warnings.simplefilter("error")
demos = pickle.load(open(sys.argv[1], "rb"))
out = []
for d in demos:
    arrays = {k: d[k] for k in ("observations", "actions", "rewards")}
    arrays.update({"init." + k: v for k, v in d["init_state_dict"].items()})
    out.append({k: {"type": type(v).__name__, "dtype": str(v.dtype), "shape": list(v.shape),
                    "c": bool(v.flags["C_CONTIGUOUS"]), "sum": float(v.sum()), "first": float(v.flat[0]),
                    "last": float(v.flat[-1])} for k, v in arrays.items()})
print(json.dumps({"type": type(demos).__name__, "demos": out}))
"#;
    let report: serde_json::Value = serde_json::from_str(&run_python(&py, script, &[path.to_str().unwrap()])).unwrap();
    assert_eq!(report["type"], "list");
    for (d, r) in demos.iter().zip(report["demos"].as_array().unwrap()) {
        let s = d.init_state.as_relocate().unwrap();
        let expect: [(&str, Vec<usize>, Vec<f64>); 9] = [
            ("observations", vec![d.len(), 39], d.observations.concat()),
            ("actions", vec![d.len(), 30], d.actions.concat()),
            ("rewards", vec![d.len()], d.rewards.clone()),
            ("init.hand_qpos", vec![30], s.hand_qpos.clone()),
            ("init.obj_pos", vec![3], s.obj_pos.to_vec()),
            ("init.target_pos", vec![3], s.target_pos.to_vec()),
            ("init.palm_pos", vec![3], s.palm_pos.to_vec()),
            ("init.qpos", vec![36], s.qpos.clone()),
            ("init.qvel", vec![36], s.qvel.clone()),
        ];
        for (key, shape, data) in expect {
            let a = &r[key];
            assert_eq!(
                (a["type"].as_str(), a["dtype"].as_str(), a["c"].as_bool()),
                (Some("ndarray"), Some("float64"), Some(true)),
                "{key}"
            );
            assert_eq!(a["shape"], serde_json::json!(shape), "{key}");
            assert_eq!(a["first"].as_f64().unwrap(), data[0], "{key}");
            assert_eq!(a["last"].as_f64().unwrap(), data[data.len() - 1], "{key}");
            let sum: f64 = data.iter().sum();
            assert!((a["sum"].as_f64().unwrap() - sum).abs() <= 1e-9 * (1.0 + sum.abs()), "{key} sum");
        }
    }
}

#[test]
fn pickles_numpy_writes_now_read_in_every_protocol() {
    let Some(py) = python_with_numpy() else {
        eprintln!("NOTICE: no Python with numpy here; skipping pickles generated at test time");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for args in [&["2"][..], &["3", "--fortran"], &["4"], &["5"], &["2", "--numpy-core"]] {
        let out = dir.path().join(format!("p{}.pickle", args.join("")));
        let mut argv = vec![args[0], out.to_str().unwrap()];
        argv.extend(&args[1..]);
        run_python(&py, &format!("exec(open({MAKE_FIXTURE:?}).read())"), &argv);
        let demos = read_dapg_pickle(&std::fs::read(&out).unwrap()).unwrap_or_else(|e| panic!("{args:?}: {e}"));
        assert_eq!(demos, vec![fixture_demo(0), fixture_demo(1)], "{args:?}");
    }
}

/// A pickle of one demo built from `fixture_demo(0)`, damaged as asked: `obs_cols` observation
/// columns, `t_actions` action rows, one poisoned observation, rewards left out; its
/// `init_state_dict` always lacks `target_pos` and the rest.
fn one_demo(obs_cols: usize, t_actions: usize, poison: Option<f64>, skip_rewards: bool) -> Vec<u8> {
    let d = fixture_demo(0);
    let mut e = Encoder::new();
    e.empty_list();
    e.mark();
    e.empty_dict();
    e.mark();
    e.str("observations");
    let mut obs: Vec<f64> = d.observations.iter().flat_map(|r| r[..obs_cols].to_vec()).collect();
    if let Some(p) = poison {
        obs[4] = p;
    }
    e.ndarray_f8(&[3, obs_cols], &obs);
    e.str("actions");
    e.ndarray_f8(&[t_actions, 30], &vec![0.5; t_actions * 30]);
    if !skip_rewards {
        e.str("rewards");
        e.ndarray_f8(&[3], &d.rewards);
    }
    e.str("init_state_dict");
    e.empty_dict();
    e.mark();
    let init = d.init_state.as_relocate().unwrap();
    for (k, v) in [("hand_qpos", init.hand_qpos.clone()), ("obj_pos", init.obj_pos.to_vec())] {
        e.str(k);
        e.ndarray_f8(&[v.len()], &v);
    }
    e.set_items();
    e.set_items();
    e.appends();
    e.finish()
}

#[test]
fn malformed_pickles_are_refused_with_the_place_named() {
    for cut in [0, 1, 2, 100, FIXTURE.len() / 2, FIXTURE.len() - 1] {
        let err = read_dapg_pickle(&FIXTURE[..cut]).unwrap_err();
        assert!(matches!(err, DapgError::Pickle { .. }), "cut {cut}: {err}");
    }
    // 't' is TUPLE, which needs a MARK.
    let err = read_dapg_pickle(b"this is not a pickle").unwrap_err();
    assert_eq!(err.to_string(), "not a readable pickle (byte 0): no MARK on the stack");
    let err = read_dapg_pickle(b"\x80\x02\xf0").unwrap_err();
    assert_eq!(err.to_string(), "not a readable pickle (byte 2): unknown opcode 0xf0");

    let msg = |b: Vec<u8>| read_dapg_pickle(&b).unwrap_err().to_string();
    assert_eq!(
        msg(one_demo(38, 3, None, false)),
        "demos[0].observations: shape [3, 38], expected (T, 39) for relocate"
    );
    assert_eq!(msg(one_demo(39, 4, None, false)), "demos[0].actions: shape [4, 30], expected (3, 30) for relocate");
    assert!(msg(one_demo(39, 3, Some(f64::NAN), false)).starts_with("demos[0].observations: element 4 is NaN"));
    assert!(msg(one_demo(39, 3, None, true)).starts_with("demos[0]: missing `rewards` (keys: observations, actions"));
    assert!(msg(one_demo(39, 3, None, false)).contains("demos[0].init_state_dict: missing `target_pos`"));

    let mut e = Encoder::new();
    e.empty_list();
    assert_eq!(msg(e.finish()), "demos: the list is empty");
    let mut e = Encoder::new();
    e.empty_dict();
    assert_eq!(msg(e.finish()), "demos: is a dict, expected a list of demo dicts");

    // Writing refuses invalid demos too, and leaves no file.
    let dir = tempfile::tempdir().unwrap();
    let mut bad = fixture_demo(1);
    bad.rewards.pop();
    let err = write_dapg_pickle_file(&[fixture_demo(0), bad], dir.path().join("x.pickle")).unwrap_err();
    assert!(err.to_string().starts_with("demos[1]: 4 observations, 4 actions, 3 rewards"), "{err}");
    assert!(!dir.path().join("x.pickle").exists());
}

#[test]
fn refusals_carry_the_values_at_fault() {
    let err = read_dapg_pickle(b"\x80\x02\xf0").unwrap_err();
    assert!(matches!(err, DapgError::Pickle { offset: 2, reason: LoadProblem::UnknownOpcode(0xf0) }), "{err:?}");

    // An entry that is not an array names its path and what it is.
    let mut e = Encoder::new();
    e.empty_list();
    e.mark();
    e.empty_dict();
    e.mark();
    e.str("observations");
    e.str("not an array");
    e.set_items();
    e.appends();
    let err = read_dapg_pickle(&e.finish()).unwrap_err();
    assert_eq!(err.to_string(), "demos[0].observations: str is not an array");
    let DapgError::Array { path, reason } = &err else { panic!("{err:?}") };
    assert_eq!((path.as_str(), reason), ("demos[0].observations", &NdArrayError::NotArray("str".into())));

    // A float64 array whose data is one byte short.
    let mut e = Encoder::new();
    e.empty_list();
    e.mark();
    e.empty_dict();
    e.mark();
    e.str("observations");
    e.ndarray_f8(&[1, 39], &[0.0; 39]);
    e.set_items();
    e.appends();
    let mut bytes = e.finish();
    // The data is the last `_codecs.encode` text: 312 latin-1 characters (zeros) as BINUNICODE
    // (312 zero bytes in UTF-8). Drop one and fix the length.
    let at = bytes.windows(5).position(|w| w == [b'X', 0x38, 0x01, 0, 0]).expect("the data's BINUNICODE");
    bytes[at + 1] = 0x37;
    bytes.remove(at + 5);
    let err = read_dapg_pickle(&bytes).unwrap_err();
    let DapgError::Array { reason, .. } = &err else { panic!("{err:?}") };
    assert_eq!(reason, &NdArrayError::DataLength { found: 311, expected: 312 });
    assert_eq!(err.to_string(), "demos[0].observations: array data is 311 bytes, shape and dtype need 312");
}
