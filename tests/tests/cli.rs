//! The command line as a user meets it: bad input is refused with exit code 2 and one line
//! that names the offending value, and nothing is written; good input is deterministic.

use fjstack_tests::{supervisor, Scratch};

fn refused(args: &[&str], needle: &str, out: &Scratch) {
    let o = supervisor(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: not one line: {err}"
    );
    assert!(
        err.contains(needle),
        "{args:?}: {err} does not name {needle}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !out.path().join("out/report.json").exists(),
        "{args:?} wrote a report"
    );
}

#[test]
fn bad_arguments_exit_2_with_one_line() {
    let s = Scratch::new("cli-bad");
    let out = s.arg("out");
    refused(&["sim", "--controller", "pid", "--out", &out], "pid", &s);
    refused(&["sim", "--profile", "fast", "--out", &out], "fast", &s);
    refused(&["sim", "--stiffness", "stiff", "--out", &out], "stiff", &s);
    refused(&["sim", "--stiffness", "-5", "--out", &out], "-5", &s);
    refused(&["sim", "--stiffness", "0", "--out", &out], "0", &s);
    let unknown = s.arg("unknown.toml");
    std::fs::write(&unknown, "[plant]\nresistanse = 1.0\n").unwrap();
    refused(
        &["sim", "--config", &unknown, "--out", &out],
        "resistanse",
        &s,
    );
    let range = s.arg("range.toml");
    std::fs::write(&range, "[plant]\ninductance = -4e-3\n").unwrap();
    refused(
        &["sim", "--config", &range, "--out", &out],
        "plant.inductance = -0.004",
        &s,
    );
    let rates = s.arg("rates.toml");
    std::fs::write(&rates, "[rates]\nposition = 3000\n").unwrap();
    refused(
        &["sim", "--config", &rates, "--out", &out],
        "rates.position = 3000",
        &s,
    );
    refused(
        &["sim", "--config", &s.arg("missing.toml"), "--out", &out],
        "missing.toml",
        &s,
    );
    refused(&["check-config", &unknown], "resistanse", &s);
}

#[test]
fn check_config_prints_the_effective_configuration() {
    let s = Scratch::new("cli-check");
    let f = s.arg("c.toml");
    std::fs::write(&f, "profile = \"paper\"\n[plant]\ninductance = 6e-3\n").unwrap();
    let o = supervisor(&["check-config", &f]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("profile = \"paper\"") && text.contains("inductance = 0.006"),
        "{text}"
    );
    assert!(text.contains("switching = 40000"), "{text}");
}

/// The same configuration gives byte-identical telemetry and equal tracking figures.
#[test]
fn telemetry_is_deterministic() {
    let s = Scratch::new("cli-det");
    let cfg = s.arg("short.toml");
    std::fs::write(&cfg, "[sim]\nduration = 0.6\n").unwrap();
    let run = |dir: &str| {
        let out = s.arg(dir);
        let o = supervisor(&[
            "sim",
            "--controller",
            "sme",
            "--stiffness",
            "1000",
            "--config",
            &cfg,
            "--out",
            &out,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(s.path().join(dir).join("sme-k1000/telemetry.csv")).unwrap()
    };
    let (a, b) = (run("a"), run("b"));
    assert!(a.len() > 1000);
    assert!(a == b, "telemetry differs between identical runs");
}
