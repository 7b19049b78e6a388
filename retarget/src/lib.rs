//! Hand tracking in, Adroit actions out: the LeapMotion hand-frame model and the mapping from a
//! human hand onto the 30-DoF Adroit hand.
//!
//! This crate is pure: no I/O, no clocks, no MuJoCo. Frames come from `recordings` (MCAP replay,
//! leapjs import) or the device source in the `dexrec` binary; actions go to `sim`.
//!
//! # Layout
//!
//! - [`frame`]: [`HandFrame`] and its parts, in sensor units, with validation.
#![deny(missing_docs)]

pub mod frame;

pub use frame::{Bone, Digit, FrameError, Hand, HandFrame, HandKind, Palm, Quat, Vec3};
