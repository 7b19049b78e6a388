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
use sim::{ACT_DIM, AdroitModel, EnvState, NQ, OBS_DIM, RelocateEnv};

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
