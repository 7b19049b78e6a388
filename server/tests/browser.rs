//! The control page in a real browser: headless Chromium driven through chromedriver (W3C
//! WebDriver over HTTP). Opens the page with the token, clicks start, stop, save, waits for the
//! demo in the list, and takes a screenshot of the 3D view that must show the hand.

mod common;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{Daemon, TOKEN};
use serde_json::{Value, json};

struct Driver {
    child: Child,
    base: String,
    session: String,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = ureq::delete(&format!("{}/session/{}", self.base, self.session)).call();
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

impl Driver {
    fn start(profile: &std::path::Path) -> Driver {
        let chromedriver = std::env::var("CHROMEDRIVER").unwrap_or_else(|_| "/usr/bin/chromedriver".into());
        let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
        assert!(
            std::path::Path::new(&chromedriver).exists() && std::path::Path::new(&chromium).exists(),
            "the browser test needs Debian's chromium and chromium-driver: `make test` installs them \
             (scripts/browser.sh), or `apt-get install chromium chromium-driver`"
        );
        let port = free_port();
        let child = Command::new(&chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver");
        let base = format!("http://127.0.0.1:{port}");
        let t = Instant::now();
        while ureq::get(&format!("{base}/status")).call().is_err() {
            assert!(t.elapsed() < Duration::from_secs(20), "chromedriver did not start");
            std::thread::sleep(Duration::from_millis(100));
        }
        let caps = json!({"capabilities": {"alwaysMatch": {"goog:chromeOptions": {
            "binary": chromium,
            "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                     "--disable-background-networking", "--disable-component-update", "--disable-sync",
                     "--no-first-run", "--disable-quic", "--window-size=1280,900",
                     format!("--user-data-dir={}", profile.display())]
        }}}});
        let resp: Value = post(&format!("{base}/session"), &caps);
        let session = resp["value"]["sessionId"].as_str().expect("a session id").to_string();
        Driver { child, base, session }
    }

    fn cmd(&self, path: &str, body: Value) -> Value {
        post(&format!("{}/session/{}{path}", self.base, self.session), &body)["value"].clone()
    }

    fn script(&self, js: &str) -> Value {
        self.cmd("/execute/sync", json!({"script": js, "args": []}))
    }

    fn wait_for(&self, what: &str, js: &str) -> Value {
        let t = Instant::now();
        loop {
            let v = self.script(js);
            if v != Value::Null && v != json!(false) {
                return v;
            }
            assert!(t.elapsed() < Duration::from_secs(60), "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn click(&self, testid: &str) {
        let el = self.cmd("/element", json!({"using": "css selector", "value": format!("[data-testid=\"{testid}\"]")}));
        let id =
            el.as_object().and_then(|o| o.values().next()).and_then(|v| v.as_str()).expect("element id").to_string();
        self.cmd(&format!("/element/{id}/click"), json!({}));
    }

    fn element_screenshot(&self, testid: &str) -> Vec<u8> {
        let el = self.cmd("/element", json!({"using": "css selector", "value": format!("[data-testid=\"{testid}\"]")}));
        let id = el.as_object().and_then(|o| o.values().next()).and_then(|v| v.as_str()).unwrap().to_string();
        let r = ureq::get(&format!("{}/session/{}/element/{id}/screenshot", self.base, self.session)).call().unwrap();
        let v: Value = r.into_json().unwrap();
        decode_base64(v["value"].as_str().unwrap())
    }
}

fn post(url: &str, body: &Value) -> Value {
    match ureq::post(url).send_json(body.clone()) {
        Ok(r) => r.into_json().unwrap(),
        Err(ureq::Error::Status(c, r)) => panic!("{url}: {c} {}", r.into_string().unwrap_or_default()),
        Err(e) => panic!("{url}: {e}"),
    }
}

fn decode_base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let clean: Vec<u8> = s.bytes().filter(|c| *c != b'=' && !c.is_ascii_whitespace()).collect();
    let mut out = Vec::with_capacity(clean.len() * 3 / 4);
    for chunk in clean.chunks(4) {
        let n = chunk.iter().enumerate().fold(0u32, |acc, (i, c)| acc | (u32::from(val(*c)) << (18 - 6 * i)));
        out.push((n >> 16) as u8);
        if chunk.len() > 2 {
            out.push((n >> 8) as u8);
        }
        if chunk.len() > 3 {
            out.push(n as u8);
        }
    }
    out
}

#[test]
fn page_records_a_demo_and_shows_the_hand() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &[]);
    let drv = Driver::start(&dir.path().join("profile"));
    drv.cmd("/url", json!({"url": format!("{}/?token={TOKEN}", d.base)}));
    drv.wait_for("the scene and a first state", "return window.dexrecReady === true");

    drv.click("btn-start");
    drv.wait_for(
        "recording",
        "return document.querySelector('[data-testid=\"status-phase\"]').textContent.includes('recording')",
    );
    d.wait_status("40 recorded steps", |s| s["progress"]["steps"].as_u64().unwrap_or(0) >= 40);
    drv.click("btn-stop");
    drv.wait_for(
        "stopped",
        "return document.querySelector('[data-testid=\"status-phase\"]').textContent.includes('stopped')",
    );
    drv.click("btn-save");
    let items = drv.wait_for(
        "the saved demo in the list",
        "const l = document.querySelectorAll('[data-testid=\"demo-list\"] [data-testid^=\"demo-item\"]'); return l.length > 0 ? l.length : null;",
    );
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
