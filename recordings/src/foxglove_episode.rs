//! Foxglove's view of an episode, written into every episode MCAP beside our own channels, with
//! Foxglove's own JSON schemas (vendored from foxglove-sdk, `schemas/foxglove/`), so opening a
//! demo in Foxglove shows the hand moving in 3D and plots its joints with no extension:
//!
//! - [`TF_TOPIC`](crate::schemas::TF_TOPIC) (`foxglove.FrameTransforms`), one message per step: every body's pose in its
//!   parent body's frame (the model's kinematic tree, rooted at `world`), and the `target`
//!   frame. Foxglove's 3D panel draws each frame's axes and a line to its parent: the hand's
//!   skeleton.
//! - [`SCENE_TOPIC`](crate::schemas::SCENE_TOPIC) (`foxglove.SceneUpdate`), once at the start: a sphere locked to each body
//!   frame, the ball, the target's translucent sphere and the table, so the scene has volume.
//! - [`JOINTS_TOPIC`](crate::schemas::JOINTS_TOPIC) (`foxglove.JointStates`), one message per step: the 30 hand joints'
//!   positions and velocities, by name (`/joint_states.joints[:]{name=="FFJ1"}.position`).
//!
//! Relocate episodes only, for now: an episode of another task gets no Foxglove channels (its
//! model is not the relocate scene this module poses).
//!
//! Poses come from forward kinematics of each step's recorded joints (on a model copy this
//! module keeps per writer); timestamps are the steps' host times. Every required field of the
//! schemas is written, so each message validates against them.

use std::sync::OnceLock;

use retarget::JOINT_NAMES;
use serde_json::{Value, json};
use sim::{AdroitModel, InitState, RelocateEnv, scene::Scene};

use crate::episode::StepRecord;
use crate::step_state::StepStateExt;

/// The model and its scene, loaded once per process.
fn shared() -> Option<&'static (AdroitModel, Scene)> {
    static SHARED: OnceLock<Option<(AdroitModel, Scene)>> = OnceLock::new();
    SHARED
        .get_or_init(|| {
            AdroitModel::load().ok().map(|m| {
                let scene = Scene::from_model(&m);
                (m, scene)
            })
        })
        .as_ref()
}

fn time(us: i64) -> Value {
    let us = us.max(0);
    json!({ "sec": us / 1_000_000, "nsec": (us % 1_000_000) * 1000 })
}

fn r6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// Quaternion product a·b (w, x, y, z).
fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// Rotates v by the inverse of unit quaternion q.
fn rotate_inv(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let c = [q[0], -q[1], -q[2], -q[3]];
    let p = qmul(qmul(c, [0.0, v[0], v[1], v[2]]), q);
    [p[1], p[2], p[3]]
}

fn transform(t_us: i64, parent: &str, child: &str, pos: [f64; 3], q: [f64; 4]) -> Value {
    json!({
        "timestamp": time(t_us),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": { "x": r6(pos[0]), "y": r6(pos[1]), "z": r6(pos[2]) },
        "rotation": { "x": r6(q[1]), "y": r6(q[2]), "z": r6(q[3]), "w": r6(q[0]) },
    })
}

fn sphere(at: [f64; 3], diameter: f64, rgba: [f64; 4]) -> Value {
    json!({
        "pose": { "position": { "x": at[0], "y": at[1], "z": at[2] }, "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } },
        "size": { "x": diameter, "y": diameter, "z": diameter },
        "color": { "r": rgba[0], "g": rgba[1], "b": rgba[2], "a": rgba[3] },
    })
}

fn entity(t_us: i64, frame: &str, id: &str, spheres: Vec<Value>, cubes: Vec<Value>) -> Value {
    json!({
        "timestamp": time(t_us), "frame_id": frame, "id": id,
        "lifetime": { "sec": 0, "nsec": 0 }, "frame_locked": true, "metadata": [],
        "arrows": [], "cubes": cubes, "spheres": spheres, "cylinders": [], "lines": [],
        "triangles": [], "texts": [], "models": [],
    })
}

/// The Foxglove messages of one episode.
pub struct FoxgloveEpisode {
    env: RelocateEnv,
    scene: &'static Scene,
    init: InitState,
}

impl FoxgloveEpisode {
    /// For an episode starting at `init`; `None` when the model cannot be loaded (the episode
    /// is then written without Foxglove channels).
    pub fn new(init: &InitState) -> Option<Self> {
        let (model, scene) = shared()?;
        Some(FoxgloveEpisode { env: RelocateEnv::new(model), scene, init: init.clone() })
    }

    /// The scene message (`foxglove.SceneUpdate`) at `t_us`.
    pub fn scene_update(&self, t_us: i64) -> Value {
        let s = self.scene;
        let skin = [0.93, 0.74, 0.58, 1.0];
        let mut entities: Vec<Value> = s
            .bodies
            .iter()
            .enumerate()
            .skip(1)
            .filter(|(i, _)| *i != s.object_body)
            .map(|(_, name)| entity(t_us, name, &format!("body/{name}"), vec![sphere([0.0; 3], 0.018, skin)], vec![]))
            .collect();
        let ball = &s.bodies[s.object_body];
        entities.push(entity(t_us, ball, "ball", vec![sphere([0.0; 3], 0.07, [0.85, 0.51, 0.17, 1.0])], vec![]));
        let target_d = 2.0 * s.target_radius_m;
        entities.push(entity(
            t_us,
            "target",
            "target",
            vec![sphere([0.0; 3], target_d, [0.13, 0.87, 0.33, 0.35])],
            vec![],
        ));
        let table = json!({
            "pose": { "position": { "x": 0.0, "y": 0.0, "z": -0.001 }, "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } },
            "size": { "x": 1.2, "y": 1.2, "z": 0.002 },
            "color": { "r": 0.55, "g": 0.57, "b": 0.6, "a": 1.0 },
        });
        entities.push(entity(t_us, "world", "table", vec![], vec![table]));
        json!({ "deletions": [], "entities": entities })
    }

    /// The transforms (`foxglove.FrameTransforms`) and joints (`foxglove.JointStates`) of one
    /// step, posed from its recorded joints; `None` for a state the simulator refuses.
    pub fn step(&mut self, step: &StepRecord) -> Option<(Value, Value)> {
        let t = step.host_time_us;
        let state = step.state.as_relocate()?;
        self.env.show_pose(self.init.obj_pos, self.init.target_pos, &state.qpos).ok()?;
        let poses = self.env.body_poses_with_ball(state.obj_pos);
        let s = self.scene;
        let mut transforms = Vec::with_capacity(s.bodies.len() + 1);
        for (i, name) in s.bodies.iter().enumerate().skip(1) {
            let p = s.parents.get(i).copied().unwrap_or(0);
            let (c, par) = (&poses[i], &poses[p]);
            let (qc, qp) = ([c[3], c[4], c[5], c[6]], [par[3], par[4], par[5], par[6]]);
            let rel_pos = rotate_inv(qp, [c[0] - par[0], c[1] - par[1], c[2] - par[2]]);
            let rel_q = qmul([qp[0], -qp[1], -qp[2], -qp[3]], qc);
            let parent = if p == 0 { "world" } else { s.bodies[p].as_str() };
            transforms.push(transform(t, parent, name, rel_pos, rel_q));
        }
        transforms.push(transform(t, "world", "target", state.target_pos, [1.0, 0.0, 0.0, 0.0]));
        let joints: Vec<Value> = JOINT_NAMES
            .iter()
            .enumerate()
            .map(|(i, name)| json!({ "name": name, "position": state.qpos[i], "velocity": state.qvel[i] }))
            .collect();
        Some((json!({ "transforms": transforms }), json!({ "timestamp": time(t), "joints": joints })))
    }
}
