//! The script's numbers: [`ScriptedParams`] (speeds, heights, times, IK weights, what counts as a
//! drop), [`Pursuit`] (a hand that heads for what it looks at, for the simulated person), and the
//! two finger postures measured off the DAPG expert, [`GRASP_FINGERS_RAD`] and
//! [`PRESHAPE_FINGERS_RAD`].

use sim::tracker::ARM;

/// The power grasp the expert closes on the ball: its mean finger, little-finger and thumb
/// *controls* (joint units, qpos indices 8..30) while holding the ball (see the module docs).
/// Controls, not positions: the ball stops the fingers short of them, and the difference is the
/// grip (finger servos have kp = 1).
pub const GRASP_FINGERS_RAD: [f64; 22] = [
    -0.01, 0.80, 0.86, 1.14, // FFJ3..0
    0.13, 0.79, 0.93, 0.81, // MFJ3..0
    -0.08, 0.46, 0.99, 1.04, // RFJ3..0
    0.68, -0.27, 0.72, 1.51, 1.09, // LFJ4..0
    0.77, 1.18, 0.21, -0.28, -0.53, // THJ4..0
];

/// The open hand while reaching: fingers lightly flexed, thumb swung out (the expert's joint
/// positions on its way to the ball, about 0.25 s into an original-space episode, rounded).
pub const PRESHAPE_FINGERS_RAD: [f64; 22] = [
    0.25, 0.45, 0.15, 0.05, // FFJ3..0
    0.05, 0.10, 0.25, 0.15, // MFJ3..0
    -0.15, 0.05, 0.45, 0.35, // RFJ3..0
    0.05, -0.30, 0.05, 0.30, 0.25, // LFJ4..0
    -1.00, 0.50, 0.15, 0.15, -0.05, // THJ4..0
];

/// Tunable parameters of the script (lengths in metres, times in seconds).
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedParams {
    /// Palm site − ball centre when grasped (world frame): the expert's mean while holding.
    pub grasp_offset_m: [f64; 3],
    /// Height of the pre-grasp point above the grasp point.
    pub pregrasp_height_m: f64,
    /// How far the pre-grasp point lies behind the grasp point (toward the arm, −y), so the
    /// fingers come down in front of the ball instead of landing on it.
    pub pregrasp_back_m: f64,
    /// Mean palm speed while reaching.
    pub speed_m_per_s: f64,
    /// Mean palm speed while carrying the ball.
    pub carry_speed_m_per_s: f64,
    /// The palm counts as arrived at a waypoint within this distance.
    pub arrive_tolerance_m: f64,
    /// Longest wait for the palm to arrive after its reference has (then the script goes on).
    pub arrive_timeout_s: f64,
    /// Shortest reach or carry segment.
    pub min_move_s: f64,
    /// Descent from the pre-grasp point to the grasp point.
    pub descend_s: f64,
    /// Closing the fingers from the pre-shape to the grasp.
    pub close_s: f64,
    /// Extra time holding still after closing, before lifting.
    pub settle_s: f64,
    /// Straight-up lift before the carry starts.
    pub lift_height_m: f64,
    /// Duration of that lift.
    pub lift_s: f64,
    /// Gain (1/s) of the integral correction that pulls the ball onto the target while holding.
    pub hold_gain_per_s: f64,
    /// Limit of that correction.
    pub hold_correction_max_m: f64,
    /// Arm rotations (ARRx ARRy ARRz) the IK prefers while grasping. ARRx pitches the hand down;
    /// 0.235 rad puts the palm site at the ball's centre height with the vertical slide at 0.
    pub nominal_arm_rot_rad: [f64; 3],
    /// IK cost of moving each arm joint while reaching and grasping: the rotations cost more, so
    /// the slides position the palm and the hand keeps the orientation it grasps with.
    pub grasp_ik_weight: [f64; ARM],
    /// IK cost per arm joint while lifting, carrying and holding: the vertical slide costs more,
    /// because its servo barely lifts the arm against gravity; pitching the arm (ARRx) lifts.
    pub carry_ik_weight: [f64; ARM],
    /// Wrist (WRJ1 WRJ0) target throughout.
    pub wrist_rad: [f64; 2],
    /// Highest ARTy (vertical slide) target: near its 0.2 m limit the servo cannot hold the arm up.
    pub arty_max_m: f64,
    /// Ball further than this from its grasped place in the hand counts as dropped (then regrasp).
    pub drop_distance_m: f64,
    /// How the palm reference moves: `None` along the planned minimum-jerk segments (the
    /// script), or by visual pursuit of each waypoint from where the palm is seen ([`Pursuit`]).
    pub pursuit: Option<Pursuit>,
    /// Reach-to-grasp coupling: while descending, the hand starts closing as the palm nears the
    /// grasp point — not at all at the first distance (m), halfway at the second — and the close
    /// goes on from there. `None`: the hand stays open until the close phase (the script).
    pub grasp_coupling_m: Option<(f64, f64)>,
}

/// Visual pursuit: each step the palm reference is the palm as seen plus a share of the way to
/// the current waypoint, capped — a hand that heads for what it looks at, so the command is a
/// function of where the palm, ball and target are (what a policy observes too) rather than of
/// the time since a segment started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pursuit {
    /// Share of the distance to the waypoint the reference leads the palm by.
    pub lead_fraction: f64,
    /// Longest lead (m).
    pub max_lead_m: f64,
}

impl Default for ScriptedParams {
    fn default() -> Self {
        ScriptedParams {
            grasp_offset_m: [0.005, -0.033, 0.0],
            pregrasp_height_m: 0.06,
            pregrasp_back_m: 0.03,
            speed_m_per_s: 1.5,
            carry_speed_m_per_s: 1.5,
            arrive_tolerance_m: 0.015,
            arrive_timeout_s: 0.1,
            min_move_s: 0.15,
            descend_s: 0.1,
            close_s: 0.1,
            settle_s: 0.03,
            lift_height_m: 0.03,
            lift_s: 0.08,
            hold_gain_per_s: 3.0,
            hold_correction_max_m: 0.05,
            nominal_arm_rot_rad: [0.235, 0.0, 0.05],
            grasp_ik_weight: [1.0, 1.0, 1.0, 6.0, 6.0, 6.0],
            carry_ik_weight: [1.0, 6.0, 1.0, 1.0, 6.0, 6.0],
            wrist_rad: [0.07, -0.03],
            arty_max_m: 0.17,
            drop_distance_m: 0.06,
            pursuit: None,
            grasp_coupling_m: None,
        }
    }
}
