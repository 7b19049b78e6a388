//! [`Synthesizer`]: Leap-like hand frames from Adroit joint configurations, by MuJoCo's forward
//! kinematics — what a LeapMotion would report if the Adroit were the hand over it.
//!
//! The joint configuration (36 qpos values, or the 30 arm and hand joints) is written with
//! [`RelocateEnv::set_qpos_kinematic`]; the world poses of the hand bodies (`forearm`, `wrist`,
//! `palm`, `ffproximal` … `lfdistal`, `lfmetacarpal`, `thbase` … `thdistal`) and fingertip sites
//! (`S_fftip` … `S_thtip`) become a [`retarget::kinematics::AdroitPoses`], which
//! [`retarget::synthetic::hand_from_poses`] draws in sensor coordinates. That is the exact
//! inverse of `retarget`'s mapping, so retargeting a synthesized frame recovers the joints (up to
//! the two filled-in rolls; see `retarget::pose`). The retargeter's joint limits for the same
//! model come from `sim::limits_from_model`. Its errors are the environment's ([`SimError`]: a
//! configuration's length or values, a name the model lacks).

use mujoco_rs::prelude::*;
use retarget::kinematics::{AdroitPoses, BodyPose, DigitPoses};
use retarget::synthetic::{SynthOptions, hand_from_poses};
use retarget::{Hand, HandFrame, SensorMap};
use sim::{ACT_DIM, AdroitModel, NQ, RelocateEnv, SimError};

/// Body and site ids of one digit.
#[derive(Debug, Clone, Copy)]
struct DigitIds {
    metacarpal: Option<usize>,
    proximal: usize,
    middle: usize,
    distal: usize,
    tip_site: usize,
}

/// Ids of everything the synthesizer reads.
#[derive(Debug, Clone, Copy)]
struct Ids {
    forearm: usize,
    wrist: usize,
    palm: usize,
    digits: [DigitIds; 5],
}

impl Ids {
    fn lookup(m: &MjModel) -> Result<Self, SimError> {
        let body = |name: &str| {
            m.name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .ok_or_else(|| SimError::MissingName { kind: "body", name: name.into() })
        };
        let site = |name: &str| {
            m.name_to_id(MjtObjBase::mjOBJ_SITE, name)
                .ok_or_else(|| SimError::MissingName { kind: "site", name: name.into() })
        };
        let finger = |p: &str, meta: Option<&str>| -> Result<DigitIds, SimError> {
            Ok(DigitIds {
                metacarpal: meta.map(body).transpose()?,
                proximal: body(&format!("{p}proximal"))?,
                middle: body(&format!("{p}middle"))?,
                distal: body(&format!("{p}distal"))?,
                tip_site: site(&format!("S_{p}tip"))?,
            })
        };
        Ok(Ids {
            forearm: body("forearm")?,
            wrist: body("wrist")?,
            palm: body("palm")?,
            digits: [
                finger("th", Some("thbase"))?,
                finger("ff", None)?,
                finger("mf", None)?,
                finger("rf", None)?,
                finger("lf", Some("lfmetacarpal"))?,
            ],
        })
    }
}

/// Synthesizes Leap-like frames; owns one environment used for kinematics only.
#[derive(Debug)]
pub struct Synthesizer {
    env: RelocateEnv,
    ids: Ids,
    map: SensorMap,
    opts: SynthOptions,
}

impl Synthesizer {
    /// A synthesizer with the default calibration and mapping (`SensorMap::default()`).
    pub fn new(model: &AdroitModel) -> Result<Self, SimError> {
        let ids = Ids::lookup(model.mj_model())?;
        Ok(Synthesizer { env: RelocateEnv::new(model), ids, map: SensorMap::default(), opts: SynthOptions::default() })
    }

    /// Uses another sensor map (it must be the one the retargeter uses, to invert it).
    pub fn with_map(mut self, map: SensorMap) -> Self {
        self.map = map;
        self
    }

    /// Sets the hand id, visible time and palm velocity the hands carry.
    pub fn with_options(mut self, opts: SynthOptions) -> Self {
        self.opts = opts;
        self
    }

    /// The sensor map in use.
    pub fn map(&self) -> &SensorMap {
        &self.map
    }

    /// World poses of the hand bodies for a configuration: 36 qpos values, or the 30 arm and
    /// hand joints (the object's joints then stay at 0; they do not move the hand).
    pub fn poses(&mut self, qpos: &[f64]) -> Result<AdroitPoses, SimError> {
        let mut full = [0.0; NQ];
        match qpos.len() {
            NQ => full.copy_from_slice(qpos),
            ACT_DIM => full[..ACT_DIM].copy_from_slice(qpos),
            n => return Err(SimError::length("qpos (36, or the 30 hand joints)", NQ, n)),
        }
        self.env.set_qpos_kinematic(&full)?;
        Ok(poses_of(&self.env, &self.ids))
    }

    /// The hand a LeapMotion would report for a configuration.
    pub fn hand(&mut self, qpos: &[f64]) -> Result<Hand, SimError> {
        let poses = self.poses(qpos)?;
        Ok(hand_from_poses(&poses, &self.map, &self.opts))
    }

    /// A one-hand frame at `time_us` (device and host time alike).
    pub fn frame(&mut self, qpos: &[f64], frame_id: u64, time_us: i64) -> Result<HandFrame, SimError> {
        let hand = self.hand(qpos)?;
        Ok(retarget::synthetic::frame_with(hand, frame_id, time_us))
    }

    /// World position (m) of every fingertip site (thumb, index, middle, ring, little) for a
    /// configuration.
    pub fn fingertips_m(&mut self, qpos: &[f64]) -> Result<[[f64; 3]; 5], SimError> {
        let poses = self.poses(qpos)?;
        Ok(poses.digits.map(|d| d.tip_m))
    }
}

fn poses_of(env: &RelocateEnv, ids: &Ids) -> AdroitPoses {
    let d = env.mj_data();
    let (xpos, xmat, site) = (d.xpos(), d.xmat(), d.site_xpos());
    let body = |b: usize| {
        let m = xmat[b];
        BodyPose { pos_m: xpos[b], rot: [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]] }
    };
    let digit = |g: &DigitIds| DigitPoses {
        metacarpal: g.metacarpal.map(body),
        proximal: body(g.proximal),
        middle: body(g.middle),
        distal: body(g.distal),
        tip_m: site[g.tip_site],
    };
    AdroitPoses {
        forearm: body(ids.forearm),
        wrist: body(ids.wrist),
        palm: body(ids.palm),
        digits: ids.digits.map(|g| digit(&g)),
    }
}
