//! The store's one canonical form of a demo and its two download formats.
//!
//! Whatever arrives — an episode recorded here, an uploaded episode MCAP, an uploaded hand_dapg
//! pickle — is stored as an episode MCAP ([`canonical_uploads`]): an MCAP upload as sent (after
//! strict validation), each demo of a pickle as the episode [`recordings::episode_from_dapg`]
//! makes of it (arrays verbatim, states reconstructed by replay, tagged by whether the replay
//! reproduced it). Every demo then serves `format=mcap` as that file and `format=dapg` as the
//! pickle of its steps ([`served`]). Stores written before this form existed hold uploaded
//! pickles as `.pickle` files; those are converted on the way out, never rewritten.

use protocol::{DemoMode, DemoRecord, ModeError, SystemTag};
use recordings::{DapgDemo, DapgOrigin, Episode, EpisodeReader, ReadMode, WriterOptions};
use sim::AdroitModel;

use crate::store::NewDemo;

/// A download format of `GET /api/demos/{id}/file?format=`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DemoFormat {
    /// The episode MCAP file.
    Mcap,
    /// A hand_dapg pickle of the episode (a list with one demo dict).
    Dapg,
}

impl DemoFormat {
    /// Parses `?format=` (absent: MCAP).
    pub fn parse(text: Option<&str>) -> Result<Self, UnknownFormat> {
        match text {
            None | Some("mcap") => Ok(DemoFormat::Mcap),
            Some("dapg") => Ok(DemoFormat::Dapg),
            Some(other) => Err(UnknownFormat(other.to_string())),
        }
    }

    /// The `Content-Type` of a download.
    pub fn mime(self) -> &'static str {
        match self {
            DemoFormat::Mcap => "application/x-mcap",
            DemoFormat::Dapg => "application/x-python-pickle",
        }
    }

    /// The file extension of a download.
    pub fn extension(self) -> &'static str {
        match self {
            DemoFormat::Mcap => "mcap",
            DemoFormat::Dapg => "pickle",
        }
    }
}

/// A download format that is neither `mcap` nor `dapg`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown format `{0}`: use mcap or dapg")]
pub struct UnknownFormat(pub String);

/// Why an upload was refused.
#[derive(Debug, thiserror::Error)]
pub enum UploadError {
    /// Neither an MCAP file nor a pickle.
    #[error(
        "unknown file type: expected an MCAP file (starts with \\x89MCAP) or a Python pickle (starts with \\x80), \
         got {0:02x?}"
    )]
    UnknownType(Vec<u8>),
    /// An MCAP file that is not a complete, valid episode.
    #[error("not a valid episode MCAP: {0}")]
    Episode(#[from] recordings::ReadError),
    /// A pickle that is not a list of valid DAPG demos (or cannot be replayed).
    #[error("not a valid DAPG pickle: {0}")]
    Dapg(#[from] recordings::DapgError),
    /// An episode MCAP whose `/episode/meta` names a mode this store does not know.
    #[error("not a valid episode MCAP: meta.mode: {0}")]
    Mode(#[from] ModeError),
    /// The episode could not be encoded (a bug, not the upload's fault).
    #[error("cannot write the episode MCAP: {0}")]
    Write(#[from] recordings::WriteError),
}

impl UploadError {
    /// Whether the upload is at fault (4xx) rather than the daemon (5xx).
    pub fn is_client_error(&self) -> bool {
        !matches!(self, UploadError::Write(_))
    }
}

/// One demo ready for [`super::store::Store::insert`]: its record and its episode MCAP bytes.
pub struct CanonicalDemo {
    /// The index row.
    pub demo: NewDemo,
    /// The episode MCAP file.
    pub mcap: Vec<u8>,
    /// For a pickle's demo, how its replay compared (none for an MCAP upload).
    pub replay: Option<recordings::ReplayCheck>,
}

/// A door, hammer or pen state as the demo record's `task_init` holds it.
pub fn task_init_json(s: &sim::TaskState) -> serde_json::Value {
    serde_json::to_value(s).unwrap_or(serde_json::Value::Null)
}

/// A demo record's `init_state` and `task_init` for an episode's meta: relocate's state and
/// none, or for door, hammer or pen the relocate placeholder and the task's state as JSON
/// (see [`DemoRecord::task_init`]).
pub fn record_init(meta: &recordings::EpisodeMeta) -> (sim::InitState, Option<serde_json::Value>) {
    match &meta.init_state {
        sim::TaskState::Relocate(init) => (init.clone(), None),
        other => (crate::task_pipeline::TaskPipeline::placeholder_state(), Some(task_init_json(other))),
    }
}

/// The record of an episode about to be stored (refused when its meta's mode is not one of
/// [`DemoMode`]'s).
pub fn new_demo_of(
    ep: &Episode,
    operator: String,
    created_wall_us: i64,
    tags: Vec<String>,
) -> Result<NewDemo, UploadError> {
    let (init_state, task_init) = record_init(&ep.meta);
    Ok(NewDemo {
        created_wall_us,
        operator,
        mode: ep.meta.mode.parse()?,
        init_state,
        task: ep.meta.task,
        task_init,
        steps: ep.steps.len() as i64,
        success: ep.goal_steps() > ep.meta.task.spec().success_min_goal_steps,
        tags,
        complete: ep.end.is_some(),
    })
}

/// The uploaded bytes as demos in canonical form, all validated before any is returned.
/// `operator` names who uploaded (a pickle carries no operator; an MCAP keeps its own).
pub fn canonical_uploads(
    model: &AdroitModel,
    bytes: &[u8],
    operator: &str,
    now_wall_us: i64,
) -> Result<Vec<CanonicalDemo>, UploadError> {
    if bytes.starts_with(b"\x89MCAP") {
        let ep = EpisodeReader::from_bytes(bytes, "upload", ReadMode::Strict)?;
        let demo = new_demo_of(&ep, ep.meta.operator.clone(), now_wall_us, vec![SystemTag::Uploaded.into()])?;
        return Ok(vec![CanonicalDemo { demo, mcap: bytes.to_vec(), replay: None }]);
    }
    if bytes.first() != Some(&0x80) {
        return Err(UploadError::UnknownType(bytes[..bytes.len().min(8)].to_vec()));
    }
    let demos = recordings::read_dapg_pickle(bytes)?;
    let named: Vec<recordings::ImportedEpisode> =
        demos.into_iter().enumerate().map(|(i, d)| (format!("demos[{i}]"), d, None)).collect();
    canonical_dapg(model, &named, operator, DemoMode::Uploaded, now_wall_us, &[SystemTag::Uploaded, SystemTag::Dapg])
}

/// DAPG demos (named for errors) as demos in canonical form: each an episode whose states are
/// the recorded ones when given, else replayed from its initial state (see
/// `recordings::dapg_episode`), with `mode` and `tags` (the replay tag is added). All are
/// converted before any is returned.
pub fn canonical_dapg(
    model: &AdroitModel,
    demos: &[recordings::ImportedEpisode],
    operator: &str,
    mode: DemoMode,
    now_wall_us: i64,
    tags: &[SystemTag],
) -> Result<Vec<CanonicalDemo>, UploadError> {
    let origin = DapgOrigin {
        operator: operator.to_string(),
        mode: mode.to_string(),
        start_wall_time_us: now_wall_us,
        tags: tags.iter().map(|t| t.to_string()).collect(),
        software_version: format!("dexrec {}", env!("CARGO_PKG_VERSION")),
    };
    demos
        .iter()
        .map(|(name, d, states)| {
            let (mut ep, check) = recordings::episode_from_dapg(model.task_model(), d, &origin, name)?;
            if let Some(states) = states {
                recordings::keep_recorded_states(&mut ep, states, name)?;
            }
            let mcap = recordings::episode_bytes(&ep, &WriterOptions::default())?;
            let demo = new_demo_of(&ep, operator.to_string(), now_wall_us, ep.meta.tags.clone())?;
            Ok(CanonicalDemo { demo, mcap, replay: Some(check) })
        })
        .collect()
}

/// Why a stored demo could not be served.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The stored file does not read back as an episode (or legacy pickle).
    #[error("stored demo {id} ({file}): {reason}")]
    Unreadable {
        /// Demo id.
        id: i64,
        /// Its file.
        file: String,
        /// What failed.
        reason: String,
    },
}

/// A stored demo's bytes (already checksum-verified) in `format`: (bytes, file name).
pub fn served(
    model: &AdroitModel,
    rec: &DemoRecord,
    stored: Vec<u8>,
    format: DemoFormat,
) -> Result<(Vec<u8>, String), ServeError> {
    let unreadable = |reason: String| ServeError::Unreadable { id: rec.id, file: rec.file.clone(), reason };
    let stem = rec.file.rsplit_once('.').map_or(rec.file.as_str(), |(s, _)| s);
    let name = format!("{stem}.{}", format.extension());
    let legacy_pickle = stored.first() == Some(&0x80);
    let bytes = match (format, legacy_pickle) {
        (DemoFormat::Mcap, false) => stored,
        (DemoFormat::Dapg, true) => stored,
        (DemoFormat::Dapg, false) => {
            let ep = EpisodeReader::from_bytes(&stored, &rec.file, ReadMode::Recover)
                .map_err(|e| unreadable(e.to_string()))?;
            let demo = DapgDemo::from_episode(&ep).map_err(|e| unreadable(e.to_string()))?;
            recordings::dapg_pickle_bytes(&[demo]).map_err(|e| unreadable(e.to_string()))?
        }
        (DemoFormat::Mcap, true) => {
            let demos = recordings::read_dapg_pickle(&stored).map_err(|e| unreadable(e.to_string()))?;
            let [demo] = demos.as_slice() else {
                return Err(unreadable(format!("holds {} demos; a stored pickle holds one", demos.len())));
            };
            let origin = DapgOrigin {
                operator: rec.operator.clone(),
                mode: rec.mode.to_string(),
                start_wall_time_us: rec.created_wall_us,
                tags: rec.tags.clone(),
                software_version: format!("dexrec {}", env!("CARGO_PKG_VERSION")),
            };
            let (ep, _) = recordings::episode_from_dapg(model.task_model(), demo, &origin, "demos[0]")
                .map_err(|e| unreadable(e.to_string()))?;
            recordings::episode_bytes(&ep, &WriterOptions::default()).map_err(|e| unreadable(e.to_string()))?
        }
    };
    Ok((bytes, name))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(file: &str) -> DemoRecord {
        DemoRecord {
            station: "test".into(),
            id: 4,
            created_wall_us: 1_700_000_000_000_000,
            operator: "ana".into(),
            mode: DemoMode::Uploaded,
            init_state: sim::InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
            task: sim::Task::Relocate,
            task_init: None,
            steps: 0,
            success: false,
            tags: vec![SystemTag::Uploaded.into(), SystemTag::Dapg.into()],
            file: file.into(),
            sha256: String::new(),
            bytes: 0,
            complete: true,
        }
    }

    /// A short expert demo from a restrictive state, as DAPG arrays.
    fn demo(model: &AdroitModel) -> DapgDemo {
        let mut env = sim::RelocateEnv::new(model);
        env.reset(&sim::InitSpace::Restrictive.sample_n(1, 3)[0]).unwrap();
        let expert = sim::expert_policy();
        let mut d = DapgDemo {
            observations: vec![],
            actions: vec![],
            rewards: vec![],
            init_state: recordings::StepState::Relocate(env.env_state()),
        };
        for _ in 0..30 {
            let o = env.observation().0;
            let a = expert.mean_action(&o);
            d.rewards.push(env.step(&sim::Action(a)).unwrap().reward);
            d.observations.push(o.to_vec());
            d.actions.push(a.to_vec());
        }
        d
    }

    #[test]
    fn a_legacy_stored_pickle_serves_both_formats_without_being_rewritten() {
        let model = AdroitModel::load().unwrap();
        let d = demo(&model);
        let pickle = recordings::dapg_pickle_bytes(std::slice::from_ref(&d)).unwrap();
        let rec = record("demo-000004-0123abcd.pickle");
        let (bytes, name) = served(&model, &rec, pickle.clone(), DemoFormat::Dapg).unwrap();
        assert_eq!((bytes, name.as_str()), (pickle.clone(), "demo-000004-0123abcd.pickle"));
        let (bytes, name) = served(&model, &rec, pickle, DemoFormat::Mcap).unwrap();
        assert_eq!(name, "demo-000004-0123abcd.mcap");
        let ep = EpisodeReader::from_bytes(&bytes, &name, ReadMode::Strict).unwrap();
        assert_eq!(DapgDemo::from_episode(&ep).unwrap(), d);
        assert!(SystemTag::ReplayReproduced.is_in(&ep.meta.tags), "{:?}", ep.meta.tags);
        assert_eq!((ep.meta.operator.as_str(), ep.meta.start_wall_time_us), ("ana", rec.created_wall_us));
    }

    #[test]
    fn uploads_are_validated_before_anything_is_returned() {
        let model = AdroitModel::load().unwrap();
        let good = demo(&model);
        let mut off_table = good.clone();
        if let recordings::StepState::Relocate(s) = &mut off_table.init_state {
            s.obj_pos[0] = 0.7;
        }
        let two = recordings::dapg_pickle_bytes(&[good.clone(), off_table]).unwrap();
        let e = canonical_uploads(&model, &two, "ana", 0).err().unwrap();
        assert!(e.is_client_error());
        let text = e.to_string();
        assert!(text.contains("demos[1].init_state_dict") && text.contains("obj_pos[0]"), "{text}");
        assert!(matches!(canonical_uploads(&model, b"PK\x03\x04", "ana", 0), Err(UploadError::UnknownType(_))));
        let ok = canonical_uploads(&model, &recordings::dapg_pickle_bytes(&[good]).unwrap(), "ana", 5).unwrap();
        assert_eq!(ok.len(), 1);
        assert_eq!((ok[0].demo.steps, ok[0].demo.operator.as_str(), ok[0].demo.created_wall_us), (30, "ana", 5));
        assert!(ok[0].replay.is_some_and(|c| c.reproduced()));
    }
}
