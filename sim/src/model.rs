//! [`AdroitModel`]: the Adroit relocate model, embedded in the binary and loaded once.
//!
//! The 19 model files (`scripts/deps.sh` unpacks them from the `gymnasium-robotics` wheel) are
//! compiled in by `build.rs` and handed to MuJoCo through a virtual file system, so a built
//! binary needs only `libmujoco.so`. Loading applies DAPG's actuator gain overrides and checks
//! the model's dimensions, then caches the ids and actuator ranges every environment uses.
//! [`limits_from_model`] hands the model's joint table to `retarget`.

use std::ffi::CString;
use std::sync::Arc;

use mujoco_rs::mujoco_c::mj_addBufferVFS;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_auxiliary::MjVfs;

use retarget::AdroitLimits;

use crate::{ACT_DIM, NQ, SimError};

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/adroit_files.rs"));
}

/// The model's files, as (path relative to the model root, bytes): for a viewer to serve meshes.
pub fn model_files() -> &'static [(&'static str, &'static [u8])] {
    embedded::ADROIT_FILES
}

/// The loaded relocate model plus what every environment needs to know about it.
#[derive(Debug, Clone)]
pub struct AdroitModel {
    pub(crate) model: Arc<MjModel>,
    pub(crate) ids: ModelIds,
    /// ctrl = act_mid + a · act_rng (mid and half-range of each actuator's ctrlrange).
    pub(crate) act_mid: [f64; ACT_DIM],
    pub(crate) act_rng: [f64; ACT_DIM],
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
        let mut vfs = MjVfs::new();
        for (name, bytes) in embedded::ADROIT_FILES {
            let cname = CString::new(*name).map_err(|e| SimError::Model(e.to_string()))?;
            let len = i32::try_from(bytes.len()).map_err(|e| SimError::Model(e.to_string()))?;
            // SAFETY: the VFS copies the buffer; `cname` and `bytes` outlive the call.
            let rc = unsafe { mj_addBufferVFS(vfs.ffi_mut(), cname.as_ptr(), bytes.as_ptr().cast(), len) };
            if rc != 0 {
                return Err(SimError::Model(format!("adding {name} to the VFS failed (code {rc})")));
            }
        }
        let mut model =
            MjModel::from_xml_vfs("adroit_relocate.xml", &vfs).map_err(|e| SimError::Model(format!("{e:?}")))?;
        let nq = model.ffi().nq as usize;
        let nu = model.ffi().nu as usize;
        if nq != NQ || nu != ACT_DIM {
            return Err(SimError::Model(format!(
                "expected nq = {NQ}, nu = {ACT_DIM}; the model has nq = {nq}, nu = {nu}"
            )));
        }
        apply_dapg_gains(&mut model)?;

        let body = |m: &MjModel, name: &str| {
            m.name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .ok_or_else(|| SimError::MissingName { kind: "body", name: name.into() })
        };
        let site = |m: &MjModel, name: &str| {
            m.name_to_id(MjtObjBase::mjOBJ_SITE, name)
                .ok_or_else(|| SimError::MissingName { kind: "site", name: name.into() })
        };
        let ids = ModelIds {
            obj_body: body(&model, "Object")?,
            grasp_site: site(&model, "S_grasp")?,
            target_site: site(&model, "target")?,
        };
        let mut act_mid = [0.0; ACT_DIM];
        let mut act_rng = [0.0; ACT_DIM];
        for (i, [lo, hi]) in model.actuator_ctrlrange().iter().enumerate() {
            act_mid[i] = 0.5 * (lo + hi);
            act_rng[i] = 0.5 * (hi - lo);
        }
        Ok(AdroitModel { model: Arc::new(model), ids, act_mid, act_rng })
    }

    /// The MuJoCo model (read-only; environments hold their own mutable copy).
    pub fn mj_model(&self) -> &MjModel {
        &self.model
    }

    /// The shared compiled model, for an `MjData` of one's own that only runs kinematics (an IK
    /// solver's). Environments copy the model instead, because a reset writes into it.
    pub fn shared_mj_model(&self) -> Arc<MjModel> {
        Arc::clone(&self.model)
    }

    /// The ball body's and the palm and target sites' ids.
    pub fn ids(&self) -> ModelIds {
        self.ids
    }

    /// Per-actuator (lo, hi) control range in joint units (m or rad), in actuator order.
    pub fn ctrl_range(&self) -> Vec<(f64, f64)> {
        (0..ACT_DIM).map(|i| (self.act_mid[i] - self.act_rng[i], self.act_mid[i] + self.act_rng[i])).collect()
    }

    /// Per-joint (lo, hi) limits of the first 30 joints (qpos order), in m or rad.
    pub fn joint_range(&self) -> Vec<(f64, f64)> {
        self.model.jnt_range().iter().take(ACT_DIM).map(|[lo, hi]| (*lo, *hi)).collect()
    }

    /// Maps a normalised action in [-1, 1] to actuator controls (no clipping).
    pub fn action_to_ctrl(&self, a: &[f64; ACT_DIM]) -> [f64; ACT_DIM] {
        std::array::from_fn(|i| self.act_mid[i] + a[i] * self.act_rng[i])
    }

    /// Maps actuator controls (joint targets) to the normalised action.
    pub fn ctrl_to_action(&self, ctrl: &[f64; ACT_DIM]) -> [f64; ACT_DIM] {
        std::array::from_fn(|i| (ctrl[i] - self.act_mid[i]) / self.act_rng[i])
    }
}

/// The model's joint limits and actuator ranges as a `retarget` table (what a `Retargeter` and a
/// `Calibrator` take).
pub fn limits_from_model(model: &AdroitModel) -> Result<AdroitLimits, SimError> {
    let m = model.mj_model();
    let names: Vec<&str> = (0..ACT_DIM).map(|j| m.id_to_name(MjtObjBase::mjOBJ_JOINT, j).unwrap_or("")).collect();
    Ok(AdroitLimits::new(&names, &model.joint_range(), &model.ctrl_range())?)
}

/// mj_envs sets these at load: wrist actuators kp = 10, finger/thumb actuators kp = 1 (position
/// servos: gain [kp,0,0], bias [0,−kp,0]). For this XML they equal what it declares already.
fn apply_dapg_gains(model: &mut MjModel) -> Result<(), SimError> {
    let id = |m: &MjModel, name: &str| {
        m.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, name)
            .ok_or_else(|| SimError::MissingName { kind: "actuator", name: name.into() })
    };
    let wr0 = id(model, "A_WRJ1")?;
    let wr1 = id(model, "A_WRJ0")?;
    let f0 = id(model, "A_FFJ3")?;
    let f1 = id(model, "A_THJ0")?;
    let set = |model: &mut MjModel, range: std::ops::RangeInclusive<usize>, kp: f64| {
        for a in range {
            // SAFETY: gain values only; the actuator's type and sizes stay as compiled.
            let g = unsafe { &mut model.actuator_gainprm_mut()[a] };
            g[..3].copy_from_slice(&[kp, 0.0, 0.0]);
            let b = &mut model.actuator_biasprm_mut()[a];
            b[..3].copy_from_slice(&[0.0, -kp, 0.0]);
        }
    };
    set(model, wr0..=wr1, 10.0);
    set(model, f0..=f1, 1.0);
    Ok(())
}
