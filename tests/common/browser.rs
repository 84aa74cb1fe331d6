#![allow(dead_code)] // shared by tests/browser.rs and examples/report_bench.rs, which use different parts
//! Debian's Chromium, headless, driven over the DevTools protocol: the reports are checked in
//! a real browser. Chromium talks the protocol over a pipe (`--remote-debugging-pipe`: it reads
//! commands from fd 3 and writes replies and events to fd 4, each message JSON ended by a NUL
//! byte), so no port, websocket or driver is involved.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use base64::Engine;
use serde_json::{json, Value};

const CHROMIUM: &str = "/usr/bin/chromium";
/// How long one protocol command may take (a page with a 240-frame GIF loads in well under 1 s).
const REPLY_TIMEOUT: Duration = Duration::from_secs(60);

/// A headless Chromium, killed when dropped.
pub struct Browser {
    child: Child,
    commands: ChildStdin,
    messages: Receiver<Value>,
    next_id: u64,
    /// Events received while waiting for replies, in order.
    events: Vec<Value>,
    _profile: tempfile::TempDir,
}

/// What went wrong on a page while it loaded and ran: console errors, uncaught exceptions,
/// failed requests.
#[derive(Debug, Default)]
pub struct Problems(pub Vec<String>);

impl Browser {
    /// Starts Chromium. A missing Chromium fails the test: `.ci/install-deps --test` installs it.
    pub fn launch() -> Browser {
        assert!(
            Path::new(CHROMIUM).exists(),
            "{CHROMIUM} is missing: install Debian's chromium (.ci/install-deps --test does)"
        );
        let profile = tempfile::tempdir().unwrap();
        // The shell hands the two pipes on as fds 3 and 4 and gives Chromium's own stdin and
        // stdout /dev/null; stderr (its log) is dropped too.
        let mut child = Command::new("sh")
            .arg("-c")
            .arg(r#"exec "$@" 3<&0 4>&1 </dev/null >/dev/null 2>/dev/null"#)
            .arg("sh")
            .arg(CHROMIUM)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--hide-scrollbars",
                "--mute-audio",
                "--remote-debugging-pipe",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("start chromium");
        let commands = child.stdin.take().unwrap();
        let mut replies = BufReader::new(child.stdout.take().unwrap());
        let (tx, messages) = std::sync::mpsc::channel();
        std::thread::spawn(move || loop {
            let mut message = Vec::new();
            match replies.read_until(0, &mut message) {
                Ok(0) | Err(_) => return,
                Ok(_) => {
                    message.pop();
                    if let Ok(v) = serde_json::from_slice::<Value>(&message) {
                        if tx.send(v).is_err() {
                            return;
                        }
                    }
                }
            }
        });
        Browser {
            child,
            commands,
            messages,
            next_id: 1,
            events: Vec::new(),
            _profile: profile,
        }
    }

    /// Sends `method` (to the page `session`, or the browser) and waits for its reply.
    fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let mut message = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = session {
            message["sessionId"] = json!(s);
        }
        let mut bytes = serde_json::to_vec(&message).unwrap();
        bytes.push(0);
        self.commands.write_all(&bytes).expect("write to chromium");
        self.commands.flush().unwrap();
        let deadline = Instant::now() + REPLY_TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.messages.recv_timeout(left) {
                Ok(v) if v["id"] == json!(id) => {
                    assert!(v.get("error").is_none(), "{method} failed: {}", v["error"]);
                    return v["result"].clone();
                }
                Ok(v) => self.events.push(v),
                Err(RecvTimeoutError::Timeout) => panic!("chromium did not answer {method}"),
                Err(RecvTimeoutError::Disconnected) => panic!("chromium ended during {method}"),
            }
        }
    }

    /// Waits for the event `method` of `session` that arrives after `since` events were
    /// seen, keeping every event.
    fn wait_event(&mut self, session: &str, method: &str, since: usize) {
        let deadline = Instant::now() + REPLY_TIMEOUT;
        let mut seen = since;
        loop {
            let found = self.events[seen..]
                .iter()
                .any(|e| e["method"] == method && e["sessionId"] == session);
            if found {
                return;
            }
            seen = self.events.len();
            let left = deadline.saturating_duration_since(Instant::now());
            match self.messages.recv_timeout(left) {
                Ok(v) => self.events.push(v),
                Err(_) => panic!("no {method} from chromium"),
            }
        }
    }

    /// Opens `file` in a new tab `width` px wide (a phone's viewport when `mobile`) and waits
    /// until it and its images have loaded.
    pub fn open(&mut self, file: &Path, width: u32, mobile: bool) -> Page {
        let target = self.call(None, "Target.createTarget", json!({ "url": "about:blank" }));
        let target_id = target["targetId"].as_str().unwrap().to_string();
        let attached = self.call(
            None,
            "Target.attachToTarget",
            json!({ "targetId": target_id, "flatten": true }),
        );
        let session = attached["sessionId"].as_str().unwrap().to_string();
        let s = Some(session.as_str());
        for domain in ["Page", "Runtime", "Log", "Network"] {
            self.call(s, &format!("{domain}.enable"), json!({}));
        }
        self.call(
            s,
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": width, "height": if mobile { 844 } else { 900 },
                    "deviceScaleFactor": 1, "mobile": mobile }),
        );
        let since = self.events.len();
        let url = format!("file://{}", file.canonicalize().unwrap().display());
        let nav = self.call(s, "Page.navigate", json!({ "url": url }));
        assert!(nav.get("errorText").is_none(), "cannot open {url}: {nav}");
        self.wait_event(&session, "Page.loadEventFired", since);
        let page = Page { session, target_id };
        // Every image decoded (or failed, which the checks report), every video able to play
        // its first frame (or failed).
        self.eval(
            &page,
            "Promise.allSettled([...document.images].map(i => i.decode()).concat(\
               [...document.querySelectorAll('video')].map(v => v.readyState >= 2 ? 0 :\
                 new Promise((ok, no) => { v.onloadeddata = ok; v.onerror = () => no(new Error('video: ' + (v.error && v.error.message))); }))))\
             .then(() => true)",
        );
        page
    }

    /// Evaluates `expression` (awaiting a promise) in the page and returns its value.
    pub fn eval(&mut self, page: &Page, expression: &str) -> Value {
        let r = self.call(
            Some(&page.session),
            "Runtime.evaluate",
            json!({ "expression": expression, "returnByValue": true, "awaitPromise": true }),
        );
        assert!(
            r.get("exceptionDetails").is_none(),
            "{expression} threw: {}",
            r["exceptionDetails"]
        );
        r["result"]["value"].clone()
    }

    /// A screenshot of the page region `clip` (x, y, width, height in CSS px of the document),
    /// as RGBA.
    pub fn screenshot(&mut self, page: &Page, clip: [f64; 4]) -> image::RgbaImage {
        let [x, y, width, height] = clip;
        let shot = self.call(
            Some(&page.session),
            "Page.captureScreenshot",
            json!({ "format": "png", "captureBeyondViewport": true,
                    "clip": { "x": x, "y": y, "width": width, "height": height, "scale": 1 } }),
        );
        let png = base64::engine::general_purpose::STANDARD
            .decode(shot["data"].as_str().unwrap())
            .unwrap();
        image::load_from_memory(&png).unwrap().to_rgba8()
    }

    /// A full-page screenshot as PNG bytes.
    pub fn page_png(&mut self, page: &Page) -> Vec<u8> {
        let shot = self.call(
            Some(&page.session),
            "Page.captureScreenshot",
            json!({ "format": "png", "captureBeyondViewport": true }),
        );
        base64::engine::general_purpose::STANDARD
            .decode(shot["data"].as_str().unwrap())
            .unwrap()
    }

    /// A real mouse click at the centre of the first element matching `selector`.
    pub fn click(&mut self, page: &Page, selector: &str) {
        let centre = self.eval(
            page,
            &format!(
                "(() => {{ const e = document.querySelector({sel}); e.scrollIntoView({{block: 'center'}});\
                  const r = e.getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; }})()",
                sel = json!(selector)
            ),
        );
        let (x, y) = (centre[0].as_f64().unwrap(), centre[1].as_f64().unwrap());
        for kind in ["mousePressed", "mouseReleased"] {
            self.call(
                Some(&page.session),
                "Input.dispatchMouseEvent",
                json!({ "type": kind, "x": x, "y": y, "button": "left", "clickCount": 1 }),
            );
        }
    }

    /// Closes the tab.
    pub fn close(&mut self, page: Page) {
        self.call(
            None,
            "Target.closeTarget",
            json!({ "targetId": page.target_id }),
        );
    }

    /// Console errors, uncaught exceptions and failed requests of `page` so far.
    pub fn problems(&mut self, page: &Page) -> Problems {
        // A round trip, so that events sent before it have arrived.
        self.eval(page, "0");
        let mut found = Vec::new();
        for e in self
            .events
            .iter()
            .filter(|e| e["sessionId"] == page.session.as_str())
        {
            let p = &e["params"];
            match e["method"].as_str().unwrap_or("") {
                "Runtime.exceptionThrown" => {
                    found.push(format!("exception: {}", p["exceptionDetails"]))
                }
                "Runtime.consoleAPICalled"
                    if ["error", "assert"].contains(&p["type"].as_str().unwrap_or("")) =>
                {
                    found.push(format!(
                        "console.{}: {}",
                        p["type"].as_str().unwrap_or(""),
                        p["args"]
                    ))
                }
                "Log.entryAdded" if p["entry"]["level"] == "error" => {
                    found.push(format!("log: {} {}", p["entry"]["text"], p["entry"]["url"]))
                }
                "Network.loadingFailed" => found.push(format!("request failed: {p}")),
                "Network.responseReceived"
                    if p["response"]["status"].as_i64().unwrap_or(0) >= 400 =>
                {
                    found.push(format!(
                        "HTTP {}: {}",
                        p["response"]["status"], p["response"]["url"]
                    ))
                }
                _ => {}
            }
        }
        Problems(found)
    }

    /// Every request the page made, by URL.
    pub fn requests(&self, page: &Page) -> Vec<String> {
        self.events
            .iter()
            .filter(|e| {
                e["sessionId"] == page.session.as_str()
                    && e["method"] == "Network.requestWillBeSent"
            })
            .filter_map(|e| e["params"]["request"]["url"].as_str().map(str::to_string))
            .collect()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A tab of the browser.
pub struct Page {
    session: String,
    target_id: String,
}

/// The checks every report passes, at `width`: no console error or failed request, every
/// request a file beside the report, every image, video and SVG drawn at a non-zero size, and
/// no horizontal scrollbar.
pub fn check_report(browser: &mut Browser, report: &Path, width: u32) -> Page {
    let page = browser.open(report, width, width < 600);
    let problems = browser.problems(&page);
    assert!(
        problems.0.is_empty(),
        "{} at {width} px: {:#?}",
        report.display(),
        problems.0
    );
    let dir = format!(
        "file://{}",
        report.parent().unwrap().canonicalize().unwrap().display()
    );
    for url in browser.requests(&page) {
        assert!(
            url.starts_with(&dir) || url.starts_with("data:"),
            "{} requested {url}, which is not beside it",
            report.display()
        );
    }
    let empty = browser.eval(
        &page,
        "[...document.querySelectorAll('img, svg, video')].filter(e => {\
           const r = e.getBoundingClientRect();\
           const loaded = e.tagName === 'IMG' ? e.naturalWidth > 0 : e.tagName === 'VIDEO' ? e.videoWidth > 0 : true;\
           return !(r.width > 0 && r.height > 0 && loaded); }).map(e => e.outerHTML.slice(0, 80))",
    );
    assert_eq!(
        empty,
        json!([]),
        "{} at {width} px: elements of no size",
        report.display()
    );
    let widths = browser.eval(
        &page,
        "[document.documentElement.scrollWidth, document.documentElement.clientWidth,\
          [...document.body.querySelectorAll('*')]\
            .filter(e => e.getBoundingClientRect().right > document.documentElement.clientWidth + 0.5)\
            .slice(0, 5).map(e => e.tagName + '.' + e.className + ': ' + (e.textContent || '').slice(0, 40))]",
    );
    assert!(
        widths[0].as_f64() <= widths[1].as_f64(),
        "{} at {width} px scrolls horizontally: content {} px wide in {} px; sticking out: {}",
        report.display(),
        widths[0],
        widths[1],
        widths[2]
    );
    page
}

/// The document-relative box of the first element matching `selector`, scrolled into view.
pub fn element_box(browser: &mut Browser, page: &Page, selector: &str) -> [f64; 4] {
    let r = browser.eval(
        page,
        &format!(
            "(() => {{ const e = document.querySelector({sel}); if (!e) return null;\
              const r = e.getBoundingClientRect();\
              return [r.x + window.scrollX, r.y + window.scrollY, r.width, r.height]; }})()",
            sel = json!(selector)
        ),
    );
    assert!(!r.is_null(), "no {selector} on the page");
    [0, 1, 2, 3].map(|i| r[i].as_f64().unwrap())
}

/// Asserts that the element `selector` shows a moving picture: two screenshots of its box a
/// second apart differ.
pub fn assert_animates(browser: &mut Browser, page: &Page, selector: &str) {
    let clip = element_box(browser, page, selector);
    assert!(
        clip[2] > 0.0 && clip[3] > 0.0,
        "{selector} has no size: {clip:?}"
    );
    let first = browser.screenshot(page, clip);
    std::thread::sleep(Duration::from_secs(1));
    let second = browser.screenshot(page, clip);
    assert_eq!(first.dimensions(), second.dimensions());
    let changed = first
        .pixels()
        .zip(second.pixels())
        .filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 8))
        .count();
    let total = (first.width() * first.height()) as usize;
    assert!(
        changed * 200 > total,
        "{selector} did not move in 1 s: {changed} of {total} pixels changed"
    );
}
