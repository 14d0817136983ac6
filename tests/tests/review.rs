//! `supervisor report` on finished runs, `--json`, completions and the manual page.

use fjstack_tests::{read_json, stack_id, supervisor, Scratch};

fn ok(o: &std::process::Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `report DIR` prints what the run printed, and draws the plots again from the files.
#[test]
fn report_prints_the_run_again_and_redraws_its_plots() {
    let dir = Scratch::new("review");
    let out = dir.arg("sim");
    let printed = ok(&supervisor(&[
        "sim",
        "--controller",
        "sme",
        "--stiffness",
        "10000",
        "--out",
        &out,
    ]));
    let summary = printed
        .split("report: ")
        .next()
        .expect("the summary before the report's path");
    let plot = dir.path().join("sim/sme-k10000/tracking.svg");
    std::fs::remove_file(&plot).unwrap();
    let again = ok(&supervisor(&["report", &out]));
    assert!(
        again.starts_with(summary),
        "{again}\n-- against --\n{summary}"
    );
    assert!(again.contains("plots drawn again: 2"), "{again}");
    assert!(
        std::fs::metadata(&plot).unwrap().len() > 1000,
        "tracking.svg not drawn again"
    );
    // Not a run directory: a clear error.
    let o = supervisor(&["report", &dir.arg("nothing")]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("report.json"));
}

/// Two lockstep runs of one configuration: every tracking figure has the ratio 1 and no
/// setting differs; a changed setting is named.
#[test]
fn report_compares_two_runs_figure_by_figure() {
    let dir = Scratch::new("compare");
    let run = |name: &str, extra: &[&str]| {
        let id = stack_id(name);
        let mut args = vec![
            "run",
            "--clock",
            "lockstep",
            "--controller",
            "erf",
            "--duration",
            "1",
        ];
        args.extend_from_slice(extra);
        let out = dir.arg(name);
        args.extend_from_slice(&["--out", &out, "--stack-id", &id]);
        ok(&supervisor(&args));
        fjstack_tests::assert_clean(&id);
        out
    };
    let (a, b) = (run("a", &[]), run("b", &[]));
    let text = ok(&supervisor(&["report", &a, &b]));
    assert!(
        text.contains("== configuration: where B differs from A\n  (none)"),
        "{text}"
    );
    let tracking: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("  tracking."))
        .collect();
    assert!(tracking.len() >= 12, "{text}");
    for line in tracking {
        assert!(
            line.ends_with(" 1"),
            "lockstep runs of one configuration differ: {line}"
        );
    }
    std::fs::write(dir.path().join("c.toml"), "[plant]\ninductance = 0.006\n").unwrap();
    let c = run("c", &["--config", &dir.arg("c.toml")]);
    let text = ok(&supervisor(&["report", &a, &c]));
    assert!(
        text.contains("config.plant.inductance: 0.00445 -> 0.006"),
        "{text}"
    );
    assert!(text
        .lines()
        .any(|l| l.starts_with("  tracking.rms_qe_w1_rad[1]") && !l.ends_with(" 1")));
}

/// `--json` prints report.json itself on stdout and nothing else.
#[test]
fn json_prints_the_report() {
    let dir = Scratch::new("json");
    let out = dir.arg("sim");
    let printed = ok(&supervisor(&[
        "sim",
        "--controller",
        "erf",
        "--stiffness",
        "1000",
        "--out",
        &out,
        "--json",
    ]));
    let parsed: serde_json::Value = serde_json::from_str(&printed).expect("stdout is JSON");
    assert_eq!(parsed, read_json(&dir.path().join("sim/report.json")));
    fjstack_tests::assert_valid_report(&parsed);
}

/// Completions and the manual page come from the clap definitions.
#[test]
fn completions_and_manual_page() {
    for shell in ["bash", "zsh", "fish"] {
        let text = ok(&supervisor(&["completions", shell]));
        assert!(
            text.contains("check-config") && text.contains("controller"),
            "{shell}"
        );
    }
    let man = ok(&supervisor(&["man"]));
    assert!(
        man.contains(".TH supervisor") && man.contains("report"),
        "{man}"
    );
    let o = supervisor(&["completions", "cmd.exe"]);
    assert_eq!(o.status.code(), Some(2));
}

/// Every SVG plot has a PNG next to it that decodes, has the plot's size and is not blank
/// (its text drawn with the built-in font: this must hold on a machine without fonts).
#[test]
fn plots_come_as_png_too() {
    let dir = Scratch::new("png");
    let out = dir.arg("sim");
    ok(&supervisor(&[
        "sim",
        "--controller",
        "erf",
        "--stiffness",
        "10000",
        "--out",
        &out,
    ]));
    let r = read_json(&dir.path().join("sim/report.json"));
    let plots: Vec<String> = r["cases"][0]["plots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap().to_owned())
        .collect();
    for (svg, size) in [("tracking.svg", (1200, 800)), ("torque.svg", (1200, 500))] {
        let png = svg.replace(".svg", ".png");
        assert!(
            plots.iter().any(|p| p.ends_with(svg)) && plots.iter().any(|p| p.ends_with(&png)),
            "{plots:?}"
        );
        let path = dir.path().join("sim/erf-k10000").join(&png);
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
        let mut reader = decoder.read_info().expect("a PNG");
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).expect("decodes");
        assert_eq!((info.width, info.height), size, "{png}");
        let px = info.color_type.samples();
        let pixels = &buf[..info.buffer_size()];
        let inked = pixels
            .chunks(px)
            .filter(|p| p.iter().take(3).any(|c| *c < 200))
            .count();
        let total = (info.width * info.height) as usize;
        // Curves, grid and text cover a few percent of the canvas; a blank or black one fails.
        assert!(
            inked > total / 100 && inked < total / 2,
            "{png}: {inked} of {total} pixels inked"
        );
    }
}

/// `run --progress lines` reports the trajectory time as it goes, on stderr; stdout keeps the
/// summary alone.
#[test]
fn run_shows_progress_lines() {
    let dir = Scratch::new("progress");
    let id = stack_id("progress");
    let out = dir.arg("out");
    let o = supervisor(&[
        "run",
        "--clock",
        "lockstep",
        "--controller",
        "sme",
        "--duration",
        "4",
        "--progress",
        "lines",
        "--out",
        &out,
        "--stack-id",
        &id,
    ]);
    let stdout = ok(&o);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let times: Vec<f64> = stderr
        .lines()
        .filter_map(|l| l.strip_prefix("lockstep sme: t "))
        .map(|l| l.split(' ').next().unwrap().parse().unwrap())
        .collect();
    assert!(!times.is_empty(), "no progress lines: {stderr}");
    assert!(
        times.windows(2).all(|w| w[0] <= w[1]) && times.iter().all(|t| *t <= 4.0),
        "{times:?}"
    );
    assert!(
        !stdout.contains("lockstep sme: t "),
        "progress went to stdout"
    );
    fjstack_tests::assert_clean(&id);
}

/// `sim --progress lines` says each finished case on stderr.
#[test]
fn sim_shows_progress_lines() {
    let dir = Scratch::new("simprogress");
    let o = supervisor(&[
        "sim",
        "--controller",
        "erf",
        "--progress",
        "lines",
        "--out",
        &dir.arg("out"),
    ]);
    ok(&o);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let done: Vec<&str> = stderr.lines().filter(|l| l.starts_with("sim: ")).collect();
    assert_eq!(done.len(), 2, "{stderr}");
    assert!(
        done.iter().any(|l| l.contains("2/2 cases done")),
        "{stderr}"
    );
}
