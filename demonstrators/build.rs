//! Lets this crate's tests find libmujoco without LD_LIBRARY_PATH: a dependency's
//! link arguments do not reach final binaries, so each package that links one says it itself.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
