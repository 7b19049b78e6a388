//! The task the daemon runs (`serve --task`, the `switch_task` command): [`Tasks`], what building
//! a task's pipeline needs (the retargeting and episode options, whether the frames come from a
//! simulated demonstrator), the task running now, and each task's scene, built once from its
//! compiled model and served by `GET /api/scene` for the task running.
//!
//! A task's pipeline is built here, off the loop (loading the model, the retargeter for its
//! joints, the first state drawn): relocate's as the daemon always built it, door, hammer and
//! pen on a `sim::TaskEnv` with the retargeter mapped onto the model's joints by name.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use capture::loop_pipeline::LoopPipeline;
use capture::pipeline::{Pipeline, PipelineConfig};
use capture::task_pipeline::TaskPipeline;
use capture::teleop::RetargetTeleop;
use sim::scene::Scene;
use sim::{AdroitModel, InitSpace, Rng, Task, TaskModel};

/// What the daemon needs to run any task, and the one it runs.
pub struct Tasks {
    /// Retargeting configuration (every task's).
    pub retarget: retarget::RetargetConfig,
    /// Episode options.
    pub pipeline: PipelineConfig,
    /// The frames come from a simulated demonstrator (relocate only: switching is refused).
    pub simulated_source: bool,
    current: Mutex<Task>,
    scenes: Mutex<BTreeMap<Task, Arc<Scene>>>,
}

impl Tasks {
    /// Running `task`, whose scene is `scene`.
    pub fn new(
        task: Task,
        scene: Arc<Scene>,
        retarget: retarget::RetargetConfig,
        pipeline: PipelineConfig,
        simulated_source: bool,
    ) -> Self {
        Tasks {
            retarget,
            pipeline,
            simulated_source,
            current: Mutex::new(task),
            scenes: Mutex::new(BTreeMap::from([(task, scene)])),
        }
    }

    /// The task running.
    pub fn current(&self) -> Task {
        *self.current.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Records that the loop runs `task` now, with its scene.
    pub fn set_current(&self, task: Task, scene: Arc<Scene>) {
        self.scenes.lock().unwrap_or_else(|p| p.into_inner()).insert(task, scene);
        *self.current.lock().unwrap_or_else(|p| p.into_inner()) = task;
    }

    /// The task running and its scene.
    pub fn scene(&self) -> (Task, Option<Arc<Scene>>) {
        let task = self.current();
        (task, self.scenes.lock().unwrap_or_else(|p| p.into_inner()).get(&task).cloned())
    }

    /// The scene of `task`, if built.
    pub fn scene_of(&self, task: Task) -> Option<Arc<Scene>> {
        self.scenes.lock().unwrap_or_else(|p| p.into_inner()).get(&task).cloned()
    }
}

/// Why a task's pipeline could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The model or the first state.
    #[error("{task}: {source}")]
    Sim {
        /// The task.
        task: Task,
        /// What the simulator refused.
        source: sim::SimError,
    },
    /// The model's joints do not map onto the hand's.
    #[error("{task}: the model's joints: {source}")]
    Joints {
        /// The task.
        task: Task,
        /// What was wrong with them.
        source: retarget::LimitsError,
    },
    /// The retargeting configuration.
    #[error("{task}: {source}")]
    Capture {
        /// The task.
        task: Task,
        /// What was refused.
        source: capture::CaptureError,
    },
}

/// Builds the pipeline of `task` (relocate on `relocate`, its first state drawn from the
/// restrictive space as the daemon always did; the others with their first state drawn from
/// their v0 reset distribution) and its scene. Blocking (loads a model): off the loop and off
/// the async threads.
pub fn build_pipeline(
    task: Task,
    relocate: &AdroitModel,
    tasks: &Tasks,
    calibration: &retarget::Calibration,
    rng: &mut Rng,
) -> Result<(LoopPipeline, Arc<Scene>), BuildError> {
    let capture_err = |source| BuildError::Capture { task, source };
    let sim_err = |source| BuildError::Sim { task, source };
    if task == Task::Relocate {
        let teleop = RetargetTeleop::new(relocate, tasks.retarget.clone())
            .map_err(capture_err)?
            .with_calibration(calibration.clone());
        let first = InitSpace::Restrictive.sample(rng);
        let p = Pipeline::new(relocate, Box::new(teleop), tasks.pipeline.clone(), first).map_err(sim_err)?;
        let scene = tasks.scene_of(task).unwrap_or_else(|| Arc::new(Scene::from_model(relocate)));
        return Ok((p.into(), scene));
    }
    let model = TaskModel::load(task).map_err(sim_err)?;
    let joints = retarget::ModelJoints::new(&model.joint_names(), &model.joint_range(), &model.ctrl_range())
        .map_err(|source| BuildError::Joints { task, source })?;
    let teleop = RetargetTeleop::for_model(joints, tasks.retarget.clone())
        .map_err(capture_err)?
        .with_calibration(calibration.clone());
    let first = sim::task::sample_v0(task, rng);
    let p = TaskPipeline::new(&model, Box::new(teleop), tasks.pipeline.clone(), first).map_err(sim_err)?;
    let scene = tasks.scene_of(task).unwrap_or_else(|| Arc::new(Scene::from_task_model(&model)));
    Ok((p.into(), scene))
}
