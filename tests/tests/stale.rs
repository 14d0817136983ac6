//! A supervisor that dies (`kill -9`): its roles go with it, what it leaves in /dev/shm is
//! removed by `supervisor clean` or by the next `supervisor run`, and a live stack is never
//! touched; a stack id in use is refused; `supervisor ps` lists the live stacks; a role the
//! supervisor did not start leaves by itself once the supervisor's heartbeat stops.

use fjstack_tests::{
    bin, processes_mentioning, signal, stack_files, stack_id, supervisor, wait_child, wait_until,
    Scratch, Supervised,
};
use std::process::{Command, Stdio};
use std::time::Duration;

static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Starts a long real-time run and kills its supervisor with SIGKILL once it runs; checks
/// that no role outlives it by more than a second and that it left files.
fn kill_supervisor_mid_run(dir: &Scratch, id: &str) {
    let mut sup = Supervised::start(&[
        "run",
        "--controller",
        "sme",
        "--duration",
        "30",
        "--out",
        &dir.arg(id),
        "--stack-id",
        id,
    ]);
    sup.wait_running();
    std::thread::sleep(Duration::from_millis(200));
    signal(sup.pid(), libc::SIGKILL);
    let _ = sup.finish(Duration::from_secs(10));
    // The kernel kills them with their parent (PR_SET_PDEATHSIG); the bound only guards
    // against a hang, it measures nothing.
    wait_until(
        "the roles to die with their supervisor",
        Duration::from_secs(5),
        || processes_mentioning(id).is_empty(),
    );
    // A process that is exiting has lost its command line (its memory goes first) before it
    // closes its files: its iceoryx2 node lock is released a little later.
    wait_until(
        "the dead roles' node locks to be released",
        Duration::from_secs(5),
        || {
            let o = supervisor(&["ps"]);
            !String::from_utf8_lossy(&o.stdout).contains(id)
        },
    );
    assert!(
        !stack_files(id).is_empty(),
        "a killed supervisor leaves files"
    );
}

#[test]
fn a_killed_supervisor_leaves_nothing_that_clean_or_the_next_run_does_not_remove() {
    let _serial = serial();
    let dir = Scratch::new("stale");

    // A live stack: a long lockstep run.
    let live = stack_id("live");
    let mut other = Supervised::start(&[
        "run",
        "--clock",
        "lockstep",
        "--controller",
        "sme",
        "--duration",
        "60",
        "--out",
        &dir.arg("live"),
        "--stack-id",
        &live,
    ]);
    other.wait_running();
    // A stack whose supervisor is killed beside it (after the live one started: a starting
    // run cleans dead stacks itself).
    let dead = stack_id("dead");
    kill_supervisor_mid_run(&dir, &dead);
    let live_files = stack_files(&live);
    assert!(!live_files.is_empty());

    // Its id is in use: refused, nothing touched.
    let o = supervisor(&[
        "run",
        "--clock",
        "lockstep",
        "--stack-id",
        &live,
        "--out",
        &dir.arg("dup"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("in use") && err.contains(&live), "{err}");
    assert!(
        !dir.path().join("dup").exists(),
        "a refused run wrote its directory"
    );

    // `ps` lists it, with its roles and pids.
    let o = supervisor(&["ps"]);
    let ps = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{ps}");
    let line = ps
        .lines()
        .find(|l| l.starts_with(&live))
        .unwrap_or_else(|| panic!("{ps}"));
    assert!(line.contains("clock lockstep"), "{line}");
    for role in ["plant", "position-loop", "torque-loop", "current-loop"] {
        assert!(ps.contains(&format!("  {role}")), "{role} missing: {ps}");
    }
    assert!(!ps.contains(&dead), "a dead stack is listed: {ps}");

    // `clean` removes the dead stack, every file of it, and leaves the live one alone.
    let o = supervisor(&["clean"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}");
    assert!(out.contains(&format!("removed stack {dead}")), "{out}");
    assert!(stack_files(&dead).is_empty(), "{:?}", stack_files(&dead));
    assert_eq!(stack_files(&live), live_files, "clean touched a live stack");

    // The live run is unharmed.
    other.signal(libc::SIGINT);
    let (status, err) = other.finish(Duration::from_secs(60));
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(stack_files(&live).is_empty());

    // Another dead stack: the next `run` removes it at start and says so.
    let dead2 = stack_id("dead2");
    kill_supervisor_mid_run(&dir, &dead2);
    let next = stack_id("next");
    let o = supervisor(&[
        "run",
        "--clock",
        "lockstep",
        "--duration",
        "0.1",
        "--out",
        &dir.arg("next"),
        "--stack-id",
        &next,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("dead stack") && err.contains(&dead2), "{err}");
    assert!(stack_files(&dead2).is_empty());
    fjstack_tests::assert_clean(&next);
}

/// A role that the supervisor did not start (here an external current loop) does not run on
/// once the supervisor is gone: without its heartbeat it leaves with exit code 69.
#[test]
fn an_external_role_leaves_when_the_supervisor_dies() {
    let _serial = serial();
    let dir = Scratch::new("orphan");
    let id = stack_id("orphan");
    let out = dir.arg("out");
    let mut sup = Supervised::start(&[
        "run",
        "--clock",
        "lockstep",
        "--controller",
        "sme",
        "--duration",
        "60",
        "--external",
        "current-loop",
        "--out",
        &out,
        "--stack-id",
        &id,
    ]);
    let args_file = dir.path().join("out/sme-k10000/current-loop.args");
    wait_until("the arguments file", Duration::from_secs(30), || {
        args_file.exists()
    });
    let text = std::fs::read_to_string(&args_file).unwrap();
    let mut role = Command::new(bin("current-loop"))
        .args(text.lines())
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    sup.wait_running();
    std::thread::sleep(Duration::from_millis(300));
    signal(sup.pid(), libc::SIGKILL);
    let _ = sup.finish(Duration::from_secs(10));
    let status = wait_child(&mut role, Duration::from_secs(30));
    assert_eq!(status.code(), Some(69), "the orphan ended with {status}");
    let mut err = String::new();
    let _ = std::io::Read::read_to_string(role.stderr.as_mut().unwrap(), &mut err);
    assert!(err.contains("supervisor lost"), "{err}");
    let o = supervisor(&["clean"]);
    assert!(o.status.success());
    assert!(stack_files(&id).is_empty(), "{:?}", stack_files(&id));
    assert!(processes_mentioning(&id).is_empty());
}
