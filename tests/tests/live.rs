//! `run --live`: a WebSocket client speaking the Foxglove protocol connects to a running stack,
//! subscribes to its channels and decodes what comes: plausible telemetry with increasing
//! time, per-role timing and the run's state. A connected client changes nothing in lockstep.

use fjstack_tests::{assert_clean, read_json, stack_id, supervisor, Scratch, Supervised};
use serde_json::Value;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

/// One stack at a time: a real-time run beside another is not measured fairly, and ids of
/// parallel runs must not prefix each other.
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The port the live view of `sup` listens on, as the supervisor prints it.
fn live_port(sup: &mut Supervised) -> u16 {
    sup.wait_for_line("live view on", Duration::from_secs(60));
    sup.stderr()
        .lines()
        .find_map(|l| l.split("(port ").nth(1))
        .and_then(|r| r.split(')').next())
        .and_then(|p| p.parse().ok())
        .expect("the port on stderr")
}

/// Connects to `port` and collects, per topic, the decoded JSON messages for `window`.
fn listen(port: u16, window: Duration) -> BTreeMap<String, Vec<Value>> {
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).expect("connects to the live view");
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
    }
    let mut topics: BTreeMap<u64, String> = BTreeMap::new();
    let mut got: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    let end = Instant::now() + window;
    while Instant::now() < end {
        let msg = match ws.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {
                continue
            }
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::TimedOut => continue,
            Err(_) => break,
        };
        match msg {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if v["op"] == "advertise" {
                    let mut subs = Vec::new();
                    for c in v["channels"].as_array().unwrap() {
                        let id = c["id"].as_u64().unwrap();
                        assert_eq!(c["encoding"], "json", "{c}");
                        assert!(
                            c["schema"]
                                .as_str()
                                .is_some_and(|s| s.contains("properties")),
                            "{c}"
                        );
                        topics.insert(id, c["topic"].as_str().unwrap().to_owned());
                        subs.push(serde_json::json!({ "id": id, "channelId": id }));
                    }
                    let sub = serde_json::json!({ "op": "subscribe", "subscriptions": subs });
                    ws.send(Message::text(sub.to_string())).unwrap();
                }
            }
            Message::Binary(b) if b.first() == Some(&1) && b.len() > 13 => {
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as u64;
                let v: Value = serde_json::from_slice(&b[13..]).expect("JSON payload");
                if let Some(topic) = topics.get(&sub) {
                    got.entry(topic.clone()).or_default().push(v);
                }
            }
            _ => {}
        }
    }
    got
}

#[test]
fn a_client_sees_the_stack_live_and_changes_nothing_in_lockstep() {
    let dir = Scratch::new("live");
    let _serial = serial();
    let id = stack_id("lvls");
    let out = dir.arg("live");
    let mut sup = Supervised::start(&[
        "run",
        "--clock",
        "lockstep",
        "--controller",
        "sme",
        "--duration",
        "16",
        "--live",
        "127.0.0.1:0",
        "--out",
        &out,
        "--stack-id",
        &id,
    ]);
    let port = live_port(&mut sup);
    let got = listen(port, Duration::from_millis(2500));
    let (status, err) = sup.finish(Duration::from_secs(120));
    assert!(status.success(), "{err}");
    assert_clean(&id);

    let tele = got
        .get("/fjstack/telemetry")
        .unwrap_or_else(|| panic!("no telemetry: {got:?}"));
    assert!(tele.len() >= 10, "{} telemetry messages", tele.len());
    let t: Vec<f64> = tele.iter().map(|m| m["t"].as_f64().unwrap()).collect();
    assert!(
        t.windows(2).all(|w| w[0] <= w[1]) && t.last() > t.first(),
        "{t:?}"
    );
    for m in tele {
        // The link angles stay in the workspace of the circle (MODEL.md 3).
        let q = |j: usize| m["q"][j].as_f64().unwrap();
        assert!(
            (-0.5..0.5).contains(&q(0)) && (1.0..2.1).contains(&q(1)),
            "{m}"
        );
        let e = m["q_e"][0].as_f64().unwrap();
        assert!(
            e.abs() < 0.05 && (e - (q(0) - m["q_d"][0].as_f64().unwrap())).abs() < 1e-12,
            "{m}"
        );
    }
    let timing = got.get("/fjstack/timing").expect("per-role timing");
    let roles: std::collections::BTreeSet<&str> =
        timing.iter().map(|m| m["role"].as_str().unwrap()).collect();
    assert!(
        roles.contains("plant") && roles.contains("current-loop"),
        "{roles:?}"
    );
    let state = got.get("/fjstack/state").expect("the run's state");
    assert!(state
        .iter()
        .any(|m| m["state"] == "running" && m["stack_id"] == id.as_str()));

    // The same run without a client: the same figures, to the last digit.
    let id2 = stack_id("lvnone");
    let o = supervisor(&[
        "run",
        "--clock",
        "lockstep",
        "--controller",
        "sme",
        "--duration",
        "16",
        "--out",
        &dir.arg("nolive"),
        "--stack-id",
        &id2,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a = read_json(&dir.path().join("live/report.json"));
    let b = read_json(&dir.path().join("nolive/report.json"));
    assert_eq!(a["cases"][0]["tracking"], b["cases"][0]["tracking"]);
    assert_clean(&id2);
}

#[test]
fn a_client_sees_a_realtime_stack_live() {
    let dir = Scratch::new("live-rt");
    let _serial = serial();
    let id = stack_id("lvrt");
    let out = dir.arg("out");
    let mut sup = Supervised::start(&[
        "run",
        "--controller",
        "erf",
        "--duration",
        "4",
        "--live",
        "127.0.0.1:0",
        "--out",
        &out,
        "--stack-id",
        &id,
    ]);
    let port = live_port(&mut sup);
    sup.wait_running();
    let got = listen(port, Duration::from_millis(2500));
    let (status, err) = sup.finish(Duration::from_secs(120));
    assert!(status.success(), "{err}");
    assert_clean(&id);
    let tele = got
        .get("/fjstack/telemetry")
        .unwrap_or_else(|| panic!("no telemetry: {got:?}"));
    // 50 Hz for most of 2.5 s.
    assert!(tele.len() >= 40, "{} telemetry messages", tele.len());
    let t: Vec<f64> = tele.iter().map(|m| m["t"].as_f64().unwrap()).collect();
    assert!(
        t.windows(2).all(|w| w[0] <= w[1]) && t.last().unwrap() - t[0] > 1.0,
        "{t:?}"
    );
    let timing = got.get("/fjstack/timing").expect("per-role timing");
    assert!(timing
        .iter()
        .any(|m| m["role"] == "torque-loop" && m["cycles"].as_u64() > Some(0)));
}
