//! DAPG demo pickles (what hand_dapg reads): a Python list of dicts with `observations` (T×39),
//! `actions` (T×30), `rewards` (T) and `init_state_dict` (`hand_qpos`, `obj_pos`,
//! `target_pos`, `palm_pos`, `qpos`, `qvel`), every array a float64 numpy ndarray.
//!
//! `observations[t]` is the observation `actions[t]` was chosen from (the first is the reset
//! observation) and `rewards[t]` the reward of that step; `init_state_dict` is the state at
//! reset. That is exactly an episode's steps ([`crate::episode`]), so conversion is direct.

use std::io::Write;
use std::path::Path;

use sim::{ACT_DIM, EnvState, NQ, OBS_DIM};

use crate::episode::Episode;
use crate::error::DapgError;
use crate::pickle::{Encoder, NdArray, Value, load, to_ndarray};

/// One demonstration in hand_dapg's layout.
#[derive(Debug, Clone, PartialEq)]
pub struct DapgDemo {
    /// T observations; `observations[t]` is what `actions[t]` was chosen from.
    pub observations: Vec<[f64; OBS_DIM]>,
    /// T normalised actions.
    pub actions: Vec<[f64; ACT_DIM]>,
    /// T rewards.
    pub rewards: Vec<f64>,
    /// The environment state at reset (`init_state_dict`).
    pub init_state: EnvState,
}

fn finite(path: &str, v: &[f64]) -> Result<(), DapgError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(DapgError::structure(path, format!("element {i} is {}, not a finite number", v[i]))),
        None => Ok(()),
    }
}

impl DapgDemo {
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
        let mut demo = DapgDemo {
            observations: Vec::with_capacity(episode.steps.len()),
            actions: Vec::with_capacity(episode.steps.len()),
            rewards: Vec::with_capacity(episode.steps.len()),
            init_state: first.state.clone(),
        };
        for s in &episode.steps {
            let at = |what: &str| format!("episode.steps[{}].{what}", s.step);
            let obs: [f64; OBS_DIM] =
                s.obs.as_slice().try_into().map_err(|_| {
                    DapgError::structure(at("obs"), format!("{} values, expected {OBS_DIM}", s.obs.len()))
                })?;
            let act: [f64; ACT_DIM] = s.action.as_slice().try_into().map_err(|_| {
                DapgError::structure(at("action"), format!("{} values, expected {ACT_DIM}", s.action.len()))
            })?;
            demo.observations.push(obs);
            demo.actions.push(act);
            demo.rewards.push(s.reward);
        }
        demo.validate("episode")?;
        Ok(demo)
    }

    /// Checks lengths agree, T ≥ 1, every number is finite and the state is complete; errors
    /// name `path` (e.g. `demos[2]`).
    pub fn validate(&self, path: &str) -> Result<(), DapgError> {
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
        for (i, o) in self.observations.iter().enumerate() {
            finite(&format!("{path}.observations[{i}]"), o)?;
        }
        for (i, a) in self.actions.iter().enumerate() {
            finite(&format!("{path}.actions[{i}]"), a)?;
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

/// The pickle bytes of `demos` (protocol 2, numpy arrays as numpy writes them). Demos are
/// validated first.
pub fn dapg_pickle_bytes(demos: &[DapgDemo]) -> Result<Vec<u8>, DapgError> {
    for (i, d) in demos.iter().enumerate() {
        d.validate(&format!("demos[{i}]"))?;
    }
    let mut e = Encoder::new();
    e.empty_list();
    e.mark();
    for d in demos {
        let t = d.len();
        e.empty_dict();
        e.mark();
        e.str("observations");
        e.ndarray_f8(&[t, OBS_DIM], d.observations.as_flattened());
        e.str("actions");
        e.ndarray_f8(&[t, ACT_DIM], d.actions.as_flattened());
        e.str("rewards");
        e.ndarray_f8(&[t], &d.rewards);
        e.str("init_state_dict");
        e.empty_dict();
        e.mark();
        let s = &d.init_state;
        for (key, v) in [
            ("hand_qpos", s.hand_qpos.as_slice()),
            ("obj_pos", &s.obj_pos[..]),
            ("target_pos", &s.target_pos[..]),
            ("palm_pos", &s.palm_pos[..]),
            ("qpos", s.qpos.as_slice()),
            ("qvel", s.qvel.as_slice()),
        ] {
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

fn rows<const N: usize>(a: &NdArray, t: Option<usize>, path: &str) -> Result<Vec<[f64; N]>, DapgError> {
    let ok = a.shape.len() == 2 && a.shape[1] == N && t.is_none_or(|t| a.shape[0] == t);
    if !ok {
        let want = t.map_or("T".to_string(), |t| t.to_string());
        return Err(DapgError::structure(path, format!("shape {:?}, expected ({want}, {N})", a.shape)));
    }
    Ok(a.data.chunks_exact(N).map(|c| c.try_into().unwrap_or([0.0; N])).collect())
}

fn vector(a: &NdArray, n: usize, path: &str) -> Result<Vec<f64>, DapgError> {
    let len_ok = a.data.len() == n;
    let shape_ok = a.shape == [n] || a.shape.iter().filter(|&&d| d != 1).count() <= 1;
    if !(len_ok && shape_ok) {
        return Err(DapgError::structure(path, format!("shape {:?}, expected ({n},)", a.shape)));
    }
    Ok(a.data.clone())
}

fn vec3(a: &NdArray, path: &str) -> Result<[f64; 3], DapgError> {
    let v = vector(a, 3, path)?;
    Ok([v[0], v[1], v[2]])
}

/// Parses a DAPG demo pickle (ours, hand_dapg's, any numpy-written one) with validation:
/// a non-empty list of demo dicts; shapes (T, 39), (T, 30), (T,); T ≥ 1 and equal across the
/// three; every number finite; `init_state_dict` complete with the right lengths.
pub fn read_dapg_pickle(bytes: &[u8]) -> Result<Vec<DapgDemo>, DapgError> {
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
    let mut demos = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let path = format!("demos[{i}]");
        if !matches!(item, Value::Dict(_)) {
            return Err(DapgError::structure(&path, format!("is a {}, expected a dict", item.type_name())));
        }
        let obs = array(item, "observations", &path)?;
        let observations: Vec<[f64; OBS_DIM]> = rows(&obs, None, &format!("{path}.observations"))?;
        let t = observations.len();
        let actions: Vec<[f64; ACT_DIM]> = rows(&array(item, "actions", &path)?, Some(t), &format!("{path}.actions"))?;
        let rewards = vector(&array(item, "rewards", &path)?, t, &format!("{path}.rewards"))?;
        let init_path = format!("{path}.init_state_dict");
        let init =
            item.get("init_state_dict").ok_or_else(|| DapgError::structure(&path, "missing `init_state_dict`"))?;
        if !matches!(init, Value::Dict(_)) {
            return Err(DapgError::structure(&init_path, format!("is a {}, expected a dict", init.type_name())));
        }
        let field = |key: &str, n: usize| -> Result<Vec<f64>, DapgError> {
            vector(&array(&init, key, &init_path)?, n, &format!("{init_path}.{key}"))
        };
        let init_state = EnvState {
            hand_qpos: field("hand_qpos", ACT_DIM)?,
            obj_pos: vec3(&array(&init, "obj_pos", &init_path)?, &format!("{init_path}.obj_pos"))?,
            target_pos: vec3(&array(&init, "target_pos", &init_path)?, &format!("{init_path}.target_pos"))?,
            palm_pos: vec3(&array(&init, "palm_pos", &init_path)?, &format!("{init_path}.palm_pos"))?,
            qpos: field("qpos", NQ)?,
            qvel: field("qvel", NQ)?,
        };
        let demo = DapgDemo { observations, actions, rewards, init_state };
        demo.validate(&path)?;
        demos.push(demo);
    }
    Ok(demos)
}
