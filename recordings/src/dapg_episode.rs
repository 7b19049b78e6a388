//! DAPG demos as episodes, and action replay: how a hand_dapg pickle, which holds observations,
//! actions, rewards and only the *first* simulator state, becomes an episode MCAP whose every
//! step carries a full state, and how any episode's actions are checked against the simulator.
//!
//! [`episode_from_dapg`] keeps the pickle's arrays verbatim (`obs`, `action`, `reward` of step
//! t are `observations[t]`, `actions[t]`, `rewards[t]`; step 0's `state` is `init_state_dict`),
//! so the pickle served back from the episode equals the uploaded one bit for bit. The other
//! states are reconstructed by replaying the actions from `init_state_dict` in the relocate
//! environment ([`replay_actions`]), and [`ReplayCheck`] says whether that replay reproduces the
//! recorded observations and rewards: demos recorded here (or by any MuJoCo 3.17 relocate-v0)
//! do, to the last bit; hand_dapg's own human demos, recorded on MuJoCo 1.50, drift. The
//! episode is tagged [`SystemTag::ReplayReproduced`] or [`SystemTag::ReplayDiverged`] accordingly and its
//! end record's `detail` gives the figures. `goal_achieved` of step t is read off the recorded
//! observation after it (`|obj − target| < 0.1`, `observations[t+1][36..39]`); the last step's
//! comes from the replay, which is all there is.

use protocol::SystemTag;
use retarget::linalg::norm;
use sim::{ACT_DIM, AdroitModel, EnvState, HORIZON, OBS_DIM, RelocateEnv, SimError};

use crate::dapg::DapgDemo;
use crate::episode::{EPISODE_FORMAT_VERSION, EndReason, Episode, EpisodeEnd, EpisodeMeta, StepRecord};
use crate::error::DapgError;

/// Largest |replayed − recorded| observation or reward value for a replay to count as
/// reproducing the demo. The same MuJoCo build reproduces exactly; this leaves room for another
/// CPU's rounding and no more.
pub const REPLAY_TOLERANCE: f64 = 1e-6;
/// `hand_source` of an episode made from a DAPG demo.
pub const DAPG_HAND_SOURCE: &str = "dapg-pickle";
/// Host-time spacing of reconstructed steps: one env step, 10 ms.
const STEP_US: i64 = 10_000;

/// What the simulator did with a list of actions from a start state.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionReplay {
    /// Observation before each action, then after the last one (T + 1).
    pub observations: Vec<[f64; OBS_DIM]>,
    /// State before each action, then after the last one (T + 1).
    pub states: Vec<EnvState>,
    /// Reward of each step (T).
    pub rewards: Vec<f64>,
    /// `goal_achieved` after each step (T).
    pub goal_achieved: Vec<bool>,
}

/// Replays `actions` from `start` (DAPG's reset + `set_env_state`) and records what happened.
pub fn replay_actions(
    model: &AdroitModel,
    start: &EnvState,
    actions: &[[f64; ACT_DIM]],
) -> Result<ActionReplay, SimError> {
    let mut env = RelocateEnv::new(model);
    let first = env.reset(&start.as_init_state())?;
    let n = actions.len();
    let mut out = ActionReplay {
        observations: Vec::with_capacity(n + 1),
        states: Vec::with_capacity(n + 1),
        rewards: Vec::with_capacity(n),
        goal_achieved: Vec::with_capacity(n),
    };
    out.observations.push(first.0);
    out.states.push(env.env_state());
    for a in actions {
        let step = env.step(&sim::Action(*a))?;
        out.observations.push(step.obs.0);
        out.states.push(env.env_state());
        out.rewards.push(step.reward);
        out.goal_achieved.push(step.goal_achieved);
    }
    Ok(out)
}

/// How closely a replay reproduces recorded observations and rewards.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ReplayCheck {
    /// Steps compared.
    pub steps: usize,
    /// Largest |replayed − recorded| over every observation value.
    pub max_obs_error: f64,
    /// Largest |replayed − recorded| reward.
    pub max_reward_error: f64,
    /// First step whose observation or reward is off by more than [`REPLAY_TOLERANCE`].
    pub first_divergent_step: Option<usize>,
}

impl ReplayCheck {
    /// Compares `recorded` observations (`obs[t]` before action t) and rewards with a replay.
    pub fn compare(recorded_obs: &[[f64; OBS_DIM]], recorded_rewards: &[f64], replay: &ActionReplay) -> Self {
        let mut check = ReplayCheck {
            steps: recorded_obs.len(),
            max_obs_error: 0.0,
            max_reward_error: 0.0,
            first_divergent_step: None,
        };
        for (t, (rec, rep)) in recorded_obs.iter().zip(&replay.observations).enumerate() {
            let obs_err = rec.iter().zip(rep).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            let rew_err = match (recorded_rewards.get(t), replay.rewards.get(t)) {
                (Some(a), Some(b)) => (a - b).abs(),
                _ => 0.0,
            };
            check.max_obs_error = check.max_obs_error.max(obs_err);
            check.max_reward_error = check.max_reward_error.max(rew_err);
            let off = !(obs_err <= REPLAY_TOLERANCE && rew_err <= REPLAY_TOLERANCE);
            if off && check.first_divergent_step.is_none() {
                check.first_divergent_step = Some(t);
            }
        }
        check
    }

    /// Whether every step matched within [`REPLAY_TOLERANCE`].
    pub fn reproduced(&self) -> bool {
        self.first_divergent_step.is_none()
    }

    /// [`SystemTag::ReplayReproduced`] or [`SystemTag::ReplayDiverged`] (the latter: the states
    /// past step 0 are the simulator's, not the demonstrator's).
    pub fn tag(&self) -> SystemTag {
        if self.reproduced() { SystemTag::ReplayReproduced } else { SystemTag::ReplayDiverged }
    }

    /// One sentence for people (and the episode end's `detail`).
    pub fn describe(&self) -> String {
        let figures = format!(
            "max |Δobs| {:.3e}, max |Δreward| {:.3e} over {} steps",
            self.max_obs_error, self.max_reward_error, self.steps
        );
        match self.first_divergent_step {
            None => format!("replaying the actions reproduces the recorded observations and rewards ({figures})"),
            Some(t) => format!(
                "replaying the actions departs from the recorded observations from step {t} on ({figures}; \
                 tolerance {REPLAY_TOLERANCE:e}): states after step 0 are the simulator's"
            ),
        }
    }
}

/// Who and when, for an episode made from a DAPG demo.
#[derive(Debug, Clone, PartialEq)]
pub struct DapgOrigin {
    /// The episode's operator.
    pub operator: String,
    /// The episode's mode (e.g. `uploaded`, `imported`).
    pub mode: String,
    /// Unix time of the first step, µs (later steps follow 10 ms apart).
    pub start_wall_time_us: i64,
    /// Tags to add (the replay tag is added too).
    pub tags: Vec<String>,
    /// Version string of the converting software.
    pub software_version: String,
}

/// The episode of a DAPG demo (see the module docs) and how well its replay reproduced it.
/// `path` names the demo in errors (e.g. `demos[1]`).
pub fn episode_from_dapg(
    model: &AdroitModel,
    demo: &DapgDemo,
    origin: &DapgOrigin,
    path: &str,
) -> Result<(Episode, ReplayCheck), DapgError> {
    demo.validate(path)?;
    let replay = replay_actions(model, &demo.init_state, &demo.actions)
        .map_err(|source| DapgError::Replay { path: format!("{path}.init_state_dict"), source })?;
    let check = ReplayCheck::compare(&demo.observations, &demo.rewards, &replay);
    let t_max = demo.len();
    let reached = |obs: &[f64; OBS_DIM]| norm([obs[36], obs[37], obs[38]]) < 0.1;
    let steps: Vec<StepRecord> = (0..t_max)
        .map(|t| StepRecord {
            step: t as u32,
            obs: demo.observations[t].to_vec(),
            action: demo.actions[t].to_vec(),
            reward: demo.rewards[t],
            goal_achieved: match demo.observations.get(t + 1) {
                Some(next) => reached(next),
                None => replay.goal_achieved[t],
            },
            state: if t == 0 { demo.init_state.clone() } else { replay.states[t].clone() },
            host_time_us: t as i64 * STEP_US,
            wall_time_us: origin.start_wall_time_us + t as i64 * STEP_US,
            device_time_us: None,
            frame_id: None,
        })
        .collect();
    let mut tags = origin.tags.clone();
    tags.push(check.tag().to_string());
    let meta = EpisodeMeta {
        format_version: EPISODE_FORMAT_VERSION,
        episode_id: String::new(),
        operator: origin.operator.clone(),
        mode: origin.mode.clone(),
        task_space: None,
        init_state: demo.init_state.as_init_state(),
        hand_source: DAPG_HAND_SOURCE.to_string(),
        start_wall_time_us: origin.start_wall_time_us,
        start_host_time_us: 0,
        tags,
        software_version: origin.software_version.clone(),
    };
    meta.validate().map_err(|e| DapgError::structure(format!("{path}.init_state_dict"), e.to_string()))?;
    let end_t = t_max as i64 * STEP_US;
    let reason = if t_max == HORIZON { EndReason::Horizon } else { EndReason::Stopped };
    let mut end =
        EpisodeEnd::from_steps(&steps, reason, origin.start_wall_time_us + end_t, end_t, replay.states.last().cloned());
    end.detail = check.describe();
    Ok((Episode { meta, steps, frames: Vec::new(), end: Some(end), truncation: None }, check))
}

/// An episode read from a dataset (`crate::minari`, `crate::lerobot`): its name, its DAPG
/// arrays, and the recorded states (N + 1) when the dataset has them, for
/// [`keep_recorded_states`].
pub type ImportedEpisode = (String, DapgDemo, Option<Vec<EnvState>>);

/// Puts the recorded states of an imported dataset (N + 1: before each step, then after the
/// last) into an episode made by [`episode_from_dapg`], in place of the replayed ones, so the
/// episode holds what the dataset holds even where a replay drifts (float32 actions, another
/// MuJoCo). `path` names the episode in errors.
pub fn keep_recorded_states(ep: &mut Episode, states: &[EnvState], path: &str) -> Result<(), DapgError> {
    if states.len() != ep.steps.len() + 1 {
        return Err(DapgError::structure(
            format!("{path}.states"),
            format!("{} states for {} steps, expected {}", states.len(), ep.steps.len(), ep.steps.len() + 1),
        ));
    }
    for (i, s) in states.iter().enumerate() {
        s.validate().map_err(|e| DapgError::structure(format!("{path}.states[{i}]"), e.to_string()))?;
    }
    for (step, s) in ep.steps.iter_mut().zip(states) {
        step.state = s.clone();
    }
    if let Some(end) = ep.end.as_mut() {
        end.final_state = states.last().cloned();
    }
    Ok(())
}

/// Replays a recorded episode's actions from its first step's state and compares what the
/// simulator does with what was recorded.
pub fn check_episode_replay(model: &AdroitModel, episode: &Episode) -> Result<(ActionReplay, ReplayCheck), DapgError> {
    let demo = DapgDemo::from_episode(episode)?;
    let replay = replay_actions(model, &demo.init_state, &demo.actions)
        .map_err(|source| DapgError::Replay { path: "episode.steps[0].state".into(), source })?;
    let check = ReplayCheck::compare(&demo.observations, &demo.rewards, &replay);
    Ok((replay, check))
}
