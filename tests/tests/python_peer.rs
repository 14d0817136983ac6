//! The contract is language-neutral: `examples/python/position_loop.py`, a position loop
//! written against iceoryx2's Python bindings and docs/CONTRACT.md alone (no fjstack code),
//! takes the position loop's slot of a real-time run, and the stack takes its samples.
//!
//! The bindings come from PyPI (`iceoryx2==0.10.0`, the stack's iceoryx2 version): the test
//! installs them under `target/pylib` once, or uses the interpreter in `FJSTACK_PYTHON`.

use fjstack_tests::{assert_clean, bin, read_json, stack_id, Scratch};
use std::path::PathBuf;
use std::process::Command;

/// The interpreter, and the PYTHONPATH that gives it iceoryx2 0.10.0.
fn python() -> (String, Option<PathBuf>) {
    if let Ok(py) = std::env::var("FJSTACK_PYTHON") {
        return (py, None);
    }
    let target = bin("supervisor")
        .parent()
        .and_then(|d| d.parent())
        .expect("target dir")
        .to_path_buf();
    let lib = target.join("pylib");
    if !lib.join("iceoryx2").exists() {
        let o = Command::new("python3")
            .args(["-m", "pip", "install", "--quiet", "--target"])
            .arg(&lib)
            .args(["iceoryx2==0.10.0", "tomli; python_version < '3.11'"])
            .output()
            .expect("python3 -m pip runs");
        assert!(
            o.status.success(),
            "installing iceoryx2==0.10.0 for Python failed (set FJSTACK_PYTHON to an \
             interpreter that has it): {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    ("python3".into(), Some(lib))
}

#[test]
fn a_python_position_loop_joins_a_realtime_stack() {
    let (py, lib) = python();
    let dir = Scratch::new("python-peer");
    let id = stack_id("py");
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/python/position_loop.py");
    let cfg = dir.path().join("py.toml");
    std::fs::write(
        &cfg,
        format!(
            "[command]\nposition-loop = [{py:?}, {:?}]\n",
            script.display().to_string()
        ),
    )
    .unwrap();
    let mut cmd = Command::new(bin("supervisor"));
    cmd.args([
        "run",
        "--clock",
        "realtime",
        "--controller",
        "sme",
        "--duration",
        "1",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        &dir.arg("run"),
        "--stack-id",
        &id,
    ]);
    // The roles inherit the supervisor's environment.
    if let Some(lib) = &lib {
        cmd.env("PYTHONPATH", lib);
    }
    let o = cmd.output().expect("supervisor starts");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read_json(&dir.path().join("run/report.json"));
    fjstack_tests::assert_valid_report(&r);
    let c = &r["cases"][0];
    let roles = &c["timing"]["roles"];
    // The Python peer announced itself, cycled and sent its final statistics ...
    assert_eq!(roles["position-loop"]["final_sample"], true);
    assert!(roles["position-loop"]["cycles"].as_u64().unwrap() > 100);
    // ... and its setpoints were valid: the torque loop refused none, the recorder took them.
    assert_eq!(roles["torque-loop"]["rejected_inputs"].as_u64(), Some(0));
    let sp = &c["recording"]["torque_setpoints"];
    assert!(sp["received"].as_u64().unwrap() > 100, "{sp}");
    assert_eq!(sp["invalid"].as_u64(), Some(0));
    assert!(c["tracking"]["t_end_s"].as_f64().unwrap() > 0.9);
    assert_clean(&id);
}
