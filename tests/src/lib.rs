//! Helpers for the workspace's integration tests: locating the built binaries and scratch
//! directories that clean up after themselves.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Path of a workspace binary built in the same profile as the running test.
///
/// Cargo does not build other packages' binaries for a test crate, so the README's test
/// command builds them first (`cargo build --release --bins`).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps/..");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo build --release --workspace --bins` before the tests",
        path.display()
    );
    path
}

/// Runs the supervisor with `args`.
pub fn supervisor(args: &[&str]) -> Output {
    Command::new(bin("supervisor"))
        .args(args)
        .output()
        .expect("supervisor starts")
}

/// Polls `ready` every 10 ms; panics naming `what` if it is not true within `limit` (a guard
/// against hangs, not a timing check).
pub fn wait_until(what: &str, limit: std::time::Duration, mut ready: impl FnMut() -> bool) {
    let deadline = std::time::Instant::now() + limit;
    while !ready() {
        if std::time::Instant::now() > deadline {
            panic!("gave up after {limit:?} waiting for {what}");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Waits for `child` up to `limit` (a hang guard), killing it if it does not finish.
pub fn wait_child(
    child: &mut std::process::Child,
    limit: std::time::Duration,
) -> std::process::ExitStatus {
    let mut status = None;
    let id = child.id();
    let finished = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        wait_until(&format!("process {id} to finish"), limit, || {
            status = child.try_wait().expect("wait");
            status.is_some()
        })
    }));
    if let Err(e) = finished {
        let _ = child.kill();
        let _ = child.wait();
        std::panic::resume_unwind(e);
    }
    status.expect("finished")
}

/// A supervisor started in the background, its stderr read line by line by a thread (so that
/// it never blocks on a full pipe); killed and reaped if the test fails before it ends.
pub struct Supervised {
    child: std::process::Child,
    lines: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Supervised {
    /// Starts `supervisor ARGS`.
    pub fn start(args: &[&str]) -> Self {
        let mut child = Command::new(bin("supervisor"))
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("supervisor starts");
        let pipe = child.stderr.take().expect("piped stderr");
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = std::sync::Arc::clone(&lines);
        let reader = std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
                sink.lock().expect("lines").push(line);
            }
        });
        Self {
            child,
            lines,
            reader: Some(reader),
        }
    }

    /// The supervisor's pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// What it wrote on stderr so far.
    pub fn stderr(&self) -> String {
        self.lines.lock().expect("lines").join("\n")
    }

    /// Waits (bounded) until a stderr line contains `needle`.
    pub fn wait_for_line(&mut self, needle: &str, limit: std::time::Duration) {
        let lines = std::sync::Arc::clone(&self.lines);
        let child = &mut self.child;
        wait_until(
            &format!("'{needle}' on the supervisor's stderr"),
            limit,
            || {
                if lines
                    .lock()
                    .expect("lines")
                    .iter()
                    .any(|l| l.contains(needle))
                {
                    return true;
                }
                if let Ok(Some(s)) = child.try_wait() {
                    panic!(
                        "the supervisor ended ({s}) before '{needle}': {}",
                        lines.lock().expect("lines").join("\n")
                    );
                }
                false
            },
        );
    }

    /// Waits (bounded) until the supervisor has handed out the epoch: the roles run.
    pub fn wait_running(&mut self) {
        self.wait_for_line("running (", std::time::Duration::from_secs(60));
    }

    /// Sends `sig` to the supervisor.
    pub fn signal(&self, sig: i32) {
        signal(self.pid(), sig);
    }

    /// Waits for the supervisor (bounded); returns its exit status and stderr.
    pub fn finish(mut self, limit: std::time::Duration) -> (std::process::ExitStatus, String) {
        let status = wait_child(&mut self.child, limit);
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        (status, self.stderr())
    }
}

impl Drop for Supervised {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Sends signal `sig` to process `pid`, as `kill -SIG pid` from a shell would.
pub fn signal(pid: u32, sig: i32) {
    // SAFETY: kill takes a pid and a signal number; a wrong pid only fails.
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}

/// The pid of role `role` of stack `id` (the process whose executable is named `role`), if
/// it runs.
pub fn role_pid(id: &str, role: &str) -> Option<u32> {
    processes_mentioning(id)
        .into_iter()
        .find(|(_, c)| {
            let exe = c.split(' ').next().unwrap_or("");
            exe.rsplit('/').next() == Some(role)
        })
        .map(|(p, _)| p)
}

/// A scratch directory under the system temp dir, removed on drop.
pub struct Scratch(PathBuf);

impl Scratch {
    /// A fresh, empty directory named after `tag` and this process.
    pub fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("fjstack-test-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("scratch dir");
        Self(p)
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// A path inside it, as a string argument.
    pub fn arg(&self, rel: &str) -> String {
        self.0.join(rel).display().to_string()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Reads and parses a JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("valid JSON")
}

/// A stack id unique to this test process and `tag`.
pub fn stack_id(tag: &str) -> String {
    format!("t{}-{tag}", std::process::id())
}

/// Processes whose command line mentions `needle` (e.g. a stack id), other than this one.
pub fn processes_mentioning(needle: &str) -> Vec<(u32, String)> {
    let me = std::process::id();
    let mut found = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return found;
    };
    for e in dir.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == me {
            continue;
        }
        if let Ok(raw) = std::fs::read(e.path().join("cmdline")) {
            let cmd = String::from_utf8_lossy(&raw).replace('\0', " ");
            if cmd.contains(needle) {
                found.push((pid, cmd));
            }
        }
    }
    found
}

/// iceoryx2 files of a stack still present.
pub fn stack_files(id: &str) -> Vec<PathBuf> {
    fjstack_runtime::ports::stack_files(id)
}

/// Asserts that no process mentions stack `id` and none of its iceoryx2 files is left.
pub fn assert_clean(id: &str) {
    let procs = processes_mentioning(id);
    assert!(procs.is_empty(), "processes left: {procs:?}");
    let files = stack_files(id);
    assert!(files.is_empty(), "iceoryx2 files left: {files:?}");
}

/// The JSON keys docs/REPORT.md documents: every quoted lowercase word followed by a colon in
/// its ```text blocks (comments after `//` left out).
pub fn documented_keys() -> std::collections::BTreeSet<String> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/REPORT.md"))
        .expect("docs/REPORT.md");
    let mut keys = std::collections::BTreeSet::new();
    for block in doc.split("```text").skip(1) {
        let block = block.split("```").next().unwrap_or("");
        for line in block.lines() {
            let code = line.split("//").next().unwrap_or("");
            let parts: Vec<&str> = code.split('"').collect();
            for i in (1..parts.len()).step_by(2) {
                let key = parts[i];
                let after = parts.get(i + 1).copied().unwrap_or("");
                let word = !key.is_empty()
                    && key
                        .bytes()
                        .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_');
                if word && after.trim_start().starts_with(':') {
                    keys.insert(key.to_owned());
                }
            }
        }
    }
    keys
}

/// The report schema, docs/report.schema.json.
pub fn report_schema() -> serde_json::Value {
    read_json(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/report.schema.json"
    )))
}

/// Validates `report` against docs/report.schema.json; the error lists every violation.
pub fn validate_report(report: &serde_json::Value) -> Result<(), String> {
    let mut schemas = boon::Schemas::new();
    let mut compiler = boon::Compiler::new();
    let url = "file:///fjstack/report.schema.json";
    compiler
        .add_resource(url, report_schema())
        .map_err(|e| format!("{e:#}"))?;
    let index = compiler
        .compile(url, &mut schemas)
        .map_err(|e| format!("schema does not compile: {e:#}"))?;
    schemas.validate(report, index).map_err(|e| format!("{e}"))
}

/// Asserts that `report` conforms to docs/report.schema.json.
pub fn assert_valid_report(report: &serde_json::Value) {
    if let Err(e) = validate_report(report) {
        panic!("report.json does not match docs/report.schema.json:\n{e}");
    }
}

/// Every property name the schema defines (keys of its `properties` objects).
pub fn schema_keys(schema: &serde_json::Value, out: &mut std::collections::BTreeSet<String>) {
    match schema {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                if k == "properties" {
                    if let serde_json::Value::Object(props) = v {
                        out.extend(props.keys().cloned());
                    }
                }
                schema_keys(v, out);
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| schema_keys(x, out)),
        _ => {}
    }
}
