//! Each task's observation, reward (with mj_envs' bonuses, `ADD_BONUS_REWARDS = True`), goal and
//! done, read from the simulation exactly as its v0 `get_obs` and `step` compute them.
//!
//! | task | observation | goal | done |
//! |---|---|---|---|
//! | relocate (39) | qpos[:30], palm−obj, palm−target, obj−target | \|obj − target\| < 0.1 | never |
//! | door (39) | qpos[1:-2], latch, hinge, palm, handle, palm−handle, ±1 open | hinge ≥ 1.35 | never |
//! | hammer (46) | qpos[:-6], clip(qvel[-6:]), palm, hammer pos, hammer euler, nail, clip(nail sensor) | \|nail − goal\| < 0.01 | never |
//! | pen (45) | qpos[:-6], pen pos, pen qvel, pen axis, target axis, pos error, axis error | pos error < 0.075 and alignment > 0.95 | pen z < 0.075 |

use mujoco_rs::prelude::*;
use retarget::linalg::dist;

use crate::task::quat2euler;
use crate::task_model::TaskIds;

type Data = MjData<Box<MjModel>>;

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Writes the observation into `out` (which is the task's `obs_dim` long).
pub(crate) fn observe(ids: &TaskIds, d: &Data, out: &mut [f64]) {
    let qpos = d.qpos();
    let qvel = d.qvel();
    let sites = d.site_xpos();
    let mut w = Writer { out, at: 0 };
    match *ids {
        TaskIds::Relocate { obj_body, grasp_site, target_site } => {
            let (obj, palm, target) = (d.xpos()[obj_body], sites[grasp_site], sites[target_site]);
            w.put(&qpos[..30]);
            w.put(&sub(palm, obj));
            w.put(&sub(palm, target));
            w.put(&sub(obj, target));
        }
        TaskIds::Door { hinge_dof, grasp_site, handle_site, .. } => {
            let (palm, handle) = (sites[grasp_site], sites[handle_site]);
            let nq = qpos.len();
            let door_pos = qpos[hinge_dof];
            w.put(&qpos[1..nq - 2]);
            w.put(&[qpos[nq - 1], door_pos]);
            w.put(&palm);
            w.put(&handle);
            w.put(&sub(palm, handle));
            w.put(&[if door_pos > 1.0 { 1.0 } else { -1.0 }]);
        }
        TaskIds::Hammer { target_site, grasp_site, obj_body, nail_sensor, .. } => {
            let (nq, nv) = (qpos.len(), qvel.len());
            w.put(&qpos[..nq - 6]);
            for v in &qvel[nv - 6..] {
                w.put(&[v.clamp(-1.0, 1.0)]);
            }
            w.put(&sites[grasp_site]);
            w.put(&d.xpos()[obj_body]);
            w.put(&quat2euler(d.xquat()[obj_body]));
            w.put(&sites[target_site]);
            w.put(&[d.sensordata()[nail_sensor].clamp(-1.0, 1.0)]);
        }
        TaskIds::Pen { obj_body, eps_ball_site, .. } => {
            let (nq, nv) = (qpos.len(), qvel.len());
            let obj_pos = d.xpos()[obj_body];
            let desired_pos = sites[eps_ball_site];
            let (obj_orien, desired_orien) = pen_axes(ids, d);
            w.put(&qpos[..nq - 6]);
            w.put(&obj_pos);
            w.put(&qvel[nv - 6..]);
            w.put(&obj_orien);
            w.put(&desired_orien);
            w.put(&sub(obj_pos, desired_pos));
            w.put(&sub(obj_orien, desired_orien));
        }
    }
}

struct Writer<'a> {
    out: &'a mut [f64],
    at: usize,
}

impl Writer<'_> {
    fn put(&mut self, v: &[f64]) {
        self.out[self.at..self.at + v.len()].copy_from_slice(v);
        self.at += v.len();
    }
}

/// (pen axis, target axis): (top − bottom) / length of each, as pen-v0 computes them.
fn pen_axes(ids: &TaskIds, d: &Data) -> ([f64; 3], [f64; 3]) {
    match *ids {
        TaskIds::Pen {
            obj_top_site,
            obj_bottom_site,
            tar_top_site,
            tar_bottom_site,
            pen_length_m,
            tar_length_m,
            ..
        } => {
            let s = d.site_xpos();
            let o = sub(s[obj_top_site], s[obj_bottom_site]).map(|v| v / pen_length_m);
            let t = sub(s[tar_top_site], s[tar_bottom_site]).map(|v| v / tar_length_m);
            (o, t)
        }
        _ => ([0.0; 3], [0.0; 3]),
    }
}

/// (reward, goal_achieved, done) of the step that led to the current state.
pub(crate) fn reward_goal_done(ids: &TaskIds, d: &Data) -> (f64, bool, bool) {
    let sites = d.site_xpos();
    match *ids {
        TaskIds::Relocate { obj_body, grasp_site, target_site } => {
            let (obj, palm, target) = (d.xpos()[obj_body], sites[grasp_site], sites[target_site]);
            let palm_obj = dist(palm, obj);
            let obj_target = dist(obj, target);
            let mut reward = -0.1 * palm_obj;
            if obj[2] > 0.04 {
                reward += 1.0;
                reward -= 0.5 * dist(palm, target);
                reward -= 0.5 * obj_target;
            }
            if obj_target < 0.1 {
                reward += 10.0;
            }
            if obj_target < 0.05 {
                reward += 20.0;
            }
            (reward, obj_target < 0.1, false)
        }
        TaskIds::Door { hinge_dof, grasp_site, handle_site, .. } => {
            let (palm, handle) = (sites[grasp_site], sites[handle_site]);
            let door_pos = d.qpos()[hinge_dof];
            let mut reward = -0.1 * dist(palm, handle);
            reward += -0.1 * (door_pos - 1.57) * (door_pos - 1.57);
            reward += -1e-5 * d.qvel().iter().map(|v| v * v).sum::<f64>();
            if door_pos > 0.2 {
                reward += 2.0;
            }
            if door_pos > 1.0 {
                reward += 8.0;
            }
            if door_pos > 1.35 {
                reward += 10.0;
            }
            (reward, door_pos >= 1.35, false)
        }
        TaskIds::Hammer { target_site, grasp_site, obj_body, tool_site, goal_site, .. } => {
            let obj = d.xpos()[obj_body];
            let (palm, tool, target, goal) =
                (sites[grasp_site], sites[tool_site], sites[target_site], sites[goal_site]);
            let nail_goal = dist(target, goal);
            let mut reward = -0.1 * dist(palm, obj);
            reward -= dist(tool, target);
            reward -= 10.0 * nail_goal;
            reward -= 1e-2 * norm(d.qvel());
            if obj[2] > 0.04 && tool[2] > 0.04 {
                reward += 2.0;
            }
            if nail_goal < 0.020 {
                reward += 25.0;
            }
            if nail_goal < 0.010 {
                reward += 75.0;
            }
            (reward, nail_goal < 0.010, false)
        }
        TaskIds::Pen { obj_body, eps_ball_site, .. } => {
            let obj_pos = d.xpos()[obj_body];
            let (obj_orien, desired_orien) = pen_axes(ids, d);
            let pos_err = dist(obj_pos, sites[eps_ball_site]);
            let mut reward = -pos_err;
            let orien_similarity: f64 = obj_orien.iter().zip(&desired_orien).map(|(a, b)| a * b).sum();
            reward += orien_similarity;
            if pos_err < 0.075 && orien_similarity > 0.9 {
                reward += 10.0;
            }
            if pos_err < 0.075 && orien_similarity > 0.95 {
                reward += 50.0;
            }
            let done = obj_pos[2] < 0.075;
            if done {
                reward -= 5.0;
            }
            (reward, pos_err < 0.075 && orien_similarity > 0.95, done)
        }
    }
}
