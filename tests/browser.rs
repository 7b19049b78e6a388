//! The control page in a real browser: headless Chromium driven through chromedriver (W3C
//! WebDriver over HTTP). Opens the page with the token, clicks start, stop, save, waits for the
//! demo in the list, and takes a screenshot of the 3D view that must show the hand; does the same
//! with three.js blocked, where the view must say why it is empty; selects a demo, starts a
//! training job from the Train card and follows it to `done` in the jobs list.

mod common;

use std::time::Duration;

use common::webdriver::{Driver, save_png};
use common::{Daemon, TOKEN};
use serde_json::{Value, json};

/// Start, at least `steps` recorded steps, stop and save, all by clicking the page's buttons;
/// returns how many demos the page then lists.
fn record_from_page(drv: &Driver, d: &Daemon, steps: u64) -> Value {
    let phase_is = |what: &str| {
        format!("return document.querySelector('[data-testid=\"status-phase\"]').textContent.includes('{what}')")
    };
    drv.click("btn-start");
    drv.wait_for("recording", &phase_is("recording"));
    d.wait_status("recorded steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= steps);
    drv.click("btn-stop");
    drv.wait_for("stopped", &phase_is("stopped"));
    drv.click("btn-save");
    drv.wait_for(
        "the saved demo in the list",
        "const l = document.querySelectorAll('[data-testid=\"demo-list\"] [data-testid^=\"demo-item\"]'); \
         return l.length > 0 ? l.length : null;",
    )
}

#[test]
fn page_records_a_demo_and_shows_the_hand() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &[]);
    let drv = Driver::start(&dir.path().join("profile"));
    drv.cmd("/url", json!({"url": format!("{}/?token={TOKEN}", d.base)}));
    drv.wait_for("the scene and a first state", "return window.dexrecReady === true");

    // Motion-to-photon: hand frame at the daemon → its pose on this screen, on the daemon's
    // clock (ping exchange): the loop, the 30 Hz stream, the view's one-state smoothing and the
    // drawing (software WebGL here: most of it). Positive, and far below a second unless the
    // clocks are mapped wrong.
    let mtp = drv.wait_for(
        "motion-to-photon figures",
        "const m = window.dexrecStats.motion_to_photon_ms; return m.n >= 60 ? m : null;",
    );
    let (p50, p99) = (mtp["p50"].as_f64().unwrap(), mtp["p99"].as_f64().unwrap());
    eprintln!("motion-to-photon on loopback: p50 {p50} ms, p99 {p99} ms over {} frames", mtp["n"]);
    assert!(0.0 < p50 && p50 <= p99 && p99 < 1000.0, "{mtp}");
    let rtt = drv.script("return window.dexrecStats.clock.rtt_ms;").as_f64().unwrap();
    assert!((0.0..100.0).contains(&rtt), "a loopback ping takes {rtt} ms");

    let items = record_from_page(&drv, &d, 40);
    assert_eq!(items, json!(1));
    let demos = d.get_json("/api/demos");
    assert_eq!(demos.as_array().unwrap().len(), 1, "the page's save stored exactly one demo");

    // The 3D view: the hand is drawn skin-coloured, distinct from the grey table, the dark
    // background, the orange ball and the green target.
    let png = drv.element_screenshot("view");
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("control-page-view.png");
    std::fs::write(&out, &png).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(&png));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let px = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    let mut hand_like = 0usize;
    for p in buf[..w * h * px].chunks(px) {
        let (r, g, b) = (p[0] as i32, p[1] as i32, p[2] as i32);
        // Skin tone: red over blue by a margin, green close to red (the ball's green is half its red).
        if r > 120 && r - b > 35 && g * 10 > r * 7 && g > b {
            hand_like += 1;
        }
    }
    let share = hand_like as f64 / (w * h) as f64;
    eprintln!("view screenshot {w}×{h} at {}: {:.1}% hand-coloured pixels", out.display(), 100.0 * share);
    assert!(share > 0.01, "the hand should be visible in the 3D view ({:.2}% skin-coloured pixels)", 100.0 * share);
}

#[test]
fn page_without_three_js_still_records_and_says_why_the_view_is_empty() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &[]);
    let drv = Driver::start(&dir.path().join("profile"));
    // What a missing web/node_modules or a blocked CDN does: three.js never arrives.
    drv.block_urls(&["*/vendor/three/*"]);
    drv.cmd("/url", json!({"url": format!("{}/?token={TOKEN}", d.base)}));
    let msg = drv.wait_for(
        "the view's explanation",
        "const m = document.querySelector('[data-testid=\"view-message\"]'); \
         return !m.hidden && m.textContent.includes('three.js did not load') ? m.textContent : null;",
    );
    eprintln!("view message without three.js: {msg}");
    let why = drv.script("return window.dexrecStats.view;");
    assert!(why.as_str().unwrap().starts_with("three.js did not load"), "{why}");
    drv.wait_for("the websocket", "return window.dexrecStats.connected === true");
    drv.wait_for("the status from the stream", "return window.dexrecStats.states_received > 0");

    let items = record_from_page(&drv, &d, 20);
    assert_eq!(items, json!(1));
    let demos = d.get_json("/api/demos");
    assert_eq!(demos.as_array().unwrap().len(), 1, "the page's save stored exactly one demo");
    assert!(demos[0]["steps"].as_i64().unwrap() >= 20, "{demos}");
    assert_eq!(drv.script("return window.dexrecReady;"), json!(false), "no scene was drawn");
    assert_eq!(drv.script("return window.dexrecStats.frames_rendered;"), json!(0));
    save_png("page-without-three.png", &drv.screenshot());
}

/// Counts the elements matching a CSS selector inside the job item with `id`.
fn count_in_job(drv: &Driver, id: u64, css: &str) -> i64 {
    let js = format!(
        "const j = document.querySelector('[data-testid=\"job-item\"][data-job-id=\"{id}\"]'); \
         return j ? j.querySelectorAll('{css}').length : -1;"
    );
    drv.script(&js).as_i64().expect("a count")
}

#[test]
fn page_starts_a_training_job_and_follows_it_to_done() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &["--workers", "1", "--worker-threads", "1"]);
    let (code, up) = d.upload(&std::fs::read(common::fixture()).unwrap());
    assert_eq!(code, 201, "upload the fixture demo: {up}");
    let demo_id = up["demos"][0]["id"].as_i64().expect("the uploaded demo's id");

    // A demonstrator's phone first (the 3D view is then scrolled away while the form is used,
    // and not drawn), a researcher's desktop at the end.
    let drv = Driver::start(&dir.path().join("profile"));
    drv.set_window(390, 844);
    drv.cmd("/url", json!({"url": format!("{}/?token={TOKEN}", d.base)}));
    drv.wait_for("the narrow layout", "return window.innerWidth <= 400");
    drv.wait_for(
        "the uploaded demo in the list",
        &format!("return document.querySelector('[data-testid=\"demo-item\"][data-demo-id=\"{demo_id}\"]') !== null"),
    );
    drv.wait_for("the websocket", "return window.dexrecStats.connected === true");

    // Nothing selected: the page refuses before asking the daemon, and says what to do.
    drv.click("btn-train-start");
    let msg = drv.wait_for(
        "the no-demo toast",
        "const t = [...document.querySelectorAll('[data-testid=\"toast-error\"]')].map(e => e.textContent) \
         .find(t => t.includes('tick at least one demo')); return t || null;",
    );
    eprintln!("toast without a selection: {msg}");
    drv.dismiss_toasts();

    drv.click_css(&format!("[data-demo-id=\"{demo_id}\"] [data-testid=\"demo-select\"]"));
    drv.wait_for(
        "the selection count",
        "return document.querySelector('[data-testid=\"demo-selected-count\"]').textContent === '1 selected'",
    );
    drv.type_into("train-iterations", "2");
    drv.type_into("train-bc-epochs", "1");
    drv.type_into("train-eval-episodes", "1");

    // A value the daemon refuses: its 422 is shown as a toast naming the field, and the field
    // is marked; nothing is queued.
    drv.type_into("train-traj-per-iter", "0");
    drv.click("btn-train-start");
    let msg = drv.wait_for(
        "the daemon's error toast",
        "const t = [...document.querySelectorAll('[data-testid=\"toast-error\"]')].map(e => e.textContent) \
         .find(t => t.includes('/api/jobs')); return t || null;",
    );
    let msg = msg.as_str().unwrap().to_string();
    assert!(msg.contains("traj_per_iter"), "the error should name the field: {msg}");
    let marked = drv
        .script("return document.querySelector('[data-testid=\"train-traj-per-iter\"]').getAttribute('aria-invalid');");
    assert_eq!(marked, json!("true"), "the field the daemon named is marked");
    assert_eq!(d.get_json("/api/jobs"), json!([]), "a refused request queues nothing");
    drv.dismiss_toasts();

    drv.type_into("train-traj-per-iter", "2");
    drv.type_into("train-name", "browser tiny job");
    drv.click("btn-train-start");
    let id = drv
        .wait_for(
            "the job in the list",
            "const j = document.querySelector('[data-testid=\"job-list\"] [data-testid=\"job-item\"]'); \
             return j ? Number(j.dataset.jobId) : null;",
        )
        .as_u64()
        .unwrap();
    let job = d.get_json(&format!("/api/jobs/{id}"));
    assert_eq!(job["name"], json!("browser tiny job"));
    assert_eq!(job["demos"], json!([demo_id]), "the ticked demo, and only it");
    assert_eq!(job["config"]["iterations"], json!(2));
    assert_eq!(job["config"]["traj_per_iter"], json!(2));
    assert_eq!(job["config"]["bc"]["epochs"], json!(1));
    assert_eq!(job["config"]["eval"]["episodes"], json!(1));
    assert_eq!(job["config"]["space"], json!("original"));
    assert_eq!(job["config"]["seed"], json!(123), "an empty field takes the default");

    // Followed live (websocket `job` messages; the page is never reloaded).
    let sel = format!("[data-testid=\"job-item\"][data-job-id=\"{id}\"]");
    drv.wait_for_within(
        "the job to reach done in the page",
        Duration::from_secs(150),
        &format!(
            "const j = document.querySelector('{sel}'); if (!j) return null; \
             if (['failed', 'cancelled'].includes(j.dataset.jobState)) return 'ended ' + j.textContent; \
             return j.dataset.jobState === 'done' && \
                    j.querySelector('[data-testid=\"job-state\"]').textContent === 'done';"
        ),
    );
    let state = drv.script(&format!("return document.querySelector('{sel}').dataset.jobState;"));
    assert_eq!(state, json!("done"), "the job ended otherwise: {}", d.get_json(&format!("/api/jobs/{id}")));

    // The curve: one sampled point and one eval point per iteration, the BC point at x = 0.
    assert_eq!(count_in_job(&drv, id, "[data-testid=curve-sampled]"), 2, "a sampled point per iteration");
    assert_eq!(count_in_job(&drv, id, "[data-testid=curve-eval]"), 2, "an eval point per iteration");
    assert_eq!(count_in_job(&drv, id, "[data-testid=curve-bc]"), 1, "the BC point");
    let line_points = drv.script(&format!(
        "return document.querySelector('{sel} [data-testid=\"curve-line-sampled\"]') \
         .getAttribute('points').trim().split(/\\s+/).length;"
    ));
    assert_eq!(line_points, json!(2), "the sampled polyline has a vertex per iteration");
    // The points sit where the API's curve puts them: x = iterations done (1, 2 of 2), y = rate.
    let done = d.get_json(&format!("/api/jobs/{id}"));
    let points = done["curve"]["points"].as_array().unwrap();
    assert_eq!(points.len(), 2);
    let dots = drv.script(&format!(
        "return [...document.querySelectorAll('{sel} [data-testid=\"curve-sampled\"]')] \
         .map(c => [Number(c.getAttribute('cx')), Number(c.getAttribute('cy'))]);"
    ));
    for (i, (p, dot)) in points.iter().zip(dots.as_array().unwrap()).enumerate() {
        let rate = p["sampled_success_rate"].as_f64().unwrap();
        // The page's plot box: x from 36 to 340 - 10, y from 8 to 150 - 24 (100 % at the top).
        let want_x = 36.0 + (340.0 - 36.0 - 10.0) * (i as f64 + 1.0) / 2.0;
        let want_y = 8.0 + (150.0 - 8.0 - 24.0) * (1.0 - rate);
        let (x, y) = (dot[0].as_f64().unwrap(), dot[1].as_f64().unwrap());
        assert!(
            (x - want_x).abs() < 0.2 && (y - want_y).abs() < 0.2,
            "point {i} ({rate}) at {dot}, expected ({want_x}, {want_y})"
        );
    }
    let progress =
        drv.script(&format!("return document.querySelector('{sel} [data-testid=\"job-progress\"]').textContent;"));
    assert!(progress.as_str().unwrap().contains("2 iterations"), "progress text: {progress}");

    // Result links work as plain downloads (token in the URL).
    let hrefs = drv.script(&format!(
        "return Object.fromEntries([...document.querySelectorAll('{sel} [data-testid=\"job-file\"]')] \
         .map(a => [a.dataset.file, a.href]));"
    ));
    for name in ["policy.json", "log.jsonl", "log.csv", "success.svg"] {
        let href = hrefs[name].as_str().unwrap_or_else(|| panic!("no link to {name}: {hrefs}"));
        let (code, body) = common::status_body(ureq::get(href).call());
        assert_eq!(code, 200, "{href}: {}", String::from_utf8_lossy(&body));
        if name == "success.svg" {
            assert!(String::from_utf8_lossy(&body).contains("<svg"), "success.svg is an SVG");
        }
        if name == "log.jsonl" {
            assert_eq!(String::from_utf8_lossy(&body).lines().count(), 2, "a log line per iteration");
        }
    }
    assert_eq!(count_in_job(&drv, id, "[data-testid=job-cancel]"), 0, "a done job cannot be cancelled");
    drv.dismiss_toasts();

    // A second, long job: it shows up as queued or running with a Cancel button that works.
    drv.type_into("train-iterations", "500");
    drv.type_into("train-traj-per-iter", "50");
    drv.click("btn-train-start");
    let second = drv
        .wait_for(
            "the second job, newest first",
            &format!(
                "const j = document.querySelector('[data-testid=\"job-list\"] [data-testid=\"job-item\"]'); \
                 return j && Number(j.dataset.jobId) !== {id} ? Number(j.dataset.jobId) : null;"
            ),
        )
        .as_u64()
        .unwrap();
    let sel2 = format!("[data-testid=\"job-item\"][data-job-id=\"{second}\"]");
    drv.script("window.confirm = () => true; return null;");
    drv.click_css(&format!("{sel2} [data-testid=\"job-cancel\"]"));
    drv.wait_for(
        "the second job cancelled in the page",
        &format!("const j = document.querySelector('{sel2}'); return j && j.dataset.jobState === 'cancelled';"),
    );
    assert_eq!(d.get_json(&format!("/api/jobs/{second}"))["state"], json!("cancelled"));
    assert_eq!(count_in_job(&drv, second, "[data-testid=job-cancel]"), 0, "no Cancel on a cancelled job");

    // Screenshots for people to look at: phone, then desktop width.
    drv.script("document.querySelectorAll('#toasts .toast').forEach(t => t.remove()); return null;");
    let overflow = drv.script("return document.documentElement.scrollWidth - window.innerWidth;");
    assert!(overflow.as_i64().unwrap() <= 0, "the page scrolls sideways on a phone by {overflow} px");
    save_png("jobs-phone.png", &drv.element_screenshot("job-list"));
    save_png("train-phone.png", &drv.element_screenshot("train-form"));
    drv.script("document.querySelector('[data-testid=\"train-form\"]').scrollIntoView(); return null;");
    save_png("page-phone.png", &drv.screenshot());
    drv.set_window(1280, 900);
    drv.wait_for("the wide layout", "return window.innerWidth >= 1200");
    save_png("jobs-desktop.png", &drv.element_screenshot("job-list"));
    drv.script("document.querySelector('[data-testid=\"train-form\"]').scrollIntoView(); return null;");
    save_png("page-desktop.png", &drv.screenshot());
}
