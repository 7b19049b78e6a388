//! Our episodes in the field's dataset formats, read by the real readers: two episodes
//! recorded through headless replay are exported as a Minari dataset (loaded with
//! `minari.load_dataset`) and a LeRobot v3.0 dataset (read with `pyarrow` and checked against
//! the v3.0 layout: `lerobot` itself needs torch, see the README), and their arrays are compared
//! with the episode MCAPs'.

mod common;

use recordings::StepStateExt;
use std::path::Path;
use std::process::{Command, Output};

use serde_json::{Value, json};

fn dexrec(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dexrec-e2e")).args(args).output().expect("run dexrec")
}

fn ok(o: Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Two episodes of the bundled recording replayed headless from two initial states.
fn two_episodes(dir: &Path) -> Vec<(std::path::PathBuf, recordings::Episode)> {
    let states = sim::InitSpace::Restrictive.sample_n(2, 8);
    (0..2)
        .map(|i| {
            let init = dir.join(format!("init{i}.json"));
            std::fs::write(&init, serde_json::to_string(&states[i]).unwrap()).unwrap();
            let out = dir.join(format!("ep{i}.mcap"));
            ok(dexrec(&[
                "replay",
                common::fixture().to_str().unwrap(),
                "--headless",
                "--init",
                init.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ]));
            let ep = recordings::EpisodeReader::open(&out).unwrap();
            (out, ep)
        })
        .collect()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()).collect()
}

#[test]
fn two_recorded_episodes_load_in_minari_and_as_a_lerobot_v3_dataset_with_the_mcaps_arrays() {
    let dir = tempfile::tempdir().unwrap();
    let eps = two_episodes(dir.path());
    let files: Vec<&str> = eps.iter().map(|(p, _)| p.to_str().unwrap()).collect();
    let root = dir.path().join("minari");
    let minari_dir = root.join("dexrec/relocate/human-v0");
    let lerobot_dir = dir.path().join("lerobot");
    let mut args = files.clone();
    args.extend(["--format", "minari", "-o", minari_dir.to_str().unwrap(), "--json"]);
    let summary: Value = serde_json::from_str(&ok(dexrec(&[&["export"], args.as_slice()].concat()))).unwrap();
    assert_eq!(summary["episodes"], json!(2));
    let mut args = files.clone();
    args.extend(["--format", "lerobot", "-o", lerobot_dir.to_str().unwrap(), "--json"]);
    ok(dexrec(&[&["export"], args.as_slice()].concat()));

    // Minari, by its own loader.
    let script = r#"
import json, os, sys, minari
os.environ["MINARI_DATASETS_PATH"] = sys.argv[1]
ds = minari.load_dataset("dexrec/relocate/human-v0")
out = {"episodes": ds.total_episodes, "steps": ds.total_steps, "env": ds.spec.env_spec.id,
       "description": ds.storage.metadata["description"], "obs_space": str(ds.observation_space), "eps": []}
for ep in ds.iterate_episodes():
    out["eps"].append({"obs": ep.observations.tolist(), "act": ep.actions.tolist(), "act_dtype": str(ep.actions.dtype),
                       "rew": ep.rewards.tolist(), "trunc": ep.truncations.tolist(), "term": ep.terminations.tolist(),
                       "qpos": ep.infos["qpos"].tolist()})
print(json.dumps(out))
"#;
    let m: Value = serde_json::from_str(&common::run_python(script, &[root.to_str().unwrap()])).unwrap();
    assert_eq!((m["episodes"].as_u64(), m["env"].as_str()), (Some(2), Some("AdroitHandRelocate-v1")));
    assert!(m["description"].as_str().unwrap().contains("sign bug"), "{}", m["description"]);
    let total: usize = eps.iter().map(|(_, e)| e.steps.len()).sum();
    assert_eq!(m["steps"].as_u64(), Some(total as u64));
    for ((_, ep), got) in eps.iter().zip(m["eps"].as_array().unwrap()) {
        let n = ep.steps.len();
        let (obs, act, qpos) = (rows(&got["obs"]), rows(&got["act"]), rows(&got["qpos"]));
        assert_eq!((obs.len(), act.len(), qpos.len(), got["rew"].as_array().unwrap().len()), (n + 1, n, n + 1, n));
        assert_eq!(got["act_dtype"], "float32");
        for (t, s) in ep.steps.iter().enumerate() {
            assert_eq!(obs[t], s.obs, "observations are float64, exact");
            assert_eq!(qpos[t], s.state.qpos());
            assert!(act[t].iter().zip(&s.action).all(|(a, b)| (a - b).abs() <= 1e-6 * b.abs().max(1.0)), "step {t}");
            assert_eq!(got["rew"][t].as_f64().unwrap(), s.reward);
        }
        // The last observation is the state after the last step.
        let end = ep.end.as_ref().unwrap().final_state.as_ref().unwrap();
        assert_eq!(qpos[n], end.qpos());
        assert_eq!(got["trunc"].as_array().unwrap().iter().filter(|v| **v == json!(true)).count(), 1);
        assert_eq!(got["trunc"][n - 1], json!(true));
        assert!(got["term"].as_array().unwrap().iter().all(|v| *v == json!(false)));
    }

    // LeRobot v3.0, by pyarrow, against the layout lerobot loads.
    let script = r#"
import json, sys, pyarrow.parquet as pq
root = sys.argv[1]
info = json.load(open(f"{root}/meta/info.json"))
data = pq.read_table(f"{root}/data/chunk-000/file-000.parquet")
tasks = pq.read_table(f"{root}/meta/tasks.parquet")
episodes = pq.read_table(f"{root}/meta/episodes/chunk-000/file-000.parquet")
stats = json.load(open(f"{root}/meta/stats.json"))
types = {f.name: str(f.type) for f in data.schema}
pandas = json.loads(tasks.schema.metadata[b"pandas"])
print(json.dumps({"info": info, "types": types, "columns": data.column_names, "rows": data.num_rows,
  "data": {c: data.column(c).to_pylist() for c in ["observation.state", "action", "timestamp", "frame_index",
           "episode_index", "index", "task_index", "next.done", "observation.qpos"]},
  "tasks": tasks.to_pydict(), "pandas_index": pandas["index_columns"],
  "episodes": episodes.to_pydict(), "stats_keys": sorted(stats["action"].keys()), "stats_count": stats["action"]["count"]}))
"#;
    let l: Value = serde_json::from_str(&common::run_python(script, &[lerobot_dir.to_str().unwrap()])).unwrap();
    let info = &l["info"];
    assert_eq!((info["codebase_version"].as_str(), info["fps"].as_u64()), (Some("v3.0"), Some(100)));
    assert_eq!((info["total_episodes"].as_u64(), info["total_frames"].as_u64()), (Some(2), Some(total as u64)));
    assert_eq!(info["features"]["observation.state"]["shape"], json!([39]));
    assert_eq!(info["features"]["action"]["shape"], json!([30]));
    assert_eq!(info["features"]["observation.qpos"]["shape"], json!([36]));
    let features: Vec<&String> = info["features"].as_object().unwrap().keys().collect();
    let mut columns: Vec<String> =
        l["columns"].as_array().unwrap().iter().map(|c| c.as_str().unwrap().to_string()).collect();
    let mut declared: Vec<String> = features.iter().map(|s| s.to_string()).collect();
    columns.sort();
    declared.sort();
    assert_eq!(columns, declared, "the data columns are exactly the declared features");
    assert_eq!(l["types"]["observation.state"], "fixed_size_list<item: float>[39]");
    assert_eq!((l["types"]["timestamp"].as_str(), l["types"]["index"].as_str()), (Some("float"), Some("int64")));
    assert_eq!(l["pandas_index"], json!(["task"]), "the task text is the pandas index");
    assert_eq!(l["tasks"]["task_index"], json!([0]));
    let n0 = eps[0].1.steps.len() as i64;
    assert_eq!(l["episodes"]["episode_index"], json!([0, 1]));
    assert_eq!(l["episodes"]["dataset_from_index"], json!([0, n0]));
    assert_eq!(l["episodes"]["dataset_to_index"], json!([n0, total]));
    assert!(
        ["count", "max", "mean", "min", "q01", "q99", "std"]
            .iter()
            .all(|k| l["stats_keys"].as_array().unwrap().contains(&json!(k)))
    );
    assert_eq!(l["stats_count"], json!([total]));
    let d = &l["data"];
    let mut row = 0usize;
    for (e, (_, ep)) in eps.iter().enumerate() {
        let t0 = ep.steps[0].host_time_us;
        let mut last_ts = -1.0;
        for (t, s) in ep.steps.iter().enumerate() {
            assert_eq!(
                (d["episode_index"][row].as_u64(), d["frame_index"][row].as_u64()),
                (Some(e as u64), Some(t as u64))
            );
            assert_eq!(d["index"][row].as_u64(), Some(row as u64));
            let ts = d["timestamp"][row].as_f64().unwrap();
            assert!(ts > last_ts, "timestamps strictly increase within an episode");
            assert_eq!(ts, ((s.host_time_us - t0) as f64 / 1e6) as f32 as f64, "the recorded time, as float32");
            last_ts = ts;
            let state = rows(&json!([d["observation.state"][row]])).remove(0);
            assert!(state.iter().zip(&s.obs).all(|(a, b)| *a == (*b as f32) as f64), "row {row}: float32 of the obs");
            let action = rows(&json!([d["action"][row]])).remove(0);
            assert!(action.iter().zip(&s.action).all(|(a, b)| *a == (*b as f32) as f64));
            assert_eq!(rows(&json!([d["observation.qpos"][row]])).remove(0), s.state.qpos(), "qpos kept in float64");
            assert_eq!(d["next.done"][row], json!(t + 1 == ep.steps.len()));
            row += 1;
        }
    }
    assert_eq!(l["rows"].as_u64(), Some(row as u64));
}

#[test]
fn an_export_writes_all_or_nothing_and_names_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let eps = two_episodes(dir.path());
    let good = eps[0].0.to_str().unwrap();
    // A damaged episode among good ones: nothing is written, the file is named.
    let bad = dir.path().join("bad.mcap");
    let bytes = std::fs::read(good).unwrap();
    std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
    for format in ["lerobot", "minari"] {
        let out = dir.path().join(format!("out-{format}"));
        let o = dexrec(&["export", good, bad.to_str().unwrap(), "--format", format, "-o", out.to_str().unwrap()]);
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains("bad.mcap"), "{e}");
        assert!(!out.exists(), "nothing written for a failed {format} export");
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .collect();
        assert!(left.is_empty(), "no temporary directory left");
    }
    // An existing destination is never overwritten.
    let out = dir.path().join("taken");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("mine.txt"), "keep").unwrap();
    let o = dexrec(&["export", good, "--format", "lerobot", "-o", out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("already exists"), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(out.join("mine.txt")).unwrap(), "keep");
}

/// Writes, with the `minari` package itself (`create_dataset_from_buffers`, Arrow storage),
/// a dataset of `eps` under `root` as `test/relocate/tiny-v0`.
fn minari_made_by_minari(root: &Path, eps: &[(std::path::PathBuf, recordings::Episode)]) {
    let model = sim::AdroitModel::load().unwrap();
    let episodes: Vec<Value> = eps
        .iter()
        .map(|(p, ep)| {
            let a = recordings::tabular::EpisodeArrays::of(&model, ep, &p.display().to_string()).unwrap();
            json!({
                "obs": a.observations.iter().map(|o| o.to_vec()).collect::<Vec<_>>(),
                "act": a.actions.iter().map(|o| o.to_vec()).collect::<Vec<_>>(),
                "rew": a.rewards,
                "qpos": a.states.iter().map(|s| s.qpos.clone()).collect::<Vec<_>>(),
                "qvel": a.states.iter().map(|s| s.qvel.clone()).collect::<Vec<_>>(),
                "obj_pos": a.states.iter().map(|s| s.obj_pos).collect::<Vec<_>>(),
                "target_pos": a.states.iter().map(|s| s.target_pos).collect::<Vec<_>>(),
            })
        })
        .collect();
    let input = root.join("buffers.json");
    std::fs::write(&input, serde_json::to_string(&episodes).unwrap()).unwrap();
    let script = r#"
import json, os, sys
import numpy as np, gymnasium as gym
os.environ["MINARI_DATASETS_PATH"] = sys.argv[1]
import minari
from minari.data_collector.episode_buffer import EpisodeBuffer
eps = json.load(open(sys.argv[2]))
buffers = []
for i, e in enumerate(eps):
    n = len(e["act"])
    buffers.append(EpisodeBuffer(id=i, observations=np.array(e["obs"]), actions=np.array(e["act"], dtype=np.float32),
        rewards=list(e["rew"]), terminations=[False] * n, truncations=[False] * (n - 1) + [True],
        infos={k: np.array(e[k]) for k in ["qpos", "qvel", "obj_pos", "target_pos"]}))
minari.create_dataset_from_buffers("test/relocate/tiny-v0", buffers,
    observation_space=gym.spaces.Box(-np.inf, np.inf, (39,), np.float64),
    action_space=gym.spaces.Box(-1.0, 1.0, (30,), np.float32), data_format="arrow", author="test")
print("ok")
"#;
    assert_eq!(common::run_python(script, &[root.to_str().unwrap(), input.to_str().unwrap()]).trim(), "ok");
}

/// Every episode of a Minari dataset as JSON arrays (observations, actions, rewards).
fn minari_arrays(root: &Path, id: &str) -> Value {
    let script = r#"
import json, os, sys
os.environ["MINARI_DATASETS_PATH"] = sys.argv[1]
import minari
ds = minari.load_dataset(sys.argv[2])
print(json.dumps([{"obs": e.observations.tolist(), "act": e.actions.tolist(), "rew": e.rewards.tolist()} for e in ds.iterate_episodes()]))
"#;
    serde_json::from_str(&common::run_python(script, &[root.to_str().unwrap(), id])).unwrap()
}

#[test]
fn a_dataset_minari_wrote_imports_trains_a_bc_job_and_exports_back_with_equal_arrays() {
    let dir = tempfile::tempdir().unwrap();
    let eps = two_episodes(dir.path());
    let root = dir.path().join("minari");
    std::fs::create_dir_all(&root).unwrap();
    minari_made_by_minari(&root, &eps);
    let original = minari_arrays(&root, "test/relocate/tiny-v0");

    let store = dir.path().join("data");
    let src = root.join("test/relocate/tiny-v0");
    let r: Value = serde_json::from_str(&ok(dexrec(&[
        "import",
        src.to_str().unwrap(),
        "--data",
        store.to_str().unwrap(),
        "--json",
        "--log",
        "warn",
    ])))
    .unwrap();
    assert_eq!((r["format"].as_str(), r["demos"].clone()), (Some("minari"), json!([1, 2])), "{r}");

    // The imported demos train: a BC-only job on the daemon that keeps this store.
    let d = common::Daemon::start(&store, &[]);
    let list = d.get_json("/api/demos");
    assert!(
        list.as_array().unwrap().iter().all(|x| x["tags"].as_array().unwrap().contains(&json!("minari"))),
        "{list}"
    );
    let (_, dapg) = d.get("/api/demos/1/file?format=dapg");
    assert_eq!(dapg.first(), Some(&0x80), "format=dapg serves a pickle");
    let (code, job) = d.post_json("/api/jobs", &json!({"demos": [1, 2], "config": common::tiny_config(0)}));
    assert_eq!(code, 201, "{job}");
    let done =
        d.wait_json(&format!("/api/jobs/{}", job["id"]), "the BC job", std::time::Duration::from_secs(300), |j| {
            j["state"] != "queued" && j["state"] != "running"
        });
    assert_eq!(done["state"], "done", "{done}");
    drop(d);

    // And come back out as the same arrays.
    let back = dir.path().join("back");
    let back_ds = back.join("test/relocate/back-v0");
    ok(dexrec(&[
        "export",
        "--store",
        store.to_str().unwrap(),
        "--format",
        "minari",
        "--dataset-id",
        "test/relocate/back-v0",
        "-o",
        back_ds.to_str().unwrap(),
        "--log",
        "warn",
    ]));
    let again = minari_arrays(&back, "test/relocate/back-v0");
    for (k, (a, b)) in again.as_array().unwrap().iter().zip(original.as_array().unwrap()).enumerate() {
        for field in ["obs", "act", "rew"] {
            let (x, y) = (a[field].as_array().unwrap(), b[field].as_array().unwrap());
            assert_eq!(x.len(), y.len(), "episode {k} {field}: lengths");
            if let Some(t) = (0..x.len()).find(|&t| x[t] != y[t]) {
                panic!("episode {k} {field}[{t}] changed on the way through: {} vs {}", x[t], y[t]);
            }
        }
    }
    assert_eq!(again.as_array().unwrap().len(), 2);
}

/// Runs `script` with the dataset path and expects `dexrec import` of the result to fail
/// mentioning every one of `expect`, with no demo stored.
fn import_fails(dir: &Path, dataset: &Path, expect: &[&str]) {
    let store = dir.join(format!("store-{}", dataset.file_name().unwrap().to_string_lossy()));
    let o = dexrec(&["import", dataset.to_str().unwrap(), "--data", store.to_str().unwrap(), "--log", "warn"]);
    assert!(!o.status.success(), "{} imported", dataset.display());
    let e = String::from_utf8_lossy(&o.stderr);
    for want in expect {
        assert!(e.contains(want), "the error for {} should say {want:?}: {e}", dataset.display());
    }
    let stored = store.join("demos");
    let n = std::fs::read_dir(&stored).map(|r| r.count()).unwrap_or(0);
    assert_eq!(n, 0, "nothing stored for a bad dataset");
}

#[test]
fn bad_datasets_are_refused_with_the_episode_and_field_named_and_nothing_stored() {
    let dir = tempfile::tempdir().unwrap();
    let eps = two_episodes(dir.path());
    let good = eps[0].0.to_str().unwrap().to_string();
    let export = |format: &str, name: &str| {
        let out = dir.path().join(name);
        ok(dexrec(&[
            "export",
            &good,
            eps[1].0.to_str().unwrap(),
            "--format",
            format,
            "-o",
            out.to_str().unwrap(),
            "--log",
            "warn",
        ]));
        out
    };
    // LeRobot without meta/info.json.
    let l = export("lerobot", "no-info");
    std::fs::remove_file(l.join("meta/info.json")).unwrap();
    import_fails(dir.path(), &l, &["no-info", "meta/info.json", "not a LeRobot dataset"]);
    // LeRobot with a wrong shape declared.
    let l = export("lerobot", "wrong-shape");
    let info_path = l.join("meta/info.json");
    let mut info: Value = serde_json::from_str(&std::fs::read_to_string(&info_path).unwrap()).unwrap();
    info["features"]["action"]["shape"] = json!([24]);
    std::fs::write(&info_path, info.to_string()).unwrap();
    import_fails(dir.path(), &l, &["features.action", "expected [30]"]);
    // LeRobot with its data file cut short.
    let l = export("lerobot", "truncated");
    let data = l.join("data/chunk-000/file-000.parquet");
    let bytes = std::fs::read(&data).unwrap();
    std::fs::write(&data, &bytes[..bytes.len() * 2 / 3]).unwrap();
    import_fails(dir.path(), &l, &["file-000.parquet", "damaged or truncated"]);
    // Minari with a NaN in episode 1's observations (rewritten by pyarrow).
    let m = export("minari", "nan");
    let script = r#"
import sys, pyarrow as pa, pyarrow.parquet as pq, numpy as np
path = sys.argv[1] + "/data/1/part-0.parquet"
t = pq.read_table(path)
obs = np.stack(t.column("observations").to_numpy(zero_copy_only=False))
obs[7, 12] = np.nan
col = pa.FixedSizeListArray.from_arrays(pa.array(obs.reshape(-1)), 39)
pq.write_table(t.set_column(t.schema.get_field_index("observations"), "observations", col), path)
print("ok")
"#;
    common::run_python(script, &[m.to_str().unwrap()]);
    import_fails(dir.path(), &m, &["episode 1", "observations[7][12]", "not a finite number"]);
    // Minari without the simulator state.
    let m = export("minari", "no-state");
    let script = r#"
import sys, pyarrow.parquet as pq
for i in (0, 1):
    path = f"{sys.argv[1]}/data/{i}/part-0.parquet"
    t = pq.read_table(path)
    pq.write_table(t.drop_columns(["infos"]), path)
print("ok")
"#;
    common::run_python(script, &[m.to_str().unwrap()]);
    import_fails(dir.path(), &m, &["episode 0", "infos.qpos", "simulator state"]);
}

/// Composes the transforms from `world` to `frame` (each `[tx, ty, tz, qw, qx, qy, qz]` in its
/// parent): the frame's world position.
fn world_position(tf: &std::collections::HashMap<String, (String, [f64; 7])>, frame: &str) -> [f64; 3] {
    let mut chain = vec![];
    let mut f = frame.to_string();
    while f != "world" {
        let (parent, t) = tf.get(&f).unwrap_or_else(|| panic!("frame {f} has no transform"));
        chain.push(*t);
        f = parent.clone();
        assert!(chain.len() < 100, "a cycle in the transform tree");
    }
    let mut p = [0.0; 3];
    for t in chain.iter() {
        // p_parent = R(q)·p + t, applied from the frame up to the world.
        let (w, x, y, z) = (t[3], t[4], t[5], t[6]);
        let r = [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ];
        p = std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i]);
    }
    p
}

#[test]
fn every_foxglove_message_of_a_saved_episode_validates_and_poses_the_recorded_ball() {
    let dir = tempfile::tempdir().unwrap();
    let d = common::Daemon::start(&dir.path().join("data"), &[]);
    assert_eq!(d.control(json!({"cmd": "reset", "mode": "restrictive"})).0, 200);
    assert_eq!(d.control(json!({"cmd": "start"})).0, 200);
    d.wait_status("steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= 40);
    assert_eq!(d.control(json!({"cmd": "stop"})).0, 200);
    let (code, saved) = d.control(json!({"cmd": "save"}));
    assert_eq!(code, 200, "{saved}");
    let (_, bytes) = d.get(&format!("/api/demos/{}/file", saved["demo"]["id"]));
    let ep = recordings::EpisodeReader::from_bytes(&bytes, "saved", recordings::ReadMode::Strict).unwrap();

    // Every message on a foxglove.* schema, with its schema name and channel.
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let mut lines = String::new();
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    let mut tf_by_time = std::collections::BTreeMap::<u64, Value>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let Some(schema) = m.channel.schema.as_ref() else { continue };
        if !schema.name.starts_with("foxglove.") {
            continue;
        }
        assert_eq!((schema.encoding.as_str(), m.channel.message_encoding.as_str()), ("jsonschema", "json"));
        let msg: Value = serde_json::from_slice(&m.data).unwrap();
        *counts.entry(format!("{} {}", m.channel.topic, schema.name)).or_default() += 1;
        if schema.name == "foxglove.FrameTransforms" {
            tf_by_time.insert(m.log_time, msg.clone());
        }
        lines.push_str(&json!({"schema": schema.name, "message": msg}).to_string());
        lines.push('\n');
    }
    drop(summary);
    let n = ep.steps.len();
    let expected: std::collections::BTreeMap<String, usize> = [
        ("/foxglove/joint_states foxglove.JointStates".to_string(), n),
        ("/foxglove/scene foxglove.SceneUpdate".to_string(), 1),
        ("/foxglove/tf foxglove.FrameTransforms".to_string(), n),
    ]
    .into();
    assert_eq!(counts, expected);
    let messages = dir.path().join("foxglove.jsonl");
    std::fs::write(&messages, lines).unwrap();
    let schemas = concat!(env!("CARGO_MANIFEST_DIR"), "/../recordings/schemas/foxglove");
    let script = r#"
import json, sys, jsonschema
schemas = {}
bad = 0
count = 0
for line in open(sys.argv[1]):
    rec = json.loads(line)
    name = rec["schema"]
    if name not in schemas:
        schemas[name] = jsonschema.Draft202012Validator(json.load(open(f"{sys.argv[2]}/{name.split('.', 1)[1]}.json")))
    errors = list(schemas[name].iter_errors(rec["message"]))
    count += 1
    if errors:
        bad += 1
        print(name, errors[0].message, file=sys.stderr)
print(json.dumps({"checked": count, "invalid": bad, "schemas": sorted(schemas)}))
"#;
    let r: Value = serde_json::from_str(&common::run_python(script, &[messages.to_str().unwrap(), schemas])).unwrap();
    assert_eq!(r["checked"].as_u64(), Some(2 * n as u64 + 1), "{r}");
    assert_eq!(r["invalid"], json!(0), "every message validates against Foxglove's schema: {r}");

    // The transforms pose the bodies: composed from the world along the kinematic tree, every
    // body is where the playback (forward kinematics) draws it, the ball where the episode
    // recorded it, the target where its state says.
    let names: Vec<String> = d.get_json("/api/scene")["bodies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_str().unwrap().to_string())
        .collect();
    let play = d.get_json(&format!("/api/demos/{}/playback", saved["demo"]["id"]));
    for (k, step) in ep.steps.iter().enumerate().step_by(10) {
        let tf_msg = &tf_by_time[&((step.host_time_us as u64) * 1000)];
        let mut tf = std::collections::HashMap::new();
        for t in tf_msg["transforms"].as_array().unwrap() {
            let v = |o: &Value, k: &str| o[k].as_f64().unwrap();
            let (tr, q) = (&t["translation"], &t["rotation"]);
            tf.insert(
                t["child_frame_id"].as_str().unwrap().to_string(),
                (
                    t["parent_frame_id"].as_str().unwrap().to_string(),
                    [v(tr, "x"), v(tr, "y"), v(tr, "z"), v(q, "w"), v(q, "x"), v(q, "y"), v(q, "z")],
                ),
            );
        }
        for (b, name) in names.iter().enumerate().skip(1) {
            let at = world_position(&tf, name);
            let drawn = &play["steps"][k]["bodies"][b];
            for i in 0..3 {
                assert!((at[i] - drawn[i].as_f64().unwrap()).abs() < 1e-4, "step {k} body {name}: {at:?} vs {drawn}");
            }
        }
        let ball = world_position(&tf, "Object");
        let target = world_position(&tf, "target");
        for i in 0..3 {
            assert!(
                (ball[i] - step.state.as_relocate().unwrap().obj_pos[i]).abs() < 1e-5,
                "step {k}: ball {ball:?} vs {:?}",
                step.state.as_relocate().unwrap().obj_pos
            );
            assert!((target[i] - step.state.as_relocate().unwrap().target_pos[i]).abs() < 1e-5);
        }
    }
}
