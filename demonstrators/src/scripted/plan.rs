//! The script's plan: the [`Phase`]s of a grasp, the waypoints the palm heads for in each (relative
//! to the ball and the target), the minimum-jerk segments between them, and the blend of one
//! finger posture into another.

use retarget::linalg::{add, norm, sub};
use sim::{ModelIds, RelocateEnv, STEP_S};

use super::params::ScriptedParams;

/// What the script is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Moving the open hand to the pre-grasp point above the ball.
    Reach,
    /// Lowering the palm onto the ball.
    Descend,
    /// Closing the fingers and thumb around the ball.
    Close,
    /// Lifting the ball straight up.
    Lift,
    /// Carrying the ball to the target.
    Carry,
    /// Holding the ball at the target until the episode ends.
    Hold,
}

/// A minimum-jerk segment of the palm reference from `from` toward a (possibly moving) end point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Segment {
    /// Where the segment starts (world, m).
    pub from: [f64; 3],
    /// The step it starts at.
    pub start_step: usize,
    /// Its length in steps.
    pub steps: usize,
}

impl Segment {
    /// The reference at `step` on the way to `to`.
    pub fn point(&self, step: usize, to: [f64; 3]) -> [f64; 3] {
        let tau = ((step.saturating_sub(self.start_step)) as f64 / self.steps.max(1) as f64).min(1.0);
        let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
        std::array::from_fn(|k| self.from[k] + s * (to[k] - self.from[k]))
    }

    /// Whether the segment's time is up at `step`.
    pub fn done(&self, step: usize) -> bool {
        step >= self.start_step + self.steps
    }

    /// A segment from `from` toward `to` starting at `step`, as long as the distance takes at
    /// `speed_m_per_s`, and at least `min_s`.
    pub fn moving(from: [f64; 3], to: [f64; 3], step: usize, speed_m_per_s: f64, min_s: f64) -> Segment {
        let secs = (norm(sub(to, from)) / speed_m_per_s).max(min_s);
        Segment { from, start_step: step, steps: (secs / STEP_S).round() as usize }
    }

    /// A segment from `from` starting at `step` that lasts `secs` (at least one step).
    pub fn lasting(from: [f64; 3], step: usize, secs: f64) -> Segment {
        Segment { from, start_step: step, steps: steps_of(secs) }
    }
}

/// Steps in `secs` seconds, rounded, at least 1.
pub(crate) fn steps_of(secs: f64) -> usize {
    (secs / STEP_S).round().max(1.0) as usize
}

/// (ball, palm site, target) world positions now, m.
pub(crate) fn points(env: &RelocateEnv, ids: &ModelIds) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let d = env.mj_data();
    let sites = d.site_xpos();
    (d.xpos()[ids.obj_body], sites[ids.grasp_site], sites[ids.target_site])
}

/// Where the palm site grasps a ball at `ball_m`: the ball plus the grasp offset.
pub(crate) fn grasp_point(ball_m: [f64; 3], p: &ScriptedParams) -> [f64; 3] {
    add(ball_m, p.grasp_offset_m)
}

/// The pre-grasp point: above the grasp point and behind it (toward the arm).
pub(crate) fn reach_point(ball_m: [f64; 3], p: &ScriptedParams) -> [f64; 3] {
    let mut q = grasp_point(ball_m, p);
    q[1] -= p.pregrasp_back_m;
    q[2] += p.pregrasp_height_m;
    q
}

/// `a` moved a share `w` of the way to `b`, joint by joint.
pub(crate) fn blend(a: &[f64; 22], b: &[f64; 22], w: f64) -> [f64; 22] {
    std::array::from_fn(|i| a[i] + w * (b[i] - a[i]))
}
