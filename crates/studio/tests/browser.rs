//! End to end in headless Chromium through WebDriver (`chromedriver`): the studio on the
//! simulated rig with a 1280×1024 camera, the page loads without console errors, a scan runs to
//! a visible point cloud, dragging the FTP window changes the wrapped phase, and screenshots
//! are saved under `target/tmp/studio-browser/`.
//!
//! Needs the Debian packages `chromium` and `chromium-driver`. Without them the test skips with
//! a message, except under `CI=true`, where a missing browser fails it.

mod common;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine;
use serde_json::{Value, json};

/// The first file named `name` on `PATH`, like the shell's `command -v`.
fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(name)).find(|p| p.is_file())
}

/// A chromedriver process and one browser session.
struct Browser {
    driver: Child,
    base: String,
    session: String,
    agent: ureq::Agent,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.agent.delete(&format!("{}/session/{}", self.base, self.session)).call();
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn post(agent: &ureq::Agent, url: &str, body: &Value) -> Value {
    let mut r = agent
        .post(url)
        .header("content-type", "application/json")
        .send(body.to_string())
        .unwrap_or_else(|e| panic!("POST {url}: {e}"));
    let text = r.body_mut().read_to_string().unwrap();
    let v: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
    assert!(v["value"]["error"].is_null(), "POST {url} {body}: {text}");
    v["value"].clone()
}

impl Browser {
    fn start(profile: &Path, chromium: &Path, chromedriver: &Path) -> Browser {
        let port = free_port();
        let driver = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver");
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs(120)))
            .build()
            .new_agent();
        let base = format!("http://127.0.0.1:{port}");
        let t = Instant::now();
        while agent.get(&format!("{base}/status")).call().is_err() {
            assert!(t.elapsed() < Duration::from_secs(30), "chromedriver did not start");
            std::thread::sleep(Duration::from_millis(100));
        }
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:loggingPrefs": {"browser": "ALL"},
            "goog:chromeOptions": {"binary": chromium, "args": [
                "--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1500,1100",
                "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                format!("--user-data-dir={}", profile.display()),
            ]},
        }}});
        let v = post(&agent, &format!("{base}/session"), &caps);
        let session = v["sessionId"].as_str().expect("session id").to_owned();
        Browser { driver, base, session, agent }
    }

    fn url(&self, tail: &str) -> String {
        format!("{}/session/{}/{tail}", self.base, self.session)
    }

    fn go(&self, url: &str) {
        post(&self.agent, &self.url("url"), &json!({"url": url}));
    }

    /// Runs `script` (a function body) in the page and returns its value.
    fn js(&self, script: &str) -> Value {
        post(&self.agent, &self.url("execute/sync"), &json!({"script": script, "args": []}))
    }

    /// Waits until `script` returns true.
    fn wait_for(&self, what: &str, script: &str, secs: u64) -> Duration {
        let t = Instant::now();
        loop {
            if self.js(script) == Value::Bool(true) {
                return t.elapsed();
            }
            if t.elapsed() > Duration::from_secs(secs) {
                let state = self.js(
                    "const s = window.studio; return s ? {errors: s.errors, window: s.window, \
                     manual: !!s.windowManual, busy: s.ftpBusy, version: s.wrappedVersion} : null;",
                );
                panic!("timed out waiting for {what}; page: {state}");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn click(&self, css: &str) {
        let el = post(
            &self.agent,
            &self.url("element"),
            &json!({"using": "css selector", "value": css}),
        );
        let id = el
            .as_object()
            .and_then(|o| o.values().next())
            .and_then(Value::as_str)
            .unwrap()
            .to_owned();
        post(&self.agent, &self.url(&format!("element/{id}/click")), &json!({}));
    }

    /// Drags with the mouse from viewport point `from` by `by`, in `steps` moves.
    fn drag(&self, from: (f64, f64), by: (f64, f64), steps: usize) {
        let mut actions = vec![
            json!({"type": "pointerMove", "duration": 0, "x": from.0 as i64, "y": from.1 as i64}),
            json!({"type": "pointerDown", "button": 0}),
        ];
        for k in 1..=steps {
            let f = k as f64 / steps as f64;
            actions.push(json!({"type": "pointerMove", "duration": 50,
                "x": (from.0 + by.0 * f) as i64, "y": (from.1 + by.1 * f) as i64}));
        }
        actions.push(json!({"type": "pointerUp", "button": 0}));
        let body = json!({"actions": [{"type": "pointer", "id": "mouse",
            "parameters": {"pointerType": "mouse"}, "actions": actions}]});
        post(&self.agent, &self.url("actions"), &body);
    }

    fn screenshot(&self, path: &Path) {
        let mut r = self.agent.get(&self.url("screenshot")).call().unwrap();
        let v: Value = serde_json::from_str(&r.body_mut().read_to_string().unwrap()).unwrap();
        let png =
            base64::engine::general_purpose::STANDARD.decode(v["value"].as_str().unwrap()).unwrap();
        std::fs::write(path, png).unwrap();
    }

    /// Console entries at level SEVERE since the last call.
    fn console_errors(&self) -> Vec<String> {
        let v = post(&self.agent, &self.url("se/log"), &json!({"type": "browser"}));
        v.as_array()
            .map(|a| {
                a.iter()
                    .filter(|e| e["level"] == "SEVERE")
                    .map(|e| e["message"].as_str().unwrap_or("").to_owned())
                    .collect()
            })
            .unwrap_or_default()
    }
}

fn artefacts() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("studio-browser");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn studio_in_headless_chromium() {
    let (Some(chromium), Some(chromedriver)) = (on_path("chromium"), on_path("chromedriver"))
    else {
        let msg = "chromium or chromedriver is not on PATH \
                   (Debian: apt-get install -y chromium chromium-driver)";
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{msg}");
        }
        eprintln!("skipping: {msg}");
        return;
    };
    let studio = common::studio(1280, 1024, None);
    let profile = tempfile::tempdir().unwrap();
    let b = Browser::start(profile.path(), &chromium, &chromedriver);
    let out = artefacts();

    // The page loads, connects and shows the rig, with no console errors.
    b.go(&studio.url);
    b.wait_for("the rig state", "return !!(window.studio && window.studio.state);", 60);
    let errors = b.console_errors();
    assert!(errors.is_empty(), "console errors on load: {errors:?}");

    // "Scan" to a rendered point cloud.
    b.click("#scan-btn");
    b.wait_for("the point cloud", "return window.studio.lastScanMs !== null;", 120);
    let ms = b.js("return window.studio.lastScanMs;").as_f64().unwrap();
    let lit = b.js("return window.studio.cloudLitPixels();").as_f64().unwrap();
    let points = b.js("return window.studio.cloudPoints;").as_f64().unwrap();
    eprintln!(
        "scan click to rendered cloud: {:.2} s; {points} points shown, {lit} pixels lit",
        ms / 1000.0
    );
    assert!(points > 100_000.0, "{points} points");
    assert!(lit > 20_000.0, "the point cloud covers only {lit} pixels");
    b.screenshot(&out.join("results.png"));
    // Orbit: dragging on the view changes the picture.
    let before = b.js("return window.studio.cloudDrawn;").as_f64().unwrap();
    let r = b.js("const r = document.getElementById('cloud').getBoundingClientRect(); return [r.left + r.width/2, r.top + r.height/2];");
    b.drag((r[0].as_f64().unwrap(), r[1].as_f64().unwrap()), (80.0, 30.0), 4);
    assert!(b.js("return window.studio.cloudDrawn;").as_f64().unwrap() > before);

    // The method panel: the spectrum with the automatic window; drag the window.
    b.click("#tabs button[data-tab=method]");
    b.wait_for("the FTP view", "return !!(window.studio.window && window.studio.wrappedVersion > 0 && !window.studio.ftpBusy);", 60);
    let hash0 = b.js("return window.studio.wrappedHash;");
    let version0 = b.js("return window.studio.wrappedVersion;").as_f64().unwrap();
    let p = b.js("const g = windowCanvas(), c = document.getElementById('spectrum'), r = c.getBoundingClientRect(); \
                  return [r.left + g.x * r.width / c.width, r.top + g.y * r.height / c.height];");
    b.drag((p[0].as_f64().unwrap(), p[1].as_f64().unwrap()), (30.0, 20.0), 5);
    b.wait_for(
        "the wrapped phase of the moved window",
        &format!("return window.studio.wrappedVersion > {version0} && !window.studio.ftpBusy && window.studio.windowManual;"),
        60,
    );
    let hash1 = b.js("return window.studio.wrappedHash;");
    assert_ne!(hash0, hash1, "dragging the window did not change the wrapped phase");
    b.screenshot(&out.join("method.png"));

    // Teaching mode: every step of the sequence shows its picture and its equation.
    b.click("#tabs button[data-tab=teach]");
    for k in 0..8 {
        b.js(&format!("teachShow({k}); return true;"));
        b.wait_for(&format!("teaching step {k}"), "return teach.wait === null;", 60);
        let eq = b.js("return document.getElementById('teach-eq').textContent;");
        assert!(
            eq.as_str().is_some_and(|e| e.contains("eq") || e.contains("Fig")),
            "step {k}: {eq}"
        );
    }
    b.screenshot(&out.join("teaching.png"));

    // Live view: frames keep arriving (the rate is printed, not asserted: it depends on the machine).
    b.click("#tabs button[data-tab=live]");
    b.click("#live-toggle");
    let f0 = b.js("return window.studio.frames;").as_f64().unwrap();
    std::thread::sleep(Duration::from_secs(4));
    let f1 = b.js("return window.studio.frames;").as_f64().unwrap();
    b.click("#live-toggle");
    eprintln!("live view: {:.1} frames/s received at 1280x1024", (f1 - f0) / 4.0);
    assert!(f1 > f0, "no live frames");
    b.screenshot(&out.join("live.png"));

    let errors = b.console_errors();
    assert!(errors.is_empty(), "console errors: {errors:?}");
    let page_errors = b.js("return window.studio.errors;");
    assert_eq!(page_errors, json!([]), "errors shown in the page");
    eprintln!("screenshots in {}", out.display());
}
