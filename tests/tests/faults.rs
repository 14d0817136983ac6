//! Faults, injected with `run --fault` and sent from outside as a shell would: every kind and
//! every role fails the run with exit code 3, a report that names the role and the cause, the
//! plant's switches open from detection on, and nothing left behind; a fault shorter than the
//! hang bound is survived; input refusals are counted and reported.

use fjstack_tests::{assert_clean, read_json, role_pid, signal, stack_id, Scratch, Supervised};
use serde_json::Value;
use std::time::Duration;

/// The stacks of these tests would compete for the two CPUs; run them one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `supervisor run` with `args`; returns exit code, stderr and the report.
fn run(dir: &Scratch, tag: &str, args: &[&str]) -> (Option<i32>, String, Value) {
    let id = stack_id(tag);
    let out = dir.arg(tag);
    let mut all = vec!["run", "--out", &out, "--stack-id", &id];
    all.extend_from_slice(args);
    let (status, err) = Supervised::start(&all).finish(Duration::from_secs(180));
    assert_clean(&id);
    let report = dir.path().join(tag).join("report.json");
    assert!(report.exists(), "no report ({status}): {err}");
    let r = read_json(&report);
    fjstack_tests::assert_valid_report(&r);
    (status.code(), err, r)
}

/// A failed run's report: the role and cause named, detection after the fault, and the
/// inverters open by the time the supervisor knew (the watchdog's trip or the safe state).
fn check_failure(r: &Value, role: &str, cause: &str, err: &str) {
    let e = &r["ending"];
    assert_eq!(e["state"], "failed", "{e}");
    assert_eq!(e["role"], role, "{e}\n{err}");
    assert_eq!(e["cause"], cause, "{e}\n{err}");
    assert!(
        err.contains(&format!("error: {role} {cause}")),
        "stderr does not name {role} {cause}: {err}"
    );
    let f = &r["faults"][0];
    assert_eq!(f["role"], role, "{f}");
    assert!(
        f["outcome"].as_str().unwrap().starts_with("detected"),
        "{f}"
    );
    let (fault, detected) = (e["fault_t_s"].as_f64(), e["detected_t_s"].as_f64());
    assert!(fault.is_some() && detected.is_some(), "{e}");
    assert!(detected >= fault, "{e}");
    assert!(e["detection_latency_ms"].as_f64() >= Some(0.0), "{e}");
    if role != "plant" {
        // The plant lived to open its switches: at the latest on the safe-state command,
        // which it confirmed after the supervisor became aware.
        let open = e["switches_open_t_s"].as_f64().expect("switches opened");
        let safe = e["safe_state_t_s"]
            .as_f64()
            .expect("the plant confirmed the safe state");
        assert!(open <= safe && safe >= detected.unwrap() - 1e-3, "{e}");
        assert!(e["safe_state_latency_ms"].as_f64() >= Some(0.0), "{e}");
    }
}

/// Each kind of fault at least once, each role at least once, on both clocks.
#[test]
fn injected_faults_fail_the_run_naming_role_and_cause() {
    let _serial = serial();
    let dir = Scratch::new("faults");
    for (n, (clock, ctrl, fault, role, cause)) in [
        (
            "realtime",
            "sme",
            "current-loop:stop@0.6",
            "current-loop",
            "hung",
        ),
        ("realtime", "sme", "plant:hang@0.6", "plant", "hung"),
        (
            "realtime",
            "sme",
            "position-loop:silence@0.6",
            "position-loop",
            "hung",
        ),
        (
            "realtime",
            "erf",
            "torque-loop:garbage@0.6",
            "torque-loop",
            "invalid-output",
        ),
        (
            "realtime",
            "sme",
            "torque-loop:exit@0.6",
            "torque-loop",
            "exited",
        ),
        (
            "realtime",
            "spa",
            "current-loop:kill@0.6",
            "current-loop",
            "killed",
        ),
        (
            "lockstep",
            "sme",
            "current-loop:hang@0.3",
            "current-loop",
            "hung",
        ),
        (
            "lockstep",
            "sme",
            "position-loop:silence@0.3",
            "position-loop",
            "hung",
        ),
        (
            "lockstep",
            "spa",
            "torque-loop:stop@0.3",
            "torque-loop",
            "hung",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let tag = format!("f{n}");
        let (code, err, r) = run(
            &dir,
            &tag,
            &[
                "--clock",
                clock,
                "--controller",
                ctrl,
                "--duration",
                "1.5",
                "--fault",
                fault,
            ],
        );
        assert_eq!(code, Some(3), "{fault}: {err}");
        check_failure(&r, role, cause, &err);
    }
    // In lockstep a loop that refuses the plant's garbage ends, and says why.
    let (code, err, r) = run(
        &dir,
        "lockstep-garbage",
        &[
            "--clock",
            "lockstep",
            "--controller",
            "sme",
            "--duration",
            "1",
            "--fault",
            "plant:garbage@0.3",
        ],
    );
    assert_eq!(code, Some(3), "{err}");
    assert_eq!(r["ending"]["cause"], "refused-inputs", "{}", r["ending"]);
    assert_eq!(r["ending"]["exit_code"], 65);
    assert!(r["ending"]["detail"]
        .as_str()
        .unwrap()
        .contains("protocol version 57005"));
    // After all that, a run is fine.
    let (code, err, r) = run(&dir, "after", &["--clock", "lockstep", "--duration", "0.2"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(r["ending"]["state"], "completed");
}

/// `kill -STOP` and `kill -9` of a role from outside, the way they happen.
#[test]
fn faults_from_outside_are_caught_too() {
    let _serial = serial();
    let dir = Scratch::new("outside");
    for (role, sig, cause) in [
        ("torque-loop", libc::SIGSTOP, "hung"),
        ("plant", libc::SIGSTOP, "hung"),
        ("position-loop", libc::SIGKILL, "killed"),
    ] {
        let id = stack_id(&format!("out-{role}"));
        let out = dir.arg(role);
        let mut sup = Supervised::start(&[
            "run",
            "--controller",
            "sme",
            "--duration",
            "20",
            "--out",
            &out,
            "--stack-id",
            &id,
        ]);
        sup.wait_running();
        std::thread::sleep(Duration::from_millis(300));
        let pid = role_pid(&id, role).expect("the role runs");
        signal(pid, sig);
        let (status, err) = sup.finish(Duration::from_secs(60));
        assert_eq!(status.code(), Some(3), "{role}: {err}");
        let r = read_json(&dir.path().join(role).join("report.json"));
        fjstack_tests::assert_valid_report(&r);
        let e = &r["ending"];
        assert_eq!(
            (e["role"].as_str(), e["cause"].as_str()),
            (Some(role), Some(cause)),
            "{e}"
        );
        if sig == libc::SIGSTOP {
            assert!(
                e["detail"]
                    .as_str()
                    .unwrap()
                    .contains("stopped by a signal"),
                "{e}"
            );
        }
        assert!(e["detected_t_s"].as_f64().unwrap() < 19.0, "{e}");
        assert_clean(&id);
    }
}

/// A stop shorter than the hang bound (a role whose CPU was briefly not its own) is no hang:
/// the run completes and the fault is reported as survived.
#[test]
fn a_short_stop_is_not_a_hang() {
    let _serial = serial();
    let dir = Scratch::new("short");
    let (code, err, r) = run(
        &dir,
        "short",
        &[
            "--controller",
            "sme",
            "--duration",
            "1.5",
            "--fault",
            "current-loop:stop@0.6+0.01",
        ],
    );
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(r["ending"]["state"], "completed");
    let f = &r["faults"][0];
    assert!(f["injected_t_s"].as_f64().is_some(), "{f}");
    assert_eq!(f["outcome"], "not detected: the run completed", "{f}");
    // The plant's watchdog opened the inverter while the current loop was stopped.
    let trips = r["cases"][0]["timing"]["watchdog_trip_t_s"]
        .as_array()
        .unwrap();
    let at = f["injected_t_s"].as_f64().unwrap();
    assert!(
        trips
            .iter()
            .any(|t| (at - 0.001..at + 0.02).contains(&t.as_f64().unwrap())),
        "no trip during the stop at {at}"
    );
}

/// Invalid samples upstream of each loop, for less than the hang bound: every consumer
/// refuses them, holds its last valid input, counts them and reports the first; the run goes
/// on and completes.
#[test]
fn every_loop_refuses_invalid_inputs_and_holds_the_last_valid_one() {
    let _serial = serial();
    let dir = Scratch::new("refuse");
    let (code, err, r) = run(
        &dir,
        "refuse",
        &[
            "--controller",
            "sme",
            "--duration",
            "1.5",
            "--fault",
            "position-loop:garbage@0.4+0.02",
            "--fault",
            "torque-loop:garbage@0.7+0.02",
            "--fault",
            "plant:garbage@1.0+0.01",
        ],
    );
    assert_eq!(code, Some(0), "{err}");
    let roles = &r["cases"][0]["timing"]["roles"];
    for (role, service) in [
        ("torque-loop", "torque-setpoint"),
        ("current-loop", "current-setpoint"),
        ("position-loop", "sensors"),
    ] {
        assert!(
            roles[role]["rejected_inputs"].as_u64() > Some(0),
            "{role}: {}",
            roles[role]
        );
        let first = err
            .lines()
            .find(|l| l.starts_with(&format!("{role}: refused ")));
        let first = first.unwrap_or_else(|| panic!("{role} reported no refusal: {err}"));
        assert!(
            first.contains(service) || first.contains("sensors"),
            "{first}"
        );
        // Reported once, when the role ended (not on its real-time thread), with the count
        // and the first refusal's service and cause.
        assert!(
            first.contains("protocol version 57005")
                && first.contains("the last valid one held")
                && first.contains(&format!(
                    "refused {} input sample(s)",
                    roles[role]["rejected_inputs"]
                )),
            "{first}"
        );
    }
    // Holding the last valid input kept the arm on its path, unless a host stall of
    // milliseconds (every loop stopped while the physics ran on) explains a larger error.
    assert_eq!(r["cases"][0]["tracking"]["diverged"], false);
    let max = r["cases"][0]["tracking"]["max_qe_w1_rad"][1].as_f64();
    let stalled = roles
        .as_object()
        .unwrap()
        .values()
        .any(|v| v["wake_lateness_us"]["max"].as_f64() > Some(5_000.0));
    assert!(
        max < Some(0.05) || stalled,
        "max |q_e2| {max:?} without a host stall"
    );
}
