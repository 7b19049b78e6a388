//! [`ScenePublisher`]: the loop's side of a simulated source's [`SceneSlot`] — after every tick
//! it copies the pipeline's scene into the slot (without waiting or allocating) and counts the
//! arms and recordings the source tells episodes apart by.

use std::sync::Arc;

use protocol::Phase;

use crate::pipeline::Pipeline;
use crate::source::scene::{LiveScene, SceneSlot};

/// Publishes the loop's scene to a simulated source.
#[derive(Debug)]
pub struct ScenePublisher {
    slot: Arc<SceneSlot>,
    /// The armed initial state last seen (its address: every arm hands in a new one).
    init: usize,
    arms: u64,
    recordings: u64,
    phase: Phase,
    steps: u64,
}

impl ScenePublisher {
    /// A publisher into `slot`.
    pub fn new(slot: Arc<SceneSlot>) -> Self {
        ScenePublisher { slot, init: 0, arms: 0, recordings: 0, phase: Phase::Free, steps: 0 }
    }

    /// Leaves the scene after tick `tick` for the source (skipped if the source is reading).
    pub fn publish(&mut self, p: &Pipeline, tick: u64) {
        let init = p.shared_init();
        let address = Arc::as_ptr(init) as usize;
        let progress = p.progress();
        if p.phase() == Phase::Armed && address != self.init {
            self.arms += 1;
        }
        // A new recording: entering the phase, or a new episode's count starting over (stop, save,
        // reset and start all between two ticks).
        if p.phase() == Phase::Recording && (self.phase != Phase::Recording || progress.steps < self.steps) {
            self.recordings += 1;
        }
        self.init = address;
        self.phase = p.phase();
        self.steps = progress.steps;
        let env = p.env();
        let mut scene = LiveScene {
            tick,
            phase: p.phase(),
            steps: progress.steps,
            arms: self.arms,
            recordings: self.recordings,
            init_obj_pos: init.obj_pos,
            target_pos: init.target_pos,
            qpos: [0.0; sim::NQ],
            qvel: [0.0; sim::NQ],
        };
        scene.qpos.copy_from_slice(env.qpos());
        scene.qvel.copy_from_slice(env.mj_data().qvel());
        self.slot.offer(&scene);
    }
}
