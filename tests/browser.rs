//! The control page in a real browser: headless Chromium driven through chromedriver (W3C
//! WebDriver over HTTP). Opens the page with the token, clicks start, stop, save, waits for the
//! demo in the list, and takes a screenshot of the 3D view that must show the hand; does the same
//! with three.js blocked, where the view must say why it is empty; selects a demo, starts a
//! training job from the Train card and follows it to `done` in the jobs list; and, as a phone
//! (390×844 at DPR 3, touch taps), measures motion-to-photon, calibrates, reviews a saved demo to
//! its last step, watches π0 at a corrective state, records from it, re-records and excludes.

mod common;

use recordings::StepStateExt;
use std::time::Duration;

use common::webdriver::{Driver, save_png};
use common::{Daemon, TOKEN};
use serde_json::{Value, json};

/// How long the page may take to draw the 60 frames motion-to-photon is measured over: a hang
/// guard, not a timing assertion. Software WebGL beside three other browser tests on a 2-core
/// machine under a training run here did not draw 60 in 60 s.
const MTP_FRAMES_WITHIN: Duration = Duration::from_secs(180);

/// Motion-to-photon, hand frame at the daemon → its pose on the page's screen, on the daemon's
/// clock (ping exchange): the loop, the 30 Hz stream, the view's one-state smoothing and the
/// drawing (software WebGL here: most of it). Waits for 60 measured frames; returns p50, p99 (ms)
/// and the count. How long a frame takes depends on the machine's load (a loaded 2-core CI run
/// gave a p50 of 1337 ms and a p99 of 3738 ms), so the figures are held to what holds on any
/// machine: every measured frame reached the daemon after it started and was drawn before now,
/// so with the clocks mapped right (to within half the best ping) each is positive and under the
/// daemon's lifetime plus a ping. Mapped wrong (ms for µs, the wrong clock, the offset's sign)
/// they are negative or hours to decades.
fn motion_to_photon(drv: &Driver, d: &Daemon) -> (f64, f64, u64) {
    let mtp = drv.wait_for_within(
        "motion-to-photon figures",
        MTP_FRAMES_WITHIN,
        "const m = window.dexrecStats.motion_to_photon_ms; return m.n >= 60 ? m : null;",
    );
    let rtt = drv.script("return window.dexrecStats.clock.rtt_ms;").as_f64().unwrap();
    let lifetime_ms = d.started.elapsed().as_secs_f64() * 1e3;
    let (p50, p99) = (mtp["p50"].as_f64().unwrap(), mtp["p99"].as_f64().unwrap());
    assert!(0.0 < p50 && p50 <= p99 && p99 <= lifetime_ms + rtt, "{mtp} within the daemon's {lifetime_ms} ms");
    assert!((0.0..=lifetime_ms).contains(&rtt), "a loopback ping took {rtt} ms in a daemon {lifetime_ms} ms old");
    (p50, p99, mtp["n"].as_u64().unwrap())
}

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

    let (p50, p99, n) = motion_to_photon(&drv, &d);
    eprintln!("motion-to-photon on loopback: p50 {p50} ms, p99 {p99} ms over {n} frames");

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

/// The value of `[data-testid=...]`'s text.
fn text_of(drv: &Driver, testid: &str) -> String {
    let v = drv.script(&format!("return document.querySelector('[data-testid=\"{testid}\"]').textContent;"));
    v.as_str().unwrap_or_default().to_string()
}

/// Waits until the button with `testid` is enabled (or disabled, with `enabled` false).
fn wait_enabled(drv: &Driver, testid: &str, enabled: bool) {
    drv.wait_for(
        &format!("{testid} {}", if enabled { "enabled" } else { "disabled" }),
        &format!("return document.querySelector('[data-testid=\"{testid}\"]').disabled === {};", !enabled),
    );
}

/// Start, at least `steps` steps, Stop, Save, each by a finger's tap once it is enabled; returns
/// the newest demo once the store lists `demos`.
fn tap_record(drv: &Driver, d: &Daemon, steps: u64, demos: usize) -> Value {
    wait_enabled(drv, "btn-start", true);
    drv.tap("btn-start");
    d.wait_status("recorded steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= steps);
    wait_enabled(drv, "btn-stop", true);
    drv.tap("btn-stop");
    wait_enabled(drv, "btn-save", true);
    drv.tap("btn-save");
    let list = d.wait_json("/api/demos", "the saved demo", std::time::Duration::from_secs(30), |l| {
        l.as_array().unwrap().len() == demos
    });
    list[0].clone()
}

/// Scrubs the review bar to its last step (the range input's value and its `input` event, as a
/// finger's drag ends) and waits until the view draws it; returns `stats.review`.
fn scrub_to_last(drv: &Driver) -> Value {
    drv.script(
        "const s = document.querySelector('[data-testid=\"review-scrub\"]'); s.value = s.max; \
         s.dispatchEvent(new Event('input', {bubbles: true})); return null;",
    );
    drv.wait_for(
        "the last step drawn",
        "const r = window.dexrecStats.review; if (!r.open || r.index !== r.steps - 1 || !r.ball) return null; \
         const d = Math.max(...r.ball.map((v, k) => Math.abs(v - r.obj_pos[k]))); return d < 1e-4 ? r : null;",
    )
}

#[test]
fn on_a_phone_the_demonstrator_reviews_watches_pi0_records_calibrates_and_rerecords() {
    use common::episodes::{expert_episode, held_hand};
    let dir = tempfile::tempdir().unwrap();
    // A hand held still (so calibrating from it works), π0 and its failure queue.
    let held = dir.path().join("held.mcap");
    held_hand(&held, 0.02, 5.0);
    let states = sim::InitSpace::Full.sample_n(3, 21);
    let queue = dir.path().join("queue.json");
    std::fs::write(&queue, serde_json::to_string(&states).unwrap()).unwrap();
    let pi0 = dir.path().join("pi0.json");
    sim::expert_policy().save(&pi0).unwrap();
    let (held_s, queue_s, pi0_s) = (held.to_str().unwrap(), queue.to_str().unwrap(), pi0.to_str().unwrap());
    let d = Daemon::start(
        &dir.path().join("data"),
        &["--replay", held_s, "--loop", "--queue", queue_s, "--queue-policy", pi0_s],
    );
    // A demo worth watching: the expert carrying the ball, uploaded as any MCAP would be.
    let expert_file = dir.path().join("expert.mcap");
    let init = sim::InitSpace::Restrictive.sample_n(1, 4).remove(0);
    let steps = expert_episode(&expert_file, &init, 150);
    let (code, up) = d.upload(&std::fs::read(&expert_file).unwrap());
    assert_eq!(code, 201, "{up}");
    let watched = up["demos"][0]["id"].as_i64().unwrap();

    let drv = Driver::start_phone(&dir.path().join("profile"), &common::webdriver::Phone::UPRIGHT);
    drv.cmd("/url", json!({"url": format!("{}/?token={TOKEN}", d.base)}));
    drv.wait_for("the scene and a first state", "return window.dexrecReady === true");
    let screen = drv.script("return [window.innerWidth, window.devicePixelRatio, navigator.maxTouchPoints];");
    assert_eq!(screen, json!([390, 3, 1]), "phone emulation with touch");
    let no_scroll = "return document.documentElement.scrollWidth <= window.innerWidth;";

    // Motion-to-photon on loopback.
    let (p50, p99, n) = motion_to_photon(&drv, &d);
    eprintln!("phone, loopback: motion-to-photon p50 {p50} ms, p99 {p99} ms over {n} frames");
    assert!(text_of(&drv, "status-motion-to-photon").ends_with(" ms"));

    // Calibrate: the held hand becomes the neutral pose.
    drv.tap("btn-calibrate");
    drv.wait_for(
        "the calibration",
        "return document.querySelector('[data-testid=\"calibration-status\"]').textContent.startsWith('calibrated');",
    );
    let cal = d.get_json("/api/calibration");
    assert_eq!((cal["source"].as_str(), cal["frames"].as_u64()), (Some("measured"), Some(100)), "{cal}");

    // Review the uploaded demo: the live view pauses, the controls are off, the last step's
    // counter and ball are the file's.
    drv.wait_for("the demo list", &format!("return !!document.querySelector('[data-demo-id=\"{watched}\"]');"));
    drv.tap_css(&format!("[data-demo-id=\"{watched}\"] [data-testid=\"demo-review\"]"));
    drv.wait_for("the review", "return window.dexrecStats.review.open === true;");
    wait_enabled(&drv, "btn-start", false);
    wait_enabled(&drv, "btn-calibrate", false);
    let r = scrub_to_last(&drv);
    let last = steps.last().unwrap();
    let goal = steps.iter().filter(|s| s.goal_achieved).count();
    assert_eq!((r["steps"].as_u64(), r["step"].as_u64()), (Some(150), Some(u64::from(last.step))), "{r}");
    assert_eq!(text_of(&drv, "review-step"), format!("step {} / {} · goal {goal}", last.step, last.step));
    let ball: Vec<f64> = r["ball"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    for k in 0..3 {
        assert!(
            (ball[k] - last.state.as_relocate().unwrap().obj_pos[k]).abs() < 1e-4,
            "rendered ball {ball:?} vs the MCAP's {:?}",
            last.state.as_relocate().unwrap().obj_pos
        );
    }
    assert!((ball[2] - init.obj_pos[2]).abs() > 0.02, "the expert lifted the ball: {ball:?}");
    assert_eq!(drv.script(no_scroll), json!(true), "no horizontal scroll while reviewing");
    drv.dismiss_toasts();
    save_png("phone-review.png", &drv.screenshot());
    drv.tap("review-close");
    drv.wait_for("live again", "return window.dexrecStats.review.open === false;");
    wait_enabled(&drv, "btn-start", true);

    // Corrective mode: arm the worst failure, see its rank and π0's return there, watch π0.
    drv.script(
        "const m = document.querySelector('[data-testid=\"select-mode\"]'); m.value = 'corrective'; \
                m.dispatchEvent(new Event('change', {bubbles: true})); return null;",
    );
    drv.tap("btn-reset");
    drv.wait_for(
        "armed",
        "const s = window.dexrecStats.last_state; return s.phase === 'armed' && s.queue_entry !== null;",
    );
    let entry = d.get_json("/api/queue")[0].clone();
    let summary = d.get_json(&format!("/api/queue/{}/rollout?summary=true", entry["id"]));
    let shown = format!("π0 return {:.1}", summary["total_return"].as_f64().unwrap());
    let armed = drv.wait_for(
        "π0's return at the armed entry",
        &format!("const t = document.querySelector('[data-testid=\"queue-armed\"]').textContent; return t.includes({}) ? t : null;", json!(shown)),
    );
    assert!(armed.as_str().unwrap().contains("rank 1 of 3"), "{armed}");
    assert_eq!(text_of(&drv, "queue-left"), "3 of 3 left");
    drv.dismiss_toasts();
    drv.script(
        "document.querySelector('[data-testid=\"queue-panel\"]').scrollIntoView({block: 'center'}); return null;",
    );
    save_png("phone-queue-panel.png", &drv.element_screenshot("queue-panel"));
    wait_enabled(&drv, "btn-watch-policy", true);
    drv.tap("btn-watch-policy");
    drv.wait_for("π0's rollout", "const r = window.dexrecStats.review; return r.open && r.kind === 'policy';");
    let r = scrub_to_last(&drv);
    let rollout = d.get_json(&format!("/api/queue/{}/rollout", entry["id"]));
    assert_eq!(r["steps"].as_u64(), Some(sim::HORIZON as u64));
    assert_eq!(r["obj_pos"], rollout["steps"][sim::HORIZON - 1]["obj_pos"]);
    drv.dismiss_toasts();
    save_png("phone-watch-pi0.png", &drv.screenshot());
    drv.tap("review-close");
    drv.wait_for("live again", "return window.dexrecStats.review.open === false;");

    // Record from that same state.
    let corrective = tap_record(&drv, &d, 30, 2);
    assert_eq!(corrective["mode"], "corrective");
    assert_eq!(corrective["init_state"], entry["init_state"]);
    assert!(corrective["tags"].as_array().unwrap().contains(&json!(format!("queue:{}", entry["id"]))));
    drv.wait_for(
        "2 of 3 left",
        "return document.querySelector('[data-testid=\"queue-left\"]').textContent === '2 of 3 left';",
    );

    // Re-record it: the same state armed again, saved as a re-recording; then exclude it.
    let cid = corrective["id"].as_i64().unwrap();
    drv.wait_for("the new demo in the list", &format!("return !!document.querySelector('[data-demo-id=\"{cid}\"]');"));
    drv.tap_css(&format!("[data-demo-id=\"{cid}\"] [data-testid=\"demo-rerecord\"]"));
    drv.wait_for(
        "re-armed",
        &format!("const s = window.dexrecStats.last_state; return s.phase === 'armed' && s.rerecord_of === {cid};"),
    );
    assert_eq!(d.get_json("/api/status")["init"], entry["init_state"]);
    let again = tap_record(&drv, &d, 10, 3);
    assert!(again["tags"].as_array().unwrap().contains(&json!(format!("rerecord:{cid}"))), "{again}");
    assert_eq!(again["init_state"], entry["init_state"]);
    let aid = again["id"].as_i64().unwrap();
    drv.wait_for(
        "the re-recording in the list",
        &format!("return !!document.querySelector('[data-demo-id=\"{aid}\"]');"),
    );
    drv.tap_css(&format!("[data-demo-id=\"{aid}\"] [data-testid=\"demo-exclude\"]"));
    drv.wait_for(
        "excluded",
        &format!("const b = document.querySelector('[data-demo-id=\"{aid}\"] [data-testid=\"demo-select\"]'); return b && b.disabled;"),
    );
    assert!(d.get_json(&format!("/api/demos/{aid}"))["tags"].as_array().unwrap().contains(&json!("excluded")));
    assert_eq!(drv.script(no_scroll), json!(true), "no horizontal scroll at 390 px");
    drv.dismiss_toasts();
    save_png("phone-demos.png", &drv.screenshot());
}
