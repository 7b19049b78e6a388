//! One canonical stored form: every demo, whatever arrived, downloads as an episode MCAP and as
//! a hand_dapg pickle. Pickle in (written by numpy) → both formats out, arrays bit for bit, the
//! MCAP through `dexrec replay` and `dexrec export`; episode MCAP in → pickle out → uploaded
//! again → the same steps and simulator states.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{Daemon, run_python};
use recordings::{EpisodeReader, ReadMode};
use serde_json::{Value, json};
use sim::{Action, AdroitModel, InitSpace, RelocateEnv};

fn dexrec(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dexrec-e2e")).args(args).output().expect("run dexrec")
}

/// Two expert demos from restrictive states as plain JSON arrays (what a user's script would
/// hold). The second's observations are shifted by 1e-3 from step 50 on, as a demo recorded on
/// another simulator build would be: its replay cannot reproduce them.
fn two_demos() -> Value {
    let model = AdroitModel::load().unwrap();
    let expert = sim::expert_policy();
    let mut env = RelocateEnv::new(&model);
    let demos: Vec<Value> = InitSpace::Restrictive
        .sample_n(2, 5)
        .iter()
        .enumerate()
        .map(|(k, init)| {
            env.reset(init).unwrap();
            let s = env.env_state();
            let (mut obs, mut act, mut rew) = (Vec::new(), Vec::new(), Vec::new());
            for t in 0..sim::HORIZON {
                let mut o = env.observation().0;
                let a = expert.mean_action(&o);
                let out = env.step(&Action(a)).unwrap();
                if k == 1 && t >= 50 {
                    o[0] += 1e-3;
                }
                obs.push(o.to_vec());
                act.push(a.to_vec());
                rew.push(out.reward);
            }
            json!({
                "observations": obs, "actions": act, "rewards": rew,
                "init_state_dict": {
                    "hand_qpos": s.hand_qpos, "obj_pos": s.obj_pos, "target_pos": s.target_pos,
                    "palm_pos": s.palm_pos, "qpos": s.qpos, "qvel": s.qvel,
                },
            })
        })
        .collect();
    Value::Array(demos)
}

/// Writes the JSON demos as a pickle the way a numpy user does (`pickle.dump` of a list of
/// dicts of float64 ndarrays, Python's default protocol).
const WRITE_WITH_NUMPY: &str = r#"
import json, pickle, sys
import numpy as np
demos = json.load(open(sys.argv[1]))
out = []
for d in demos:
    out.append({
        'observations': np.array(d['observations'], dtype=np.float64),
        'actions': np.array(d['actions'], dtype=np.float64),
        'rewards': np.array(d['rewards'], dtype=np.float64),
        'init_state_dict': {k: np.array(v, dtype=np.float64) for k, v in d['init_state_dict'].items()},
    })
with open(sys.argv[2], 'wb') as f:
    pickle.dump(out, f)
print(pickle.DEFAULT_PROTOCOL)
"#;

/// Loads a pickle with numpy and compares every array of its demos, exactly (`array_equal` on
/// float64), with demos `first..` of the JSON reference; prints a JSON report.
const CHECK_WITH_NUMPY: &str = r#"
import json, pickle, sys
import numpy as np
got = pickle.load(open(sys.argv[1], 'rb'))
ref = json.load(open(sys.argv[2]))[int(sys.argv[3]):]
report = {'demos': len(got), 'mismatches': []}
for i, (g, r) in enumerate(zip(got, ref)):
    pairs = [(k, g[k], r[k]) for k in ('observations', 'actions', 'rewards')]
    pairs += [('init_state_dict.' + k, g['init_state_dict'][k], v) for k, v in r['init_state_dict'].items()]
    for name, a, b in pairs:
        if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and np.array_equal(a, np.array(b))):
            report['mismatches'].append(f'demo {i} {name}')
print(json.dumps(report))
"#;

fn check_pickle(pickle: &Path, reference: &Path, first: usize) -> Value {
    let out =
        run_python(CHECK_WITH_NUMPY, &[pickle.to_str().unwrap(), reference.to_str().unwrap(), &first.to_string()]);
    serde_json::from_str(&out).unwrap()
}

#[test]
fn a_numpy_pickle_of_two_demos_serves_both_formats_with_its_arrays_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("demos.json");
    std::fs::write(&reference, two_demos().to_string()).unwrap();
    let uploaded = dir.path().join("uploaded.pickle");
    let protocol = run_python(WRITE_WITH_NUMPY, &[reference.to_str().unwrap(), uploaded.to_str().unwrap()]);
    eprintln!("numpy wrote the pickle with protocol {}", protocol.trim());
    assert_eq!(check_pickle(&uploaded, &reference, 0)["mismatches"], json!([]), "the reference pickle itself");

    let d = Daemon::start(&dir.path().join("data"), &["--workers", "0"]);
    let (code, body) = d.upload(&std::fs::read(&uploaded).unwrap());
    assert_eq!(code, 201, "{body}");
    let records = body["demos"].as_array().unwrap().clone();
    assert_eq!(records.len(), 2, "one demo per list entry: {body}");
    // Stored canonically: episode MCAP files, nothing else.
    for r in &records {
        assert!(r["file"].as_str().unwrap().ends_with(".mcap"), "{r}");
        assert_eq!(r["steps"], 200);
        assert_eq!(r["mode"], "uploaded");
    }
    let tags =
        |r: &Value| r["tags"].as_array().unwrap().iter().map(|t| t.as_str().unwrap().to_string()).collect::<Vec<_>>();
    assert!(tags(&records[0]).contains(&"replay-reproduced".into()), "{:?}", tags(&records[0]));
    assert!(tags(&records[1]).contains(&"replay-diverged".into()), "{:?}", tags(&records[1]));

    let mut mcaps = Vec::new();
    for (i, r) in records.iter().enumerate() {
        let id = r["id"].as_i64().unwrap();
        // format=dapg: a pickle holding exactly the uploaded arrays.
        let p = d.download(&format!("/api/demos/{id}/file?format=dapg"));
        assert_eq!(p.status, 200);
        assert_eq!(p.content_type, "application/x-python-pickle");
        assert!(p.filename.ends_with(".pickle") && !p.filename.contains(".mcap"), "{}", p.filename);
        let pickle = dir.path().join(format!("download-{i}.pickle"));
        std::fs::write(&pickle, &p.bytes).unwrap();
        let report = check_pickle(&pickle, &reference, i);
        assert_eq!((report["demos"].as_u64(), &report["mismatches"]), (Some(1), &json!([])), "demo {i}: {report}");

        // format=mcap: an episode MCAP with the same arrays; its states are the replay's.
        let m = d.download(&format!("/api/demos/{id}/file?format=mcap"));
        assert_eq!(m.status, 200);
        assert_eq!(m.content_type, "application/x-mcap");
        assert!(m.filename.ends_with(".mcap") && !m.filename.contains(".pickle"), "{}", m.filename);
        let ep = EpisodeReader::from_bytes(&m.bytes, "download", ReadMode::Strict).unwrap();
        assert_eq!(ep.steps.len(), 200);
        assert!(ep.frames.is_empty());
        assert_eq!(ep.meta.hand_source, "dapg-pickle");
        let detail = &ep.end.as_ref().unwrap().detail;
        eprintln!("demo {i}: {detail}");
        let mcap = dir.path().join(format!("download-{i}.mcap"));
        std::fs::write(&mcap, &m.bytes).unwrap();
        mcaps.push(mcap);

        // dexrec replay: the recorded actions from the recorded first state.
        let o = dexrec(&["replay", mcaps[i].to_str().unwrap(), "--headless", "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v = common::parse_json_strict(&o.stdout).expect("one JSON object, each key once");
        assert_eq!(v["mode"], "actions");
        assert_eq!((v["steps"].as_u64(), v["compared_steps"].as_u64()), (Some(200), Some(200)), "{v}");
        if i == 0 {
            assert_eq!((v["reproduced"].as_bool(), v["max_obs_error"].as_f64()), (Some(true), Some(0.0)), "{v}");
            assert_eq!(v["return"].as_f64().unwrap(), r_sum(&reference, 0), "the replayed return is the recorded one");
        } else {
            assert_eq!((v["reproduced"].as_bool(), v["first_divergent_step"].as_u64()), (Some(false), Some(50)), "{v}");
            assert!((v["max_obs_error"].as_f64().unwrap() - 1e-3).abs() < 1e-9, "{v}");
        }
    }

    // dexrec export of the downloaded MCAPs, and of a downloaded pickle: the uploaded arrays.
    let both = dir.path().join("both.pickle");
    let o = dexrec(
        &["export", mcaps[0].to_str().unwrap(), mcaps[1].to_str().unwrap(), "--format", "dapg", "-o"]
            .into_iter()
            .chain([both.to_str().unwrap()])
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = check_pickle(&both, &reference, 0);
    assert_eq!((report["demos"].as_u64(), &report["mismatches"]), (Some(2), &json!([])), "{report}");
    let again = dir.path().join("again.pickle");
    let downloaded = dir.path().join("download-1.pickle");
    let o = dexrec(&["export", downloaded.to_str().unwrap(), "-o", again.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = check_pickle(&again, &reference, 1);
    assert_eq!((report["demos"].as_u64(), &report["mismatches"]), (Some(1), &json!([])), "{report}");
}

fn r_sum(reference: &Path, i: usize) -> f64 {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(reference).unwrap()).unwrap();
    v[i]["rewards"].as_array().unwrap().iter().map(|r| r.as_f64().unwrap()).sum()
}

#[test]
fn an_episode_served_as_a_pickle_uploads_back_to_the_same_steps_and_states() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &["--workers", "0"]);
    let original = std::fs::read(common::fixture()).unwrap();
    let src = EpisodeReader::from_bytes(&original, "fixture", ReadMode::Strict).unwrap();
    let (code, body) = d.upload(&original);
    assert_eq!(code, 201, "{body}");
    let id = body["demos"][0]["id"].as_i64().unwrap();
    // An uploaded MCAP is stored as sent.
    let m = d.download(&format!("/api/demos/{id}/file"));
    assert_eq!((m.status, m.content_type.as_str()), (200, "application/x-mcap"));
    assert_eq!(m.bytes, original);

    // format=dapg holds the episode's steps exactly, and numpy reads it.
    let p = d.download(&format!("/api/demos/{id}/file?format=dapg"));
    assert_eq!((p.status, p.content_type.as_str()), (200, "application/x-python-pickle"));
    let demos = recordings::read_dapg_pickle(&p.bytes).unwrap();
    assert_eq!(demos.len(), 1);
    assert_eq!(demos[0].init_state, src.steps[0].state);
    for (t, s) in src.steps.iter().enumerate() {
        assert_eq!(demos[0].observations[t].to_vec(), s.obs, "observations[{t}]");
        assert_eq!(demos[0].actions[t].to_vec(), s.action, "actions[{t}]");
        assert_eq!(demos[0].rewards[t], s.reward, "rewards[{t}]");
    }
    let pickle = dir.path().join("fixture.pickle");
    std::fs::write(&pickle, &p.bytes).unwrap();
    let shape = run_python(
        "import pickle, sys; d = pickle.load(open(sys.argv[1], 'rb'))[0]; \
         print(d['observations'].shape, d['actions'].shape, d['observations'].dtype)",
        &[pickle.to_str().unwrap()],
    );
    assert_eq!(shape.trim(), format!("({0}, 39) ({0}, 30) float64", src.steps.len()));

    // Uploaded back: the replay reproduces the recording, so every step's state is the
    // recorded one, bit for bit (not only the arrays the pickle carried).
    let (code, body) = d.upload(&p.bytes);
    assert_eq!(code, 201, "{body}");
    let back_id = body["demos"][0]["id"].as_i64().unwrap();
    assert!(body["demos"][0]["tags"].as_array().unwrap().contains(&json!("replay-reproduced")), "{body}");
    assert_eq!(body["demos"][0]["success"], json!(src.end.as_ref().unwrap().success));
    let back = d.download(&format!("/api/demos/{back_id}/file?format=mcap"));
    let ep = EpisodeReader::from_bytes(&back.bytes, "back", ReadMode::Strict).unwrap();
    assert_eq!(ep.steps.len(), src.steps.len());
    for (a, b) in ep.steps.iter().zip(&src.steps) {
        assert_eq!((&a.obs, &a.action, a.reward), (&b.obs, &b.action, b.reward), "step {}", a.step);
        assert_eq!(a.state, b.state, "state of step {}", a.step);
        assert_eq!(a.goal_achieved, b.goal_achieved, "goal of step {}", a.step);
    }
    assert_eq!(ep.end.unwrap().final_state, src.end.unwrap().final_state);
}
