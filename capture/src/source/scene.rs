//! What a simulated source sees of the loop: [`LiveScene`], a fixed-size copy of the scene after
//! a tick (phase, episode step, every joint's position and velocity, the ball's and the
//! target's placement), and [`SceneSlot`], where the loop leaves the newest one without waiting
//! and the source takes it.
//!
//! The loop writes with [`SceneSlot::offer`], a `try_lock`: if the source is copying the
//! previous scene out at that instant the loop skips this tick's scene (the source then sees one
//! a tick older) rather than wait. The source holds the lock only for a ~600-byte copy. Neither
//! side allocates.

use std::sync::Mutex;

use protocol::Phase;
use sim::NQ;

/// The scene after one tick of the loop: what the screen shows, as numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveScene {
    /// The loop's tick count when it was published (1 for the first tick).
    pub tick: u64,
    /// The episode's phase after the tick.
    pub phase: Phase,
    /// Steps recorded in this episode so far (0 before the first recorded step).
    pub steps: u64,
    /// Resets armed since the loop started (a new value at every arm, even to the same state).
    pub arms: u64,
    /// Recordings started since the loop started (the k-th recording of this run is k + 1 while
    /// it records).
    pub recordings: u64,
    /// Where the armed initial state placed the ball's body (the origin of its free joints), m.
    pub init_obj_pos: [f64; 3],
    /// The target's position, m.
    pub target_pos: [f64; 3],
    /// Every joint's position (36, qpos order: 30 arm and hand, then the ball's 6).
    pub qpos: [f64; NQ],
    /// Every joint's velocity (36).
    pub qvel: [f64; NQ],
}

/// The newest [`LiveScene`], shared by the loop (writer) and one simulated source (reader).
#[derive(Debug, Default)]
pub struct SceneSlot {
    newest: Mutex<Option<LiveScene>>,
}

impl SceneSlot {
    /// An empty slot (no scene until the loop's first tick).
    pub fn new() -> Self {
        SceneSlot::default()
    }

    /// Leaves `scene` for the source unless the source is reading the slot right now; never
    /// waits, never allocates. Whether it was left.
    pub fn offer(&self, scene: &LiveScene) -> bool {
        match self.newest.try_lock() {
            Ok(mut slot) => {
                *slot = Some(*scene);
                true
            }
            // The source panicked while copying: the slot still holds a whole scene (a copy of
            // a `Copy` value cannot be torn by a panic), so write through the poison.
            Err(std::sync::TryLockError::Poisoned(p)) => {
                *p.into_inner() = Some(*scene);
                true
            }
            Err(std::sync::TryLockError::WouldBlock) => false,
        }
    }

    /// The newest scene the loop left (`None` before its first tick).
    pub fn newest(&self) -> Option<LiveScene> {
        *self.newest.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(tick: u64) -> LiveScene {
        LiveScene {
            tick,
            phase: Phase::Armed,
            steps: 0,
            arms: 1,
            recordings: 0,
            init_obj_pos: [0.1, 0.2, 0.035],
            target_pos: [0.0, -0.1, 0.2],
            qpos: [0.0; NQ],
            qvel: [0.0; NQ],
        }
    }

    #[test]
    fn the_reader_gets_the_newest_scene_and_a_busy_slot_is_skipped_not_waited_on() {
        let slot = SceneSlot::new();
        assert_eq!(slot.newest(), None);
        assert!(slot.offer(&scene(1)));
        assert!(slot.offer(&scene(2)));
        assert_eq!(slot.newest().map(|s| s.tick), Some(2));
        // While the reader holds the slot the writer skips instead of blocking.
        let held = slot.newest.lock().unwrap();
        assert!(!slot.offer(&scene(3)));
        drop(held);
        assert_eq!(slot.newest().map(|s| s.tick), Some(2));
        assert!(slot.offer(&scene(4)));
        assert_eq!(slot.newest().map(|s| s.tick), Some(4));
    }
}
