//! A Foxglove view of the raw frames: one `foxglove.PosesInFrame` message per frame, one pose
//! per joint, in metres in the sensor frame (`frame_id` [`POSES_FRAME_ID`]).
//!
//! Pose order per hand: palm, elbow, wrist, then for each digit (thumb..pinky) the four bones'
//! base joints and the tip, each with the rotation of the bone it starts (the tip: the distal
//! bone's). So [`POSES_PER_HAND`] poses per hand, hands in the frame's order.

use retarget::{Bone, HandFrame, Quat, Vec3};
use serde_json::{Value, json};

/// Reference frame name of the poses.
pub const POSES_FRAME_ID: &str = "leap";
/// Poses per hand: palm, elbow, wrist, 5 digits × (4 bone bases + tip).
pub const POSES_PER_HAND: usize = 3 + 5 * 5;

fn pose(position_mm: Vec3, q: Quat) -> Value {
    json!({
        "position": { "x": position_mm[0] / 1000.0, "y": position_mm[1] / 1000.0, "z": position_mm[2] / 1000.0 },
        "orientation": { "x": q[1], "y": q[2], "z": q[3], "w": q[0] },
    })
}

/// The `foxglove.PosesInFrame` message for one frame (timestamp: host time, or device time
/// when the host time is unknown).
pub fn hand_poses(frame: &HandFrame) -> Value {
    let t_us = if frame.host_time_us > 0 { frame.host_time_us } else { frame.device_time_us }.max(0);
    let mut poses = Vec::with_capacity(frame.hands.len() * POSES_PER_HAND);
    for h in &frame.hands {
        poses.push(pose(h.palm.position_mm, h.palm.orientation));
        poses.push(pose(h.arm.prev_joint_mm, h.arm.rotation));
        poses.push(pose(h.arm.next_joint_mm, h.arm.rotation));
        for d in &h.digits {
            for b in &d.bones {
                poses.push(pose(b.prev_joint_mm, b.rotation));
            }
            let tip: &Bone = &d.bones[3];
            poses.push(pose(tip.next_joint_mm, tip.rotation));
        }
    }
    json!({
        "timestamp": { "sec": t_us / 1_000_000, "nsec": (t_us % 1_000_000) * 1000 },
        "frame_id": POSES_FRAME_ID,
        "poses": poses,
    })
}
