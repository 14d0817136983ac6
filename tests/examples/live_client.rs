//! A Foxglove WebSocket client for measuring what a connected viewer costs a run:
//! `cargo run --release -p fjstack-tests --example live_client -- PORT SECONDS` subscribes to
//! every channel of a `supervisor run --live` and prints how many messages each topic got.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

fn main() {
    let mut args = std::env::args().skip(1);
    let port: u16 = args.next().and_then(|p| p.parse().ok()).expect("PORT");
    let secs: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).expect("connects");
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
    }
    let mut topics: BTreeMap<u32, String> = BTreeMap::new();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let end = Instant::now() + Duration::from_secs_f64(secs);
    while Instant::now() < end {
        match ws.read() {
            Ok(Message::Text(t)) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["op"] == "advertise" {
                    let mut subs = Vec::new();
                    for c in v["channels"].as_array().unwrap() {
                        let id = c["id"].as_u64().unwrap();
                        topics.insert(id as u32, c["topic"].as_str().unwrap().to_owned());
                        subs.push(serde_json::json!({ "id": id, "channelId": id }));
                    }
                    let msg = serde_json::json!({ "op": "subscribe", "subscriptions": subs });
                    ws.send(Message::text(msg.to_string())).unwrap();
                }
            }
            Ok(Message::Binary(b)) if b.first() == Some(&1) && b.len() > 5 => {
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                if let Some(t) = topics.get(&sub) {
                    *counts.entry(t.clone()).or_default() += 1;
                }
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => break,
        }
    }
    for (topic, n) in counts {
        println!("{topic} {n}");
    }
}
