//! The capture daemon: real-time loop, store, REST API and websocket control page.
//!
//! # Layout
//!
//! - [`store`]: demo files + SQLite index.

pub mod store;
