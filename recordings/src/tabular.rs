//! Episodes as the arrays dataset formats hold, and the Parquet files they are written to.
//!
//! [`EpisodeArrays`] turns an [`Episode`] into per-step arrays with the `N + 1` observations
//! (and states) the Gymnasium convention wants: the observation and state before each of the N
//! steps, then the one after the last (from the end record's `final_state`, or, for an episode
//! cut short, by replaying its last action from its last state). [`write_parquet`] writes one
//! Arrow record batch as a Parquet file (snappy, one row group), the layout `pyarrow`,
//! `datasets` and Minari read; [`fixed_f64`] and friends build its vector columns.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{Array, ArrayRef, FixedSizeListArray, Float32Array, Float64Array, RecordBatch};
use arrow_schema::{DataType, Field};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use sim::{ACT_DIM, AdroitModel, EnvState, NQ, OBS_DIM, RelocateEnv, Task, TaskEnv, TaskEnvState, TaskModel};

use crate::episode::Episode;
use crate::error::DatasetError;
use crate::step_state::StepStateExt;

/// One episode as arrays: N steps, N + 1 observations and states.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeArrays {
    /// Observations before each step, then after the last (N + 1).
    pub observations: Vec<[f64; OBS_DIM]>,
    /// Actions (N), as recorded (clipped to [−1, 1] by the env).
    pub actions: Vec<[f64; ACT_DIM]>,
    /// Rewards (N).
    pub rewards: Vec<f64>,
    /// The goal held after the step (N).
    pub goal_achieved: Vec<bool>,
    /// States before each step, then after the last (N + 1).
    pub states: Vec<EnvState>,
    /// Seconds since the first step, from the recorded host times (N).
    pub timestamps_s: Vec<f64>,
}

impl EpisodeArrays {
    /// The arrays of `ep`; `what` names it in errors.
    pub fn of(model: &AdroitModel, ep: &Episode, what: &str) -> Result<Self, DatasetError> {
        let first = ep.steps.first().ok_or_else(|| DatasetError::new(what, "steps", "the episode has no steps"))?;
        let n = ep.steps.len();
        let mut a = EpisodeArrays {
            observations: Vec::with_capacity(n + 1),
            actions: Vec::with_capacity(n),
            rewards: Vec::with_capacity(n),
            goal_achieved: Vec::with_capacity(n),
            states: Vec::with_capacity(n + 1),
            timestamps_s: Vec::with_capacity(n),
        };
        for s in &ep.steps {
            let at = |field: &str| format!("steps[{}].{field}", s.step);
            let obs: [f64; OBS_DIM] = s.obs.as_slice().try_into().map_err(|_| {
                DatasetError::new(what, at("obs"), format!("{} values, expected {OBS_DIM}", s.obs.len()))
            })?;
            let act: [f64; ACT_DIM] = s.action.as_slice().try_into().map_err(|_| {
                DatasetError::new(what, at("action"), format!("{} values, expected {ACT_DIM}", s.action.len()))
            })?;
            a.observations.push(obs);
            a.actions.push(act);
            a.rewards.push(s.reward);
            a.goal_achieved.push(s.goal_achieved);
            let state = s.state.as_relocate().ok_or_else(|| {
                DatasetError::new(what, at("state"), format!("a {} episode: datasets hold relocate ones", s.task()))
            })?;
            a.states.push(state.clone());
            a.timestamps_s.push((s.host_time_us - first.host_time_us) as f64 / 1e6);
        }
        let mut env = RelocateEnv::new(model);
        let last_state = match ep.end.as_ref().and_then(|e| e.final_state.as_ref()?.as_relocate().cloned()) {
            Some(s) => s,
            None => {
                // Cut short: the state after the last step, by replaying its action.
                env.set_env_state(&a.states[n - 1])
                    .map_err(|e| DatasetError::new(what, "steps[last].state", e.to_string()))?;
                env.step(&sim::Action(a.actions[n - 1]))
                    .map_err(|e| DatasetError::new(what, "steps[last].action", e.to_string()))?;
                env.env_state()
            }
        };
        env.set_env_state(&last_state).map_err(|e| DatasetError::new(what, "end.final_state", e.to_string()))?;
        a.observations.push(env.observation().0);
        a.states.push(last_state);
        Ok(a)
    }

    /// Steps (N).
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether there are no steps.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

/// The one task of `episodes` (each named, with its task), which a dataset is of: `dest` names
/// the dataset in errors. Episodes of two tasks are refused, naming both and an episode of
/// each.
pub fn common_task<'a>(dest: &str, episodes: impl IntoIterator<Item = (&'a str, Task)>) -> Result<Task, DatasetError> {
    let mut first: Option<(&str, Task)> = None;
    for (name, task) in episodes {
        match first {
            None => first = Some((name, task)),
            Some((first_name, t)) if t != task => {
                return Err(DatasetError::new(
                    dest,
                    "episodes",
                    format!(
                        "{first_name} is a {t} episode but {name} is a {task} episode: a dataset holds one \
                         task, export each task's episodes on their own"
                    ),
                ));
            }
            Some(_) => {}
        }
    }
    first.map(|(_, t)| t).ok_or_else(|| DatasetError::new(dest, "episodes", "none given"))
}

/// One episode of any task as the rows a dataset holds, sized by the task: N steps, N + 1
/// observations and states. The state is a list of named fields (relocate's [`EnvState`]
/// fields, a door state's `qpos`, `qvel`, `door_body_pos`, …), each N + 1 rows of its width.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskArrays {
    /// The task.
    pub task: Task,
    /// Observations before each step, then after the last (N + 1 rows of `obs_dim`).
    pub observations: Vec<Vec<f64>>,
    /// Actions (N rows of `act_dim`).
    pub actions: Vec<Vec<f64>>,
    /// Rewards (N).
    pub rewards: Vec<f64>,
    /// The goal held after the step (N).
    pub goal_achieved: Vec<bool>,
    /// Seconds since the first step (N).
    pub timestamps_s: Vec<f64>,
    /// State fields (at least `qpos` and `qvel`): name, width, N + 1 rows of that width, row-major.
    pub states: Vec<(String, usize, Vec<f64>)>,
}

impl TaskArrays {
    /// Steps (N).
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether there are no steps.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Checks every row against the task's sizes; `what` names the episode in errors.
    pub fn validate(&self, what: &str) -> Result<(), DatasetError> {
        let spec = self.task.spec();
        let n = self.len();
        if n == 0 {
            return Err(DatasetError::new(what, "steps", "the episode has no steps"));
        }
        let rows = |field: &str, rows: &[Vec<f64>], count: usize, width: usize| -> Result<(), DatasetError> {
            if rows.len() != count {
                return Err(DatasetError::new(what, field, format!("{} rows, expected {count}", rows.len())));
            }
            match rows.iter().position(|r| r.len() != width) {
                Some(i) => Err(DatasetError::new(
                    what,
                    format!("{field}[{i}]"),
                    format!("{} values, a {} episode has {width}", rows[i].len(), self.task),
                )),
                None => Ok(()),
            }
        };
        rows("observations", &self.observations, n + 1, spec.obs_dim)?;
        rows("actions", &self.actions, n, spec.act_dim)?;
        if self.rewards.len() != n || self.goal_achieved.len() != n || self.timestamps_s.len() != n {
            return Err(DatasetError::new(
                what,
                "rewards",
                format!(
                    "{} rewards, {} goal flags and {} timestamps for {n} steps",
                    self.rewards.len(),
                    self.goal_achieved.len(),
                    self.timestamps_s.len()
                ),
            ));
        }
        for (name, width) in [("qpos", spec.nq), ("qvel", spec.nv)] {
            if self.state(name).map(|(w, _)| w) != Some(width) {
                return Err(DatasetError::new(what, format!("states.{name}"), format!("missing, or not {width} wide")));
            }
        }
        for (name, width, values) in &self.states {
            if values.len() != (n + 1) * width {
                return Err(DatasetError::new(
                    what,
                    format!("states.{name}"),
                    format!("{} values, expected {} ({} rows of {width})", values.len(), (n + 1) * width, n + 1),
                ));
            }
        }
        Ok(())
    }
}

impl TaskArrays {
    /// State field `name`: its width and rows.
    pub fn state(&self, name: &str) -> Option<(usize, &[f64])> {
        self.states.iter().find(|(n, _, _)| n == name).map(|(_, w, v)| (*w, v.as_slice()))
    }
}

impl TaskArrays {
    /// The arrays of `ep`, an episode of `model`'s task; `what` names it in errors. Relocate
    /// episodes go through [`EpisodeArrays::of`] (the same rows as before); the others take the
    /// observation after the last step from the end record's `final_state` in their own env, or,
    /// for an episode cut short, by replaying its last action from its last state.
    pub fn of_episode(model: &TaskModel, ep: &Episode, what: &str) -> Result<Self, DatasetError> {
        let task = model.task();
        if ep.meta.task != task {
            return Err(DatasetError::new(
                what,
                "meta.task",
                format!("a {} episode, where a {task} dataset is being written", ep.meta.task),
            ));
        }
        if task == Task::Relocate {
            let relocate = AdroitModel::from_task_model(model.clone())
                .map_err(|e| DatasetError::new(what, "meta.task", e.to_string()))?;
            return Ok(TaskArrays::from(&EpisodeArrays::of(&relocate, ep, what)?));
        }
        let spec = task.spec();
        let first = ep.steps.first().ok_or_else(|| DatasetError::new(what, "steps", "the episode has no steps"))?;
        let n = ep.steps.len();
        let mut observations = Vec::with_capacity(n + 1);
        let mut actions = Vec::with_capacity(n);
        let mut states: Vec<TaskEnvState> = Vec::with_capacity(n + 1);
        let (mut rewards, mut goal_achieved, mut timestamps_s) = (Vec::new(), Vec::new(), Vec::new());
        for s in &ep.steps {
            let at = |field: &str| format!("steps[{}].{field}", s.step);
            for (field, row, width) in [("obs", &s.obs, spec.obs_dim), ("action", &s.action, spec.act_dim)] {
                if row.len() != width {
                    return Err(DatasetError::new(
                        what,
                        at(field),
                        format!("{} values, expected {width} for {task}", row.len()),
                    ));
                }
            }
            if s.state.task() != task {
                return Err(DatasetError::new(
                    what,
                    at("state"),
                    format!("a {} state in a {task} episode", s.state.task()),
                ));
            }
            observations.push(s.obs.clone());
            actions.push(s.action.clone());
            rewards.push(s.reward);
            goal_achieved.push(s.goal_achieved);
            states.push(s.state.clone());
            timestamps_s.push((s.host_time_us - first.host_time_us) as f64 / 1e6);
        }
        let mut env = TaskEnv::new(model);
        let last_state = match ep.end.as_ref().and_then(|e| e.final_state.clone()) {
            Some(s) if s.task() == task => s,
            _ => {
                env.set_env_state(&states[n - 1])
                    .map_err(|e| DatasetError::new(what, "steps[last].state", e.to_string()))?;
                env.step(&actions[n - 1]).map_err(|e| DatasetError::new(what, "steps[last].action", e.to_string()))?;
                env.env_state()
            }
        };
        env.set_env_state(&last_state).map_err(|e| DatasetError::new(what, "end.final_state", e.to_string()))?;
        observations.push(env.observation());
        states.push(last_state);
        Ok(TaskArrays {
            task,
            observations,
            actions,
            rewards,
            goal_achieved,
            timestamps_s,
            states: task_state_fields(&states),
        })
    }
}

/// A door, hammer or pen state's fields as (name, width, rows), in `get_env_state`'s key order
/// (hammer's `target_pos` is the nail head's site, which an env state always has).
fn task_state_fields(states: &[TaskEnvState]) -> Vec<(String, usize, Vec<f64>)> {
    let mut fields: Vec<(String, usize, Vec<f64>)> = Vec::new();
    let mut push = |name: &str, row: &[f64]| match fields.iter_mut().find(|f| f.0 == name) {
        Some(f) => f.2.extend_from_slice(row),
        None => fields.push((name.to_string(), row.len(), row.to_vec())),
    };
    for s in states {
        match s {
            TaskEnvState::Relocate(r) => {
                push("qpos", &r.qpos);
                push("qvel", &r.qvel);
            }
            TaskEnvState::Door(d) => {
                push("qpos", &d.qpos);
                push("qvel", &d.qvel);
                push("door_body_pos", &d.door_body_pos);
            }
            TaskEnvState::Hammer(h) => {
                push("qpos", &h.qpos);
                push("qvel", &h.qvel);
                push("board_pos", &h.board_pos);
                push("target_pos", &h.target_pos.unwrap_or([f64::NAN; 3]));
            }
            TaskEnvState::Pen(p) => {
                push("qpos", &p.qpos);
                push("qvel", &p.qvel);
                push("desired_orien", &p.desired_orien);
            }
        }
    }
    fields
}

impl From<&EpisodeArrays> for TaskArrays {
    fn from(a: &EpisodeArrays) -> Self {
        TaskArrays {
            task: Task::Relocate,
            observations: a.observations.iter().map(|o| o.to_vec()).collect(),
            actions: a.actions.iter().map(|o| o.to_vec()).collect(),
            rewards: a.rewards.clone(),
            goal_achieved: a.goal_achieved.clone(),
            timestamps_s: a.timestamps_s.clone(),
            states: relocate_state_fields(&a.states),
        }
    }
}

/// Every [`EnvState`] field as (name, width, rows), in [`state_columns`]' order.
fn relocate_state_fields(states: &[EnvState]) -> Vec<(String, usize, Vec<f64>)> {
    let flat = |f: &dyn Fn(&EnvState) -> Vec<f64>| -> Vec<f64> { states.iter().flat_map(f).collect() };
    vec![
        ("qpos".into(), NQ, flat(&|s| s.qpos.clone())),
        ("qvel".into(), NQ, flat(&|s| s.qvel.clone())),
        ("hand_qpos".into(), ACT_DIM, flat(&|s| s.hand_qpos.clone())),
        ("obj_pos".into(), 3, flat(&|s| s.obj_pos.to_vec())),
        ("target_pos".into(), 3, flat(&|s| s.target_pos.to_vec())),
        ("palm_pos".into(), 3, flat(&|s| s.palm_pos.to_vec())),
    ]
}

/// A column of fixed-size `f32` vectors from slices of length `n`, rounded from f64.
pub fn fixed_f32_slices<'a>(rows: impl IntoIterator<Item = &'a [f64]>, n: usize) -> ArrayRef {
    let values: Vec<f32> = rows.into_iter().flat_map(|r| r.iter().map(|v| *v as f32)).collect();
    fixed(Arc::new(Float32Array::from(values)), DataType::Float32, n)
}

/// A column of fixed-size `f64` vectors (Arrow `fixed_size_list<double>[N]`).
pub fn fixed_f64<const N: usize>(rows: impl IntoIterator<Item = [f64; N]>) -> ArrayRef {
    let values: Vec<f64> = rows.into_iter().flatten().collect();
    fixed(Arc::new(Float64Array::from(values)), DataType::Float64, N)
}

/// A column of fixed-size `f32` vectors (Arrow `fixed_size_list<float>[N]`), rounded from f64.
pub fn fixed_f32<const N: usize>(rows: impl IntoIterator<Item = [f64; N]>) -> ArrayRef {
    let values: Vec<f32> = rows.into_iter().flatten().map(|v| v as f32).collect();
    fixed(Arc::new(Float32Array::from(values)), DataType::Float32, N)
}

/// A column of fixed-size `f64` vectors from slices of length `n` (states' `Vec`s).
pub fn fixed_f64_slices<'a>(rows: impl IntoIterator<Item = &'a [f64]>, n: usize) -> ArrayRef {
    let values: Vec<f64> = rows.into_iter().flat_map(|r| r.iter().copied()).collect();
    fixed(Arc::new(Float64Array::from(values)), DataType::Float64, n)
}

fn fixed(values: ArrayRef, item: DataType, n: usize) -> ArrayRef {
    let field = Arc::new(Field::new("item", item, true));
    let size = i32::try_from(n).unwrap_or(i32::MAX);
    Arc::new(FixedSizeListArray::new(field, size, values, None))
}

/// Every [`EnvState`] field as a column: (name, values per row, column).
pub fn state_columns(states: &[EnvState]) -> Vec<(&'static str, usize, ArrayRef)> {
    vec![
        ("qpos", NQ, fixed_f64_slices(states.iter().map(|s| s.qpos.as_slice()), NQ)),
        ("qvel", NQ, fixed_f64_slices(states.iter().map(|s| s.qvel.as_slice()), NQ)),
        ("hand_qpos", ACT_DIM, fixed_f64_slices(states.iter().map(|s| s.hand_qpos.as_slice()), ACT_DIM)),
        ("obj_pos", 3, fixed_f64(states.iter().map(|s| s.obj_pos))),
        ("target_pos", 3, fixed_f64(states.iter().map(|s| s.target_pos))),
        ("palm_pos", 3, fixed_f64(states.iter().map(|s| s.palm_pos))),
    ]
}

/// Writes `batch` to `path` as Parquet (snappy, one row group), with `metadata` key/values on
/// the Arrow schema (readers such as pyarrow and pandas find them there, e.g. `pandas`).
pub fn write_parquet(path: &Path, batch: &RecordBatch, metadata: &[(&str, String)]) -> Result<(), DatasetError> {
    let fail = |e: &dyn std::fmt::Display| DatasetError::new(path.display().to_string(), "file", e.to_string());
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_max_row_group_row_count(Some(batch.num_rows().max(1)))
        .build();
    let batch = if metadata.is_empty() {
        batch.clone()
    } else {
        let meta: std::collections::HashMap<String, String> =
            metadata.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
        let schema = Arc::new(batch.schema().as_ref().clone().with_metadata(meta));
        batch.clone().with_schema(schema).map_err(|e| fail(&e))?
    };
    let file = std::fs::File::create(path).map_err(|e| fail(&e))?;
    let mut w = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(|e| fail(&e))?;
    w.write(&batch).map_err(|e| fail(&e))?;
    let file = w.into_inner().map_err(|e| fail(&e))?;
    file.sync_all().map_err(|e| fail(&e))
}

/// A record batch from named columns (all nullable fields, as pyarrow writes them).
pub fn batch(columns: Vec<(&str, ArrayRef)>) -> Result<RecordBatch, DatasetError> {
    let fields: Vec<Field> = columns.iter().map(|(n, a)| Field::new(*n, a.data_type().clone(), true)).collect();
    let arrays: Vec<ArrayRef> = columns.into_iter().map(|(_, a)| a).collect();
    RecordBatch::try_new(Arc::new(arrow_schema::Schema::new(fields)), arrays)
        .map_err(|e| DatasetError::new("record batch", "columns", e.to_string()))
}

/// A dataset directory written whole or not at all: files go into a temporary sibling, which is
/// renamed to the destination by [`commit`](Self::commit); dropped uncommitted, it is removed.
#[derive(Debug)]
pub struct StagedDir {
    tmp: PathBuf,
    dest: PathBuf,
    done: bool,
}

impl StagedDir {
    /// Stages `dest`, which must not exist yet.
    pub fn new(dest: &Path) -> Result<Self, DatasetError> {
        let what = dest.display().to_string();
        if dest.exists() {
            return Err(DatasetError::new(what, "-o", "already exists: give a new directory (nothing is overwritten)"));
        }
        let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "dataset".into());
        let parent = dest.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(|e| DatasetError::new(&what, "-o", e.to_string()))?;
        let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp).map_err(|e| DatasetError::new(&what, "-o", e.to_string()))?;
        Ok(StagedDir { tmp, dest: dest.to_path_buf(), done: false })
    }

    /// Where to write (inside the temporary directory); parents are created.
    pub fn path(&self, relative: &str) -> Result<PathBuf, DatasetError> {
        let p = self.tmp.join(relative);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| DatasetError::new(self.dest.display().to_string(), relative, e.to_string()))?;
        }
        Ok(p)
    }

    /// Writes a JSON file.
    pub fn write_json(&self, relative: &str, value: &serde_json::Value) -> Result<(), DatasetError> {
        let text = serde_json::to_vec_pretty(value)
            .map_err(|e| DatasetError::new(self.dest.display().to_string(), relative, e.to_string()))?;
        std::fs::write(self.path(relative)?, text)
            .map_err(|e| DatasetError::new(self.dest.display().to_string(), relative, e.to_string()))
    }

    /// Moves the finished directory into place.
    pub fn commit(mut self) -> Result<PathBuf, DatasetError> {
        std::fs::rename(&self.tmp, &self.dest)
            .map_err(|e| DatasetError::new(self.dest.display().to_string(), "-o", e.to_string()))?;
        self.done = true;
        Ok(self.dest.clone())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// Checks every value of a column is finite; the error names the row and column.
pub fn check_finite(what: &str, field: &str, values: &[f64], row_len: usize) -> Result<(), DatasetError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(DatasetError::new(
            what,
            format!("{field}[{}][{}]", i / row_len.max(1), i % row_len.max(1)),
            format!("{} is not a finite number", values[i]),
        )),
    }
}

/// Reads a column's values as f64 (f32 and f64 fixed-size lists or plain columns).
pub fn column_f64(array: &dyn Array) -> Option<(Vec<f64>, usize)> {
    use arrow_array::cast::AsArray;
    if let Some(list) = array.as_fixed_size_list_opt() {
        let n = usize::try_from(list.value_length()).ok()?;
        let (vals, _) = column_f64(list.values().as_ref())?;
        return Some((vals, n));
    }
    if let Some(a) = array.as_primitive_opt::<arrow_array::types::Float64Type>() {
        return Some((a.values().to_vec(), 1));
    }
    if let Some(a) = array.as_primitive_opt::<arrow_array::types::Float32Type>() {
        return Some((a.values().iter().map(|v| f64::from(*v)).collect(), 1));
    }
    None
}

/// A table read back: its columns by name, each as f64 values with its row width, and its
/// row count. Booleans read as 0/1; struct columns are flattened to `struct.field` names.
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// Rows.
    pub rows: usize,
    columns: std::collections::BTreeMap<String, (Vec<f64>, usize)>,
}

impl Table {
    /// Reads every Parquet (`.parquet`) or Arrow IPC (`.arrow`, `.feather`) file of `paths`,
    /// in order, as one table; `what` names the dataset in errors.
    pub fn read(paths: &[PathBuf], what: &str) -> Result<Table, DatasetError> {
        let mut t = Table::default();
        for p in paths {
            let name = p.display().to_string();
            let fail = |e: &dyn std::fmt::Display| {
                DatasetError::new(what, &name, format!("{e} (a damaged or truncated file?)"))
            };
            let file = std::fs::File::open(p).map_err(|e| fail(&e))?;
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            let batches: Vec<RecordBatch> = if ext == "parquet" {
                parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
                    .map_err(|e| fail(&e))?
                    .build()
                    .map_err(|e| fail(&e))?
                    .collect::<Result<_, _>>()
                    .map_err(|e| fail(&e))?
            } else {
                arrow_ipc::reader::FileReader::try_new(file, None)
                    .map_err(|e| fail(&e))?
                    .collect::<Result<_, _>>()
                    .map_err(|e| fail(&e))?
            };
            for b in &batches {
                t.append(b, what, &name)?;
            }
        }
        Ok(t)
    }

    fn append(&mut self, b: &RecordBatch, what: &str, file: &str) -> Result<(), DatasetError> {
        let schema = b.schema();
        for (field, col) in schema.fields().iter().zip(b.columns()) {
            self.append_column(field.name(), col.as_ref(), what, file)?;
        }
        self.rows += b.num_rows();
        Ok(())
    }

    fn append_column(&mut self, name: &str, col: &dyn Array, what: &str, file: &str) -> Result<(), DatasetError> {
        use arrow_array::cast::AsArray;
        if let Some(s) = col.as_struct_opt() {
            for (f, c) in s.fields().iter().zip(s.columns()) {
                self.append_column(&format!("{name}.{}", f.name()), c.as_ref(), what, file)?;
            }
            return Ok(());
        }
        let values = if let Some(b) = col.as_boolean_opt() {
            Some(((0..b.len()).map(|i| f64::from(u8::from(b.value(i)))).collect(), 1))
        } else if let Some(a) = col.as_primitive_opt::<arrow_array::types::Int64Type>() {
            Some((a.values().iter().map(|v| *v as f64).collect(), 1))
        } else if let Some(a) = col.as_primitive_opt::<arrow_array::types::Int32Type>() {
            Some((a.values().iter().map(|v| f64::from(*v)).collect(), 1))
        } else if let Some(l) = col.as_list_opt::<i32>() {
            // Variable lists of numbers: every row must have the same length.
            let offsets = l.value_offsets();
            let width = offsets.windows(2).map(|w| (w[1] - w[0]) as usize).next().unwrap_or(0);
            if offsets.windows(2).any(|w| (w[1] - w[0]) as usize != width) {
                return Err(DatasetError::new(what, name, format!("{file}: rows of different lengths")));
            }
            column_f64(l.values().as_ref()).map(|(v, _)| (v, width))
        } else {
            column_f64(col)
        };
        // Columns of other types (strings, binary) are not needed by the importers.
        let Some((vals, width)) = values else { return Ok(()) };
        if col.null_count() > 0 {
            return Err(DatasetError::new(what, name, format!("{file}: {} missing values", col.null_count())));
        }
        let entry = self.columns.entry(name.to_string()).or_insert_with(|| (Vec::new(), width));
        if entry.1 != width {
            return Err(DatasetError::new(what, name, format!("{file}: {width} values a row, {} before", entry.1)));
        }
        entry.0.extend(vals);
        Ok(())
    }

    /// Column `name` as rows of `width` values; the error names the column and what it is.
    pub fn rows_of(&self, name: &str, width: usize, what: &str) -> Result<Vec<Vec<f64>>, DatasetError> {
        let (vals, w) =
            self.columns.get(name).ok_or_else(|| DatasetError::new(what, name, "missing (no such column)"))?;
        if *w != width {
            return Err(DatasetError::new(what, name, format!("{w} values a row, expected {width}")));
        }
        check_finite(what, name, vals, width)?;
        Ok(vals.chunks(width.max(1)).map(<[f64]>::to_vec).collect())
    }

    /// Whether the table has column `name`.
    pub fn has(&self, name: &str) -> bool {
        self.columns.contains_key(name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dataset_is_of_one_task_and_mixed_tasks_are_refused_naming_both() {
        let same = [("a.mcap", Task::Door), ("b.mcap", Task::Door)];
        assert_eq!(common_task("out", same).unwrap(), Task::Door);
        let mixed = [("a.mcap", Task::Door), ("b.mcap", Task::Door), ("c.mcap", Task::Pen)];
        let e = common_task("out", mixed).unwrap_err().to_string();
        assert!(e.contains("a.mcap is a door episode") && e.contains("c.mcap is a pen episode"), "{e}");
        assert!(common_task("out", []).unwrap_err().to_string().contains("none given"));
    }
}
