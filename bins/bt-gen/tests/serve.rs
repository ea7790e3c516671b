//! `bt-gen serve` on port 0 with the tiny random SmolVLM2: chat completions plain and streamed,
//! `/v1/bt`, `/v1/models`, bad requests, a client that drops mid-stream, the body limit and the
//! loopback rule. One server serves every step, so each step also checks it survived the last.

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use common::{Server, assert_error, png_data_url, request, sse_data};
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
    write!(stream, "POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}", body.len()).unwrap();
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
