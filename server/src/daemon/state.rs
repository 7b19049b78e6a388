//! [`AppState`]: what every HTTP and websocket handler shares — the stores, the job queue, the
//! loop's command channel and snapshot, the scene, the model, and the signals viewers follow.

use std::sync::{Arc, Mutex};

use arc_swap::ArcSwap;
use capture::demo_store::DemoStore;
use capture::rt::LoopHandle;
use capture::shutdown::Shutdown;
use capture::store::Store;
use jobs::JobQueue;
use sim::scene::Scene;
use sim::{AdroitModel, Rng};
use tokio::sync::broadcast;

/// Shared state of the HTTP side.
#[derive(Clone)]
pub struct AppState {
    /// Access token.
    pub token: Arc<str>,
    /// The local store: the corrective queue, and the demos unless they are shared (blocking:
    /// use from `spawn_blocking`).
    pub store: Arc<Store>,
    /// The demo store (the local one, or every station's; blocking).
    pub demos: Arc<dyn DemoStore>,
    /// Training jobs (blocking: use from `spawn_blocking`).
    pub jobs: Arc<dyn JobQueue>,
    /// The loop.
    pub rt: LoopHandle,
    /// Static scene.
    pub scene: Arc<Scene>,
    /// The model, for converting uploads (replaying a pickle's actions) off the loop.
    pub model: AdroitModel,
    /// Sampler for reset modes (request side only).
    pub rng: Arc<Mutex<Rng>>,
    /// Default operator.
    pub operator: String,
    /// Fires when the demo list changes.
    pub demos_changed: broadcast::Sender<()>,
    /// The daemon's shutdown signal (websocket sessions end on it).
    pub shutdown: Shutdown,
    /// The calibration in use (the loop applies each new one; this is what
    /// `GET /api/calibration` answers).
    pub calibration: Arc<ArcSwap<capture::calibrate::CalibrationRecord>>,
    /// Where it is kept: `calibration.json` in the data dir.
    pub calibration_file: capture::calibrate::CalibrationFile,
    /// π0, the policy whose failures the corrective queue holds (kept in the data dir).
    pub queue_policy: Arc<super::queue_api::QueuePolicy>,
    /// The newest snapshot as a websocket `state` message, serialized once for every viewer:
    /// (the snapshot's `state_host_us`, its JSON text).
    pub state_message: Arc<ArcSwap<(i64, String)>>,
}

impl AppState {
    /// Tells websocket viewers the demo list changed.
    pub fn notify_demos_changed(&self) {
        let _ = self.demos_changed.send(());
    }
}
