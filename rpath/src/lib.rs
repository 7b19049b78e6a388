//! Where a package's binaries and tests find `libmujoco.so` at run time, said once for every
//! build script of the workspace.
//!
//! `mujoco-rs` links against the library in `MUJOCO_DYNAMIC_LINK_DIR` (`.deps/mujoco`, set by
//! `.cargo/config.toml`), but a dependency's link arguments do not reach final binaries: each
//! package that builds a binary or a test that links MuJoCo calls [`link_mujoco`] from its
//! `build.rs`. The run-time search path it writes (`DT_RUNPATH`) is, in order:
//!
//! 1. `$ORIGIN` and `$ORIGIN/../lib`: the directory of the binary itself and `../lib` beside it,
//!    so an installed or copied binary (`make install PREFIX=DIR` puts `bin/dexrec` and
//!    `lib/libmujoco.so*` under DIR) runs wherever it is put, with no environment variables;
//! 2. `extra` directories the caller names (the `dexrec` binary adds its install prefix's
//!    absolute `lib/`: the dynamic loader ignores `$ORIGIN` for a binary given capabilities with
//!    `setcap`, as the real-time loop asks);
//! 3. the absolute `MUJOCO_DYNAMIC_LINK_DIR`, so binaries and tests run in place in the clone.
//!
//! A package's `build.rs` is then one line: `fn main() { rpath::link_mujoco(&[]); }`.
#![deny(missing_docs)]

/// The environment variable naming the directory MuJoCo's shared library was linked from.
pub const MUJOCO_DIR_VAR: &str = "MUJOCO_DYNAMIC_LINK_DIR";

/// The run-time search path, in the order the dynamic loader tries it: `$ORIGIN`,
/// `$ORIGIN/../lib`, then `extra`, then `mujoco_dir` (empty entries are left out).
pub fn search_path(extra: &[&str], mujoco_dir: Option<&str>) -> String {
    let mut dirs = vec!["$ORIGIN", "$ORIGIN/../lib"];
    dirs.extend(extra.iter().copied().filter(|d| !d.is_empty()));
    dirs.extend(mujoco_dir.filter(|d| !d.is_empty()));
    dirs.join(":")
}

/// Prints the cargo instructions that give every binary, test, example and bench of the calling
/// package the search path of [`search_path`] (call it from `build.rs`).
pub fn link_mujoco(extra: &[&str]) {
    println!("cargo::rerun-if-env-changed={MUJOCO_DIR_VAR}");
    let dir = std::env::var(MUJOCO_DIR_VAR).ok();
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", search_path(extra, dir.as_deref()));
}

#[cfg(test)]
mod tests {
    use super::search_path;

    #[test]
    fn the_binarys_own_directories_come_first_then_the_callers_then_the_clones() {
        assert_eq!(search_path(&[], None), "$ORIGIN:$ORIGIN/../lib");
        assert_eq!(
            search_path(&["/opt/dexrec/lib", ""], Some("/src/.deps/mujoco")),
            "$ORIGIN:$ORIGIN/../lib:/opt/dexrec/lib:/src/.deps/mujoco"
        );
        assert_eq!(search_path(&[], Some("")), "$ORIGIN:$ORIGIN/../lib");
    }
}
