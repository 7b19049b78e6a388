//! [`PalmIk`]: the damped least-squares inverse kinematics that places the palm site with the
//! arm's six joints — weighted per joint, pulled toward a nominal arm rotation in its null space,
//! clamped to the joint limits — and [`solve3`], its 3×3 solve.

use std::sync::Arc;

use mujoco_rs::prelude::*;
use retarget::linalg::norm;
use sim::tracker::ARM;
use sim::{ACT_DIM, AdroitModel, NQ};

/// Damped least-squares IK of the palm site over the six arm joints, on a kinematics-only
/// `MjData` (forward kinematics + `mj_comPos` only, no collisions or dynamics).
#[derive(Debug)]
pub(crate) struct PalmIk {
    data: MjData<Arc<MjModel>>,
    site: usize,
    lo: [f64; ARM],
    hi: [f64; ARM],
}

/// Share of the distance to the nominal rotation covered per IK iteration (null space).
const IK_POSTURE_RATE: f64 = 0.2;

impl PalmIk {
    /// An IK for `model` whose vertical slide (ARTy) stays under `arty_max_m`.
    pub fn new(model: &AdroitModel, arty_max_m: f64) -> Self {
        let data = MjData::new(model.shared_mj_model());
        let range = model.joint_range();
        let margin = 0.01;
        let mut lo = [0.0; ARM];
        let mut hi = [0.0; ARM];
        for j in 0..ARM {
            lo[j] = range[j].0 + if j == 1 { 0.0 } else { margin };
            hi[j] = range[j].1 - margin;
        }
        hi[1] = hi[1].min(arty_max_m);
        PalmIk { data, site: model.ids().grasp_site, lo, hi }
    }

    /// Palm site position at hand configuration `q` (30 joints).
    fn palm_at(&mut self, q: &[f64; ACT_DIM]) -> [f64; 3] {
        let qpos = self.data.qpos_mut();
        qpos[..ACT_DIM].copy_from_slice(q);
        qpos[ACT_DIM..].fill(0.0);
        self.data.kinematics();
        self.data.com_pos();
        self.data.site_xpos()[self.site]
    }

    /// Moves `q[..6]` so the palm site approaches `target`; returns the remaining distance.
    pub fn solve(
        &mut self,
        target: [f64; 3],
        nominal_rot: [f64; 3],
        weight: &[f64; ARM],
        q: &mut [f64; ACT_DIM],
        iters: usize,
    ) -> f64 {
        let mut err = f64::INFINITY;
        for _ in 0..iters {
            let p = self.palm_at(q);
            let e: [f64; 3] = std::array::from_fn(|k| target[k] - p[k]);
            err = norm(e);
            if err < 1e-5 {
                break;
            }
            let (jp, _) = self.data.jac_site(true, false, self.site);
            let nv = NQ;
            let jac = |r: usize, c: usize| jp[r * nv + c];
            // Posture step toward the nominal rotations, projected out of the palm task below.
            let mut post = [0.0; ARM];
            for k in 0..3 {
                post[3 + k] = IK_POSTURE_RATE * (nominal_rot[k] - q[3 + k]);
            }
            let mut free = [true; ARM];
            let mut dq = [0.0; ARM];
            for _ in 0..ARM {
                // Remaining task error after the fixed joints' and posture's contributions.
                let mut rem = e;
                for j in 0..ARM {
                    let d = if free[j] { post[j] } else { dq[j] };
                    for (r, v) in rem.iter_mut().enumerate() {
                        *v -= jac(r, j) * d;
                    }
                }
                let mut a = [[0.0; 3]; 3];
                for (r, row) in a.iter_mut().enumerate() {
                    for (c, cell) in row.iter_mut().enumerate() {
                        *cell = (0..ARM).filter(|&j| free[j]).map(|j| jac(r, j) * jac(c, j) / weight[j]).sum();
                    }
                    row[r] += 1e-6;
                }
                let x = solve3(&a, &rem);
                let mut clamped = false;
                for j in 0..ARM {
                    if !free[j] {
                        continue;
                    }
                    dq[j] = post[j] + (0..3).map(|r| jac(r, j) * x[r]).sum::<f64>() / weight[j];
                    let next = q[j] + dq[j];
                    if next < self.lo[j] || next > self.hi[j] {
                        dq[j] = next.clamp(self.lo[j], self.hi[j]) - q[j];
                        free[j] = false;
                        clamped = true;
                    }
                }
                if !clamped {
                    break;
                }
            }
            for j in 0..ARM {
                q[j] = (q[j] + dq[j]).clamp(self.lo[j], self.hi[j]);
            }
        }
        err
    }
}

/// Solves the symmetric positive-definite 3×3 system `a·x = b` (Cramer's rule).
fn solve3(a: &[[f64; 3]; 3], b: &[f64; 3]) -> [f64; 3] {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.abs() < 1e-18 {
        return [0.0; 3];
    }
    std::array::from_fn(|k| {
        let mut m = *a;
        for r in 0..3 {
            m[r][k] = b[r];
        }
        det(&m) / d
    })
}
