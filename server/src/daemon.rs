//! The capture daemon: real-time loop, store, REST API and websocket control page.
//!
//! # Layout
//!
//! - [`pipeline`]: one tick (frame → action → step → record), shared with headless replay.
//! - [`rt`]: the 100 Hz loop thread and its command/snapshot interface.
//! - [`store`]: demo files + SQLite index.

pub mod pipeline;
pub mod rt;
pub mod store;
