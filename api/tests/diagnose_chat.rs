//! `twinvault diagnose --report-backend chat` against a local OpenAI-compatible
//! server: every defect's request carries the crop of its best view as a PNG
//! data URL, and a malformed reply keeps the grounded report.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::path::Path;
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::thread;

/// Answers every request with a reply that is not a diagnosis; keeps the bodies.
fn serve_forever() -> (String, Arc<Mutex<Vec<serde_json::Value>>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let bodies = Arc::new(Mutex::new(Vec::new()));
    let kept = bodies.clone();
    thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(stream) = stream else { continue };
            let mut reader = BufReader::new(stream.try_clone().unwrap());
            let mut length = 0;
            loop {
                let mut line = String::new();
                if reader.read_line(&mut line).unwrap_or(0) == 0 || line.trim().is_empty() {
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
            kept.lock()
                .unwrap()
                .push(serde_json::from_slice(&body).unwrap());
            let reply = r#"{"choices":[{"message":{"content":"I cannot tell."}}]}"#;
            let mut stream = stream;
            let _ = write!(
                stream,
                "HTTP/1.1 200 OK\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n\r\n{reply}",
                reply.len()
            );
        }
    });
    (url, bodies)
}

fn run(store: &Path, args: &[&str], env: &[(&str, &str)]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_twinvault"))
        .arg("--store")
        .arg(store)
        .arg("--json")
        .args(args)
        .envs(env.iter().copied())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null)
}

/// Base64 (RFC 4648, padded) decoded by hand: the test checks the encoder, not itself.
fn unbase64(text: &str) -> Vec<u8> {
    const ALPHABET: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = Vec::new();
    let (mut acc, mut bits) = (0u32, 0);
    for c in text.bytes().filter(|&c| c != b'=') {
        let v = ALPHABET
            .iter()
            .position(|&a| a == c)
            .expect("base64 alphabet") as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    out
}

#[test]
fn the_chat_backend_is_sent_each_defects_crop() {
    let tmp = tempfile::tempdir().unwrap();
    let (store, synth) = (tmp.path().join("store"), tmp.path().join("synth"));
    let s = |p: &Path| p.to_str().unwrap().to_string();
    run(
        &store,
        &[
            "synth",
            "--views",
            "2",
            // The spall's close-up at an inspection footprint: seed 1 has one by month 6.
            "--seed",
            "1",
            "--closeups",
            "1",
            "--closeup-footprint-mm",
            "0.6",
            "--epochs",
            "0,3,6,12",
            "--width",
            "160",
            "--height",
            "120",
            "--out",
            &s(&synth),
        ],
        &[],
    );
    run(&store, &["init"], &[]);
    run(&store, &["asset", "create", "b", "--kind", "bridge"], &[]);
    let epoch = synth.join("epoch_06");
    run(
        &store,
        &[
            "ingest",
            "epoch",
            "--asset",
            "b",
            "--date",
            "2027-01-01",
            &s(&epoch),
        ],
        &[],
    );
    let (url, bodies) = serve_forever();
    let report = run(
        &store,
        &[
            "diagnose",
            "--asset",
            "b",
            "--epoch",
            "2027-01-01",
            "--ground-truth",
            &s(&epoch),
            "--report-backend",
            "chat",
            "--out",
            &s(&tmp.path().join("out")),
        ],
        &[("TWINVAULT_CHAT_URL", &url), ("TWINVAULT_CHAT_MODEL", "vl")],
    );
    let defects = report["defects"].as_array().expect("defects").len();
    let closeup = image::open(epoch.join("images/frame_002.png")).unwrap();
    let bodies = bodies.lock().unwrap();
    assert!(defects > 0, "the synthetic epoch has defects: {report}");
    assert_eq!(bodies.len(), defects, "one request per defect");
    for body in bodies.iter() {
        let parts = body["messages"][1]["content"].as_array().unwrap();
        let url = parts[1]["image_url"]["url"].as_str().unwrap();
        let b64 = url.strip_prefix("data:image/png;base64,").unwrap();
        let png = image::load_from_memory(&unbase64(b64)).unwrap();
        // A crop of the spall's close-up, not the frame itself.
        let (fw, fh) = (closeup.width(), closeup.height());
        assert!(
            png.width() <= fw && png.height() <= fh && png.width() * png.height() < fw * fh,
            "{}x{} of {fw}x{fh}",
            png.width(),
            png.height()
        );
        assert!(png.width() > 0 && png.height() > 0);
    }
}
