//! The session format (work in progress).
