//! Swapping a role for another executable: a role started by an outside process
//! (`run --external ROLE`) and a role started from a configured command line
//! (`[command] <role> = [...]`). In lockstep the swapped-in process must give byte-identical
//! telemetry: it speaks the same contract.

use fjstack_tests::{assert_clean, bin, stack_id, supervisor, wait_child, wait_until, Scratch};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

const CASE: &str = "sme-k10000";

/// A process that is killed and reaped if the test fails before it ends.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_none() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// The supervisor of a run and its stderr, read by a thread so that it never blocks.
struct Run {
    sup: Proc,
    stderr: std::thread::JoinHandle<String>,
}

impl Run {
    /// Waits for the supervisor (bounded); returns its exit status and stderr.
    fn finish(mut self, limit: Duration) -> (std::process::ExitStatus, String) {
        let status = wait_child(&mut self.sup.0, limit);
        (status, self.stderr.join().expect("stderr reader"))
    }
}

/// A lockstep run of the SME for `duration` s with `extra` options.
fn start_run(out: &str, id: &str, duration: &str, extra: &[&str]) -> Run {
    let mut child = Command::new(bin("supervisor"))
        .args([
            "run",
            "--clock",
            "lockstep",
            "--controller",
            "sme",
            "--duration",
            duration,
            "--out",
            out,
            "--stack-id",
            id,
        ])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("supervisor starts");
    let mut pipe = child.stderr.take().expect("piped stderr");
    let stderr = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut pipe, &mut s);
        s
    });
    Run {
        sup: Proc(child),
        stderr,
    }
}

/// Waits for the supervisor to write the arguments of external `role` and starts the
/// built-in binary with them, as a user would.
fn attach(run: &mut Run, case_dir: &Path, role: &str, id: &str) -> Proc {
    let args_file = case_dir.join(format!("{role}.args"));
    wait_until(
        &format!("{}", args_file.display()),
        Duration::from_secs(30),
        || {
            assert!(
                run.sup.0.try_wait().unwrap().is_none(),
                "supervisor exited early"
            );
            args_file.exists()
        },
    );
    let text = std::fs::read_to_string(&args_file).unwrap();
    let args: Vec<&str> = text.lines().collect();
    assert!(args.contains(&id), "{args:?}");
    Proc(
        Command::new(bin(role))
            .args(&args)
            .stdin(Stdio::null())
            .spawn()
            .expect("external role starts"),
    )
}

fn telemetry(out: &Path) -> Vec<u8> {
    std::fs::read(out.join(CASE).join("telemetry.csv")).expect("telemetry written")
}

/// The reference: the same run with every role built in.
fn reference(dir: &Scratch) -> Vec<u8> {
    let (status, err) = start_run(&dir.arg("ref"), &stack_id("swap-ref"), "0.3", &[])
        .finish(Duration::from_secs(120));
    assert!(status.success(), "{err}");
    telemetry(&dir.path().join("ref"))
}

/// A run of `duration` s into `dir/sub` whose current loop is an outside process, attached.
fn run_with_external_current_loop(
    dir: &Scratch,
    sub: &str,
    id: &str,
    duration: &str,
) -> (Run, Proc) {
    let mut run = start_run(&dir.arg(sub), id, duration, &["--external", "current-loop"]);
    let role = attach(
        &mut run,
        &dir.path().join(sub).join(CASE),
        "current-loop",
        id,
    );
    (run, role)
}

#[test]
fn external_and_configured_roles_speak_the_contract() {
    let dir = Scratch::new("swap");
    let expected = reference(&dir);
    assert!(expected.len() > 10_000);

    // An outside process attaches as the current loop with the arguments the supervisor wrote.
    let id = stack_id("swap-ext");
    let (run, mut role) = run_with_external_current_loop(&dir, "ext", &id, "0.3");
    let (status, err) = run.finish(Duration::from_secs(120));
    assert!(status.success(), "{err}");
    assert!(err.contains("external current-loop"), "{err}");
    assert!(
        wait_child(&mut role.0, Duration::from_secs(10)).success(),
        "the external role did not stop cleanly"
    );
    assert!(
        telemetry(&dir.path().join("ext")) == expected,
        "the external current loop changed the telemetry"
    );
    assert_clean(&id);

    // A configured command line: `env` runs the built-in torque loop with the role arguments.
    let torque = bin("torque-loop").display().to_string();
    let cfg = dir.path().join("command.toml");
    std::fs::write(
        &cfg,
        format!("[command]\ntorque-loop = [\"env\", \"FJSTACK_SWAPPED=1\", \"{torque}\"]\n"),
    )
    .unwrap();
    let id = stack_id("swap-cmd");
    let cfg_arg = cfg.display().to_string();
    let (status, err) = start_run(&dir.arg("cmd"), &id, "0.3", &["--config", &cfg_arg])
        .finish(Duration::from_secs(120));
    assert!(status.success(), "configured command run failed: {err}");
    assert!(
        telemetry(&dir.path().join("cmd")) == expected,
        "the configured torque loop changed the telemetry"
    );
    assert_clean(&id);

    // The configured command is what starts: a missing executable fails the run, named.
    std::fs::write(
        &cfg,
        "[command]\ntorque-loop = [\"/nonexistent/drive-bridge\"]\n",
    )
    .unwrap();
    let id = stack_id("swap-bad");
    let (status, err) = start_run(&dir.arg("bad"), &id, "0.3", &["--config", &cfg_arg])
        .finish(Duration::from_secs(60));
    assert!(!status.success());
    assert!(err.contains("/nonexistent/drive-bridge"), "{err}");
    assert_clean(&id);
}

/// An external role that dies mid-run fails the run like a child would: exit code 3, the
/// role named, nothing left behind.
#[test]
fn external_role_that_dies_fails_the_run() {
    let dir = Scratch::new("swap-dies");
    let id = stack_id("swap-dies");
    let (run, mut role) = run_with_external_current_loop(&dir, "out", &id, "60");
    // The run has begun once the plant publishes: wait for the stats the roles announce
    // themselves with and for the epoch, then some cycles.
    let report = dir.path().join("out/report.json");
    wait_until("the run to begin", Duration::from_secs(60), || {
        fjstack_tests::processes_mentioning(&id)
            .iter()
            .any(|(_, c)| c.contains("/plant "))
    });
    std::thread::sleep(Duration::from_millis(1500));
    role.0.kill().expect("kill the external role");
    let _ = role.0.wait();
    let (status, err) = run.finish(Duration::from_secs(60));
    assert_eq!(status.code(), Some(3), "{err}");
    assert!(err.contains("error: current-loop"), "{err}");
    let r = fjstack_tests::read_json(&report);
    let e = &r["ending"];
    assert_eq!(e["role"], "current-loop", "{e}");
    // Not the attach timeout: the role was there and the run had begun.
    assert!(e["cause"] == "hung" || e["cause"] == "exited", "{e}");
    assert!(e["detected_t_s"].as_f64() > Some(0.0), "{e}");
    assert_clean(&id);
}

#[test]
fn external_role_must_be_part_of_the_run() {
    let o = supervisor(&["run", "--controller", "erf", "--external", "current-loop"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("current loop"), "{err}");
    let o = supervisor(&["run", "--external", "gripper"]);
    assert_eq!(o.status.code(), Some(2));
}
