//! The OpenAI-compatible backend against a local HTTP/1.1 server in the test:
//! the request's shape (model, messages, the image as a data URL), a timeout,
//! and malformed replies, which give a clear error and keep the grounded report.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use serde_json::{Value, json};
use twinvault_diagnose::knowledge::KnowledgeBase;
use twinvault_diagnose::report::{
    ChatConfig, ImagePart, Method, ReportBackend, builtin_cases, chat_request, complete, diagnose,
    grounded,
};
use twinvault_diagnose::retrieve::Bm25Retriever;

/// Serves one request: sends (request line, body) back on the channel, waits
/// `delay`, then answers `reply` with status 200.
fn serve_once(reply: String, delay: Duration) -> (String, mpsc::Receiver<(String, String)>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        let (stream, _) = listener.accept().unwrap();
        let mut reader = BufReader::new(stream.try_clone().unwrap());
        let mut request_line = String::new();
        reader.read_line(&mut request_line).unwrap();
        let mut length = 0;
        loop {
            let mut line = String::new();
            reader.read_line(&mut line).unwrap();
            if line.trim().is_empty() {
                break;
            }
            if let Some((k, v)) = line.split_once(':')
                && k.eq_ignore_ascii_case("content-length")
            {
                length = v.trim().parse().unwrap();
            }
        }
        let mut body = vec![0; length];
        reader.read_exact(&mut body).unwrap();
        tx.send((
            request_line.trim().to_string(),
            String::from_utf8(body).unwrap(),
        ))
        .unwrap();
        thread::sleep(delay);
        let mut stream = stream;
        let head = format!(
            "HTTP/1.1 200 OK\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n\r\n",
            reply.len()
        );
        let _ = stream.write_all(head.as_bytes());
        let _ = stream.write_all(reply.as_bytes());
    });
    (format!("http://{addr}"), rx)
}

fn config(base_url: String, timeout_ms: u64) -> ChatConfig {
    ChatConfig {
        base_url,
        model: "qwen2.5-vl-7b-instruct".into(),
        api_key: Some("k".into()),
        timeout: Duration::from_millis(timeout_ms),
    }
}

fn completion(content: &str) -> String {
    json!({"id": "x", "object": "chat.completion", "choices": [{"index": 0, "message": {"role": "assistant", "content": content}}]}).to_string()
}

const PNG: &[u8] = b"\x89PNG\r\n\x1a\nfake";

#[test]
fn request_shape_and_a_good_reply() {
    let kb = KnowledgeBase::builtin();
    let r = Bm25Retriever::new(kb);
    let case = builtin_cases()
        .iter()
        .find(|c| c.reference.condition_state == "CS2" && c.input.defect.class == "crack")
        .unwrap();
    let truth = grounded(&case.input, kb, &r, true).unwrap();
    let answer = json!({"condition_state": truth.condition_state_label(), "citations": truth.citation_ids(), "action": "Seal the crack.",
                        "deadline_days": truth.deadline_days, "sentences": ["The crack is fair."]});
    let (url, rx) = serve_once(
        completion(&format!("```json\n{answer}\n```")),
        Duration::ZERO,
    );
    let image = ImagePart {
        mime: "image/png".into(),
        bytes: PNG.to_vec(),
    };
    let d = diagnose(
        &case.input,
        &ReportBackend::Chat(config(url, 5000)),
        kb,
        &r,
        Some(&image),
    )
    .unwrap();
    let (line, body) = rx.recv().unwrap();
    assert_eq!(line, "POST /v1/chat/completions HTTP/1.1");
    let body: Value = serde_json::from_str(&body).unwrap();
    assert_eq!(body["model"], "qwen2.5-vl-7b-instruct");
    assert_eq!(body["messages"][0]["role"], "system");
    let parts = body["messages"][1]["content"].as_array().unwrap();
    assert_eq!(parts[0]["type"], "text");
    assert!(parts[0]["text"].as_str().unwrap().contains("retrieved"));
    assert_eq!(parts[1]["type"], "image_url");
    assert_eq!(
        parts[1]["image_url"]["url"],
        "data:image/png;base64,iVBORw0KGgpmYWtl"
    );
    assert_eq!(d.method, Method::Chat);
    assert_eq!(d.condition_state_label(), case.reference.condition_state);
    assert_eq!(d.text(), "The crack is fair.");
}

#[test]
fn a_timeout_is_a_clear_error_and_keeps_the_grounded_report() {
    let kb = KnowledgeBase::builtin();
    let r = Bm25Retriever::new(kb);
    let case = &builtin_cases()[0];
    let (url, _rx) = serve_once(completion("{}"), Duration::from_secs(3));
    let cfg = config(url, 300);
    let draft = grounded(&case.input, kb, &r, true).unwrap();
    let err = complete(&cfg, &chat_request(&cfg, &case.input, &draft, kb, None))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("openai-compatible chat") && err.to_lowercase().contains("timeout"),
        "{err}"
    );

    let (url, _rx) = serve_once(completion("{}"), Duration::from_secs(3));
    let d = diagnose(
        &case.input,
        &ReportBackend::Chat(config(url, 300)),
        kb,
        &r,
        None,
    )
    .unwrap();
    assert_eq!(d.method, Method::Grounded);
    assert!(
        d.flags
            .iter()
            .any(|f| f.contains("grounded report is kept")),
        "{:?}",
        d.flags
    );
}

#[test]
fn malformed_replies_are_clear_errors_and_keep_the_grounded_report() {
    let kb = KnowledgeBase::builtin();
    let r = Bm25Retriever::new(kb);
    let case = &builtin_cases()[1];
    let want = diagnose(&case.input, &ReportBackend::Grounded, kb, &r, None).unwrap();
    for (reply, says) in [
        ("this is not json".to_string(), "the reply is not JSON"),
        (
            json!({"choices": []}).to_string(),
            "no choices[0].message.content",
        ),
        (
            completion("The crack looks fine to me."),
            "not a JSON object",
        ),
        (
            completion(
                r#"{"condition_state": "CS9", "citations": [], "action": "x", "sentences": []}"#,
            ),
            "not CS1..CS4",
        ),
    ] {
        let (url, _rx) = serve_once(reply, Duration::ZERO);
        let d = diagnose(
            &case.input,
            &ReportBackend::Chat(config(url, 5000)),
            kb,
            &r,
            None,
        )
        .unwrap();
        assert_eq!(d.method, Method::Grounded, "{says}");
        assert_eq!(
            (d.condition_state, d.citation_ids()),
            (want.condition_state, want.citation_ids())
        );
        assert!(
            d.flags
                .iter()
                .any(|f| f.contains(says) && f.contains("grounded report is kept")),
            "{says}: {:?}",
            d.flags
        );
    }
}

#[test]
fn backend_chosen_by_configuration() {
    let get = |pairs: &'static [(&'static str, &'static str)]| {
        move |k: &str| pairs.iter().find(|p| p.0 == k).map(|p| p.1.to_string())
    };
    assert_eq!(
        ReportBackend::from_lookup(get(&[])).unwrap(),
        ReportBackend::Grounded
    );
    let chat = ReportBackend::from_lookup(get(&[
        ("TWINVAULT_REPORT_BACKEND", "openai"),
        ("TWINVAULT_CHAT_URL", "http://h:8000"),
        ("TWINVAULT_CHAT_TIMEOUT_S", "2.5"),
    ]))
    .unwrap();
    assert!(matches!(chat, ReportBackend::Chat(c) if c.timeout == Duration::from_millis(2500)));
    let err = ReportBackend::from_lookup(get(&[("TWINVAULT_REPORT_BACKEND", "openai")]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("TWINVAULT_CHAT_URL"), "{err}");
}
