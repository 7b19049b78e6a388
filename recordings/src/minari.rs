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
use sim::{ACT_DIM, AdroitModel, OBS_DIM};

use crate::episode::Episode;
use crate::error::DatasetError;
use crate::tabular::{EpisodeArrays, StagedDir, batch, fixed_f32, fixed_f64, state_columns, write_parquet};

/// The Minari version whose layout this writes (recorded as the dataset's `minari_version`).
pub const MINARI_VERSION: &str = "0.5.4";
/// The Gymnasium-Robotics environment the episodes are of.
pub const ENV_ID: &str = "AdroitHandRelocate-v1";
/// Its entry point.
pub const ENV_ENTRY_POINT: &str = "gymnasium_robotics.envs.adroit_hand.adroit_relocate:AdroitHandRelocateEnv";

/// How our episodes differ from `AdroitHandRelocate-v1`'s, said in every dataset's description.
pub const KNOWN_DIFFERENCES: &str = "Recorded with dexrec on mj_envs relocate-v0 semantics (MuJoCo 3.17): \
the same 39-d observation and 30-d action as AdroitHandRelocate-v1, but the reward is relocate-v0's \
(v1 has a sign bug in its palm-to-target term: it adds the distance where v0 subtracts it), so rewards \
here differ from v1's for the same states; an episode ends when the demonstrator stops (no fixed \
200-step horizon), and its last step is marked truncated; terminations are never set, as in v1.";

/// What describes the dataset.
#[derive(Debug, Clone)]
pub struct MinariOptions {
    /// The dataset id, `(namespace/)name-v<version>`.
    pub dataset_id: String,
    /// Who made it.
    pub author: String,
    /// One line on what it holds (the known differences are appended).
    pub description: String,
}

impl Default for MinariOptions {
    fn default() -> Self {
        MinariOptions {
            dataset_id: "dexrec/relocate/human-v0".into(),
            author: "dexrec".into(),
            description: "Relocate demonstrations recorded with dexrec.".into(),
        }
    }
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

fn env_spec_json() -> String {
    serde_json::json!({
        "id": ENV_ID,
        "entry_point": ENV_ENTRY_POINT,
        "reward_threshold": null,
        "nondeterministic": false,
        "max_episode_steps": sim::HORIZON,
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
fn infos(a: &EpisodeArrays) -> ArrayRef {
    let (fields, arrays): (Vec<Field>, Vec<ArrayRef>) = state_columns(&a.states)
        .into_iter()
        .map(|(name, width, arr)| {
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
    model: &AdroitModel,
    episodes: &[(String, Episode)],
    dest: &Path,
    opts: &MinariOptions,
) -> Result<MinariSummary, DatasetError> {
    if episodes.is_empty() {
        return Err(DatasetError::new(dest.display().to_string(), "episodes", "none given"));
    }
    let stage = StagedDir::new(dest)?;
    let mut total_steps = 0;
    for (i, (name, ep)) in episodes.iter().enumerate() {
        let a = EpisodeArrays::of(model, ep, name)?;
        let n = a.len();
        total_steps += n;
        let mut actions = a.actions.clone();
        actions.push([0.0; ACT_DIM]);
        let pad = |v: &[f64]| Float64Array::from(v.iter().copied().chain([0.0]).collect::<Vec<_>>());
        let flags = |last: bool| {
            Arc::new(BooleanArray::from((0..=n).map(|k| last && k + 1 == n).collect::<Vec<bool>>())) as ArrayRef
        };
        let columns: Vec<(&str, ArrayRef)> = vec![
            ("observations", fixed_f64::<OBS_DIM>(a.observations.iter().copied())),
            ("actions", fixed_f32::<ACT_DIM>(actions)),
            ("rewards", Arc::new(pad(&a.rewards))),
            ("terminations", flags(false)),
            ("truncations", flags(true)),
            ("infos", infos(&a)),
        ];
        write_parquet(&stage.path(&format!("data/{i}/part-0.parquet"))?, &batch(columns)?, &[])?;
        stage.write_json(&format!("data/{i}/metadata.json"), &serde_json::json!({"id": i, "total_steps": n}))?;
    }
    let description = format!("{} {KNOWN_DIFFERENCES}", opts.description.trim());
    let metadata = serde_json::json!({
        "total_episodes": episodes.len(),
        "total_steps": total_steps,
        "data_format": "parquet",
        "jpeg_encoding": false,
        "observation_space": box_space("float64", OBS_DIM, "-Infinity", "Infinity"),
        "action_space": box_space("float32", ACT_DIM, "-1.0", "1.0"),
        "env_spec": env_spec_json(),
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
