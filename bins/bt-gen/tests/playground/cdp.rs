//! A minimal Chrome DevTools Protocol client for the playground test. Headless Chromium started
//! with `--remote-debugging-pipe` reads NUL-terminated JSON commands on fd 3 and writes replies
//! and events on fd 4; a shell maps those descriptors to the child's stdin and stdout. Driving the
//! page this way runs it in real time, so a streamed response is read to its end (with
//! `--dump-dom`, virtual time runs on while a response streams and the page is dumped too early).

use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

use base64::Engine;
use serde_json::{Value, json};

/// How long one command may take to be answered.
const REPLY_TIMEOUT: Duration = Duration::from_secs(60);

/// The page's size in CSS pixels, and so the screenshot's in pixels.
pub const VIEWPORT: (u32, u32) = (1400, 1100);

/// One headless Chromium with one page attached.
pub struct Browser {
    child: Child,
    commands: ChildStdin,
    messages: Receiver<Value>,
    next_id: u64,
    /// The attached page's session, which every command after attaching goes to.
    session: Option<String>,
    /// Chromium's stderr, for the message when it exits early.
    log: PathBuf,
}

impl Browser {
    /// Starts Chromium (`binary`, profile and `chromium.log` in `profile`) on a blank page of
    /// [`VIEWPORT`]'s size and attaches to it.
    pub fn launch(binary: &Path, profile: &Path) -> Browser {
        let log = profile.join("chromium.log");
        let stderr = File::create(&log).unwrap_or_else(|e| panic!("cannot create {}: {e}", log.display()));
        let mut child = Command::new("sh")
            .arg("-c")
            .arg(r#"exec "$0" "$@" 3<&0 4>&1 </dev/null >/dev/null"#)
            .arg(binary)
            .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--hide-scrollbars"])
            .arg("--remote-debugging-pipe")
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("about:blank")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", binary.display()));
        let commands = child.stdin.take().expect("chromium's command pipe");
        let replies = BufReader::new(child.stdout.take().expect("chromium's reply pipe"));
        let (sender, messages) = channel();
        std::thread::spawn(move || {
            for message in replies.split(0) {
                let Ok(message) = message else { break };
                let Ok(value) = serde_json::from_slice::<Value>(&message) else { break };
                if sender.send(value).is_err() {
                    break;
                }
            }
        });
        let mut browser = Browser { child, commands, messages, next_id: 0, session: None, log };
        let targets = browser.call("Target.getTargets", json!({}));
        let page = targets["targetInfos"]
            .as_array()
            .and_then(|targets| targets.iter().find(|t| t["type"] == "page"))
            .unwrap_or_else(|| panic!("chromium opened no page: {targets}"));
        let attached = browser.call("Target.attachToTarget", json!({ "targetId": page["targetId"], "flatten": true }));
        browser.session = Some(attached["sessionId"].as_str().expect("a session id").to_owned());
        let viewport = json!({ "width": VIEWPORT.0, "height": VIEWPORT.1, "deviceScaleFactor": 1, "mobile": false });
        browser.call("Emulation.setDeviceMetricsOverride", viewport);
        browser
    }

    /// Sends one command (to the page once attached) and returns its result; an error reply,
    /// a closed pipe or no reply within [`REPLY_TIMEOUT`] fails the test.
    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut command = json!({ "id": id, "method": method, "params": params });
        if let Some(session) = &self.session {
            command["sessionId"] = json!(session);
        }
        let mut bytes = command.to_string().into_bytes();
        bytes.push(0);
        self.commands.write_all(&bytes).unwrap_or_else(|e| panic!("{method}: chromium's pipe closed: {e}"));
        let deadline = Instant::now() + REPLY_TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let message = match self.messages.recv_timeout(left) {
                Ok(message) => message,
                Err(RecvTimeoutError::Timeout) => panic!("{method}: chromium did not answer within {REPLY_TIMEOUT:?}"),
                Err(RecvTimeoutError::Disconnected) => {
                    panic!("{method}: chromium exited; its stderr is in {}", self.log.display())
                }
            };
            if message["id"] != id {
                continue; // an event, or the reply to an earlier command
            }
            assert!(message["error"].is_null(), "{method} failed: {}", message["error"]);
            return message["result"].clone();
        }
    }

    /// Loads `url` in the page.
    pub fn open(&mut self, url: &str) {
        let navigated = self.call("Page.navigate", json!({ "url": url }));
        assert!(navigated["errorText"].is_null(), "cannot open {url}: {navigated}");
    }

    /// The value of a JavaScript expression in the page; a thrown exception fails the test.
    pub fn eval(&mut self, expression: &str) -> Value {
        let reply = self.call("Runtime.evaluate", json!({ "expression": expression, "returnByValue": true }));
        assert!(reply["exceptionDetails"].is_null(), "{expression} threw: {}", reply["exceptionDetails"]);
        reply["result"]["value"].clone()
    }

    /// Polls `<body data-state>` until it is one of `states` (the page's work ended), for at most
    /// `timeout`; returns the state reached. Each state seen on the way is pushed to `seen`.
    pub fn wait_for_state(&mut self, states: &[&str], timeout: Duration, seen: &mut Vec<String>) -> String {
        let start = Instant::now();
        loop {
            let state = self.eval("document.body ? document.body.dataset.state || '' : ''");
            let state = state.as_str().unwrap_or_default().to_owned();
            if seen.last() != Some(&state) {
                seen.push(state.clone());
            }
            if states.contains(&state.as_str()) {
                return state;
            }
            assert!(start.elapsed() < timeout, "the page stayed in {seen:?} for {timeout:?}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// The page's DOM as HTML.
    pub fn dom(&mut self) -> String {
        self.eval("document.documentElement.outerHTML").as_str().expect("the page's HTML").to_owned()
    }

    /// A PNG of the page's viewport.
    pub fn screenshot(&mut self) -> Vec<u8> {
        let shot = self.call("Page.captureScreenshot", json!({ "format": "png" }));
        let data = shot["data"].as_str().expect("a base64 screenshot");
        base64::engine::general_purpose::STANDARD.decode(data).expect("valid base64")
    }
}

impl Drop for Browser {
    /// Asks the browser to close, then kills it if it has not exited within five seconds.
    fn drop(&mut self) {
        let _ = self.commands.write_all(b"{\"id\":0,\"method\":\"Browser.close\",\"params\":{}}\0");
        let start = Instant::now();
        while matches!(self.child.try_wait(), Ok(None)) && start.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
