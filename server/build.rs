//! The `dexrec` binary's build script: where it finds libmujoco at run time (see `rpath`), and
//! the control page it carries.
//!
//! - Run-time search path: `$ORIGIN`, `$ORIGIN/../lib`, the install prefix's absolute `lib/`
//!   when `make install` builds with `DEXREC_LIBDIR` (the loader ignores `$ORIGIN` for a binary
//!   given capabilities with `setcap`), then the clone's `.deps/mujoco`.
//! - The page: every file of `web/` the page serves (HTML, JavaScript, CSS, images; not
//!   `node_modules/`, the npm and lint files) and, of three.js (`web/node_modules/three`, from
//!   `make web`), exactly the files the page's modules import, followed through their own
//!   imports; written as `OUT_DIR/web_files.rs`, a table of (URL path, bytes). Without
//!   `web/node_modules/three` the page is embedded without three.js and says so in its 3D view
//!   (a warning here says to run `make web`).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::{env, fs};

fn main() {
    println!("cargo::rerun-if-env-changed=DEXREC_LIBDIR");
    let libdir = env::var("DEXREC_LIBDIR").unwrap_or_default();
    rpath::link_mujoco(&[libdir.as_str()]);
    embed_page();
}

/// The page's own files: served at `/<name>`.
fn page_files(web: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let entries = fs::read_dir(web).unwrap_or_else(|e| panic!("reading {}: {e}", web.display()));
    for entry in entries {
        let path = entry.expect("a directory entry").path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        let served = ["html", "js", "css", "svg", "png", "ico", "webmanifest"]
            .iter()
            .any(|ext| name.ends_with(&format!(".{ext}")));
        if path.is_file() && served && !name.ends_with(".config.js") {
            out.push(name);
        }
    }
    out.sort();
    out
}

/// Import specifiers of a JavaScript module (`import … from 'x'`, `export … from 'x'`,
/// `import 'x'`, `import('x')`).
fn imports(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for marker in ["from", "import"] {
        let mut rest = text;
        while let Some(i) = rest.find(marker) {
            let after = rest[i + marker.len()..].trim_start();
            let after = after.strip_prefix('(').map(str::trim_start).unwrap_or(after);
            if let Some(q) = after.chars().next().filter(|c| *c == '\'' || *c == '"')
                && let Some(end) = after[1..].find(q)
            {
                out.push(after[1..1 + end].to_string());
            }
            rest = &rest[i + marker.len()..];
        }
    }
    out
}

/// The file of three.js (relative to the package root) a specifier names from `from_dir` (a
/// directory inside the package, `None` for the page's own modules), if it is three.js's.
fn three_file(spec: &str, from_dir: Option<&Path>) -> Option<PathBuf> {
    if spec == "three" {
        return Some(PathBuf::from("build/three.module.js"));
    }
    if let Some(addon) = spec.strip_prefix("three/addons/") {
        return Some(Path::new("examples/jsm").join(addon));
    }
    let dir = from_dir?;
    if !(spec.starts_with("./") || spec.starts_with("../")) {
        return None;
    }
    let mut out = dir.to_path_buf();
    for part in spec.split('/') {
        match part {
            "." => {}
            ".." => {
                out.pop();
            }
            p => out.push(p),
        }
    }
    Some(out)
}

fn embed_page() {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let web = manifest.join("../web");
    let web = web.canonicalize().unwrap_or(web);
    println!("cargo::rerun-if-changed={}", web.display());
    let mut table: Vec<(String, PathBuf)> = Vec::new();
    let mut wanted: Vec<PathBuf> = Vec::new();
    for name in page_files(&web) {
        let path = web.join(&name);
        println!("cargo::rerun-if-changed={}", path.display());
        if name.ends_with(".js") {
            let text = fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
            wanted.extend(imports(&text).iter().filter_map(|s| three_file(s, None)));
        }
        table.push((name, path));
    }
    let three = web.join("node_modules/three");
    if three.join("package.json").is_file() {
        println!("cargo::rerun-if-changed={}", three.join("package.json").display());
        let mut seen = BTreeSet::new();
        while let Some(rel) = wanted.pop() {
            if !seen.insert(rel.clone()) {
                continue;
            }
            let path = three.join(&rel);
            let text = fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("three.js file {} (imported by the page): {e}", path.display()));
            let dir = rel.parent().map(Path::to_path_buf).unwrap_or_default();
            wanted.extend(imports(&text).iter().filter_map(|s| three_file(s, Some(&dir))));
        }
        for rel in seen {
            let url = format!("vendor/three/{}", rel.to_string_lossy().replace('\\', "/"));
            table.push((url, three.join(rel)));
        }
    } else {
        println!(
            "cargo::warning=web/node_modules/three is missing: the binary's page will have no 3D view; run `make web` and build again"
        );
    }
    let mut out = String::from(
        "/// Every file of the control page, as (URL path without the leading `/`, bytes).\n\
         pub static WEB_FILES: &[(&str, &[u8])] = &[\n",
    );
    for (url, path) in &table {
        out.push_str(&format!("    ({url:?}, include_bytes!({:?})),\n", path.display().to_string()));
    }
    out.push_str("];\n");
    let dst = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("web_files.rs");
    fs::write(&dst, out).expect("write web_files.rs");
}
