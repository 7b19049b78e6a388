//! [`RunDir`]: a training run's output directory, and [`DirObserver`], which fills it as the run
//! goes. Layout:
//!
//! ```text
//! DIR/policy.json                          latest policy (dapg-gaussian-mlp-v1)
//! DIR/log.jsonl, DIR/log.csv               one line per RL iteration
//! DIR/success.svg                          success against iteration
//! DIR/checkpoints/iter_NNNNN.policy.json   policy after NNNNN RL iterations
//! DIR/checkpoints/iter_NNNNN.state.json    trainer state (baseline + its Adam state, log, config)
//! ```
//!
//! Files are written to a temporary name and renamed, so a crash leaves the previous version.
//! The state file is written after its policy file; [`RunDir::latest_checkpoint`] takes the
//! highest NNNNN with both.
//!
//! A new run goes into a directory without a run's files ([`RunDir::create_new`] refuses one
//! that has them): the old run is either resumed ([`RunDir::create`], then
//! [`RunDir::latest_checkpoint`]) or cleared first ([`RunDir::clear`], which removes only the
//! files above and leftover temporary files, nothing else in the directory).

use std::path::{Path, PathBuf};

use sim::GaussianMlpPolicy;

use crate::TrainError;
use crate::report::{csv, jsonl, success_svg};
use crate::trainer::{Checkpoint, Observer, Progress, TrainerState};

/// A run's output directory.
#[derive(Debug, Clone)]
pub struct RunDir {
    root: PathBuf,
}

fn write_atomic(path: &Path, text: &str) -> Result<(), TrainError> {
    crashsafe::write_atomic(path, text.as_bytes()).map_err(TrainError::io(path))
}

impl RunDir {
    /// Creates (or opens) the directory and its `checkpoints/`.
    pub fn create(root: impl Into<PathBuf>) -> Result<Self, TrainError> {
        let root = root.into();
        let ck = root.join("checkpoints");
        std::fs::create_dir_all(&ck).map_err(TrainError::io(&ck))?;
        Ok(RunDir { root })
    }

    /// Creates (or opens) the directory for a new run: refuses with [`TrainError::RunExists`]
    /// if it already holds a run's files ([`RunDir::run_files`]), which the new run would
    /// overwrite in part (its policy and logs) and mix with (the old checkpoints).
    pub fn create_new(root: impl Into<PathBuf>) -> Result<Self, TrainError> {
        let dir = Self::create(root)?;
        let files = dir.run_files()?;
        if files.is_empty() {
            return Ok(dir);
        }
        const SHOWN: usize = 4;
        let mut names: Vec<String> =
            files.iter().take(SHOWN).map(|f| f.strip_prefix(&dir.root).unwrap_or(f).display().to_string()).collect();
        if files.len() > SHOWN {
            names.push(format!("{} more", files.len() - SHOWN));
        }
        Err(TrainError::RunExists { path: dir.root, files: names })
    }

    /// The run's files in the directory: the latest policy, the logs, the plot, then every
    /// checkpoint file and leftover temporary file of an interrupted write (sorted by name).
    pub fn run_files(&self) -> Result<Vec<PathBuf>, TrainError> {
        let mut out = Vec::new();
        for name in ["policy.json", "log.jsonl", "log.csv", "success.svg"] {
            let p = self.root.join(name);
            if p.exists() {
                out.push(p);
            }
        }
        for dir in [self.root.clone(), self.root.join("checkpoints")] {
            let Ok(entries) = std::fs::read_dir(&dir) else { continue };
            let mut found = Vec::new();
            for e in entries {
                let name = e.map_err(TrainError::io(&dir))?.file_name();
                let name = name.to_string_lossy();
                let checkpoint = dir != self.root
                    && name.starts_with("iter_")
                    && (name.ends_with(".policy.json") || name.ends_with(".state.json"));
                if checkpoint || name.starts_with(crashsafe::TEMP_PREFIX) {
                    found.push(dir.join(&*name));
                }
            }
            found.sort();
            out.append(&mut found);
        }
        Ok(out)
    }

    /// Removes the run's files ([`RunDir::run_files`]), so that a new run starts clean; other
    /// files in the directory stay.
    pub fn clear(&self) -> Result<(), TrainError> {
        for f in self.run_files()? {
            std::fs::remove_file(&f).map_err(TrainError::io(&f))?;
        }
        Ok(())
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.root
    }

    /// Path of the latest policy.
    pub fn policy_path(&self) -> PathBuf {
        self.root.join("policy.json")
    }

    fn ck_paths(&self, iterations: usize) -> (PathBuf, PathBuf) {
        let base = self.root.join("checkpoints");
        (base.join(format!("iter_{iterations:05}.policy.json")), base.join(format!("iter_{iterations:05}.state.json")))
    }

    /// Writes a checkpoint, the latest policy, both logs and the plot.
    pub fn write_checkpoint(&self, c: &Checkpoint) -> Result<(), TrainError> {
        let (p, s) = self.ck_paths(c.state.completed_iterations);
        let policy_text = serde_json::to_string(&c.policy.to_file())
            .map_err(|e| TrainError::Format { path: p.clone(), message: e.to_string() })?;
        let state_text = serde_json::to_string(&c.state)
            .map_err(|e| TrainError::Format { path: s.clone(), message: e.to_string() })?;
        write_atomic(&p, &policy_text)?;
        write_atomic(&s, &state_text)?;
        write_atomic(&self.policy_path(), &policy_text)?;
        self.write_logs(&c.state)
    }

    /// Writes `log.jsonl`, `log.csv` and `success.svg` from a state's log.
    pub fn write_logs(&self, state: &TrainerState) -> Result<(), TrainError> {
        write_atomic(&self.root.join("log.jsonl"), &jsonl(&state.log))?;
        write_atomic(&self.root.join("log.csv"), &csv(&state.log))?;
        let c = &state.config;
        let starts = if c.task == sim::Task::Relocate { format!("{} space", c.space) } else { "v0 resets".into() };
        let title =
            format!("{} · {} · {starts} · {} traj/iter · seed {}", c.task, c.algorithm.name(), c.traj_per_iter, c.seed);
        write_atomic(&self.root.join("success.svg"), &success_svg(&state.log, state.bc.as_ref(), &title))
    }

    /// Reads one saved checkpoint.
    pub fn load_checkpoint(&self, iterations: usize) -> Result<Checkpoint, TrainError> {
        let (p, s) = self.ck_paths(iterations);
        let policy = GaussianMlpPolicy::load(&p)?;
        let text = std::fs::read_to_string(&s).map_err(TrainError::io(&s))?;
        let state: TrainerState =
            serde_json::from_str(&text).map_err(|e| TrainError::Format { path: s.clone(), message: e.to_string() })?;
        if state.completed_iterations != iterations {
            return Err(TrainError::Format {
                path: s,
                message: format!(
                    "field `completed_iterations` is {}; the file name says {iterations}",
                    state.completed_iterations
                ),
            });
        }
        Ok(Checkpoint { policy, state })
    }

    /// The completed iterations of the latest checkpoint, if any (read from the file names; the
    /// checkpoint itself is not loaded).
    pub fn latest_iteration(&self) -> Result<Option<usize>, TrainError> {
        let dir = self.root.join("checkpoints");
        let entries = std::fs::read_dir(&dir).map_err(TrainError::io(&dir))?;
        let mut best: Option<usize> = None;
        for e in entries {
            let name = e.map_err(TrainError::io(&dir))?.file_name();
            let name = name.to_string_lossy();
            let Some(k) = name.strip_prefix("iter_").and_then(|r| r.strip_suffix(".state.json")) else { continue };
            let Ok(k) = k.parse::<usize>() else { continue };
            if self.ck_paths(k).0.exists() && best.is_none_or(|b| k > b) {
                best = Some(k);
            }
        }
        Ok(best)
    }

    /// The checkpoint with the most iterations, if any.
    pub fn latest_checkpoint(&self) -> Result<Option<Checkpoint>, TrainError> {
        self.latest_iteration()?.map(|k| self.load_checkpoint(k)).transpose()
    }

    /// An observer that writes checkpoints here and forwards everything to `inner`.
    pub fn observer<'a>(&'a self, inner: &'a dyn Observer) -> DirObserver<'a> {
        DirObserver { dir: self, inner }
    }
}

/// Writes checkpoints into a [`RunDir`], then forwards to another observer.
pub struct DirObserver<'a> {
    dir: &'a RunDir,
    inner: &'a dyn Observer,
}

impl Observer for DirObserver<'_> {
    fn progress(&self, event: &Progress<'_>) {
        self.inner.progress(event);
    }

    fn checkpoint(&self, checkpoint: &Checkpoint) -> Result<(), TrainError> {
        self.dir.write_checkpoint(checkpoint)?;
        self.inner.checkpoint(checkpoint)
    }

    fn should_stop(&self) -> bool {
        self.inner.should_stop()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_new_run_refuses_a_directory_with_a_run_and_clear_removes_only_the_runs_files() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("run");
        RunDir::create_new(&root).expect("an empty directory takes a new run");
        std::fs::write(root.join("notes.txt"), "mine").unwrap();
        RunDir::create_new(&root).expect("files that are not a run's do not count");
        std::fs::write(root.join("policy.json"), "{}").unwrap();
        std::fs::write(root.join("log.csv"), "").unwrap();
        std::fs::write(root.join("checkpoints/iter_00003.policy.json"), "{}").unwrap();
        std::fs::write(root.join("checkpoints/iter_00003.state.json"), "{}").unwrap();
        std::fs::write(root.join(format!("checkpoints/{}1-0-x", crashsafe::TEMP_PREFIX)), "").unwrap();
        let e = RunDir::create_new(&root).unwrap_err();
        let TrainError::RunExists { path, files } = &e else { panic!("{e}") };
        assert_eq!(path, &root);
        assert_eq!(files.len(), 5, "four named, then how many more: {files:?}");
        assert_eq!(files[4], "1 more");
        assert!(files.contains(&"policy.json".to_string()), "{files:?}");
        let shown = e.to_string();
        assert!(shown.starts_with(&format!("{} already holds a training run (", root.display())), "{shown}");
        let dir = RunDir::create(&root).unwrap();
        assert_eq!(dir.run_files().unwrap().len(), 5);
        dir.clear().unwrap();
        assert_eq!(dir.run_files().unwrap(), Vec::<PathBuf>::new());
        assert_eq!(std::fs::read_to_string(root.join("notes.txt")).unwrap(), "mine", "other files stay");
        RunDir::create_new(&root).expect("a cleared directory takes a new run");
    }
}
