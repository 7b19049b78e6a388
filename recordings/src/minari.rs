//! Minari datasets (the Farama Foundation's successor of D4RL, which hosts the DAPG paper's
//! relocate datasets as `AdroitHandRelocate-v1`): [`write_minari`] writes our episodes as one.
//!
//! Layout: Minari's Arrow storage in its Parquet variant (`"data_format": "parquet"`, Minari ≥
//! 0.5), chosen over HDF5 because it is the same columnar layout the LeRobot export writes, with
//! the same writer (arrow-rs Parquet), compressed, and needs no HDF5 library. A dataset
//! directory `D` holds `D/data/metadata.json` and per episode `D/data/<i>/part-0.parquet` (one
//! row group; what `ds.write_dataset(partitioning=["episode_id"])` writes) plus
//! `D/data/<i>/metadata.json` (`{"id", "total_steps"}`). Each episode has N + 1 rows:
//! `observations` (float64 × 39), `actions` (float32 × 30, padded with a zero row), `rewards`,
//! `terminations`, `truncations` (padded), and `infos` — a struct of the state before each step
//! and after the last: `qpos`, `qvel` (36), `hand_qpos` (30), `obj_pos`, `target_pos`,
//! `palm_pos` (3), each with its `shape` in the field metadata as Minari's decoder wants. (Minari
//! 0.5.4 cannot decode nested or scalar infos in this storage, so the state is flat.)
//!
//! `minari.load_dataset(id)` reads it when `MINARI_DATASETS_PATH` is the directory above `D`'s
//! id path (`<root>/dexrec/relocate/human-v0`), and `minari.MinariDataset("D/data")` reads it
//! anywhere.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, BooleanArray, Float64Array, StructArray};
use arrow_schema::{Field, Fields};
use serde::Serialize;
use sim::TaskModel;
use sim::{ACT_DIM, OBS_DIM, Task};

use crate::episode::Episode;
use crate::error::DatasetError;
use crate::tabular::{StagedDir, TaskArrays, batch, fixed_f32_slices, fixed_f64_slices, write_parquet};

/// The Minari version whose layout this writes (recorded as the dataset's `minari_version`).
pub const MINARI_VERSION: &str = "0.5.4";
/// The Gymnasium-Robotics environment relocate episodes are of (each task's is its
/// [`TaskSpec::v1_env_id`](sim::TaskSpec)).
pub const ENV_ID: &str = "AdroitHandRelocate-v1";
/// Its entry point.
pub const ENV_ENTRY_POINT: &str = "gymnasium_robotics.envs.adroit_hand.adroit_relocate:AdroitHandRelocateEnv";

/// How our relocate episodes differ from `AdroitHandRelocate-v1`'s, said in every relocate
/// dataset's description (each task's is [`known_differences`]).
pub const KNOWN_DIFFERENCES: &str = "Recorded with dexrec on mj_envs relocate-v0 semantics (MuJoCo 3.17): \
the same 39-d observation and 30-d action as AdroitHandRelocate-v1, but the reward is relocate-v0's \
(v1 has a sign bug in its palm-to-target term: it adds the distance where v0 subtracts it), so rewards \
here differ from v1's for the same states; an episode ends when the demonstrator stops (no fixed \
200-step horizon), and its last step is marked truncated; terminations are never set, as in v1.";

/// How door episodes differ from `AdroitHandDoor-v1`'s.
pub const DOOR_DIFFERENCES: &str = "Recorded with dexrec on mj_envs door-v0 semantics (MuJoCo 3.17): \
the same 39-d observation and 28-d action as AdroitHandDoor-v1 and the same reset (the door frame's \
body_pos drawn from x [-0.3, -0.2], y [0.25, 0.35], z [0.252, 0.35]), but the reward is door-v0's \
(v1 has a sign bug in its palm-to-handle term: it adds 0.1 x the distance where v0 subtracts it), so \
rewards here differ from v1's for the same states; the goal (door hinge >= 1.35) is v0's goal_achieved, \
v1's info success; an episode ends when the demonstrator stops or at door-v0's 200-step horizon, and \
its last step is marked truncated; terminations are never set, as in v0 and v1.";

/// How hammer episodes differ from `AdroitHandHammer-v1`'s.
pub const HAMMER_DIFFERENCES: &str = "Recorded with dexrec on mj_envs hammer-v0 semantics (MuJoCo 3.17): \
the same 46-d observation and 26-d action as AdroitHandHammer-v1 and the same reset (the nail board's \
body_pos z drawn from [0.1, 0.25]), but the reward is hammer-v0's (v1 has a sign bug in its \
palm-to-hammer term: it adds 0.1 x the distance where v0 subtracts it), so rewards here differ from \
v1's for the same states; the goal (nail within 0.01 of its goal) is v0's goal_achieved, v1's info \
success; an episode ends when the demonstrator stops or at hammer-v0's 200-step horizon, and its last \
step is marked truncated; terminations are never set, as in v0 and v1.";

/// How pen episodes differ from `AdroitHandPen-v1`'s.
pub const PEN_DIFFERENCES: &str = "Recorded with dexrec on mj_envs pen-v0 semantics (MuJoCo 3.17): \
the same 45-d observation, 24-d action, reward (with its -5 when the pen is below z 0.075) and reset \
(the target's euler x and y drawn from [-1, 1]) as AdroitHandPen-v1, but pen-v0 ends an episode when \
the pen drops (z < 0.075) where v1 never terminates and keeps going, and pen-v0's horizon is 100 steps \
where v1 registers 200 (the env_spec here says 100); the last step of every episode is marked \
truncated. The goal (position error < 0.075 and axis alignment > 0.95) is v0's goal_achieved, v1's \
info success.";

/// The Gymnasium-Robotics 1.4.2 entry point of `task`'s v1 env.
pub fn env_entry_point(task: Task) -> &'static str {
    match task {
        Task::Relocate => ENV_ENTRY_POINT,
        Task::Door => "gymnasium_robotics.envs.adroit_hand.adroit_door:AdroitHandDoorEnv",
        Task::Hammer => "gymnasium_robotics.envs.adroit_hand.adroit_hammer:AdroitHandHammerEnv",
        Task::Pen => "gymnasium_robotics.envs.adroit_hand.adroit_pen:AdroitHandPenEnv",
    }
}

/// How `task`'s episodes differ from its v1 env's (reward, observation, reset, termination,
/// horizon), said in the dataset's description.
pub fn known_differences(task: Task) -> &'static str {
    match task {
        Task::Relocate => KNOWN_DIFFERENCES,
        Task::Door => DOOR_DIFFERENCES,
        Task::Hammer => HAMMER_DIFFERENCES,
        Task::Pen => PEN_DIFFERENCES,
    }
}

/// What describes the dataset.
#[derive(Debug, Clone)]
pub struct MinariOptions {
    /// The task every episode is of (its env id, spaces and known differences).
    pub task: Task,
    /// The dataset id, `(namespace/)name-v<version>`.
    pub dataset_id: String,
    /// Who made it.
    pub author: String,
    /// One line on what it holds (the known differences are appended).
    pub description: String,
}

impl Default for MinariOptions {
    fn default() -> Self {
        MinariOptions::for_task(Task::Relocate)
    }
}

impl MinariOptions {
    /// The defaults for `task`: dataset id `dexrec/<task>/human-v0`.
    pub fn for_task(task: Task) -> Self {
        let name = task.name();
        let mut title = name.to_string();
        if let Some(first) = title.get_mut(..1) {
            first.make_ascii_uppercase();
        }
        MinariOptions {
            task,
            dataset_id: default_dataset_id(task),
            author: "dexrec".into(),
            description: format!("{title} demonstrations recorded with dexrec."),
        }
    }
}

/// `dexrec/<task>/human-v0`.
pub fn default_dataset_id(task: Task) -> String {
    format!("dexrec/{}/human-v0", task.name())
}

/// What was written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MinariSummary {
    /// The dataset directory.
    pub path: String,
    /// Its id.
    pub dataset_id: String,
    /// Episodes.
    pub episodes: usize,
    /// Steps (transitions) in all.
    pub steps: usize,
}

fn box_space(dtype: &str, n: usize, low: &str, high: &str) -> String {
    let fill = |v: &str| vec![v; n].join(", ");
    format!(
        "{{\"type\": \"Box\", \"dtype\": \"{dtype}\", \"shape\": [{n}], \"low\": [{}], \"high\": [{}]}}",
        fill(low),
        fill(high)
    )
}

/// The env spec Minari stores: `task`'s v1 env, with the v0 horizon the episodes were recorded
/// under (so `recover_environment` truncates where v0 did; only pen's differs from v1's 200).
fn env_spec_json(task: Task) -> String {
    let spec = task.spec();
    serde_json::json!({
        "id": spec.v1_env_id,
        "entry_point": env_entry_point(task),
        "reward_threshold": null,
        "nondeterministic": false,
        "max_episode_steps": spec.horizon,
        "order_enforce": true,
        "disable_env_checker": false,
        "kwargs": {},
        "additional_wrappers": [],
        "vector_entry_point": null
    })
    .to_string()
}

/// The `infos` column: the state fields, flat, each with its row width as the `shape` Minari's
/// decoder reads.
fn infos(a: &TaskArrays) -> ArrayRef {
    let (fields, arrays): (Vec<Field>, Vec<ArrayRef>) = a
        .states
        .iter()
        .map(|(name, width, values)| {
            let arr = fixed_f64_slices(values.chunks((*width).max(1)), *width);
            let field = Field::new(name, arr.data_type().clone(), true)
                .with_metadata(HashMap::from([("shape".to_string(), width.to_string())]));
            (field, arr)
        })
        .unzip();
    Arc::new(StructArray::new(Fields::from(fields), arrays, None))
}

/// Writes `episodes` (named for errors) as a Minari dataset at `dest` (which must not exist;
/// written whole or not at all).
pub fn write_minari(
    model: &TaskModel,
    episodes: &[(String, Episode)],
    dest: &Path,
    opts: &MinariOptions,
) -> Result<MinariSummary, DatasetError> {
    if episodes.is_empty() {
        return Err(DatasetError::new(dest.display().to_string(), "episodes", "none given"));
    }
    let arrays: Vec<(String, TaskArrays)> = episodes
        .iter()
        .map(|(name, ep)| Ok((name.clone(), TaskArrays::of_episode(model, ep, name)?)))
        .collect::<Result<_, DatasetError>>()?;
    write_minari_arrays(&arrays, dest, opts)
}

/// Writes episodes of `opts.task` already as arrays (named for errors) as a Minari dataset at
/// `dest` (which must not exist; written whole or not at all). Every episode must be of that
/// task, with its sizes.
pub fn write_minari_arrays(
    episodes: &[(String, TaskArrays)],
    dest: &Path,
    opts: &MinariOptions,
) -> Result<MinariSummary, DatasetError> {
    let what = dest.display().to_string();
    let task = crate::tabular::common_task(&what, episodes.iter().map(|(n, a)| (n.as_str(), a.task)))?;
    if task != opts.task {
        return Err(DatasetError::new(&what, "task", format!("the episodes are {task} episodes, not {}", opts.task)));
    }
    for (name, a) in episodes {
        a.validate(name)?;
    }
    let stage = StagedDir::new(dest)?;
    let mut total_steps = 0;
    for (i, (_, a)) in episodes.iter().enumerate() {
        let n = a.len();
        total_steps += n;
        let act_dim = opts.task.spec().act_dim;
        let zeros = vec![0.0; act_dim];
        let actions = a.actions.iter().map(Vec::as_slice).chain([zeros.as_slice()]);
        let pad = |v: &[f64]| Float64Array::from(v.iter().copied().chain([0.0]).collect::<Vec<_>>());
        let flags = |last: bool| {
            Arc::new(BooleanArray::from((0..=n).map(|k| last && k + 1 == n).collect::<Vec<bool>>())) as ArrayRef
        };
        let obs_dim = opts.task.spec().obs_dim;
        let columns: Vec<(&str, ArrayRef)> = vec![
            ("observations", fixed_f64_slices(a.observations.iter().map(Vec::as_slice), obs_dim)),
            ("actions", fixed_f32_slices(actions, act_dim)),
            ("rewards", Arc::new(pad(&a.rewards))),
            ("terminations", flags(false)),
            ("truncations", flags(true)),
            ("infos", infos(a)),
        ];
        write_parquet(&stage.path(&format!("data/{i}/part-0.parquet"))?, &batch(columns)?, &[])?;
        stage.write_json(&format!("data/{i}/metadata.json"), &serde_json::json!({"id": i, "total_steps": n}))?;
    }
    let spec = opts.task.spec();
    let description = format!("{} {}", opts.description.trim(), known_differences(opts.task));
    let metadata = serde_json::json!({
        "total_episodes": episodes.len(),
        "total_steps": total_steps,
        "data_format": "parquet",
        "jpeg_encoding": false,
        "observation_space": box_space("float64", spec.obs_dim, "-Infinity", "Infinity"),
        "action_space": box_space("float32", spec.act_dim, "-1.0", "1.0"),
        "env_spec": env_spec_json(opts.task),
        "dataset_id": opts.dataset_id,
        "minari_version": MINARI_VERSION,
        "author": [opts.author],
        "algorithm_name": "human teleoperation (LeapMotion via dexrec)",
        "code_permalink": "https://github.com/dexrec/dexrec",
        "description": description,
        "requirements": ["gymnasium-robotics>=1.2.0"],
    });
    stage.write_json("data/metadata.json", &metadata)?;
    let path = stage.commit()?;
    Ok(MinariSummary {
        path: path.display().to_string(),
        dataset_id: opts.dataset_id.clone(),
        episodes: episodes.len(),
        steps: total_steps,
    })
}

/// Reads a Minari dataset (`D` with `D/data/metadata.json`, or `D/data` itself) in Arrow or
/// Parquet storage, one episode named `episode <id>` each: the first N observations, the N
/// actions and rewards, and the state of every row from `infos` (`qpos`, `qvel`, `obj_pos`,
/// `target_pos`; `hand_qpos` and `palm_pos` are derived when absent). Everything is checked
/// (shapes, lengths, finite values) before anything is returned; errors name the episode and
/// field. HDF5 storage is refused with how to convert it.
pub fn read_minari(dir: &Path) -> Result<Vec<crate::ImportedEpisode>, DatasetError> {
    let data = if dir.join("data/metadata.json").exists() { dir.join("data") } else { dir.to_path_buf() };
    let what = dir.display().to_string();
    let meta_path = data.join("metadata.json");
    let text = std::fs::read_to_string(&meta_path)
        .map_err(|e| DatasetError::new(&what, "data/metadata.json", format!("{e}: not a Minari dataset directory")))?;
    let meta: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| DatasetError::new(&what, "data/metadata.json", format!("not JSON: {e}")))?;
    let format = meta["data_format"].as_str().unwrap_or("hdf5");
    if format != "arrow" && format != "parquet" {
        return Err(DatasetError::new(
            &what,
            "data_format",
            format!(
                "`{format}` storage is not read here (it needs the HDF5 library); convert it with minari: \
                 `minari.create_dataset_from_buffers(..., data_format=\"arrow\")` from its episodes"
            ),
        ));
    }
    let episodes = meta["total_episodes"]
        .as_u64()
        .ok_or_else(|| DatasetError::new(&what, "data/metadata.json: total_episodes", "missing"))?;
    let mut out = Vec::with_capacity(episodes as usize);
    for id in 0..episodes {
        let name = format!("episode {id}");
        let ep_dir = data.join(id.to_string());
        let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(&ep_dir)
            .map_err(|e| DatasetError::new(&what, format!("{name}: data/{id}/"), e.to_string()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("parquet" | "arrow" | "feather")))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(DatasetError::new(&what, format!("{name}: data/{id}/"), "no episode file"));
        }
        let at = format!("{what}: {name}");
        let t = crate::tabular::Table::read(&files, &at)?;
        let obs = t.rows_of("observations", OBS_DIM, &at)?;
        let act = t.rows_of("actions", ACT_DIM, &at)?;
        let rew = t.rows_of("rewards", 1, &at)?;
        let n = obs.len().checked_sub(1).filter(|n| *n > 0).ok_or_else(|| {
            DatasetError::new(&at, "observations", format!("{} rows: an episode has N + 1 ≥ 2", obs.len()))
        })?;
        if act.len() != n + 1 || rew.len() != n + 1 {
            return Err(DatasetError::new(
                &at,
                "actions/rewards",
                format!("{} and {} rows, expected {} (N + 1, padded)", act.len(), rew.len(), n + 1),
            ));
        }
        let need = |field: &str, width: usize| -> Result<Vec<Vec<f64>>, DatasetError> {
            t.rows_of(&format!("infos.{field}"), width, &at).map_err(|e| {
                DatasetError::new(
                    &at,
                    e.field,
                    format!(
                        "{}: the simulator state (infos qpos, qvel, obj_pos, target_pos) is needed to import",
                        e.reason
                    ),
                )
            })
        };
        let (qpos, qvel) = (need("qpos", sim::NQ)?, need("qvel", sim::NQ)?);
        let (obj, target) = (need("obj_pos", 3)?, need("target_pos", 3)?);
        let palm = if t.has("infos.palm_pos") { Some(need("palm_pos", 3)?) } else { None };
        let three = |v: &[f64]| -> [f64; 3] { [v[0], v[1], v[2]] };
        let states: Vec<sim::EnvState> = (0..=n)
            .map(|r| sim::EnvState {
                hand_qpos: qpos[r][..ACT_DIM].to_vec(),
                obj_pos: three(&obj[r]),
                target_pos: three(&target[r]),
                palm_pos: match &palm {
                    Some(p) => three(&p[r]),
                    None => std::array::from_fn(|k| obs[r][30 + k] + obj[r][k]),
                },
                qpos: qpos[r].clone(),
                qvel: qvel[r].clone(),
            })
            .collect();
        let states: Vec<crate::StepState> = states.into_iter().map(crate::StepState::Relocate).collect();
        let init_state = states[0].clone();
        let demo = crate::DapgDemo {
            observations: obs[..n].iter().map(|o| o[..OBS_DIM].to_vec()).collect(),
            actions: act[..n].iter().map(|a| a[..ACT_DIM].to_vec()).collect(),
            rewards: rew[..n].iter().map(|r| r[0]).collect(),
            init_state,
        };
        demo.validate(&name).map_err(|e| DatasetError::new(&what, &name, e.to_string()))?;
        out.push((name, demo, Some(states)));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_task_names_its_v1_env_and_how_v0_differs() {
        for task in Task::ALL {
            let spec = task.spec();
            let env: serde_json::Value = serde_json::from_str(&env_spec_json(task)).unwrap();
            assert_eq!(env["id"], spec.v1_env_id);
            let class = spec.v1_env_id.trim_end_matches("-v1").to_string() + "Env";
            assert_eq!(
                env["entry_point"],
                format!("gymnasium_robotics.envs.adroit_hand.adroit_{}:{class}", task.name())
            );
            assert_eq!(env["max_episode_steps"], spec.horizon);
            let d = known_differences(task);
            assert!(d.contains(spec.env_id) && d.contains(spec.v1_env_id), "{task}: {d}");
            let dims = format!("{}-d observation and {}-d action", spec.obs_dim, spec.act_dim);
            assert!(
                d.contains(&dims) || d.contains(&format!("{}-d observation, {}-d action", spec.obs_dim, spec.act_dim)),
                "{task}: {d}"
            );
            assert_eq!(MinariOptions::for_task(task).dataset_id, format!("dexrec/{}/human-v0", task.name()));
        }
        // The v0/v1 differences that change the data.
        assert!(known_differences(Task::Door).contains("sign bug"));
        assert!(known_differences(Task::Hammer).contains("sign bug"));
        let pen = known_differences(Task::Pen);
        assert!(pen.contains("pen drops") && pen.contains("never terminates") && pen.contains("100"), "{pen}");
        assert_eq!(MinariOptions::default().dataset_id, "dexrec/relocate/human-v0");
        assert!(env_spec_json(Task::Pen).contains("\"max_episode_steps\":100"));
    }
}
