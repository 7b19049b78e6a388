//! Files that survive a crash, for every crate that writes one.
//!
//! This crate owns two things and nothing else: writing a whole file so that a crash at any
//! moment leaves either the old file or the complete new one ([`AtomicFile`], [`write_atomic`]:
//! a temporary file in the same directory, `fsync`, rename, `fsync` of the directory), and
//! telling what a killed process left behind from what a live one is still writing
//! ([`leftovers`]: temporary names carry the writer's pid). It knows no formats.
//!
//! # Layout
//!
//! - [`atomic`]: [`AtomicFile`] and [`write_atomic`]; temporary names `.tmp-<pid>-<n>-<hint>`.
//! - [`leftovers`]: [`leftovers::remove_stale`], and the pid liveness check behind it.
//!
//! # Example
//!
//! ```
//! use std::io::Write;
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("policy.json");
//! crashsafe::write_atomic(&path, b"{}")?;
//! let mut f = crashsafe::AtomicFile::in_dir(dir.path(), "log")?;
//! f.file().write_all(b"line\n")?;
//! f.commit_to(&dir.path().join("log.jsonl"))?;
//! assert_eq!(std::fs::read(&path)?, b"{}");
//! # Ok::<(), std::io::Error>(())
//! ```
#![deny(missing_docs)]

pub mod atomic;
pub mod leftovers;

pub use atomic::{AtomicFile, TEMP_PREFIX, write_atomic};
