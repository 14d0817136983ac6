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

/// The keys documented in the `n`-th text block of docs/REPORT.md (placeholders in angle
/// brackets left out).
pub fn documented_keys(n: usize) -> Vec<String> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/REPORT.md"))
        .expect("docs/REPORT.md");
    let block = doc
        .split("```text")
        .nth(n + 1)
        .and_then(|b| b.split("```").next())
        .expect("block");
    let mut keys = Vec::new();
    for line in block.lines() {
        let code = line.split("//").next().unwrap_or("");
        // A key is a quoted lowercase word followed by a colon.
        for (i, key) in code.split('"').enumerate().filter(|(i, _)| i % 2 == 1) {
            let after = code.split('"').nth(i + 1).unwrap_or("");
            let word = !key.is_empty()
                && key
                    .bytes()
                    .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_');
            if word && after.trim_start().starts_with(':') && !keys.iter().any(|k| k == key) {
                keys.push(key.to_owned());
            }
        }
    }
    keys
}

/// Every object key anywhere in `v`.
pub fn all_keys(v: &serde_json::Value, out: &mut std::collections::BTreeSet<String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                out.insert(k.clone());
                all_keys(x, out);
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| all_keys(x, out)),
        _ => {}
    }
}

/// Asserts that every key documented in the given blocks of docs/REPORT.md appears in `report`.
pub fn assert_documented_schema(report: &serde_json::Value, blocks: &[usize], except: &[&str]) {
    let mut have = std::collections::BTreeSet::new();
    all_keys(report, &mut have);
    for b in blocks {
        let keys = documented_keys(*b);
        assert!(keys.len() > 5, "block {b} documents too few keys: {keys:?}");
        for k in keys {
            if !except.contains(&k.as_str()) {
                assert!(
                    have.contains(&k),
                    "documented key '{k}' missing from the report"
                );
            }
        }
    }
}
