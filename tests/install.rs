//! The installed binary stands alone: `scripts/install.sh` (what `make install` runs) puts it and
//! libmujoco under a temporary prefix; with the repository hidden — an empty directory
//! bind-mounted over the clone in a private mount namespace, so neither the sources, `web/`,
//! `.deps/` nor `target/` can be reached — `serve` from the prefix answers, replays the recording
//! it carries and serves the page and three.js it carries, and the page loads and draws the hand
//! in a real browser. Needs root (mount namespaces); skipped with a message otherwise.

mod common;

use std::process::Command;

use common::webdriver::Driver;
use common::{Daemon, TOKEN};
use serde_json::json;

#[test]
fn the_installed_binary_serves_its_page_and_replays_its_recording_with_the_repo_hidden() {
    if !common::is_root() {
        eprintln!("not root: cannot hide the repository in a mount namespace; skipped");
        return;
    }
    let outside = tempfile::tempdir().unwrap();
    let prefix = outside.path().join("prefix");
    let dexrec = common::install(&prefix);
    assert!(prefix.join("lib/libmujoco.so.3.17.0").is_file() && prefix.join("lib/libmujoco.so").exists());
    let empty = outside.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let data = outside.path().join("data");
    let repo = common::repo_root().canonicalize().unwrap();
    assert!(!prefix.starts_with(&repo) && !data.starts_with(&repo), "the prefix must lie outside the repository");

    // In its own mount namespace the shell hides the clone, checks it is gone, and becomes the
    // daemon (exec: the test's Daemon owns the serve process itself).
    let mut cmd = Command::new("unshare");
    cmd.args(["--mount", "--propagation", "private", "--", "sh", "-c"])
        .arg(
            "mount --bind \"$1\" \"$2\" || exit 90; \
             if [ -e \"$2/Cargo.toml\" ] || [ -e \"$2/web/index.html\" ]; then exit 91; fi; \
             bin=\"$3\"; shift 3; exec \"$bin\" \"$@\"",
        )
        .arg("sh")
        .arg(&empty)
        .arg(&repo)
        .arg(&dexrec)
        .args(common::serve_args(&data))
        .current_dir(outside.path());
    let d = Daemon::spawn(cmd, &data);

    let status = d.wait_status("frames from the bundled recording", |s| s["frames"].as_u64().unwrap_or(0) > 50);
    let source = status["source"].as_str().unwrap();
    assert!(source.contains("bundled recording") && source.contains("looping"), "{status}");
    let (code, page) = d.get("/");
    assert_eq!(code, 200);
    assert!(String::from_utf8_lossy(&page).contains("/app.js"), "the page's index.html");
    let (code, three) = d.get("/vendor/three/build/three.module.js");
    assert_eq!(code, 200, "three.js is served from the binary");
    assert!(three.len() > 1000);
    assert_eq!(d.get("/no-such-file.js").0, 404);

    let drv = Driver::start(&outside.path().join("profile"));
    drv.cmd("/url", json!({"url": format!("{}/?token={TOKEN}", d.base)}));
    drv.wait_for("the scene drawn with a first state", "return window.dexrecReady === true");
    let view = drv.script("return window.dexrecStats.view;");
    assert_eq!(view, json!("ready"), "the 3D view loaded three.js and the scene");
}
