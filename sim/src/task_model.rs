//! [`TaskModel`]: one hand_dapg task's compiled model (embedded, loaded through MuJoCo's virtual
//! file system), with the ids, actuator ranges and constants its environment needs.
//!
//! The model files (`scripts/deps.sh` unpacks them from the `gymnasium-robotics` wheel) are
//! compiled in by `build.rs` and handed to MuJoCo through a virtual file system, so a built
//! binary needs only `libmujoco.so`. Loading applies mj_envs' v0 actuator gain overrides (wrist
//! kp 10, fingers kp 1; in all four gymnasium-robotics 1.4.2 models they equal what the XML
//! declares, so they change nothing — `task_model`'s test checks it), checks the model's
//! dimensions against [`TaskSpec`] and that the actuated joints come first in qpos, in actuator
//! order, then looks up every id the task's observation and reward read.

use std::ffi::CString;
use std::sync::Arc;

use mujoco_rs::mujoco_c::mj_addBufferVFS;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_auxiliary::MjVfs;

use crate::SimError;
use crate::task::{Task, TaskSpec};

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/adroit_files.rs"));
}

/// The model files, as (path relative to the model root, bytes): for a viewer to serve meshes.
pub fn model_files() -> &'static [(&'static str, &'static [u8])] {
    embedded::ADROIT_FILES
}

/// Ids (indices into MuJoCo's arrays) each task's observation, reward and state read, looked up
/// once by the names mj_envs uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TaskIds {
    /// relocate-v0.
    Relocate {
        /// Body `Object` (the ball).
        obj_body: usize,
        /// Site `S_grasp` (the palm point).
        grasp_site: usize,
        /// Site `target`.
        target_site: usize,
    },
    /// door-v0.
    Door {
        /// `jnt_dofadr` of joint `door_hinge` (mj_envs indexes qpos with it).
        hinge_dof: usize,
        /// Site `S_grasp`.
        grasp_site: usize,
        /// Site `S_handle`.
        handle_site: usize,
        /// Body `frame` (the door frame a reset moves).
        frame_body: usize,
    },
    /// hammer-v0.
    Hammer {
        /// Site `S_target` (the nail head).
        target_site: usize,
        /// Site `S_grasp`.
        grasp_site: usize,
        /// Body `Object` (the hammer).
        obj_body: usize,
        /// Site `tool` (the hammer head).
        tool_site: usize,
        /// Site `nail_goal`.
        goal_site: usize,
        /// Body `nail_board` (a reset moves it).
        board_body: usize,
        /// Sensor id of `S_nail` (mj_envs indexes `sensordata` with the id).
        nail_sensor: usize,
    },
    /// pen-v0.
    Pen {
        /// Body `target` (its `body_quat` is the desired orientation).
        target_body: usize,
        /// Site `S_grasp`.
        grasp_site: usize,
        /// Body `Object` (the pen).
        obj_body: usize,
        /// Site `eps_ball` (the desired position).
        eps_ball_site: usize,
        /// Sites `object_top`, `object_bottom`.
        obj_top_site: usize,
        /// See `obj_top_site`.
        obj_bottom_site: usize,
        /// Sites `target_top`, `target_bottom`.
        tar_top_site: usize,
        /// See `tar_top_site`.
        tar_bottom_site: usize,
        /// |object_top − object_bottom| at load, m (mj_envs' `pen_length`).
        pen_length_m: f64,
        /// |target_top − target_bottom| at load, m (`tar_length`).
        tar_length_m: f64,
    },
}

/// One task's loaded model plus what every environment of it needs.
#[derive(Debug, Clone)]
pub struct TaskModel {
    pub(crate) task: Task,
    pub(crate) model: Arc<MjModel>,
    pub(crate) ids: TaskIds,
    /// ctrl = act_mid + a · act_rng (mid and half-range of each actuator's ctrlrange).
    pub(crate) act_mid: Vec<f64>,
    pub(crate) act_rng: Vec<f64>,
    joint_names: Vec<String>,
}

impl TaskModel {
    /// Loads the embedded model of `task`, applies the v0 actuator gains, checks its dimensions
    /// and looks up its ids.
    pub fn load(task: Task) -> Result<Self, SimError> {
        let spec = task.spec();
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
        if !embedded::ADROIT_FILES.iter().any(|(n, _)| *n == spec.model_file) {
            return Err(SimError::Model(format!(
                "{} is not among the embedded model files: run `scripts/deps.sh` and rebuild",
                spec.model_file
            )));
        }
        let mut model = MjModel::from_xml_vfs(spec.model_file, &vfs).map_err(|e| SimError::Model(format!("{e:?}")))?;
        let (nq, nv, nu) = (model.ffi().nq as usize, model.ffi().nv as usize, model.ffi().nu as usize);
        if nq != spec.nq || nv != spec.nv || nu != spec.act_dim {
            return Err(SimError::Model(format!(
                "{}: expected nq = {}, nv = {}, nu = {}; the model has nq = {nq}, nv = {nv}, nu = {nu}",
                spec.model_file, spec.nq, spec.nv, spec.act_dim
            )));
        }
        apply_v0_gains(&mut model)?;
        let joint_names = actuated_joints(&model, spec)?;
        let ids = lookup_ids(&model, task)?;
        let mut act_mid = Vec::with_capacity(nu);
        let mut act_rng = Vec::with_capacity(nu);
        for [lo, hi] in model.actuator_ctrlrange() {
            act_mid.push(0.5 * (lo + hi));
            act_rng.push(0.5 * (hi - lo));
        }
        Ok(TaskModel { task, model: Arc::new(model), ids, act_mid, act_rng, joint_names })
    }

    /// The task.
    pub fn task(&self) -> Task {
        self.task
    }

    /// The task's numbers and names.
    pub fn spec(&self) -> &'static TaskSpec {
        self.task.spec()
    }

    /// The MuJoCo model (read-only; environments hold their own mutable copy).
    pub fn mj_model(&self) -> &MjModel {
        &self.model
    }

    /// The shared compiled model, for an `MjData` of one's own that only runs kinematics.
    /// Environments copy the model instead, because a reset writes into it.
    pub fn shared_mj_model(&self) -> Arc<MjModel> {
        Arc::clone(&self.model)
    }

    /// The ids the task's observation and reward read.
    pub fn ids(&self) -> TaskIds {
        self.ids
    }

    /// The actuated joints in qpos (= actuator) order: the model's arm joints, then the 24 hand
    /// joints (`WRJ1` … `THJ0`).
    pub fn joint_names(&self) -> Vec<String> {
        self.joint_names.clone()
    }

    /// Per-actuator (lo, hi) control range in joint units (m or rad), in actuator order.
    pub fn ctrl_range(&self) -> Vec<(f64, f64)> {
        self.act_mid.iter().zip(&self.act_rng).map(|(m, r)| (m - r, m + r)).collect()
    }

    /// Per-joint (lo, hi) limits of the actuated joints (qpos order), in m or rad.
    pub fn joint_range(&self) -> Vec<(f64, f64)> {
        self.model.jnt_range().iter().take(self.act_mid.len()).map(|[lo, hi]| (*lo, *hi)).collect()
    }

    /// Maps a normalised action to actuator controls, ctrl = mid + a·rng (no clipping), over
    /// the shorter of `action` and `ctrl` (both are `act_dim` long in use).
    pub fn action_to_ctrl(&self, action: &[f64], ctrl: &mut [f64]) {
        for (i, (c, a)) in ctrl.iter_mut().zip(action).enumerate().take(self.act_mid.len()) {
            *c = self.act_mid[i] + a * self.act_rng[i];
        }
    }

    /// Maps actuator controls (joint targets) to the normalised action, the inverse of
    /// [`action_to_ctrl`](Self::action_to_ctrl).
    pub fn ctrl_to_action(&self, ctrl: &[f64], action: &mut [f64]) {
        for (i, (a, c)) in action.iter_mut().zip(ctrl).enumerate().take(self.act_mid.len()) {
            *a = (c - self.act_mid[i]) / self.act_rng[i];
        }
    }
}

/// The first `act_dim` joints, checked to be the arm joints of `spec` then 24 hand joints, each
/// driven by the actuator of the same index.
fn actuated_joints(model: &MjModel, spec: &TaskSpec) -> Result<Vec<String>, SimError> {
    let hand = &retarget::JOINT_NAMES[6..];
    let expected: Vec<&str> = spec.arm_joints.iter().copied().chain(hand.iter().copied()).collect();
    let mut names = Vec::with_capacity(spec.act_dim);
    let trn = model.actuator_trnid();
    for (j, want) in expected.iter().enumerate() {
        let got = model.id_to_name(MjtObjBase::mjOBJ_JOINT, j).unwrap_or("");
        if got != *want || trn[j][0] as usize != j {
            return Err(SimError::Model(format!(
                "{}: joint {j} is `{got}` driven by actuator {}; expected `{want}` driven by actuator {j}",
                spec.model_file, trn[j][0]
            )));
        }
        names.push(got.to_string());
    }
    Ok(names)
}

fn lookup_ids(m: &MjModel, task: Task) -> Result<TaskIds, SimError> {
    let find = |kind: &'static str, obj: MjtObjBase, name: &str| {
        m.name_to_id(obj, name).ok_or_else(|| SimError::MissingName { kind, name: name.into() })
    };
    let body = |name: &str| find("body", MjtObjBase::mjOBJ_BODY, name);
    let site = |name: &str| find("site", MjtObjBase::mjOBJ_SITE, name);
    Ok(match task {
        Task::Relocate => {
            TaskIds::Relocate { obj_body: body("Object")?, grasp_site: site("S_grasp")?, target_site: site("target")? }
        }
        Task::Door => {
            let hinge = find("joint", MjtObjBase::mjOBJ_JOINT, "door_hinge")?;
            TaskIds::Door {
                hinge_dof: m.jnt_dofadr()[hinge] as usize,
                grasp_site: site("S_grasp")?,
                handle_site: site("S_handle")?,
                frame_body: body("frame")?,
            }
        }
        Task::Hammer => TaskIds::Hammer {
            target_site: site("S_target")?,
            grasp_site: site("S_grasp")?,
            obj_body: body("Object")?,
            tool_site: site("tool")?,
            goal_site: site("nail_goal")?,
            board_body: body("nail_board")?,
            nail_sensor: find("sensor", MjtObjBase::mjOBJ_SENSOR, "S_nail")?,
        },
        Task::Pen => {
            let (obj_top_site, obj_bottom_site) = (site("object_top")?, site("object_bottom")?);
            let (tar_top_site, tar_bottom_site) = (site("target_top")?, site("target_bottom")?);
            // mj_envs measures the lengths on its sim right after loading; the sites are fixed
            // in their bodies, so any pose gives them. The model's default pose is used.
            let mut data = MjData::new(m);
            data.forward();
            let s = data.site_xpos();
            TaskIds::Pen {
                target_body: body("target")?,
                grasp_site: site("S_grasp")?,
                obj_body: body("Object")?,
                eps_ball_site: site("eps_ball")?,
                obj_top_site,
                obj_bottom_site,
                tar_top_site,
                tar_bottom_site,
                pen_length_m: retarget::linalg::dist(s[obj_top_site], s[obj_bottom_site]),
                tar_length_m: retarget::linalg::dist(s[tar_top_site], s[tar_bottom_site]),
            }
        }
    })
}

/// mj_envs v0 sets these at load: wrist actuators kp = 10, finger/thumb actuators kp = 1
/// (position servos: gain [kp,0,0], bias [0,−kp,0]). In every model here they equal what the XML
/// declares already.
pub(crate) fn apply_v0_gains(model: &mut MjModel) -> Result<(), SimError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_task_loads_with_its_dimensions_and_joint_order() {
        for task in Task::ALL {
            let m = TaskModel::load(task).unwrap();
            let spec = task.spec();
            assert_eq!(m.task(), task);
            let names = m.joint_names();
            assert_eq!(names.len(), spec.act_dim);
            assert_eq!(&names[..spec.arm_joints.len()], spec.arm_joints);
            assert_eq!(names[spec.arm_joints.len()], "WRJ1");
            assert_eq!(names.last().map(String::as_str), Some("THJ0"));
            assert_eq!(m.ctrl_range().len(), spec.act_dim);
            assert_eq!(m.joint_range().len(), spec.act_dim);
            let a: Vec<f64> = (0..spec.act_dim).map(|i| (i as f64 / 20.0) - 0.6).collect();
            let mut ctrl = vec![0.0; spec.act_dim];
            let mut back = vec![0.0; spec.act_dim];
            m.action_to_ctrl(&a, &mut ctrl);
            m.ctrl_to_action(&ctrl, &mut back);
            for (x, y) in a.iter().zip(&back) {
                assert!((x - y).abs() < 1e-12);
            }
            for (c, (lo, hi)) in ctrl.iter().zip(m.ctrl_range()) {
                assert!(*c >= lo - 1.0 && *c <= hi + 1.0);
            }
        }
    }

    #[test]
    fn the_v0_gain_overrides_equal_what_every_model_declares() {
        for task in Task::ALL {
            let spec = task.spec();
            let mut vfs = MjVfs::new();
            for (name, bytes) in embedded::ADROIT_FILES {
                let cname = CString::new(*name).unwrap();
                // SAFETY: as in `TaskModel::load`.
                let rc = unsafe {
                    mj_addBufferVFS(vfs.ffi_mut(), cname.as_ptr(), bytes.as_ptr().cast(), bytes.len() as i32)
                };
                assert_eq!(rc, 0);
            }
            let declared = MjModel::from_xml_vfs(spec.model_file, &vfs).unwrap();
            let loaded = TaskModel::load(task).unwrap();
            assert_eq!(declared.actuator_gainprm(), loaded.mj_model().actuator_gainprm(), "{task}");
            assert_eq!(declared.actuator_biasprm(), loaded.mj_model().actuator_biasprm(), "{task}");
            let kp: Vec<f64> = loaded.mj_model().actuator_gainprm().iter().map(|g| g[0]).collect();
            let wrist = spec.arm_joints.len();
            assert_eq!(&kp[wrist..wrist + 2], &[10.0, 10.0], "{task}");
            assert!(kp[wrist + 2..].iter().all(|k| *k == 1.0), "{task}");
        }
    }

    #[test]
    fn pen_lengths_are_the_sites_distances() {
        let m = TaskModel::load(Task::Pen).unwrap();
        match m.ids() {
            TaskIds::Pen { pen_length_m, tar_length_m, .. } => {
                assert!(pen_length_m > 0.1 && pen_length_m < 0.3, "{pen_length_m}");
                assert!(tar_length_m > 0.1 && tar_length_m < 0.3, "{tar_length_m}");
            }
            other => panic!("{other:?}"),
        }
    }
}
