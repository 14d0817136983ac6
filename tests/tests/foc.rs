//! The classical current loop (`current-loop-foc`: dq PI with decoupling and anti-windup,
//! space-vector PWM sent as duty cycles) in the current loop's slot through `[command]`: in
//! lockstep the claims MODEL.md section 8 makes of the SME (A2, A5) and of the SPA at k = 1e4
//! (A1) hold with it, and a real-time run with it is recorded.

use fjstack_tests::{assert_clean, bin, read_json, stack_id, supervisor, Scratch};
use serde_json::Value;

static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn foc_config(dir: &Scratch) -> String {
    let cfg = dir.path().join("foc.toml");
    std::fs::write(
        &cfg,
        format!(
            "[command]\ncurrent-loop = [{:?}]\n",
            bin("current-loop-foc").display().to_string()
        ),
    )
    .unwrap();
    cfg.display().to_string()
}

fn run(dir: &Scratch, cfg: &str, clock: &str, ctrl: &str, k: &str, extra: &[&str]) -> Value {
    let id = stack_id(&format!("foc-{ctrl}-{k}"));
    let name = format!("{clock}-{ctrl}-{k}");
    let mut args = vec![
        "run",
        "--clock",
        clock,
        "--controller",
        ctrl,
        "--stiffness",
        k,
        "--config",
        cfg,
    ];
    args.extend_from_slice(extra);
    let out = dir.arg(&name);
    args.extend_from_slice(&["--out", &out, "--stack-id", &id]);
    let o = supervisor(&args);
    assert!(
        o.status.success(),
        "{ctrl} {k}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_clean(&id);
    let r = read_json(&dir.path().join(format!("{name}/report.json")));
    fjstack_tests::assert_valid_report(&r);
    r["cases"][0].clone()
}

fn rms(c: &Value) -> [f64; 2] {
    let v = &c["tracking"]["rms_qe_w1_rad"];
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

#[test]
fn the_foc_current_loop_holds_the_claims_in_lockstep() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = Scratch::new("foc-lockstep");
    let cfg = foc_config(&dir);
    let sme4 = run(&dir, &cfg, "lockstep", "sme", "10000", &[]);
    let sme3 = run(&dir, &cfg, "lockstep", "sme", "1000", &[]);
    let spa4 = run(&dir, &cfg, "lockstep", "spa", "10000", &[]);
    // Every command the recorder took is one of the FOC loop's: 80,000 at 20 kHz.
    assert_eq!(
        sme4["recording"]["commands"]["received"].as_u64(),
        Some(80_000)
    );
    assert_eq!(sme4["recording"]["commands"]["missed"].as_u64(), Some(0));
    let (a, b) = (rms(&sme4), rms(&sme3));
    assert!(a.iter().all(|e| *e <= 2e-3), "A2: {a:?}");
    for j in 0..2 {
        assert!(b[j] / a[j] <= 2.0, "A5 joint {j}: {b:?} / {a:?}");
    }
    assert_eq!(spa4["tracking"]["tau_d_saturated_s"].as_f64(), Some(0.0));
    let m = &spa4["tracking"]["max_qe_w1_rad"];
    assert!(
        m[0].as_f64().unwrap() < 5e-3 && m[1].as_f64().unwrap() < 5e-3,
        "A1: {m}"
    );
    // The current loop is the torque loop's equal, not the bottleneck: its torque error on W2
    // stays within the sliding-mode loop's order (0.05 Nm at k = 1e4, README).
    let tau = &sme4["tracking"]["rms_tau_err_w2_nm"];
    assert!(tau[0].as_f64().unwrap() < 1.0, "{tau}");
}

/// One second of real time with the FOC loop: it runs, and the run is recorded (no timing
/// is asserted).
#[test]
fn a_realtime_run_with_the_foc_current_loop_is_recorded() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = Scratch::new("foc-rt");
    let cfg = foc_config(&dir);
    let c = run(&dir, &cfg, "realtime", "sme", "10000", &["--duration", "1"]);
    assert!(c["tracking"]["t_end_s"].as_f64().unwrap() > 0.9);
    let roles = &c["timing"]["roles"];
    assert!(roles["current-loop"]["cycles"].as_u64().unwrap() > 10_000);
    assert_eq!(
        roles["plant"]["rejected_inputs"].as_u64(),
        Some(0),
        "valid duty cycles"
    );
    assert!(c["recording"]["commands"]["received"].as_u64().unwrap() > 10_000);
}
