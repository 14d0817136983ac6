//! The emulated servo drive at the current-setpoint cut (`--drive emulated`): no current loop
//! runs, the drive closes its own field-oriented current loop in the plant's place. Lockstep
//! equals offline byte for byte, the claims MODEL.md section 8 makes of the SME (A2, A5) and of
//! the SPA at k = 1e4 (A1) hold behind it, the ERF is refused, and a real-time run is recorded.

use fjstack_tests::{assert_clean, read_json, stack_id, supervisor, Scratch};
use serde_json::Value;

/// The stacks of these tests would compete for the two CPUs; run them one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn case<'a>(report: &'a Value, ctrl: &str, k: f64) -> &'a Value {
    report["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["controller"] == ctrl && c["stiffness"].as_f64() == Some(k))
        .unwrap_or_else(|| panic!("no case {ctrl} {k}"))
}

fn joints(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

#[test]
fn drive_lockstep_equals_offline_and_holds_the_claims() {
    let _serial = serial();
    let dir = Scratch::new("drive-lockstep");
    let o = supervisor(&["sim", "--drive", "emulated", "--out", &dir.arg("sim")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("erf left out"),
        "sim says it leaves the ERF out"
    );
    let sim = read_json(&dir.path().join("sim/report.json"));
    assert_eq!(
        sim["cases"].as_array().unwrap().len(),
        4,
        "spa and sme, both k"
    );
    assert_eq!(sim["config"]["drive"]["kind"], "emulated");
    for ctrl in ["spa", "sme"] {
        for k in ["10000", "1000"] {
            let id = stack_id(&format!("dr-{ctrl}-{k}"));
            let name = format!("ls-{ctrl}-{k}");
            let o = supervisor(&[
                "run",
                "--clock",
                "lockstep",
                "--drive",
                "emulated",
                "--controller",
                ctrl,
                "--stiffness",
                k,
                "--out",
                &dir.arg(&name),
                "--stack-id",
                &id,
            ]);
            assert!(
                o.status.success(),
                "{ctrl} {k}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            for file in ["telemetry.csv", "telemetry.mcap"] {
                let rel = format!("{ctrl}-k{k}/{file}");
                let a = std::fs::read(dir.path().join("sim").join(&rel)).unwrap();
                let b = std::fs::read(dir.path().join(&name).join(&rel)).unwrap();
                assert!(a.len() > 100_000);
                assert!(a == b, "{ctrl} {k}: lockstep {file} differs from offline");
            }
            let r = read_json(&dir.path().join(format!("{name}/report.json")));
            fjstack_tests::assert_valid_report(&r);
            let c = &r["cases"][0];
            let kf: f64 = k.parse().unwrap();
            assert_eq!(
                c["tracking"],
                case(&sim, ctrl, kf)["tracking"],
                "{ctrl} {k}"
            );
            let roles = c["timing"]["roles"].as_object().unwrap();
            assert!(!roles.contains_key("current-loop"), "no current loop runs");
            assert_eq!(roles["plant"]["cycles"].as_u64(), Some(80_000));
            // The recorder took every sample and every setpoint (10 kHz) in lockstep.
            let rec = &c["recording"];
            assert_eq!(rec["sensors"]["received"].as_u64(), Some(80_000));
            assert_eq!(rec["commands"]["received"].as_u64(), Some(40_000));
            assert_eq!(rec["sensors"]["missed"].as_u64(), Some(0));
            assert_eq!(rec["commands"]["missed"].as_u64(), Some(0));
            assert_clean(&id);
        }
    }
    // A2: the SME at k = 1e4 tracks within 2 mrad RMS on W1.
    let sme4 = joints(&case(&sim, "sme", 1e4)["tracking"]["rms_qe_w1_rad"]);
    assert!(sme4.iter().all(|e| *e <= 2e-3), "A2: {sme4:?}");
    // A5: lowering the stiffness tenfold costs the SME at most a factor 2 per joint.
    let sme3 = joints(&case(&sim, "sme", 1e3)["tracking"]["rms_qe_w1_rad"]);
    for j in 0..2 {
        assert!(
            sme3[j] / sme4[j] <= 2.0,
            "A5 joint {j}: {sme3:?} / {sme4:?}"
        );
    }
    // A1 for the SPA at k = 1e4 (MODEL.md exempts the SPA from A2 and A5): no saturation after
    // 0.5 s, max link error on W1 below 5 mrad.
    let spa = &case(&sim, "spa", 1e4)["tracking"];
    assert_eq!(spa["tau_d_saturated_s"].as_f64(), Some(0.0));
    assert!(
        joints(&spa["max_qe_w1_rad"]).iter().all(|e| *e < 5e-3),
        "{spa}"
    );
}

#[test]
fn the_erf_is_refused_behind_a_drive() {
    let dir = Scratch::new("drive-erf");
    let o = supervisor(&[
        "run",
        "--controller",
        "erf",
        "--drive",
        "emulated",
        "--out",
        &dir.arg("run"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("ERF") && err.contains("drive"), "{err}");
    assert!(!dir.path().join("run").exists(), "nothing written");
    let o = supervisor(&[
        "sim",
        "--controller",
        "erf",
        "--drive",
        "emulated",
        "--out",
        &dir.arg("sim"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("ERF"));
    let o = supervisor(&["sim", "--drive", "hydraulic", "--out", &dir.arg("sim")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("none or emulated"));
}

/// A short real-time run behind the drive is recorded from the wire: telemetry, figures, the
/// cascade latency at the drive, and what the recorder received. No timing is asserted.
#[test]
fn a_realtime_run_behind_the_drive_is_recorded() {
    let _serial = serial();
    let dir = Scratch::new("drive-rt");
    let id = stack_id("dr-rt");
    let o = supervisor(&[
        "run",
        "--clock",
        "realtime",
        "--drive",
        "emulated",
        "--controller",
        "sme",
        "--duration",
        "1",
        "--out",
        &dir.arg("run"),
        "--stack-id",
        &id,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read_json(&dir.path().join("run/report.json"));
    fjstack_tests::assert_valid_report(&r);
    let c = &r["cases"][0];
    assert!(c["tracking"]["t_end_s"].as_f64().unwrap() > 0.9);
    let rec = &c["recording"];
    assert!(rec["sensors"]["received"].as_u64().unwrap() > 10_000);
    assert!(rec["commands"]["received"].as_u64().unwrap() > 5_000);
    let cascade = &c["timing"]["cascade_latency_us"];
    assert!(cascade["position_to_actuation"]["count"].as_u64().unwrap() > 500);
    assert!(cascade["inner_to_actuation"]["count"].as_u64().unwrap() > 5_000);
    let tele = std::fs::read_to_string(dir.path().join("run/sme-k10000/telemetry.csv")).unwrap();
    assert!(tele.lines().count() > 1_000);
    assert!(dir.path().join("run/sme-k10000/recorder.hlog").exists());
    assert_clean(&id);
}

/// The worked CiA 402 bridge (`examples/`, written against the contract and iceoryx2 only, in
/// front of a simulated drive) in the plant's slot: a plant that is not the built-in one. The
/// run still has its telemetry, tracking figures and cascade latency, all from the recorder.
#[test]
fn a_bridge_in_the_plants_slot_is_recorded() {
    let _serial = serial();
    let dir = Scratch::new("drive-bridge");
    let id = stack_id("dr-br");
    let bridge = fjstack_tests::bin("cia402-bridge");
    let cfg = dir.path().join("bridge.toml");
    std::fs::write(
        &cfg,
        format!("[command]\nplant = [{:?}]\n", bridge.display().to_string()),
    )
    .unwrap();
    let o = supervisor(&[
        "run",
        "--clock",
        "realtime",
        "--drive",
        "emulated",
        "--controller",
        "spa",
        "--duration",
        "1",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        &dir.arg("run"),
        "--stack-id",
        &id,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read_json(&dir.path().join("run/report.json"));
    fjstack_tests::assert_valid_report(&r);
    let c = &r["cases"][0];
    assert!(c["tracking"]["t_end_s"].as_f64().unwrap() > 0.9);
    assert!(c["tracking"]["rms_qe_w1_rad"].is_array(), "figures over W1");
    assert!(c["recording"]["sensors"]["received"].as_u64().unwrap() > 5_000);
    let cascade = &c["timing"]["cascade_latency_us"];
    assert!(cascade["position_to_actuation"]["count"].as_u64().unwrap() > 500);
    assert!(cascade["inner_to_actuation"]["count"].as_u64().unwrap() > 5_000);
    let tele = std::fs::read_to_string(dir.path().join("run/spa-k10000/telemetry.csv")).unwrap();
    assert!(tele.lines().count() > 1_000);
    // The bridge is no built-in: it wrote no inverter events (only the plant and the drive do).
    assert!(!dir.path().join("run/spa-k10000/events.json").exists());
    assert_clean(&id);
}
