//! [`JointTracker`]: joint targets (30 values, joint units) to the normalised actions that make
//! the relocate environment's servos reach them — the environment's position-control interface.
//! Used by the capture daemon's teleoperation, whose retargeter outputs joint targets, and by the
//! `demonstrators` crate (the scripted controller, the simulated person, the bridged runs).
//!
//! Why a tracker: the arm actuators are not pure position servos. Their force is
//! `500·ctrl − 200·q`, so a constant control settles at `q = 2.5·ctrl` minus the gravity sag (48 N
//! on the vertical slide), and the slides ring (damping ratio ≈ 0.3). [`JointTracker`] turns a
//! joint target into the control that holds it: gravity and Coriolis compensation from MuJoCo's
//! `qfrc_bias`, a stiffer PD on the arm, the plain servo on the fingers. Why its default velocity
//! gain is small: see the `demonstrators` crate's `scripted` module (near-critical damping makes
//! actions that behaviour cloning cannot learn).

use crate::ACT_DIM;
use crate::env::{Action, RelocateEnv};
use crate::model::AdroitModel;

/// Arm joints (ARTx ARTy ARTz ARRx ARRy ARRz), the first six of qpos.
pub const ARM: usize = 6;
/// Arm + wrist joints: the ones with gravity compensation in [`JointTracker`].
pub const ARM_WRIST: usize = 8;

/// Turns a joint target (30 values, joint units) into the action that makes the environment's
/// servos hold it: for the arm and wrist, `force = qfrc_bias + kp·(target − q) − kd·q̇` mapped
/// through each actuator's affine law `force = gain·ctrl + bias₁·q`; for the fingers the plain
/// servo (`ctrl = target`).
#[derive(Debug, Clone)]
pub struct JointTracker {
    gain: [f64; ARM_WRIST],
    bias_q: [f64; ARM_WRIST],
    /// Proportional gain per arm/wrist joint (N/m or N·m/rad).
    pub kp: [f64; ARM_WRIST],
    /// Velocity gain per arm/wrist joint (N·s/m or N·m·s/rad), on top of the joint damping.
    pub kd: [f64; ARM_WRIST],
    /// Share of the joints' own damping force at the target velocity that is fed forward.
    pub ff_damping: f64,
    model: AdroitModel,
}

impl JointTracker {
    /// A tracker for `model`'s actuators with the default gains: slides kp 1000, rotations kp 400,
    /// wrist its own kp 10, and a tenth of [`near_critical`](Self::near_critical)'s velocity gain
    /// with no damping feed-forward, so that the actions it records stay close to a function of
    /// what a policy observes (see the module docs).
    pub fn new(model: &AdroitModel) -> Self {
        let mut t = Self::near_critical(model);
        t.kd = t.kd.map(|kd| 0.1 * kd);
        t.ff_damping = 0.0;
        t
    }

    /// The stiffest tracking: slides kp 1000 with kd 60/60/150 on top of the joints' own damping
    /// (near-critical for the 5 kg arm), the damping force at the target velocity fed forward.
    /// With it in every phase the script succeeded on all 100 states of `success_table`, but its
    /// actions are mostly velocity feedback and do not clone.
    pub fn near_critical(model: &AdroitModel) -> Self {
        let m = model.mj_model();
        let gain = std::array::from_fn(|i| m.actuator_gainprm()[i][0]);
        let bias_q = std::array::from_fn(|i| m.actuator_biasprm()[i][1]);
        JointTracker {
            gain,
            bias_q,
            kp: [1000.0, 1000.0, 1000.0, 400.0, 400.0, 400.0, 10.0, 10.0],
            kd: [60.0, 60.0, 150.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ff_damping: 1.0,
            model: model.clone(),
        }
    }

    /// Controls (joint units, actuator order) that drive `env` toward `target`, moving at
    /// `target_vel` (joint units per second; zeros to hold still).
    pub fn ctrl(&self, env: &RelocateEnv, target: &[f64; ACT_DIM], target_vel: &[f64; ACT_DIM]) -> [f64; ACT_DIM] {
        let d = env.mj_data();
        let (q, qd, bias) = (d.qpos(), d.qvel(), d.qfrc_bias());
        let damping = env.mj_data().model().dof_damping();
        let mut ctrl = *target;
        for j in 0..ARM_WRIST {
            let force = bias[j]
                + self.kp[j] * (target[j] - q[j])
                + self.kd[j] * (target_vel[j] - qd[j])
                + self.ff_damping * damping[j] * target_vel[j];
            ctrl[j] = (force - self.bias_q[j] * q[j]) / self.gain[j];
        }
        ctrl
    }

    /// The normalised action (clipped to [-1, 1]) that drives `env` toward `target`.
    pub fn action(&self, env: &RelocateEnv, target: &[f64; ACT_DIM], target_vel: &[f64; ACT_DIM]) -> Action {
        let a = self.model.ctrl_to_action(&self.ctrl(env, target, target_vel));
        Action(a.map(|v| v.clamp(-1.0, 1.0)))
    }
}
