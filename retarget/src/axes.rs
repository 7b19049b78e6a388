//! The two coordinate frames and the rotation between them.
//!
//! The LeapMotion reports millimetres in a right-handed frame with x to the demonstrator's right,
//! y up and z toward the demonstrator. The relocate scene is seen from its `fixed` camera at
//! (0, −0.7, 0.7) looking along +y: x to the demonstrator's right, y away from them, z up, in
//! metres. So a sensor vector (x, y, z) is the sim vector (x, −z, y) ([`LEAP_TO_SIM`]), a proper
//! rotation. With that map, a right forearm pointing away from the demonstrator (sensor −z), palm
//! down, is the Adroit's `forearm` body at rest: euler (−1.57, 0, 3.14) turns its z (toward the
//! fingers) to world +y, its y (the back of the hand) to world +z and its x (thumb side) to
//! world −x.

use crate::linalg::Mat3;

/// Sensor → sim axes: sim = LEAP_TO_SIM · sensor, i.e. (x, y, z) ↦ (x, −z, y).
pub const LEAP_TO_SIM: Mat3 = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];

/// The sensor reports millimetres; the hand's own geometry is drawn at this many mm per sim m.
pub const MM_PER_M: f64 = 1000.0;
