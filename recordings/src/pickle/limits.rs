//! What one pickle may build ([`LoadLimits`]): how deep containers may nest and how many bytes
//! of values it may build, memo references counted as copies of what they reference.
//!
//! The budget is in bytes of [`Value`]s (each `VALUE_BYTES`, plus its text or bytes). Every
//! opcode builds at most one value, so a pickle that references no memo slot builds at most
//! `VALUE_BYTES` (24) bytes per byte of input plus the bytes it carries: a DAPG pickle of numpy
//! arrays builds about 1.1× its size, one of Python lists of floats about 3×, of small ints 12×.
//! [`LoadLimits::for_input`] allows `BUDGET_PER_INPUT_BYTE` (32×) that, and at least
//! `BUDGET_FLOOR_BYTES` (64 MiB) so small files may share memo entries freely; a memo bomb
//! (a few KB of nested references that expand to gigabytes) stops at the reference that goes
//! over, after O(input) work.

use super::value::Value;

/// Bytes one value is charged (its size in memory).
pub(super) const VALUE_BYTES: u64 = std::mem::size_of::<Value>() as u64;
/// Containers inside containers, at most: a DAPG pickle nests 7 (list, dict, ndarray, state
/// tuple, dtype, its args); Python's own pickler gives up near 1000. 100 levels keep dropping
/// and walking a value a few tens of KB of stack.
pub const MAX_DEPTH: u32 = 100;
/// The budget per byte of input.
pub const BUDGET_PER_INPUT_BYTE: u64 = 32;
/// The smallest budget (64 MiB).
pub const BUDGET_FLOOR_BYTES: u64 = 64 << 20;

/// How deep and how large one load may build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadLimits {
    /// Deepest nesting of containers (a container of scalars is 1 deep).
    pub max_depth: u32,
    /// Bytes of values the load may build, memo references and `DUP` counted as full copies.
    pub budget_bytes: u64,
}

impl LoadLimits {
    /// The limits for an input of `len` bytes: [`MAX_DEPTH`], and a budget of
    /// `max(BUDGET_FLOOR_BYTES, BUDGET_PER_INPUT_BYTE × len)`.
    pub fn for_input(len: usize) -> LoadLimits {
        LoadLimits {
            max_depth: MAX_DEPTH,
            budget_bytes: (len as u64).saturating_mul(BUDGET_PER_INPUT_BYTE).max(BUDGET_FLOOR_BYTES),
        }
    }
}
