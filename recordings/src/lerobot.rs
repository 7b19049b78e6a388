//! LeRobot datasets, codebase version v3.0 (Hugging Face `lerobot`): [`write_lerobot`] writes
//! our episodes as one, in the layout `LeRobotDataset(repo_id, root=DIR)` loads without the hub.
//!
//! ```text
//! DIR/meta/info.json                              codebase_version "v3.0", fps 100, features
//! DIR/meta/stats.json                             min/max/mean/std/count/q01…q99 per feature
//! DIR/meta/tasks.parquet                          the task text as the pandas index `task`, task_index
//! DIR/meta/episodes/chunk-000/file-000.parquet    one row per episode: length, tasks, row ranges
//! DIR/data/chunk-000/file-000.parquet             one row per step, every episode
//! ```
//!
//! Features: `observation.state` (float32 × 39, the DAPG observation), `action` (float32 × 30),
//! `next.reward` (float32), `next.done` (bool: the episode's last step), `next.success` (bool:
//! the goal held after the step), `observation.qpos` and `observation.qvel` (float64 × 36, the
//! full simulator state before the step, so an export comes back exactly), and the five every
//! LeRobot dataset has: `timestamp` (float32 seconds since the episode's first step, *as
//! recorded*, not `frame_index / fps`), `frame_index`, `episode_index`, `index`, `task_index`
//! (int64). Vectors are Arrow `fixed_size_list`s, as lerobot writes them.

use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, BooleanArray, Float32Array, Int64Array, StringArray};
use retarget::JOINT_NAMES;
use serde::Serialize;
use serde_json::{Value, json};
use sim::{ACT_DIM, AdroitModel, NQ, OBS_DIM};

use crate::episode::Episode;
use crate::error::DatasetError;
use crate::tabular::{EpisodeArrays, StagedDir, batch, fixed_f32, fixed_f64_slices, write_parquet};

/// The codebase version written.
pub const CODEBASE_VERSION: &str = "v3.0";
/// Frames per second: one env step is 10 ms.
pub const FPS: u32 = 100;
/// The one data file and episodes file (a dataset of our size needs no rollover).
pub const DATA_FILE: &str = "data/chunk-000/file-000.parquet";
/// See [`DATA_FILE`].
pub const EPISODES_FILE: &str = "meta/episodes/chunk-000/file-000.parquet";
/// The task every episode performs unless told otherwise.
pub const DEFAULT_TASK: &str = "Relocate the ball to the green target with the Adroit hand.";

/// The 39 observation entries' names (qpos 0–29, then palm − ball, palm − target, ball − target).
pub fn observation_names() -> Vec<String> {
    let mut names: Vec<String> = JOINT_NAMES.iter().map(|s| s.to_string()).collect();
    for part in ["palm_minus_obj", "palm_minus_target", "obj_minus_target"] {
        for axis in ["x", "y", "z"] {
            names.push(format!("{part}_{axis}"));
        }
    }
    names
}

/// Options of the export.
#[derive(Debug, Clone)]
pub struct LeRobotOptions {
    /// The task text (one task for every episode).
    pub task: String,
    /// `robot_type` in `info.json`.
    pub robot_type: String,
}

impl Default for LeRobotOptions {
    fn default() -> Self {
        LeRobotOptions { task: DEFAULT_TASK.into(), robot_type: "adroit_hand".into() }
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LeRobotSummary {
    /// The dataset directory.
    pub path: String,
    /// Episodes.
    pub episodes: usize,
    /// Frames (steps) in all.
    pub frames: usize,
}

fn feature(dtype: &str, shape: usize, names: Option<Vec<String>>) -> Value {
    json!({ "dtype": dtype, "shape": [shape], "names": names })
}

/// `info.json`'s `features`, in column order.
fn features() -> Vec<(&'static str, Value)> {
    let joints: Vec<String> = JOINT_NAMES.iter().map(|s| s.to_string()).collect();
    let q = |prefix: &str| -> Vec<String> { (0..NQ).map(|i| format!("{prefix}{i}")).collect() };
    vec![
        ("observation.state", feature("float32", OBS_DIM, Some(observation_names()))),
        ("action", feature("float32", ACT_DIM, Some(joints))),
        ("next.reward", feature("float32", 1, None)),
        ("next.done", feature("bool", 1, None)),
        ("next.success", feature("bool", 1, None)),
        ("observation.qpos", feature("float64", NQ, Some(q("qpos_")))),
        ("observation.qvel", feature("float64", NQ, Some(q("qvel_")))),
        ("timestamp", feature("float32", 1, None)),
        ("frame_index", feature("int64", 1, None)),
        ("episode_index", feature("int64", 1, None)),
        ("index", feature("int64", 1, None)),
        ("task_index", feature("int64", 1, None)),
    ]
}

/// The `huggingface` schema metadata `datasets` writes (not needed to load; kept for fidelity).
fn hf_metadata(features: &[(&str, Value)]) -> String {
    let mut out = serde_json::Map::new();
    for (name, f) in features {
        let dtype = f["dtype"].clone();
        let n = f["shape"][0].as_u64().unwrap_or(1);
        let value = json!({"dtype": dtype, "_type": "Value"});
        out.insert(
            name.to_string(),
            if n == 1 { value } else { json!({"feature": value, "length": n, "_type": "List"}) },
        );
    }
    json!({"info": {"features": out}}).to_string()
}

/// Per-dimension statistics of `rows` (each of length `d`), LeRobot's `stats.json` entry.
fn stats(rows: &[Vec<f64>], d: usize) -> Value {
    let n = rows.len();
    let mut out = serde_json::Map::new();
    let column = |k: usize| -> Vec<f64> {
        let mut c: Vec<f64> = rows.iter().map(|r| r[k]).collect();
        c.sort_by(f64::total_cmp);
        c
    };
    let cols: Vec<Vec<f64>> = (0..d).map(column).collect();
    let each = |f: &dyn Fn(&[f64]) -> f64| -> Value { json!(cols.iter().map(|c| f(c)).collect::<Vec<f64>>()) };
    let mean = |c: &[f64]| c.iter().sum::<f64>() / c.len().max(1) as f64;
    out.insert("min".into(), each(&|c| c.first().copied().unwrap_or(0.0)));
    out.insert("max".into(), each(&|c| c.last().copied().unwrap_or(0.0)));
    out.insert("mean".into(), each(&mean));
    out.insert(
        "std".into(),
        each(&|c| {
            let m = mean(c);
            (c.iter().map(|v| (v - m).powi(2)).sum::<f64>() / c.len().max(1) as f64).sqrt()
        }),
    );
    out.insert("count".into(), json!([n]));
    for (key, q) in [("q01", 0.01), ("q10", 0.10), ("q50", 0.50), ("q90", 0.90), ("q99", 0.99)] {
        out.insert(
            key.into(),
            each(&|c| if c.is_empty() { 0.0 } else { c[((c.len() - 1) as f64 * q).round() as usize] }),
        );
    }
    Value::Object(out)
}

/// Writes `episodes` (named for errors) as a LeRobot v3.0 dataset at `dest` (which must not
/// exist; written whole or not at all).
pub fn write_lerobot(
    model: &AdroitModel,
    episodes: &[(String, Episode)],
    dest: &Path,
    opts: &LeRobotOptions,
) -> Result<LeRobotSummary, DatasetError> {
    if episodes.is_empty() {
        return Err(DatasetError::new(dest.display().to_string(), "episodes", "none given"));
    }
    let arrays: Vec<EpisodeArrays> =
        episodes.iter().map(|(name, ep)| EpisodeArrays::of(model, ep, name)).collect::<Result<_, _>>()?;
    let frames: usize = arrays.iter().map(EpisodeArrays::len).sum();
    let stage = StagedDir::new(dest)?;

    // Data: every episode's steps, in episode order; `index` is the row.
    let (mut obs, mut act, mut rew, mut done, mut succ) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut qpos, mut qvel) = (Vec::with_capacity(frames), Vec::with_capacity(frames));
    let (mut ts, mut frame_index, mut episode_index, mut index) = (vec![], vec![], vec![], vec![]);
    for (e, a) in arrays.iter().enumerate() {
        for t in 0..a.len() {
            obs.push(a.observations[t]);
            act.push(a.actions[t]);
            rew.push(a.rewards[t] as f32);
            done.push(t + 1 == a.len());
            succ.push(a.goal_achieved[t]);
            qpos.push(a.states[t].qpos.as_slice());
            qvel.push(a.states[t].qvel.as_slice());
            ts.push(a.timestamps_s[t] as f32);
            frame_index.push(t as i64);
            episode_index.push(e as i64);
            index.push(index.len() as i64);
        }
    }
    let features = features();
    let data = batch(vec![
        ("observation.state", fixed_f32::<OBS_DIM>(obs.iter().copied())),
        ("action", fixed_f32::<ACT_DIM>(act.iter().copied())),
        ("next.reward", Arc::new(Float32Array::from(rew.clone()))),
        ("next.done", Arc::new(BooleanArray::from(done))),
        ("next.success", Arc::new(BooleanArray::from(succ.clone()))),
        ("observation.qpos", fixed_f64_slices(qpos.iter().copied(), NQ)),
        ("observation.qvel", fixed_f64_slices(qvel.iter().copied(), NQ)),
        ("timestamp", Arc::new(Float32Array::from(ts.clone()))),
        ("frame_index", Arc::new(Int64Array::from(frame_index.clone()))),
        ("episode_index", Arc::new(Int64Array::from(episode_index.clone()))),
        ("index", Arc::new(Int64Array::from(index.clone()))),
        ("task_index", Arc::new(Int64Array::from(vec![0i64; frames]))),
    ])?;
    write_parquet(&stage.path(DATA_FILE)?, &data, &[("huggingface", hf_metadata(&features))])?;

    // Tasks: the text is the pandas index `task`.
    let pandas = json!({
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": null}
        ]
    });
    let tasks = batch(vec![
        ("task_index", Arc::new(Int64Array::from(vec![0i64])) as ArrayRef),
        ("task", Arc::new(StringArray::from(vec![opts.task.clone()]))),
    ])?;
    write_parquet(&stage.path("meta/tasks.parquet")?, &tasks, &[("pandas", pandas.to_string())])?;

    // Episodes: one row each, in order; row ranges into the data file.
    let n_ep = arrays.len();
    let lengths: Vec<i64> = arrays.iter().map(|a| a.len() as i64).collect();
    let from: Vec<i64> = lengths
        .iter()
        .scan(0i64, |acc, l| {
            let start = *acc;
            *acc += l;
            Some(start)
        })
        .collect();
    let to: Vec<i64> = from.iter().zip(&lengths).map(|(f, l)| f + l).collect();
    let zeros = || Arc::new(Int64Array::from(vec![0i64; n_ep])) as ArrayRef;
    let tasks_col = {
        let mut b = arrow_array::builder::ListBuilder::new(arrow_array::builder::StringBuilder::new());
        for _ in 0..n_ep {
            b.values().append_value(&opts.task);
            b.append(true);
        }
        Arc::new(b.finish()) as ArrayRef
    };
    let episodes_batch = batch(vec![
        ("episode_index", Arc::new(Int64Array::from((0..n_ep as i64).collect::<Vec<_>>())) as ArrayRef),
        ("tasks", tasks_col),
        ("length", Arc::new(Int64Array::from(lengths.clone()))),
        ("data/chunk_index", zeros()),
        ("data/file_index", zeros()),
        ("dataset_from_index", Arc::new(Int64Array::from(from))),
        ("dataset_to_index", Arc::new(Int64Array::from(to))),
        ("meta/episodes/chunk_index", zeros()),
        ("meta/episodes/file_index", zeros()),
    ])?;
    write_parquet(&stage.path(EPISODES_FILE)?, &episodes_batch, &[])?;

    // Stats over every frame.
    let mut all_stats = serde_json::Map::new();
    all_stats.insert("observation.state".into(), stats(&obs.iter().map(|o| o.to_vec()).collect::<Vec<_>>(), OBS_DIM));
    all_stats.insert("action".into(), stats(&act.iter().map(|a| a.to_vec()).collect::<Vec<_>>(), ACT_DIM));
    all_stats.insert("next.reward".into(), stats(&rew.iter().map(|r| vec![f64::from(*r)]).collect::<Vec<_>>(), 1));
    all_stats.insert(
        "next.success".into(),
        stats(&succ.iter().map(|s| vec![f64::from(u8::from(*s))]).collect::<Vec<_>>(), 1),
    );
    all_stats.insert("observation.qpos".into(), stats(&qpos.iter().map(|q| q.to_vec()).collect::<Vec<_>>(), NQ));
    all_stats.insert("observation.qvel".into(), stats(&qvel.iter().map(|q| q.to_vec()).collect::<Vec<_>>(), NQ));
    all_stats.insert("timestamp".into(), stats(&ts.iter().map(|t| vec![f64::from(*t)]).collect::<Vec<_>>(), 1));
    for (name, col) in [("frame_index", &frame_index), ("episode_index", &episode_index), ("index", &index)] {
        all_stats.insert(name.into(), stats(&col.iter().map(|v| vec![*v as f64]).collect::<Vec<_>>(), 1));
    }
    all_stats.insert("task_index".into(), stats(&vec![vec![0.0]; frames], 1));
    stage.write_json("meta/stats.json", &Value::Object(all_stats))?;

    let info = json!({
        "codebase_version": CODEBASE_VERSION,
        "fps": FPS,
        "features": features.iter().map(|(k, v)| (k.to_string(), v.clone())).collect::<serde_json::Map<_, _>>(),
        "total_episodes": n_ep,
        "total_frames": frames,
        "total_tasks": 1,
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": null,
        "robot_type": opts.robot_type,
        "splits": {"train": format!("0:{n_ep}")},
    });
    stage.write_json("meta/info.json", &info)?;
    let path = stage.commit()?;
    Ok(LeRobotSummary { path: path.display().to_string(), episodes: n_ep, frames })
}

/// Reads a LeRobot v3.x dataset directory as DAPG demos, one per episode named
/// `episode <index>`: `observation.state` (39), `action` (30), `next.reward`, and the initial
/// state from `observation.qpos`/`observation.qvel` (36 each) of the episode's first frame, the
/// ball and target placed from its observation (palm − ball, palm − target) and the palm by
/// forward kinematics. Everything is checked (info.json, features, shapes, lengths, finite
/// values) before anything is returned; errors name the episode and field.
pub fn read_lerobot(model: &AdroitModel, dir: &Path) -> Result<Vec<crate::ImportedEpisode>, DatasetError> {
    let what = dir.display().to_string();
    let info_text = std::fs::read_to_string(dir.join("meta/info.json"))
        .map_err(|e| DatasetError::new(&what, "meta/info.json", format!("{e}: not a LeRobot dataset directory")))?;
    let info: Value = serde_json::from_str(&info_text)
        .map_err(|e| DatasetError::new(&what, "meta/info.json", format!("not JSON: {e}")))?;
    let version = info["codebase_version"].as_str().unwrap_or("");
    if !version.starts_with("v3.") {
        return Err(DatasetError::new(
            &what,
            "meta/info.json: codebase_version",
            format!("`{version}`: this reads v3.x (convert older ones with lerobot's convert_dataset_v21_to_v30)"),
        ));
    }
    for (name, width) in
        [("observation.state", OBS_DIM), ("action", ACT_DIM), ("observation.qpos", NQ), ("observation.qvel", NQ)]
    {
        let shape = &info["features"][name]["shape"];
        if shape != &json!([width]) {
            let reason = if shape.is_null() {
                format!("not among the features; an Adroit relocate dataset has it with shape [{width}]")
            } else {
                format!("shape {shape}, expected [{width}]")
            };
            return Err(DatasetError::new(&what, format!("meta/info.json: features.{name}"), reason));
        }
    }
    let mut files: Vec<std::path::PathBuf> = Vec::new();
    let data = dir.join("data");
    for chunk in std::fs::read_dir(&data).map_err(|e| DatasetError::new(&what, "data/", e.to_string()))? {
        let chunk = chunk.map_err(|e| DatasetError::new(&what, "data/", e.to_string()))?.path();
        if chunk.is_dir() {
            for f in std::fs::read_dir(&chunk).map_err(|e| DatasetError::new(&what, "data/", e.to_string()))? {
                let f = f.map_err(|e| DatasetError::new(&what, "data/", e.to_string()))?.path();
                if f.extension().is_some_and(|e| e == "parquet") {
                    files.push(f);
                }
            }
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(DatasetError::new(&what, "data/", "no parquet files"));
    }
    let t = crate::tabular::Table::read(&files, &what)?;
    let obs = t.rows_of("observation.state", OBS_DIM, &what)?;
    let act = t.rows_of("action", ACT_DIM, &what)?;
    let rew = t.rows_of("next.reward", 1, &what)?;
    let qpos = t.rows_of("observation.qpos", NQ, &what)?;
    let qvel = t.rows_of("observation.qvel", NQ, &what)?;
    let ep_index = t.rows_of("episode_index", 1, &what)?;
    if let Some(total) = info["total_frames"].as_u64()
        && total as usize != t.rows
    {
        return Err(DatasetError::new(
            &what,
            "meta/info.json: total_frames",
            format!("{total}, but data/ has {} rows", t.rows),
        ));
    }
    let mut out: Vec<crate::ImportedEpisode> = Vec::new();
    let mut env = sim::RelocateEnv::new(model);
    let mut start = 0;
    while start < t.rows {
        let e = ep_index[start][0];
        let end = (start..t.rows).find(|&r| ep_index[r][0] != e).unwrap_or(t.rows);
        let name = format!("episode {e}");
        if out.iter().any(|(n, _, _)| *n == name) {
            return Err(DatasetError::new(&what, &name, "its frames are not contiguous in data/"));
        }
        env.set_qpos_kinematic(&qpos[start])
            .map_err(|err| DatasetError::new(&what, format!("{name}: observation.qpos[0]"), err.to_string()))?;
        let palm = env.env_state().palm_pos;
        let o = &obs[start];
        let init_state = sim::EnvState {
            hand_qpos: qpos[start][..ACT_DIM].to_vec(),
            obj_pos: std::array::from_fn(|k| palm[k] - o[30 + k]),
            target_pos: std::array::from_fn(|k| palm[k] - o[33 + k]),
            palm_pos: palm,
            qpos: qpos[start].clone(),
            qvel: qvel[start].clone(),
        };
        let demo = crate::DapgDemo {
            observations: obs[start..end].iter().map(|o| o[..OBS_DIM].to_vec()).collect(),
            actions: act[start..end].iter().map(|a| a[..ACT_DIM].to_vec()).collect(),
            rewards: rew[start..end].iter().map(|r| r[0]).collect(),
            init_state: crate::StepState::Relocate(init_state),
        };
        demo.validate(&name).map_err(|err| DatasetError::new(&what, &name, err.to_string()))?;
        // Ball and target are not stored per frame: the states come from the replay.
        out.push((name, demo, None));
        start = end;
    }
    if let Some(total) = info["total_episodes"].as_u64()
        && total as usize != out.len()
    {
        return Err(DatasetError::new(
            &what,
            "meta/info.json: total_episodes",
            format!("{total}, but data/ has {}", out.len()),
        ));
    }
    Ok(out)
}
