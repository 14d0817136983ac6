//! The paper's claims (MODEL.md section 8) on offline runs of both shipped profiles, through
//! the supervisor binary as a user runs it.

use fjstack_tests::{read_json, supervisor, Scratch};
use serde_json::Value;

fn run_profile(profile: &str) -> (Scratch, Value) {
    let dir = Scratch::new(&format!("claims-{profile}"));
    let out = dir.arg("out");
    let o = supervisor(&["sim", "--profile", profile, "--out", &out]);
    assert!(
        o.status.success(),
        "sim failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let report = read_json(&dir.path().join("out/report.json"));
    (dir, report)
}

fn case<'a>(r: &'a Value, ctrl: &str, k: f64) -> &'a Value {
    r["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["controller"] == ctrl && c["stiffness"].as_f64() == Some(k))
        .unwrap_or_else(|| panic!("case {ctrl} {k} missing"))
}

fn pair(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

fn outcome<'a>(r: &'a Value, id: &str) -> &'a str {
    r["criteria"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == id)
        .unwrap()["outcome"]
        .as_str()
        .unwrap()
}

/// Checks the claims from the tracking figures directly, independent of the report's own
/// verdicts, and that the verdicts agree.
fn check_claims(r: &Value, a7_limit: f64) {
    let rms = |c: &str, k: f64| pair(&case(r, c, k)["tracking"]["rms_qe_w1_rad"]);
    let t = |c: &str, k: f64| &case(r, c, k)["tracking"];
    for (c, k) in [
        ("erf", 1e4),
        ("erf", 1e3),
        ("sme", 1e4),
        ("sme", 1e3),
        ("spa", 1e4),
    ] {
        assert_eq!(t(c, k)["diverged"], false, "A1 {c} {k}");
        assert_eq!(
            t(c, k)["tau_d_saturated_s"].as_f64(),
            Some(0.0),
            "A1 {c} {k}"
        );
        if c != "spa" {
            assert!(
                pair(&t(c, k)["max_qe_w1_rad"]).iter().all(|e| *e < 5e-3),
                "A1 {c} {k}"
            );
        }
    }
    for c in ["erf", "sme"] {
        assert!(rms(c, 1e4).iter().all(|e| *e <= 2e-3), "A2 {c}");
        for j in 0..2 {
            assert!(rms(c, 1e3)[j] / rms(c, 1e4)[j] <= 2.0, "A5 {c} joint {j}");
        }
        for k in [1e4, 1e3] {
            let s = t(c, k)["startup_max_qe1_rad"].as_f64().unwrap();
            assert!((3e-3..=1.5e-2).contains(&s), "A8 {c} {k}: {s}");
        }
    }
    for j in 0..2 {
        assert!(
            rms("spa", 1e4)[j] / rms("erf", 1e4)[j] <= 4.0,
            "A3 joint {j}"
        );
        assert!(
            rms("spa", 1e3)[j] / rms("erf", 1e3)[j] >= 10.0,
            "A4 joint {j}"
        );
    }
    assert!(
        t("spa", 1e3)["tau_d_saturation_episodes"].as_u64().unwrap() >= 2,
        "A4 saturation"
    );
    let erf_tau = pair(&t("erf", 1e3)["rms_tau_err_w2_nm"]);
    assert!(erf_tau.iter().all(|v| *v <= a7_limit), "A7 {erf_tau:?}");
    for id in ["A1", "A2", "A3", "A4", "A5", "A7", "A8"] {
        assert_eq!(outcome(r, id), "pass", "{id}");
    }
}

#[test]
fn paper_profile_passes_a1_to_a8() {
    let (_dir, r) = run_profile("paper");
    assert_eq!(r["schema"], "fjstack.report.v2");
    assert_eq!(r["clock"], "offline");
    assert_eq!(
        case(&r, "sme", 1e4)["rates_hz"]["switching"].as_f64(),
        Some(40_000.0)
    );
    check_claims(&r, 1.5);
    let sme = pair(&case(&r, "sme", 1e3)["tracking"]["rms_tau_err_w2_nm"])[0];
    let erf = pair(&case(&r, "erf", 1e3)["tracking"]["rms_tau_err_w2_nm"])[0];
    assert!(sme / erf >= 2.0, "A6: {sme} / {erf}");
    assert_eq!(outcome(&r, "A6"), "pass");
}

#[test]
fn default_profile_passes_a1_to_a5_a7_a8() {
    let (dir, r) = run_profile("default");
    assert_eq!(r["profile"], "default");
    // The report matches docs/report.schema.json, and a wrong type in it would not.
    fjstack_tests::assert_valid_report(&r);
    let mut broken = r.clone();
    broken["cases"][0]["tracking"]["diverged"] = serde_json::json!("no");
    assert!(fjstack_tests::validate_report(&broken).is_err());
    check_claims(&r, 3.0);
    // A6 is judged but not required: with the deadbeat outer loop the SME is well damped.
    assert_eq!(outcome(&r, "A6"), "not-required");
    // Every case wrote its telemetry and plots where the report says.
    for c in r["cases"].as_array().unwrap() {
        assert_eq!(c["rates_hz"]["position"].as_f64(), Some(1000.0));
        let tele = dir
            .path()
            .join("out")
            .join(c["telemetry"].as_str().unwrap());
        let text = std::fs::read_to_string(&tele).unwrap();
        let rows = text.lines().count() - 1;
        // Decimated to 2 kHz over 4 s.
        assert!(
            (7999..=8001).contains(&rows),
            "{rows} rows in {}",
            tele.display()
        );
        // The MCAP recording next to it holds the same rows.
        let mcap = std::fs::read(tele.with_extension("mcap")).unwrap();
        assert!(mcap.starts_with(b"\x89MCAP0\r\n"), "MCAP magic");
        // Compressed chunks, smaller than the CSV, that decode to one JSON message per row.
        assert!(mcap.len() < text.len(), "{} bytes of MCAP", mcap.len());
        let messages: Vec<_> = mcap::MessageStream::new(&mcap)
            .expect("a readable MCAP file")
            .map(|m| m.expect("a message"))
            .collect();
        assert_eq!(messages.len(), rows);
        let last: serde_json::Value = serde_json::from_slice(&messages[rows - 1].data).unwrap();
        let csv_last = text.lines().last().unwrap().split(',').next().unwrap();
        assert_eq!(last["t_s"].as_f64(), csv_last.parse::<f64>().ok(), "{last}");
        for p in c["plots"].as_array().unwrap() {
            let path = dir.path().join("out").join(p.as_str().unwrap());
            if path.extension().is_some_and(|e| e == "png") {
                let png = std::fs::read(&path).unwrap();
                assert!(png.starts_with(b"\x89PNG\r\n"), "{p}");
                continue;
            }
            let svg = std::fs::read_to_string(&path).unwrap();
            assert!(svg.starts_with("<svg") && svg.contains("polyline"), "{p}");
        }
    }
}
