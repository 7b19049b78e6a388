//! Embeds the Adroit models of the four tasks into the crate and makes test binaries find libmujoco
//! (see `rpath`).
//!
//! Both inputs come from `scripts/deps.sh` (run by `make`), located through `.cargo/config.toml`.

use std::path::{Path, PathBuf};
use std::{env, fs};

fn main() {
    rpath::link_mujoco(&[]);
    println!("cargo::rerun-if-env-changed=DEXREC_ADROIT_DIR");

    let adroit = env::var("DEXREC_ADROIT_DIR").unwrap_or_else(|_| {
        panic!("DEXREC_ADROIT_DIR is not set: build through cargo in the repository (its .cargo/config.toml sets it)")
    });
    let adroit = PathBuf::from(adroit);
    if ["adroit_relocate.xml", "adroit_door.xml", "adroit_hammer.xml", "adroit_pen.xml"]
        .iter()
        .any(|f| !adroit.join(f).is_file())
    {
        panic!("an Adroit model is missing from {}: run `make deps` (or `scripts/deps.sh`) once", adroit.display());
    }
    println!("cargo::rerun-if-changed={}", adroit.display());
    let mut files = Vec::new();
    collect(&adroit, &adroit, &mut files);
    files.sort();
    let mut out = String::from(
        "/// Every file of the Adroit models (relocate, door, hammer, pen), as (path relative to the model root, bytes).\n\
         pub static ADROIT_FILES: &[(&str, &[u8])] = &[\n",
    );
    for rel in &files {
        let abs = adroit.join(rel);
        println!("cargo::rerun-if-changed={}", abs.display());
        out.push_str(&format!("    ({rel:?}, include_bytes!({:?})),\n", abs.display().to_string()));
    }
    out.push_str("];\n");
    let dst = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("adroit_files.rs");
    fs::write(&dst, out).expect("write adroit_files.rs");
}

fn collect(root: &Path, dir: &Path, out: &mut Vec<String>) {
    let entries = fs::read_dir(dir).unwrap_or_else(|e| panic!("read {}: {e}", dir.display()));
    for entry in entries {
        let path = entry.expect("dir entry").path();
        if path.is_dir() {
            collect(root, &path, out);
        } else {
            let rel = path.strip_prefix(root).expect("inside root");
            out.push(rel.to_string_lossy().replace('\\', "/"));
        }
    }
}
