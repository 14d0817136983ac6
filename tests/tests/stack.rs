//! The multi-process stack end to end: lockstep equals offline bit for bit, a real-time run
//! completes with every role cycling, a dying role puts the plant in its safe state, and
//! nothing (process or iceoryx2 file) is left behind.

use fjstack_tests::{
    assert_clean, read_json, role_pid, signal, stack_id, supervisor, Scratch, Supervised,
};
use std::time::Duration;

/// The stacks of these tests would compete for the two CPUs; run them one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// For each law and both stiffnesses of the default profile, `run --clock lockstep` and `sim`
/// give byte-identical telemetry and equal tracking figures: the IPC path changes nothing.
#[test]
fn lockstep_equals_offline() {
    let _serial = serial();
    let dir = Scratch::new("lockstep");
    let sim_out = dir.arg("sim");
    let o = supervisor(&["sim", "--out", &sim_out]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sim = read_json(&dir.path().join("sim/report.json"));
    for ctrl in ["spa", "erf", "sme"] {
        for k in ["10000", "1000"] {
            let id = stack_id(&format!("ls-{ctrl}-{k}"));
            let out = dir.arg(&format!("ls-{ctrl}-{k}"));
            let o = supervisor(&[
                "run",
                "--clock",
                "lockstep",
                "--controller",
                ctrl,
                "--stiffness",
                k,
                "--out",
                &out,
                "--stack-id",
                &id,
            ]);
            assert!(
                o.status.success(),
                "{ctrl} {k}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            let case = format!("{ctrl}-k{k}/telemetry.csv");
            let a = std::fs::read(dir.path().join("sim").join(&case)).unwrap();
            let b = std::fs::read(dir.path().join(format!("ls-{ctrl}-{k}")).join(&case)).unwrap();
            assert!(a.len() > 100_000);
            assert!(
                a == b,
                "{ctrl} {k}: lockstep telemetry differs from offline"
            );
            let mcap = format!("{ctrl}-k{k}/telemetry.mcap");
            let a = std::fs::read(dir.path().join("sim").join(&mcap)).unwrap();
            let b = std::fs::read(dir.path().join(format!("ls-{ctrl}-{k}")).join(&mcap)).unwrap();
            assert!(a == b, "{ctrl} {k}: lockstep MCAP differs from offline");
            let r = read_json(&dir.path().join(format!("ls-{ctrl}-{k}/report.json")));
            assert_eq!(r["clock"], "lockstep");
            fjstack_tests::assert_valid_report(&r);
            let lt = &r["cases"][0]["tracking"];
            let st = sim["cases"]
                .as_array()
                .unwrap()
                .iter()
                .find(|c| {
                    c["controller"] == ctrl && c["stiffness"].as_f64() == k.parse::<f64>().ok()
                })
                .unwrap();
            assert_eq!(lt, &st["tracking"], "{ctrl} {k}: tracking figures differ");
            let roles = &r["cases"][0]["timing"]["roles"];
            assert_eq!(
                roles["plant"]["cycles"].as_u64(),
                Some(80_000),
                "{ctrl} {k}"
            );
            assert_eq!(
                roles["position-loop"]["cycles"].as_u64(),
                Some(4_000),
                "{ctrl} {k}"
            );
            assert_clean(&id);
        }
    }
}

/// A 1-s real-time run completes, every role ran, and the stack leaves nothing behind.
#[test]
fn realtime_run_completes_and_cleans_up() {
    let _serial = serial();
    let dir = Scratch::new("realtime");
    let id = stack_id("rt");
    let out = dir.arg("out");
    let o = supervisor(&[
        "run",
        "--clock",
        "realtime",
        "--controller",
        "sme",
        "--duration",
        "1",
        "--out",
        &out,
        "--stack-id",
        &id,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read_json(&dir.path().join("out/report.json"));
    assert_eq!(r["clock"], "realtime");
    // A healthy run raises no hang alarm with the default bound.
    assert_eq!(r["ending"]["state"], "completed", "{}", r["ending"]);
    assert_eq!(r["supervision"]["hang_ms"], 200.0);
    let roles = &r["cases"][0]["timing"]["roles"];
    for role in ["plant", "position-loop", "torque-loop", "current-loop"] {
        let cycles = roles[role]["cycles"].as_u64().unwrap_or(0);
        assert!(cycles > 0, "{role} did not run: {roles}");
        assert_eq!(
            roles[role]["final_sample"], true,
            "{role} sent no final statistics"
        );
    }
    // Every sensor period of the run was either a plant cycle or a deadline it skipped:
    // exactly duration x rate of them (the run ends at the deadline of index 20,000).
    let p = &roles["plant"];
    let covered = p["cycles"].as_u64().unwrap() + p["skipped_deadlines"].as_u64().unwrap();
    let tracking = &r["cases"][0]["tracking"];
    if tracking["diverged"] == false {
        assert_eq!(
            covered, 20_000,
            "plant cycles plus skipped deadlines in 1 s at 20 kHz"
        );
    }
    // The report, its timing object included, matches docs/report.schema.json.
    fjstack_tests::assert_valid_report(&r);
    assert!(r["cases"][0]["timing"]["floor"].is_object(), "no floor");
    // The timing section is present and self-consistent.
    let timing = &r["cases"][0]["timing"];
    let hist_keys = ["p50", "p90", "p99", "p999", "max", "count"];
    let is_hist = |h: &serde_json::Value| hist_keys.iter().all(|k| h[k].is_number());
    for role in ["plant", "position-loop", "torque-loop", "current-loop"] {
        let t = &roles[role];
        for h in ["wake_lateness_us", "compute_us", "period_us"] {
            assert!(is_hist(&t[h]), "{role}.{h}: {t}");
        }
        assert!(
            t["deadline_misses"].is_u64() && t["cpu_s"].is_number(),
            "{role}"
        );
        let w = &t["wake_lateness_us"];
        assert!(w["p50"].as_f64() <= w["p99"].as_f64() && w["p99"].as_f64() <= w["max"].as_f64());
    }
    for hop in [
        "plant->position-loop",
        "plant->torque-loop",
        "plant->current-loop",
        "position-loop->torque-loop",
        "torque-loop->current-loop",
        "current-loop->plant",
    ] {
        assert!(
            is_hist(&timing["hops_us"][hop]),
            "hop {hop}: {}",
            timing["hops_us"]
        );
        assert!(
            timing["hops_us"][hop]["count"].as_u64() > Some(0),
            "no samples on {hop}"
        );
    }
    // Interval logs for the HdrHistogram tools, and the percentile plot.
    for role in ["plant", "position-loop", "torque-loop", "current-loop"] {
        let hlog = dir.path().join(format!("out/sme-k10000/{role}.hlog"));
        let text =
            std::fs::read_to_string(&hlog).unwrap_or_else(|e| panic!("{}: {e}", hlog.display()));
        assert!(text.contains("Tag=wake_lateness"), "{role}.hlog: {text}");
    }
    let plots = r["cases"][0]["plots"].as_array().unwrap();
    assert!(
        plots.iter().any(|p| p == "sme-k10000/latency.svg"),
        "{plots:?}"
    );
    let cascade = &timing["cascade_latency_us"];
    assert!(is_hist(&cascade["position_to_actuation"]) && is_hist(&cascade["inner_to_actuation"]));
    // The age of the position sample at actuation includes the compute time of every loop
    // on its chain.
    let compute_p50 = |role: &str| roles[role]["compute_us"]["p50"].as_f64().unwrap();
    let chain =
        compute_p50("position-loop") + compute_p50("torque-loop") + compute_p50("current-loop");
    let p50 = cascade["position_to_actuation"]["p50"].as_f64().unwrap();
    assert!(
        p50 >= chain,
        "cascade p50 {p50} us < sum of compute p50s {chain} us"
    );
    let inner = cascade["inner_to_actuation"]["p50"].as_f64().unwrap();
    // The innermost sample's way to the inverter includes the current loop's compute time.
    assert!(inner >= compute_p50("current-loop"), "inner {inner} us");
    assert_clean(&id);
}

/// Starts a 20-s real-time run of `controller` in the background and waits until it runs.
fn start_long_run(controller: &str, out: &str, id: &str) -> Supervised {
    let mut sup = Supervised::start(&[
        "run",
        "--clock",
        "realtime",
        "--controller",
        controller,
        "--duration",
        "20",
        "--out",
        out,
        "--stack-id",
        id,
    ]);
    sup.wait_running();
    sup
}

/// Killing a role mid-run ends the run with exit code 3, a message and a report naming the
/// role and how it died, the plant in its safe state, and no process or file left.
#[test]
fn dead_role_puts_the_stack_in_safe_state() {
    let _serial = serial();
    let dir = Scratch::new("kill");
    let id = stack_id("kill");
    let sup = start_long_run("spa", &dir.arg("out"), &id);
    std::thread::sleep(Duration::from_millis(300));
    signal(role_pid(&id, "current-loop").expect("current loop runs"), 9);
    let (status, err) = sup.finish(Duration::from_secs(60));
    assert_eq!(status.code(), Some(3), "{err}");
    assert!(
        err.contains("error: current-loop killed") && err.contains("safe state"),
        "{err}"
    );
    let r = read_json(&dir.path().join("out/report.json"));
    fjstack_tests::assert_valid_report(&r);
    let e = &r["ending"];
    assert_eq!(
        (
            e["state"].as_str(),
            e["role"].as_str(),
            e["cause"].as_str(),
            e["signal"].as_i64()
        ),
        (
            Some("failed"),
            Some("current-loop"),
            Some("killed"),
            Some(9)
        ),
        "{e}"
    );
    // The plant opened its switches on the safe-state command, after the supervisor knew.
    assert!(
        e["safe_state_t_s"].as_f64() >= e["detected_t_s"].as_f64(),
        "{e}"
    );
    assert!(e["switches_open_t_s"].as_f64().is_some(), "{e}");
    assert_eq!(
        r["cases"][0]["timing"]["roles"]["current-loop"]["final_sample"],
        false
    );
    assert_clean(&id);
}

/// Ctrl-C (SIGINT to the supervisor), a closed terminal (SIGHUP) and Ctrl-Z (SIGTSTP) stop
/// the stack cleanly: exit code 128 + the signal, a report of what ran and how it ended, and
/// nothing left behind.
#[test]
fn signals_stop_cleanly_and_still_report() {
    let _serial = serial();
    let dir = Scratch::new("signals");
    for (sig, name) in [(2, "SIGINT"), (1, "SIGHUP"), (20, "SIGTSTP")] {
        let id = stack_id(&format!("sig{sig}"));
        let out = dir.arg(name);
        let sup = start_long_run("erf", &out, &id);
        std::thread::sleep(Duration::from_millis(700));
        sup.signal(sig);
        let (status, err) = sup.finish(Duration::from_secs(60));
        assert_eq!(status.code(), Some(128 + sig), "{name}: {err}");
        let r = read_json(&dir.path().join(name).join("report.json"));
        fjstack_tests::assert_valid_report(&r);
        let t_end = r["cases"][0]["tracking"]["t_end_s"].as_f64().unwrap();
        assert!(t_end > 0.0 && t_end < 20.0, "{t_end}");
        assert!(r["cases"][0]["timing"]["roles"]["plant"]["cycles"].as_u64() > Some(0));
        assert_eq!(r["ending"]["state"], "interrupted", "{name}");
        assert_eq!(r["ending"]["signal"], sig, "{name}");
        assert_clean(&id);
    }
}

#[test]
fn bench_measures_every_hop_in_one_run() {
    let _serial = serial();
    let dir = Scratch::new("bench");
    let child = std::process::Command::new(fjstack_tests::bin("supervisor"))
        .args(["bench", "--out", &dir.arg("out")])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn supervisor bench");
    let id = format!("bench{}", child.id());
    let o = child.wait_with_output().expect("supervisor bench");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read_json(&dir.path().join("out/report.json"));
    fjstack_tests::assert_valid_report(&r);
    assert_eq!(r["clock"], "bench");
    for (key, trips) in [
        ("iceoryx2_poll_hop_ns", 20_000),
        ("iceoryx2_event_hop_ns", 2_000),
        ("uds_poll_hop_ns", 20_000),
        ("atomic_hop_ns", 20_000),
        ("iceoryx2_poll_sample_hop_ns", 20_000),
        ("iceoryx2_blackboard_sample_hop_ns", 20_000),
    ] {
        let h = &r["bench"][key];
        assert_eq!(h["count"].as_u64(), Some(trips), "{key}: {h}");
        let p = |k: &str| h[k].as_f64().unwrap();
        assert!(
            0.0 < p("p50") && p("p50") <= p("p99") && p("p99") <= p("max"),
            "{key}: {h}"
        );
    }
    for role in ["plant", "position-loop", "torque-loop", "current-loop"] {
        let h = &r["floor"]["waker_lateness_us"][role];
        assert!(h["count"].as_u64().unwrap() > 0, "{role} waker: {h}");
    }
    // The stdout summary states the ratios the issue asks for.
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("atomic") && out.contains("Unix"), "{out}");
    assert_clean(&id);
}
