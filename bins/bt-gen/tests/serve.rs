//! `bt-gen serve` on port 0 with the tiny random SmolVLM2: chat completions plain and streamed,
//! `/v1/bt`, `/v1/models`, bad requests, a client that drops mid-stream, the body limit and the
//! loopback rule. One server serves every step, so each step also checks it survived the last.

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use common::{Server, assert_error, png_data_url, request, sse_data, sse_events};
use serde_json::{Value, json};

fn chat_body(stream: bool, max_tokens: usize) -> String {
    json!({
        "model": "tiny",
        "messages": [{ "role": "user", "content": "put the cup in the sink" }],
        "stream": stream,
        "max_tokens": max_tokens,
        "temperature": 0.8,
        "seed": 3,
    })
    .to_string()
}

#[test]
fn server_serves_chat_streams_plans_and_survives_bad_clients() {
    let mut server = Server::start(&["--max-body-mib", "1"]);
    let addr = server.addr.clone();

    let models = request(&addr, "GET", "/v1/models", "");
    assert_eq!(models.status, 200);
    assert_eq!(models.json()["data"][0]["object"], "model");

    // Non-streamed: one chat.completion with usage that adds up.
    let plain = request(&addr, "POST", "/v1/chat/completions", &chat_body(false, 12));
    assert_eq!(plain.status, 200, "{}", plain.body);
    let plain = plain.json();
    assert_eq!(plain["object"], "chat.completion");
    assert_eq!(plain["choices"][0]["message"]["role"], "assistant");
    let usage = &plain["usage"];
    assert!(usage["completion_tokens"].as_u64().unwrap() <= 12);
    assert_eq!(
        usage["total_tokens"].as_u64(),
        Some(usage["prompt_tokens"].as_u64().unwrap() + usage["completion_tokens"].as_u64().unwrap())
    );

    // Streamed with the same seed: role chunk, content deltas, a finish chunk, [DONE]; the
    // deltas concatenate to the non-streamed text.
    let streamed = request(&addr, "POST", "/v1/chat/completions", &chat_body(true, 12));
    assert_eq!(streamed.status, 200);
    assert!(streamed.headers.contains("content-type: text/event-stream"), "{}", streamed.headers);
    let events = sse_data(&streamed.body);
    assert_eq!(events.last().map(String::as_str), Some("[DONE]"), "{events:?}");
    let chunks: Vec<Value> = events[..events.len() - 1].iter().map(|e| serde_json::from_str(e).unwrap()).collect();
    assert!(chunks.iter().all(|c| c["object"] == "chat.completion.chunk"));
    assert_eq!(chunks[0]["choices"][0]["delta"]["role"], "assistant");
    let finish = &chunks.last().unwrap()["choices"][0];
    assert!(finish["finish_reason"] == "length" || finish["finish_reason"] == "stop", "{finish}");
    let text: String = chunks.iter().filter_map(|c| c["choices"][0]["delta"]["content"].as_str()).collect();
    assert_eq!(text, plain["choices"][0]["message"]["content"].as_str().unwrap());

    // An image part as a data: URL.
    let with_image = json!({
        "messages": [{ "role": "user", "content": [
            { "type": "text", "text": "what is here?" },
            { "type": "image_url", "image_url": { "url": png_data_url(40, 30) } },
        ]}],
        "max_tokens": 4, "temperature": 0,
    });
    let response = request(&addr, "POST", "/v1/chat/completions", &with_image.to_string());
    assert_eq!(response.status, 200, "{}", response.body);

    // Bad requests: 400 in OpenAI's error shape, and the next request still works.
    assert_error(&request(&addr, "POST", "/v1/chat/completions", "{not json"), 400, "not valid");
    assert_error(&request(&addr, "POST", "/v1/chat/completions", r#"{"messages": []}"#), 400, "messages is empty");
    let broken = json!({ "messages": [{ "role": "user", "content": [{ "type": "image_url", "image_url": { "url": "data:image/png;base64,aGVsbG8=" } }] }] });
    assert_error(&request(&addr, "POST", "/v1/chat/completions", &broken.to_string()), 400, "cannot be used");
    let remote = json!({ "messages": [{ "role": "user", "content": [{ "type": "image_url", "image_url": { "url": "https://example.com/a.png" } }] }] });
    assert_error(&request(&addr, "POST", "/v1/chat/completions", &remote.to_string()), 400, "only data: URLs");
    assert_error(
        &request(&addr, "POST", "/v1/bt", r#"{"instruction": "x", "actions": []}"#),
        400,
        "action list is empty",
    );
    assert_error(
        &request(&addr, "POST", "/v1/bt", r#"{"instruction": "x", "actions": ["FLY"]}"#),
        400,
        "'FLY' is not in the primitive library",
    );
    assert_error(
        &request(&addr, "POST", "/v1/bt", r#"{"instruction": "x", "actions": ["GRASP"], "objects": ["a cup"]}"#),
        400,
        "is invalid",
    );
    assert_error(&request(&addr, "POST", "/v1/bt", r#"{"task": "nope"}"#), 400, "known tasks");
    assert_error(&request(&addr, "POST", "/v1/bt", r#"{"task": "01", "bogus": 1}"#), 400, "unknown field");
    assert_error(&request(&addr, "GET", "/v1/nothing", ""), 404, "no such route");
    assert_error(&request(&addr, "GET", "/v1/chat/completions", ""), 405, "not allowed");
    let big = format!("{{\"messages\": [{{\"role\": \"user\", \"content\": \"{}\"}}]}}", "a".repeat(1024 * 1024 + 10));
    assert_eq!(request(&addr, "POST", "/v1/chat/completions", &big).status, 413);
    assert_eq!(request(&addr, "POST", "/v1/chat/completions", &chat_body(false, 3)).status, 200);

    // A client that drops mid-stream: its generation is cancelled and the server keeps serving.
    // Uncancelled, 6000 forced tokens (`min_tokens`) keep the model busy for well over 20 s;
    // the next request, queued behind it, comes back at once.
    let mut stream = TcpStream::connect(&addr).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut long: Value = serde_json::from_str(&chat_body(true, 6000)).unwrap();
    long["min_tokens"] = json!(6000);
    let body = long.to_string();
    write!(stream, "POST /v1/chat/completions HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}", body.len()).unwrap();
    let mut first = [0u8; 512];
    let n = stream.read(&mut first).unwrap();
    assert!(String::from_utf8_lossy(&first[..n]).starts_with("HTTP/1.1 200"));
    drop(stream);
    let start = Instant::now();
    let after = request(&addr, "POST", "/v1/chat/completions", &chat_body(false, 3));
    assert_eq!(after.status, 200, "{}", after.body);
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "the dropped generation was not cancelled: {:?}",
        start.elapsed()
    );

    // /v1/bt on a benchmark task: the chosen tree, its validation and every candidate's verdict.
    let plan = request(&addr, "POST", "/v1/bt", r#"{"task": "01_picking_up_trash", "samples": 2, "max_tokens": 300}"#);
    assert_eq!(plan.status, 200, "{}", plan.body);
    let plan = plan.json();
    assert!(plan["xml"].as_str().unwrap().starts_with("<root"), "{plan}");
    assert_eq!(plan["validation"]["btcpp_valid"], true);
    let verification = &plan["verification"];
    let candidates = verification["candidates"].as_array().unwrap();
    assert!(!candidates.is_empty() && candidates.len() <= 2);
    assert_eq!(candidates[0]["verdict"]["dry_run"]["rules"], "strict");
    assert!(verification["explanation"].as_str().unwrap().contains(&format!("candidate {}", verification["chosen"])));

    // The same plan streamed: per candidate `started`, its text as `token`s, `verified`; then
    // `result` with the plan the plain request gave (seed 0 draws the same candidates).
    let streamed = request(
        &addr,
        "POST",
        "/v1/bt",
        r#"{"task": "01_picking_up_trash", "samples": 2, "max_tokens": 300, "stream": true}"#,
    );
    assert_eq!(streamed.status, 200, "{}", streamed.body);
    assert!(streamed.headers.contains("content-type: text/event-stream"), "{}", streamed.headers);
    let events = sse_events(&streamed.body);
    let (last, result) = events.last().expect("events");
    assert_eq!(last, "result", "{}", streamed.body);
    let result: Value = serde_json::from_str(result).unwrap();
    for field in ["raw", "xml", "scene_analysis", "validation"] {
        assert_eq!(result[field], plan[field], "{field}");
    }
    assert_eq!(result["verification"]["chosen"], verification["chosen"]);
    let progress: Vec<(String, Value)> =
        events[..events.len() - 1].iter().map(|(n, d)| (n.clone(), serde_json::from_str(d).unwrap())).collect();
    assert_eq!(progress.iter().filter(|(n, _)| n == "started").count(), candidates.len());
    for (index, candidate) in candidates.iter().enumerate() {
        let mine: Vec<&(String, Value)> = progress.iter().filter(|(_, d)| d["candidate"] == index).collect();
        assert_eq!(mine[0].0, "started");
        assert_eq!(mine[0].1["repair"], false);
        let (verified, tokens) = mine[1..].split_last().expect("a verified event");
        assert_eq!(verified.0, "verified");
        assert_eq!(verified.1["passes"], candidate["passes"]);
        assert!(tokens.iter().all(|(n, _)| n == "token"), "{tokens:?}");
        let text: String = tokens.iter().map(|(_, d)| d["text"].as_str().unwrap()).collect();
        let raw = verified.1["raw"].as_str().unwrap();
        // The streamed text is the answer as generated; where the budget ran out, the grammar's
        // completion replaced its last tokens in the final text.
        if candidate["stop_reason"] == "max_tokens" {
            assert!(raw.starts_with("scene_analysis:") && text.trim_start().starts_with("scene_analysis:"), "{text:?}");
        } else {
            assert_eq!(text.trim(), raw);
        }
        if index == verification["chosen"] {
            assert_eq!(raw, plan["raw"]);
        }
    }
    assert_error(&request(&addr, "POST", "/v1/bt", r#"{"task": "nope", "stream": true}"#), 400, "known tasks");
    let student = json!({ "instruction": "put the cup in the sink", "actions": ["NAVIGATE_TO", "GRASP", "PLACE_INSIDE"], "objects": ["cup", "sink"], "max_tokens": 60, "image": png_data_url(32, 32) });
    let plan = request(&addr, "POST", "/v1/bt", &student.to_string());
    assert_eq!(plan.status, 200, "{}", plan.body);
    assert!(plan.json()["verification"]["candidates"][0]["verdict"]["dry_run"].is_null());
    assert!(server.is_running());
}

#[test]
fn a_non_loopback_bind_is_refused_without_the_flag() {
    let model = common::tiny_model();
    let out = common::bt_gen().args(["serve", "--bind", "0.0.0.0:0", "--model"]).arg(model.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a loopback address"));
}

/// Sends `head` (request line and headers, without the blank line) and `body` as they are, and
/// reads the whole response.
fn raw_request(addr: &str, head: &str, body: &str) -> common::Response {
    let mut stream = TcpStream::connect(addr).expect("connect");
    stream.set_read_timeout(Some(Duration::from_secs(60))).expect("timeout");
    write!(stream, "{head}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}", body.len()).expect("write");
    let mut raw = Vec::new();
    stream.read_to_end(&mut raw).expect("read");
    common::parse_response(&raw)
}

/// Resident memory of process `pid`, in KiB.
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("/proc status");
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).expect("VmRSS");
    line.split_whitespace().nth(1).and_then(|n| n.parse().ok()).expect("VmRSS value")
}

#[test]
fn the_server_refuses_foreign_pages_and_survives_slow_and_oversized_clients() {
    let mut server = Server::start(&[
        "--read-timeout-s",
        "1",
        "--max-connections",
        "32",
        "--allow-origin",
        "http://ui.example:3000",
        "--max-image-mpx",
        "0.001",
    ]);
    let addr = server.addr.clone();
    let models = |head: &str| raw_request(&addr, &format!("GET /v1/models HTTP/1.1\r\n{head}"), "");
    let plan_body = r#"{"instruction": "x", "actions": ["FLY"]}"#;
    let post = |headers: &str, body: &str| raw_request(&addr, &format!("POST /v1/bt HTTP/1.1\r\n{headers}"), body);

    // Host and Origin: a page elsewhere, or a DNS name rebound to 127.0.0.1, is refused.
    assert_eq!(models(&format!("Host: {addr}")).status, 200);
    assert_eq!(models("Host: localhost:1").status, 200);
    let rebound = assert_error(&models("Host: evil.example:8080"), 403, "not a loopback name");
    assert_eq!(rebound["type"], "permission_error");
    let json_type = "Content-Type: application/json";
    let foreign = post(&format!("Host: {addr}\r\nOrigin: http://evil.example\r\n{json_type}"), plan_body);
    assert_error(&foreign, 403, "--allow-origin http://evil.example");
    // The server's own page, and an allowed origin (with CORS headers and a preflight).
    let own = post(&format!("Host: {addr}\r\nOrigin: http://{addr}\r\n{json_type}"), plan_body);
    assert_error(&own, 400, "'FLY' is not in the primitive library");
    let allowed = post(&format!("Host: {addr}\r\nOrigin: http://ui.example:3000\r\n{json_type}"), plan_body);
    assert_error(&allowed, 400, "'FLY'");
    assert!(allowed.headers.contains("access-control-allow-origin: http://ui.example:3000"), "{}", allowed.headers);
    let preflight = raw_request(
        &addr,
        &format!(
            "OPTIONS /v1/bt HTTP/1.1\r\nHost: {addr}\r\nOrigin: http://ui.example:3000\r\nAccess-Control-Request-Method: POST"
        ),
        "",
    );
    assert_eq!(preflight.status, 204);
    assert!(preflight.headers.contains("access-control-allow-headers: content-type"), "{}", preflight.headers);
    // JSON only: a form or text/plain body, which a page may send without a preflight, is refused.
    for content_type in ["text/plain", "application/x-www-form-urlencoded"] {
        assert_error(&post(&format!("Host: {addr}\r\nContent-Type: {content_type}"), plan_body), 415, "must be JSON");
    }
    assert_error(&post(&format!("Host: {addr}"), plan_body), 415, "must be JSON");

    // Prompt and image limits, before any model work.
    let long = json!({ "instruction": "a".repeat(70 * 1024), "actions": ["GRASP"] }).to_string();
    assert_error(&request(&addr, "POST", "/v1/bt", &long), 400, "more than the server's 65536-byte limit");
    let chat = json!({ "messages": [{ "role": "user", "content": "b".repeat(70 * 1024) }] }).to_string();
    assert_error(&request(&addr, "POST", "/v1/chat/completions", &chat), 400, "65536-byte limit");
    let image = json!({ "instruction": "x", "actions": ["GRASP"], "image": png_data_url(40, 40) }).to_string();
    assert_error(&request(&addr, "POST", "/v1/bt", &image), 400, "40×40 pixels is larger than the 1000-pixel limit");

    // A body that stops arriving gets 408 once the read timeout passes.
    let mut slow_body = TcpStream::connect(&addr).unwrap();
    slow_body.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(slow_body, "POST /v1/bt HTTP/1.1\r\nHost: {addr}\r\n{json_type}\r\nContent-Length: 100\r\n\r\n{{\"instru")
        .unwrap();
    let mut raw = Vec::new();
    slow_body.read_to_end(&mut raw).unwrap();
    assert_error(&common::parse_response(&raw), 408, "did not arrive within 1 s");

    // Slowloris: 300 connections that never finish their headers, beside normal clients. Each
    // holds one of the 32 slots for the 1 s read timeout at most, so normal requests still get
    // through, and once the slow clients are closed the server is back to its baseline.
    let baseline = rss_kib(server.pid());
    let slow: Vec<TcpStream> = (0..300)
        .filter_map(|_| {
            let mut s = TcpStream::connect(&addr).ok()?;
            let _ = write!(s, "POST /v1/bt HTTP/1.1\r\nHost: {addr}\r\nContent-");
            Some(s)
        })
        .collect();
    assert!(slow.len() >= 250, "only {} slow connections opened", slow.len());
    for _ in 0..5 {
        let start = Instant::now();
        let response = request(&addr, "GET", "/v1/models", "");
        assert_eq!(response.status, 200, "{}", response.body);
        // 300 slow clients, 32 at a time, 1 s each: ten rounds at the very worst.
        assert!(start.elapsed() < Duration::from_secs(15), "a normal request waited {:?}", start.elapsed());
    }
    drop(slow);
    // A body just under the 16 MiB limit, refused for its prompt length: its memory is released.
    let huge = json!({ "instruction": "c".repeat(15 * 1024 * 1024), "actions": ["GRASP"] }).to_string();
    assert_error(&request(&addr, "POST", "/v1/bt", &huge), 400, "byte limit");
    std::thread::sleep(Duration::from_millis(500));
    let after = rss_kib(server.pid());
    eprintln!("server RSS: {baseline} KiB before the abuse, {after} KiB after");
    assert!(after < baseline + 64 * 1024, "RSS grew from {baseline} KiB to {after} KiB");
    assert_eq!(request(&addr, "GET", "/v1/models", "").status, 200);
    assert!(server.is_running());
}
