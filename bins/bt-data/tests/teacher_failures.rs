//! The real `bt-data build` against endpoints that fail: failed episodes give exit status 1 with
//! counts, errors no retry can cure stop the build with status 2 after one request, an echoed
//! key is written nowhere, an oversized answer is refused, and a resume refuses another input.

use axum::http::{HeaderMap, StatusCode};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

const BIN: &str = env!("CARGO_BIN_EXE_bt-data");
const SECRET: &str = "sk-test-echoed-back-0042";

/// An endpoint answering every chat completion with `status` and the body `body` makes from the
/// request headers, counting requests; it stops when dropped.
struct Endpoint {
    addr: SocketAddr,
    requests: Arc<AtomicUsize>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Endpoint {
    fn start(status: StatusCode, body: impl Fn(&HeaderMap) -> String + Send + Sync + 'static) -> Self {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        listener.set_nonblocking(true).unwrap();
        let addr = listener.local_addr().unwrap();
        let requests = Arc::new(AtomicUsize::new(0));
        let (counter, body) = (requests.clone(), Arc::new(body));
        let app = axum::Router::new().route(
            "/v1/chat/completions",
            axum::routing::post(move |headers: HeaderMap| {
                let (counter, body) = (counter.clone(), body.clone());
                async move {
                    counter.fetch_add(1, Ordering::SeqCst);
                    (status, body(&headers))
                }
            }),
        );
        let (shutdown, stopped) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::spawn(move || {
            let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
            runtime.block_on(async move {
                let listener = tokio::net::TcpListener::from_std(listener).unwrap();
                axum::serve(listener, app)
                    .with_graceful_shutdown(async {
                        let _ = stopped.await;
                    })
                    .await
                    .unwrap();
            });
        });
        Self { addr, requests, shutdown: Some(shutdown), thread: Some(thread) }
    }

    fn url(&self) -> String {
        format!("http://{}/v1", self.addr)
    }

    fn requests(&self) -> usize {
        self.requests.load(Ordering::SeqCst)
    }
}

impl Drop for Endpoint {
    fn drop(&mut self) {
        let _ = self.shutdown.take().map(|s| s.send(()));
        let _ = self.thread.take().map(std::thread::JoinHandle::join);
    }
}

/// A temporary directory with `episodes` synthetic episodes under `rlds/`.
fn synthetic(episodes: usize) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let rlds = dir.path().join("rlds");
    let made = bt_data(&["synth-rlds", "--out", rlds.to_str().unwrap(), "--episodes", &episodes.to_string()]);
    assert!(made.status.success(), "{}", text(&made.stderr));
    (dir, rlds)
}

fn bt_data(args: &[&str]) -> Output {
    Command::new(BIN).args(args).env("OPENAI_API_KEY", SECRET).output().unwrap()
}

/// `bt-data build`, one episode at a time, with short backoffs.
fn build(rlds: &Path, out: &Path, url: &str, resume: bool) -> Output {
    let mut args =
        vec!["build", "--rlds", rlds.to_str().unwrap(), "--out", out.to_str().unwrap(), "--teacher-url", url];
    args.extend(["--concurrency", "1", "--quiet", "--retry-base-sleep-s", "0.01"]);
    if resume {
        args.push("--resume");
    }
    bt_data(&args)
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn failure_lines(out: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(out.join("failures.jsonl")).unwrap_or_default();
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn files_containing(dir: &Path, needle: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            found.extend(files_containing(&path, needle));
        } else if text(&std::fs::read(&path).unwrap()).contains(needle) {
            found.push(path);
        }
    }
    found
}

#[test]
fn an_echoed_key_is_written_nowhere_and_failed_episodes_exit_1_with_counts() {
    let (dir, rlds) = synthetic(3);
    let out = dir.path().join("out");
    // The key sits across the 200-character cut of a logged message.
    let echo = Endpoint::start(StatusCode::BAD_REQUEST, |headers| {
        let auth = headers.get("authorization").and_then(|v| v.to_str().ok()).unwrap_or("none");
        format!("{{\"error\": {{\"message\": \"{}request refused for {auth}, see the docs\"}}}}", "x".repeat(130))
    });
    let output = build(&rlds, &out, &echo.url(), false);
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("3 of 3 episodes failed, 0 committed"), "{stderr}");
    assert!(text(&output.stdout).contains("records: 0 new, 0 from earlier runs; 3 failed"));
    assert_eq!(echo.requests(), 3, "a 400 is not retried");
    let failures = failure_lines(&out);
    assert_eq!(failures.len(), 3);
    for failure in &failures {
        let reason = failure["reasons"][0].as_str().unwrap();
        assert!(reason.starts_with("HTTP 400 after 1 attempt(s)") && reason.contains("Bearer <redacted>"), "{reason}");
    }
    let prefix = &SECRET[..12];
    assert_eq!(files_containing(dir.path(), prefix), Vec::<PathBuf>::new(), "not even a part of the key");
    assert!(!stderr.contains(SECRET) && !text(&output.stdout).contains(SECRET));
}

#[test]
fn errors_no_retry_can_cure_stop_the_build_at_once_with_status_2() {
    let (dir, rlds) = synthetic(3);
    let refused = Endpoint::start(StatusCode::UNAUTHORIZED, |_| "{\"error\": {\"message\": \"bad key\"}}".into());
    let out = dir.path().join("out");
    let output = build(&rlds, &out, &refused.url(), false);
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("HTTP 401 after 1 attempt(s): {\"error\": {\"message\": \"bad key\"}}"), "{stderr}");
    assert!(stderr.contains("the build stopped"), "{stderr}");
    assert_eq!(refused.requests(), 1, "neither retried nor tried on the other episodes");
    assert!(failure_lines(&out).is_empty(), "the episodes are not at fault");

    for (url, expected) in [
        ("http://teacher.invalid/v1", "the teacher cannot be reached: connection failed"),
        ("ftp://127.0.0.1/v1", "is not usable: the scheme is \"ftp\""),
        ("127.0.0.1:8080/v1", "is not usable"),
    ] {
        let output = build(&rlds, &dir.path().join("other"), url, true);
        let stderr = text(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{url}: {stderr}");
        assert!(stderr.contains(expected), "{url}: {stderr}");
    }
    let dns = text(&build(&rlds, &dir.path().join("other"), "http://teacher.invalid/v1", true).stderr);
    assert!(dns.contains("dns error"), "{dns}");
}

#[test]
fn an_oversized_answer_is_refused_without_retries() {
    let (dir, rlds) = synthetic(2);
    let huge = Endpoint::start(StatusCode::OK, |_| format!("{{\"choices\": [\"{}\"]}}", "a".repeat(5 << 20)));
    let out = dir.path().join("out");
    let output = build(&rlds, &out, &huge.url(), false);
    assert_eq!(output.status.code(), Some(1), "{}", text(&output.stderr));
    assert_eq!(huge.requests(), 2);
    for failure in failure_lines(&out) {
        assert!(
            failure["reasons"][0].as_str().unwrap().contains("the answer is longer than 4194304 bytes"),
            "{failure}"
        );
    }
}

#[test]
fn a_resume_refuses_another_input() {
    let (dir, rlds) = synthetic(2);
    let other = dir.path().join("other-rlds");
    let made = bt_data(&["synth-rlds", "--out", other.to_str().unwrap(), "--episodes", "2", "--seed", "5"]);
    assert!(made.status.success());
    let failing = Endpoint::start(StatusCode::BAD_REQUEST, |_| "no".into());
    let out = dir.path().join("out");
    assert_eq!(build(&rlds, &out, &failing.url(), false).status.code(), Some(1));
    let output = build(&other, &out, &failing.url(), true);
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("this build was planned from") && stderr.contains("other-rlds"), "{stderr}");
    assert_eq!(failing.requests(), 2, "nothing was asked for the other input");
    let output = build(&rlds, &out, &failing.url(), true);
    assert_eq!(output.status.code(), Some(1), "the same input resumes: {}", text(&output.stderr));
}
