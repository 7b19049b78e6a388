//! DAPG demo pickles (what hand_dapg reads): a Python list of dicts with `observations`
//! (T × obs_dim), `actions` (T × act_dim), `rewards` (T) and `init_state_dict`, every array a
//! float64 numpy ndarray. The dimensions and the `init_state_dict` keys are the task's
//! (mj_envs' `get_env_state`):
//!
//! | task | obs | act | `init_state_dict` |
//! |---|---|---|---|
//! | relocate | 39 | 30 | `hand_qpos, obj_pos, target_pos, palm_pos, qpos, qvel` |
//! | door | 39 | 28 | `qpos, qvel, door_body_pos` |
//! | hammer | 46 | 26 | `qpos, qvel, board_pos, target_pos` |
//! | pen | 45 | 24 | `qpos, qvel, desired_orien` |
//!
//! A pickle says its task by its `init_state_dict` keys ([`detect_task`]: `door_body_pos`,
//! `board_pos`, `desired_orien`, else relocate); a reader told the task
//! ([`read_dapg_pickle_as`]) refuses a pickle of another one, naming the key. The action
//! widths differ too, and are checked against the task.
//!
//! `observations[t]` is the observation `actions[t]` was chosen from (the first is the reset
//! observation) and `rewards[t]` the reward of that step; `init_state_dict` is the state at
//! reset. That is exactly an episode's steps ([`crate::episode`]), so conversion is direct.
//! Actions are kept as recorded, outside [-1, 1] too (the env clips them; hand_dapg's door
//! demos have 5.6 % of values outside).

use std::io::Write;
use std::path::Path;

use sim::{DoorState, EnvState, HammerState, PenState, Task};

use crate::episode::Episode;
use crate::error::DapgError;
use crate::pickle::{Encoder, NdArray, Value, load, to_ndarray};
use crate::step_state::StepState;

/// One demonstration in hand_dapg's layout, of one task (its `init_state`'s).
#[derive(Debug, Clone, PartialEq)]
pub struct DapgDemo {
    /// T observations of the task's `obs_dim`; `observations[t]` is what `actions[t]` was
    /// chosen from.
    pub observations: Vec<Vec<f64>>,
    /// T normalised actions of the task's `act_dim` (as recorded: not clipped).
    pub actions: Vec<Vec<f64>>,
    /// T rewards.
    pub rewards: Vec<f64>,
    /// The environment state at reset (`init_state_dict`, the task's keys).
    pub init_state: StepState,
}

/// The `init_state_dict` keys of each task, in the order written.
pub fn init_state_keys(task: Task) -> &'static [&'static str] {
    match task {
        Task::Relocate => &["hand_qpos", "obj_pos", "target_pos", "palm_pos", "qpos", "qvel"],
        Task::Door => &["qpos", "qvel", "door_body_pos"],
        Task::Hammer => &["qpos", "qvel", "board_pos", "target_pos"],
        Task::Pen => &["qpos", "qvel", "desired_orien"],
    }
}

/// The task an `init_state_dict`'s keys belong to: `door_body_pos` door, `board_pos` hammer,
/// `desired_orien` pen, anything else relocate (whose keys the reader then asks for).
pub fn detect_task(keys: &[String]) -> Task {
    let has = |k: &str| keys.iter().any(|x| x == k);
    if has("door_body_pos") {
        Task::Door
    } else if has("board_pos") {
        Task::Hammer
    } else if has("desired_orien") {
        Task::Pen
    } else {
        Task::Relocate
    }
}

fn finite(path: &str, v: &[f64]) -> Result<(), DapgError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(DapgError::structure(path, format!("element {i} is {}, not a finite number", v[i]))),
        None => Ok(()),
    }
}

impl DapgDemo {
    /// The demo's task (its `init_state`'s).
    pub fn task(&self) -> Task {
        self.init_state.task()
    }

    /// Steps in the demo.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether it has no steps.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// The demo of a recorded episode (complete or recovered): its steps' obs, actions and
    /// rewards, and the first step's state as `init_state_dict`.
    pub fn from_episode(episode: &Episode) -> Result<DapgDemo, DapgError> {
        let first = episode.steps.first().ok_or_else(|| DapgError::structure("episode", "has no steps"))?;
        let spec = episode.meta.task.spec();
        let (obs_dim, act_dim) = (spec.obs_dim, spec.act_dim);
        let mut demo = DapgDemo {
            observations: Vec::with_capacity(episode.steps.len()),
            actions: Vec::with_capacity(episode.steps.len()),
            rewards: Vec::with_capacity(episode.steps.len()),
            init_state: first.state.clone(),
        };
        for s in &episode.steps {
            let at = |what: &str| format!("episode.steps[{}].{what}", s.step);
            if s.obs.len() != obs_dim {
                return Err(DapgError::structure(at("obs"), format!("{} values, expected {obs_dim}", s.obs.len())));
            }
            if s.action.len() != act_dim {
                let found = s.action.len();
                return Err(DapgError::structure(at("action"), format!("{found} values, expected {act_dim}")));
            }
            if s.state.task() != episode.meta.task {
                let reason = format!("a {} state in a {} episode", s.state.task(), episode.meta.task);
                return Err(DapgError::structure(at("state"), reason));
            }
            demo.observations.push(s.obs.clone());
            demo.actions.push(s.action.clone());
            demo.rewards.push(s.reward);
        }
        demo.validate("episode")?;
        Ok(demo)
    }

    /// Checks lengths agree, T ≥ 1, every row has the task's width, every number is finite
    /// and the state is complete; errors name `path` (e.g. `demos[2]`).
    pub fn validate(&self, path: &str) -> Result<(), DapgError> {
        let spec = self.task().spec();
        let t = self.actions.len();
        if t == 0 {
            return Err(DapgError::structure(path, "has no steps"));
        }
        if self.observations.len() != t || self.rewards.len() != t {
            return Err(DapgError::structure(
                path,
                format!(
                    "{} observations, {t} actions, {} rewards: lengths must agree",
                    self.observations.len(),
                    self.rewards.len()
                ),
            ));
        }
        for (name, rows, width) in
            [("observations", &self.observations, spec.obs_dim), ("actions", &self.actions, spec.act_dim)]
        {
            for (i, r) in rows.iter().enumerate() {
                if r.len() != width {
                    let reason = format!("{} values, expected {width} for {}", r.len(), spec.name);
                    return Err(DapgError::structure(format!("{path}.{name}[{i}]"), reason));
                }
                finite(&format!("{path}.{name}[{i}]"), r)?;
            }
        }
        finite(&format!("{path}.rewards"), &self.rewards)?;
        self.init_state.validate().map_err(|e| DapgError::structure(format!("{path}.init_state_dict"), e.to_string()))
    }
}

/// The demos of several episodes, in order.
pub fn demos_from_episodes(episodes: &[Episode]) -> Result<Vec<DapgDemo>, DapgError> {
    episodes
        .iter()
        .enumerate()
        .map(|(i, e)| {
            DapgDemo::from_episode(e).map_err(|err| match err {
                DapgError::Structure { path, reason } => {
                    DapgError::Structure { path: path.replacen("episode", &format!("episodes[{i}]"), 1), reason }
                }
                other => other,
            })
        })
        .collect()
}

/// The pickle bytes of `demos` (protocol 2, numpy arrays as numpy writes them), with their
/// task's dimensions and `init_state_dict` keys. Demos are validated first; demos of several
/// tasks in one pickle are refused (hand_dapg's pickles are of one env).
pub fn dapg_pickle_bytes(demos: &[DapgDemo]) -> Result<Vec<u8>, DapgError> {
    for (i, d) in demos.iter().enumerate() {
        d.validate(&format!("demos[{i}]"))?;
        if let Some(first) = demos.first()
            && d.task() != first.task()
        {
            let reason = format!("is a {} demo, demos[0] is {}: a pickle holds one task", d.task(), first.task());
            return Err(DapgError::structure(format!("demos[{i}]"), reason));
        }
    }
    let mut e = Encoder::new();
    e.empty_list();
    e.mark();
    for d in demos {
        let t = d.len();
        let spec = d.task().spec();
        e.empty_dict();
        e.mark();
        e.str("observations");
        e.ndarray_f8(&[t, spec.obs_dim], &d.observations.concat());
        e.str("actions");
        e.ndarray_f8(&[t, spec.act_dim], &d.actions.concat());
        e.str("rewards");
        e.ndarray_f8(&[t], &d.rewards);
        e.str("init_state_dict");
        e.empty_dict();
        e.mark();
        let entries: Vec<(&str, &[f64])> = match &d.init_state {
            StepState::Relocate(s) => vec![
                ("hand_qpos", &s.hand_qpos),
                ("obj_pos", &s.obj_pos),
                ("target_pos", &s.target_pos),
                ("palm_pos", &s.palm_pos),
                ("qpos", &s.qpos),
                ("qvel", &s.qvel),
            ],
            StepState::Door(s) => vec![("qpos", &s.qpos), ("qvel", &s.qvel), ("door_body_pos", &s.door_body_pos)],
            StepState::Hammer(s) => {
                let mut v: Vec<(&str, &[f64])> =
                    vec![("qpos", &s.qpos), ("qvel", &s.qvel), ("board_pos", &s.board_pos)];
                if let Some(t) = &s.target_pos {
                    v.push(("target_pos", t));
                }
                v
            }
            StepState::Pen(s) => vec![("qpos", &s.qpos), ("qvel", &s.qvel), ("desired_orien", &s.desired_orien)],
        };
        for (key, v) in entries {
            e.str(key);
            e.ndarray_f8(&[v.len()], v);
        }
        e.set_items();
        e.set_items();
    }
    e.appends();
    Ok(e.finish())
}

/// Writes `demos` as a DAPG pickle to `w`.
pub fn write_dapg_pickle<W: Write>(demos: &[DapgDemo], mut w: W) -> Result<(), DapgError> {
    let bytes = dapg_pickle_bytes(demos)?;
    let io = |source| DapgError::Io { target: "<stream>".into(), source };
    w.write_all(&bytes).map_err(io)?;
    w.flush().map_err(io)
}

/// Writes `demos` to `path` atomically (nothing appears at `path` on error); returns the size.
pub fn write_dapg_pickle_file(demos: &[DapgDemo], path: impl AsRef<Path>) -> Result<u64, DapgError> {
    let bytes = dapg_pickle_bytes(demos)?;
    let target = path.as_ref().display().to_string();
    let io = |source| DapgError::Io { target: target.clone(), source };
    crashsafe::write_atomic(path.as_ref(), &bytes).map_err(io)?;
    Ok(bytes.len() as u64)
}

/// Keys a missing-key error lists, at most (a hostile dict may have millions).
const KEYS_LISTED: usize = 20;

fn array(dict: &Value, key: &str, path: &str) -> Result<NdArray, DapgError> {
    let v = dict.get(key).ok_or_else(|| {
        let keys = dict.keys();
        let mut listed = keys.iter().take(KEYS_LISTED).cloned().collect::<Vec<_>>().join(", ");
        if keys.len() > KEYS_LISTED {
            listed.push_str(&format!(" and {} more", keys.len() - KEYS_LISTED));
        }
        DapgError::structure(path, format!("missing `{key}` (keys: {listed})"))
    })?;
    let a = to_ndarray(&v).map_err(|reason| DapgError::Array { path: format!("{path}.{key}"), reason })?;
    finite(&format!("{path}.{key}"), &a.data)?;
    Ok(a)
}

fn rows(a: &NdArray, n: usize, t: Option<usize>, task: Task, path: &str) -> Result<Vec<Vec<f64>>, DapgError> {
    let ok = a.shape.len() == 2 && a.shape[1] == n && t.is_none_or(|t| a.shape[0] == t);
    if !ok {
        let want = t.map_or("T".to_string(), |t| t.to_string());
        return Err(DapgError::structure(path, format!("shape {:?}, expected ({want}, {n}) for {task}", a.shape)));
    }
    Ok(a.data.chunks_exact(n).map(<[f64]>::to_vec).collect())
}

fn vector(a: &NdArray, n: usize, path: &str) -> Result<Vec<f64>, DapgError> {
    let len_ok = a.data.len() == n;
    let shape_ok = a.shape == [n] || a.shape.iter().filter(|&&d| d != 1).count() <= 1;
    if !(len_ok && shape_ok) {
        return Err(DapgError::structure(path, format!("shape {:?}, expected ({n},)", a.shape)));
    }
    Ok(a.data.clone())
}

fn fixed<const N: usize>(a: &NdArray, path: &str) -> Result<[f64; N], DapgError> {
    let v = vector(a, N, path)?;
    Ok(std::array::from_fn(|k| v[k]))
}

/// Parses a DAPG demo pickle (ours, hand_dapg's, any numpy-written one) of whichever task its
/// keys say ([`detect_task`]); see [`read_dapg_pickle_as`].
pub fn read_dapg_pickle(bytes: &[u8]) -> Result<Vec<DapgDemo>, DapgError> {
    read_dapg_pickle_as(bytes, None)
}

/// Parses a DAPG demo pickle with validation: a non-empty list of demo dicts of one task —
/// `task`, or if `None` the first demo's by its `init_state_dict` keys; shapes (T, obs_dim),
/// (T, act_dim), (T,) of that task; T ≥ 1 and equal across the three; every number finite;
/// `init_state_dict` with the task's keys and lengths. A demo of another task is refused,
/// naming the key that says so.
pub fn read_dapg_pickle_as(bytes: &[u8], task: Option<Task>) -> Result<Vec<DapgDemo>, DapgError> {
    let root = load(bytes).map_err(|e| DapgError::Pickle { offset: e.offset, reason: e.reason })?;
    let items = match &root {
        Value::List(_) | Value::Tuple(_) => root.items().unwrap_or_default(),
        other => {
            return Err(DapgError::structure(
                "demos",
                format!("is a {}, expected a list of demo dicts", other.type_name()),
            ));
        }
    };
    if items.is_empty() {
        return Err(DapgError::structure("demos", "the list is empty"));
    }
    let mut task = task;
    let mut demos = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let path = format!("demos[{i}]");
        if !matches!(item, Value::Dict(_)) {
            return Err(DapgError::structure(&path, format!("is a {}, expected a dict", item.type_name())));
        }
        let init_path = format!("{path}.init_state_dict");
        let init = item.get("init_state_dict");
        let keys = match &init {
            Some(d @ Value::Dict(_)) => d.keys(),
            _ => Vec::new(),
        };
        let says = detect_task(&keys);
        let task = *task.get_or_insert(says);
        if !keys.is_empty() && says != task {
            let key = init_state_keys(says).iter().find(|k| !init_state_keys(task).contains(k)).unwrap_or(&"qpos");
            let expected = init_state_keys(task).join(", ");
            let reason =
                format!("has `{key}`, a key of {says}: this is a {says} demo, not {task} (expected {expected})");
            return Err(DapgError::structure(&init_path, reason));
        }
        let spec = task.spec();
        let obs = array(item, "observations", &path)?;
        let observations = rows(&obs, spec.obs_dim, None, task, &format!("{path}.observations"))?;
        let t = observations.len();
        let actions = rows(&array(item, "actions", &path)?, spec.act_dim, Some(t), task, &format!("{path}.actions"))?;
        let rewards = vector(&array(item, "rewards", &path)?, t, &format!("{path}.rewards"))?;
        let init = init.ok_or_else(|| DapgError::structure(&path, "missing `init_state_dict`"))?;
        if !matches!(init, Value::Dict(_)) {
            return Err(DapgError::structure(&init_path, format!("is a {}, expected a dict", init.type_name())));
        }
        let field = |key: &str, n: usize| -> Result<Vec<f64>, DapgError> {
            vector(&array(&init, key, &init_path)?, n, &format!("{init_path}.{key}"))
        };
        let three = |key: &str| fixed::<3>(&array(&init, key, &init_path)?, &format!("{init_path}.{key}"));
        let init_state = match task {
            Task::Relocate => StepState::Relocate(EnvState {
                hand_qpos: field("hand_qpos", spec.act_dim)?,
                obj_pos: three("obj_pos")?,
                target_pos: three("target_pos")?,
                palm_pos: three("palm_pos")?,
                qpos: field("qpos", spec.nq)?,
                qvel: field("qvel", spec.nv)?,
            }),
            Task::Door => StepState::Door(DoorState {
                qpos: field("qpos", spec.nq)?,
                qvel: field("qvel", spec.nv)?,
                door_body_pos: three("door_body_pos")?,
            }),
            Task::Hammer => StepState::Hammer(HammerState {
                qpos: field("qpos", spec.nq)?,
                qvel: field("qvel", spec.nv)?,
                board_pos: three("board_pos")?,
                target_pos: if keys.iter().any(|k| k == "target_pos") { Some(three("target_pos")?) } else { None },
            }),
            Task::Pen => StepState::Pen(PenState {
                qpos: field("qpos", spec.nq)?,
                qvel: field("qvel", spec.nv)?,
                desired_orien: fixed::<4>(
                    &array(&init, "desired_orien", &init_path)?,
                    &format!("{init_path}.desired_orien"),
                )?,
            }),
        };
        let demo = DapgDemo { observations, actions, rewards, init_state };
        demo.validate(&path)?;
        demos.push(demo);
    }
    Ok(demos)
}
