//! Lets this package's binaries and tests find libmujoco without LD_LIBRARY_PATH (see `rpath`).
fn main() {
    rpath::link_mujoco(&[]);
}
