//! A small W3C WebDriver client for the browser tests: starts Debian's chromedriver on a free
//! port with headless Chromium, and drives it over HTTP (navigate, run scripts, click, type,
//! screenshots, and Chrome DevTools commands through chromedriver's CDP endpoint).

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

/// A chromedriver process and its session; both end on drop.
pub struct Driver {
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

/// A phone: the viewport, pixel ratio and touch input the page is designed for (a 6.1" phone
/// held upright).
pub struct Phone {
    pub width: u32,
    pub height: u32,
    pub pixel_ratio: f64,
}

impl Phone {
    pub const UPRIGHT: Phone = Phone { width: 390, height: 844, pixel_ratio: 3.0 };
}

impl Driver {
    pub fn start(profile: &std::path::Path) -> Driver {
        Self::launch(profile, None)
    }

    /// Chromium emulating `phone` (its viewport, device pixel ratio, touch events and a mobile
    /// user agent).
    pub fn start_phone(profile: &std::path::Path, phone: &Phone) -> Driver {
        Self::launch(profile, Some(phone))
    }

    fn launch(profile: &std::path::Path, phone: Option<&Phone>) -> Driver {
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
        let mut options = json!({
            "binary": chromium,
            "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                     "--disable-background-networking", "--disable-component-update", "--disable-sync",
                     "--no-first-run", "--disable-quic", "--window-size=1280,900",
                     format!("--user-data-dir={}", profile.display())]
        });
        if let Some(p) = phone {
            options["mobileEmulation"] = json!({
                "deviceMetrics": {"width": p.width, "height": p.height, "pixelRatio": p.pixel_ratio, "touch": true, "mobile": true},
                "userAgent": "Mozilla/5.0 (Linux; Android 14; Pixel 8) AppleWebKit/537.36 (KHTML, like Gecko) Chrome/120.0 Mobile Safari/537.36"
            });
        }
        let caps = json!({"capabilities": {"alwaysMatch": {"goog:chromeOptions": options}}});
        let resp: Value = post(&format!("{base}/session"), &caps);
        let session = resp["value"]["sessionId"].as_str().expect("a session id").to_string();
        Driver { child, base, session }
    }

    pub fn cmd(&self, path: &str, body: Value) -> Value {
        post(&format!("{}/session/{}{path}", self.base, self.session), &body)["value"].clone()
    }

    pub fn script(&self, js: &str) -> Value {
        self.cmd("/execute/sync", json!({"script": js, "args": []}))
    }

    pub fn wait_for(&self, what: &str, js: &str) -> Value {
        self.wait_for_within(what, Duration::from_secs(60), js)
    }

    /// Polls `js` until it returns something other than null/false (bounded by `limit`: a
    /// guard against hanging, not a timing assertion).
    pub fn wait_for_within(&self, what: &str, limit: Duration, js: &str) -> Value {
        let t = Instant::now();
        loop {
            let v = self.script(js);
            if v != Value::Null && v != json!(false) {
                return v;
            }
            assert!(t.elapsed() < limit, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The WebDriver id of the first element matching a CSS selector.
    pub fn find(&self, css: &str) -> String {
        let el = self.cmd("/element", json!({"using": "css selector", "value": css}));
        el.as_object()
            .and_then(|o| o.values().next())
            .and_then(|v| v.as_str())
            .unwrap_or_else(|| panic!("no element matches {css}: {el}"))
            .to_string()
    }

    pub fn click(&self, testid: &str) {
        self.click_css(&format!("[data-testid=\"{testid}\"]"));
    }

    pub fn click_css(&self, css: &str) {
        let id = self.find(css);
        self.cmd(&format!("/element/{id}/click"), json!({}));
    }

    /// Taps the element with `testid` with a finger (W3C touch pointer actions at its centre),
    /// scrolling it into view first.
    pub fn tap(&self, testid: &str) {
        self.tap_css(&format!("[data-testid=\"{testid}\"]"));
    }

    pub fn tap_css(&self, css: &str) {
        let id = self.find(css);
        self.script(&format!(
            "document.querySelector({}).scrollIntoView({{block: 'center'}}); return null;",
            serde_json::to_string(css).unwrap()
        ));
        let origin = json!({"element-6066-11e4-a52e-4f735466cecf": id});
        self.cmd(
            "/actions",
            json!({"actions": [{"type": "pointer", "id": "finger", "parameters": {"pointerType": "touch"}, "actions": [
                {"type": "pointerMove", "duration": 0, "origin": origin, "x": 0, "y": 0},
                {"type": "pointerDown", "button": 0},
                {"type": "pause", "duration": 50},
                {"type": "pointerUp", "button": 0}
            ]}]}),
        );
        let _ = ureq::delete(&format!("{}/session/{}/actions", self.base, self.session)).call();
    }

    /// Replaces the text of the input with `testid` by typing `text` (real key events).
    pub fn type_into(&self, testid: &str, text: &str) {
        let id = self.find(&format!("[data-testid=\"{testid}\"]"));
        self.cmd(&format!("/element/{id}/clear"), json!({}));
        self.cmd(&format!("/element/{id}/value"), json!({"text": text}));
    }

    /// Makes the browser refuse every request matching one of `patterns` (Chrome DevTools
    /// Protocol `Network.setBlockedURLs`, through chromedriver's CDP endpoint).
    pub fn block_urls(&self, patterns: &[&str]) {
        self.cmd("/goog/cdp/execute", json!({"cmd": "Network.enable", "params": {}}));
        self.cmd("/goog/cdp/execute", json!({"cmd": "Network.setBlockedURLs", "params": {"urls": patterns}}));
    }

    pub fn set_window(&self, width: u32, height: u32) {
        self.cmd("/window/rect", json!({"width": width, "height": height}));
    }

    /// Taps every toast away (a toast over a button would take the next click, as on a phone).
    pub fn dismiss_toasts(&self) {
        self.script("document.querySelectorAll('#toasts .toast').forEach(t => t.click()); return null;");
    }

    /// The viewport as a PNG.
    pub fn screenshot(&self) -> Vec<u8> {
        let r = ureq::get(&format!("{}/session/{}/screenshot", self.base, self.session)).call().unwrap();
        let v: Value = r.into_json().unwrap();
        decode_base64(v["value"].as_str().unwrap())
    }

    pub fn element_screenshot(&self, testid: &str) -> Vec<u8> {
        let el = self.cmd("/element", json!({"using": "css selector", "value": format!("[data-testid=\"{testid}\"]")}));
        let id = el.as_object().and_then(|o| o.values().next()).and_then(|v| v.as_str()).unwrap().to_string();
        let r = ureq::get(&format!("{}/session/{}/element/{id}/screenshot", self.base, self.session)).call().unwrap();
        let v: Value = r.into_json().unwrap();
        decode_base64(v["value"].as_str().unwrap())
    }
}

/// Saves a screenshot under the test target's tmp dir (for people to look at) and says where.
pub fn save_png(name: &str, png: &[u8]) {
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&out, png).unwrap();
    eprintln!("screenshot: {}", out.display());
}

/// The PNG `png` (8-bit RGB or RGBA) made `factor` times smaller each way, each pixel the mean of
/// its `factor`×`factor` block: a phone's screenshot at its device pixel ratio shrunk to CSS
/// pixels, small enough to keep in `docs/img/`. Written as RGB.
pub fn downscale_png(png: &[u8], factor: usize) -> Vec<u8> {
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("a PNG frame");
    assert_eq!(info.bit_depth, png::BitDepth::Eight, "8-bit screenshots");
    let px = info.color_type.samples();
    assert!(px >= 3, "an RGB or RGBA screenshot, not {:?}", info.color_type);
    let (w, h) = (info.width as usize / factor, info.height as usize / factor);
    let stride = info.line_size;
    let mut out = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut sum = 0usize;
                for dy in 0..factor {
                    let row = (y * factor + dy) * stride;
                    for dx in 0..factor {
                        sum += usize::from(buf[row + (x * factor + dx) * px + c]);
                    }
                }
                out[(y * w + x) * 3 + c] = (sum / (factor * factor)) as u8;
            }
        }
    }
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.write_header().unwrap().write_image_data(&out).unwrap();
    }
    bytes
}

/// Saves a screenshot meant for the documentation: into the directory `DEXREC_SCREENSHOTS` names
/// (relative to the repository, e.g. `docs/img`) when it is set, else beside the other screenshots
/// in the test target's tmp dir; says where.
pub fn save_doc_png(name: &str, png: &[u8]) {
    match std::env::var_os("DEXREC_SCREENSHOTS") {
        Some(dir) => {
            let dir = super::repo_root().join(dir);
            std::fs::create_dir_all(&dir).unwrap();
            let out = dir.join(name);
            std::fs::write(&out, png).unwrap();
            eprintln!("screenshot: {}", out.display());
        }
        None => save_png(name, png),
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
