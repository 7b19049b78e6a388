//! [`AdroitModel`]: the relocate task's [`TaskModel`] with relocate's fixed sizes (30-d
//! actions as arrays) and ids, for the code written against relocate alone.
//! [`limits_from_model`] hands the model's joint table to `retarget`.

use std::sync::Arc;

use mujoco_rs::prelude::*;

use retarget::AdroitLimits;

use crate::task::Task;
use crate::task_model::{TaskIds, TaskModel};
use crate::{ACT_DIM, SimError};

pub use crate::task_model::model_files;

/// The loaded relocate model plus what every relocate environment needs to know about it: a
/// thin wrapper of `TaskModel::load(Task::Relocate)`.
#[derive(Debug, Clone)]
pub struct AdroitModel {
    pub(crate) inner: TaskModel,
    pub(crate) ids: ModelIds,
}

/// Ids looked up once by name: indices into MuJoCo's body and site arrays (`xpos`, `site_xpos`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelIds {
    /// Body `Object` (the ball).
    pub obj_body: usize,
    /// Site `S_grasp` (the palm point).
    pub grasp_site: usize,
    /// Site `target`.
    pub target_site: usize,
}

impl AdroitModel {
    /// Loads the embedded relocate model and applies DAPG's actuator gains.
    pub fn load() -> Result<Self, SimError> {
        Self::from_task_model(TaskModel::load(Task::Relocate)?)
    }

    /// Wraps a loaded relocate [`TaskModel`]; another task's is refused.
    pub fn from_task_model(inner: TaskModel) -> Result<Self, SimError> {
        match inner.ids() {
            TaskIds::Relocate { obj_body, grasp_site, target_site } => {
                Ok(AdroitModel { inner, ids: ModelIds { obj_body, grasp_site, target_site } })
            }
            _ => Err(SimError::WrongTask { env: Task::Relocate.name(), state: inner.task().name() }),
        }
    }

    /// The task model inside (for code generic over tasks).
    pub fn task_model(&self) -> &TaskModel {
        &self.inner
    }

    /// The MuJoCo model (read-only; environments hold their own mutable copy).
    pub fn mj_model(&self) -> &MjModel {
        self.inner.mj_model()
    }

    /// The shared compiled model, for an `MjData` of one's own that only runs kinematics (an IK
    /// solver's). Environments copy the model instead, because a reset writes into it.
    pub fn shared_mj_model(&self) -> Arc<MjModel> {
        self.inner.shared_mj_model()
    }

    /// The ball body's and the palm and target sites' ids.
    pub fn ids(&self) -> ModelIds {
        self.ids
    }

    /// Per-actuator (lo, hi) control range in joint units (m or rad), in actuator order.
    pub fn ctrl_range(&self) -> Vec<(f64, f64)> {
        self.inner.ctrl_range()
    }

    /// Per-joint (lo, hi) limits of the first 30 joints (qpos order), in m or rad.
    pub fn joint_range(&self) -> Vec<(f64, f64)> {
        self.inner.joint_range()
    }

    /// Maps a normalised action in [-1, 1] to actuator controls (no clipping).
    pub fn action_to_ctrl(&self, a: &[f64; ACT_DIM]) -> [f64; ACT_DIM] {
        let mut ctrl = [0.0; ACT_DIM];
        self.inner.action_to_ctrl(a, &mut ctrl);
        ctrl
    }

    /// Maps actuator controls (joint targets) to the normalised action.
    pub fn ctrl_to_action(&self, ctrl: &[f64; ACT_DIM]) -> [f64; ACT_DIM] {
        let mut a = [0.0; ACT_DIM];
        self.inner.ctrl_to_action(ctrl, &mut a);
        a
    }
}

/// The model's joint limits and actuator ranges as a `retarget` table (what a `Retargeter` and a
/// `Calibrator` take).
pub fn limits_from_model(model: &AdroitModel) -> Result<AdroitLimits, SimError> {
    let m = model.mj_model();
    let names: Vec<&str> = (0..ACT_DIM).map(|j| m.id_to_name(MjtObjBase::mjOBJ_JOINT, j).unwrap_or("")).collect();
    Ok(AdroitLimits::new(&names, &model.joint_range(), &model.ctrl_range())?)
}
