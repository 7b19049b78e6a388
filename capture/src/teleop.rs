//! The retargeter as the pipeline's [`Teleop`].

use retarget::{RetargetConfig, Retargeter, TrackStatus};
use sim::AdroitModel;

use crate::CaptureError;
use crate::pipeline::{Teleop, TeleopOutput, TeleopStatus};

/// `retarget::Retargeter` with the model's joint limits.
pub struct RetargetTeleop {
    inner: Retargeter,
}

impl RetargetTeleop {
    /// A retargeter for `model` with `config`.
    pub fn new(model: &AdroitModel, config: RetargetConfig) -> Result<Self, CaptureError> {
        config.validate()?;
        let limits = sim::limits_from_model(model)?;
        Ok(RetargetTeleop { inner: Retargeter::new(limits).with_config(config) })
    }

    /// A retargeter for a task model's actuated joints (`sim::TaskModel::joint_names`, its
    /// joint and control ranges): all 24 hand joints, the arm joints it has.
    pub fn for_model(joints: retarget::ModelJoints, config: RetargetConfig) -> Result<Self, CaptureError> {
        config.validate()?;
        Ok(RetargetTeleop { inner: Retargeter::for_model(joints).with_config(config) })
    }

    /// The same, starting from `calibration` (a stored one; see [`crate::calibrate`]).
    pub fn with_calibration(mut self, calibration: retarget::Calibration) -> Self {
        self.inner.set_calibration(calibration);
        self
    }
}

impl Teleop for RetargetTeleop {
    fn on_frame(&mut self, frame: &retarget::HandFrame) -> TeleopOutput {
        let out = self.inner.update(frame);
        TeleopOutput {
            targets: out.targets.0,
            action: out.action,
            model_action: out.model_action,
            tracked: out.status == TrackStatus::Tracked,
            status: TeleopStatus { state: Some(out.status), reason: out.reason },
        }
    }

    fn calibrator(&self) -> Option<retarget::Calibrator> {
        Some(retarget::Calibrator::for_model(self.inner.joints()))
    }

    fn set_calibration(&mut self, calibration: retarget::Calibration) -> bool {
        self.inner.set_calibration(calibration);
        true
    }
}
