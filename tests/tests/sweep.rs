//! `supervisor sweep`: a sweep is the `sim --config` runs it stands for, whatever the number
//! of workers or shards; bad sweep files are refused before anything runs.

use fjstack_tests::{read_json, supervisor, Scratch};
use std::path::Path;
use std::process::Command;

/// A 2 x 2 sweep, short runs (1 s) of the SME at one stiffness.
const SWEEP: &str = r#"
[base]
sim.duration = 1.0

[vary]
"plant.inductance" = [0.0035, 0.006]
"rates.switching" = [20000, 40000]

[cases]
controller = ["sme"]
stiffness = [10000]
"#;

fn write(dir: &Scratch, name: &str, text: &str) -> String {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn ok(o: std::process::Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_sweep_equals_the_sim_runs_it_stands_for() {
    let dir = Scratch::new("sweep-sim");
    let file = write(&dir, "sweep.toml", SWEEP);
    ok(supervisor(&[
        "sweep",
        &file,
        "--out",
        &dir.arg("sweep"),
        "--progress",
        "none",
    ]));
    let sweep = read_json(&dir.path().join("sweep/sweep.json"));
    let combos = sweep["combinations"].as_array().unwrap();
    assert_eq!(combos.len(), 4);
    assert_eq!(sweep["combinations_total"], 4);
    for c in combos {
        let (l, sw) = (
            &c["values"]["plant.inductance"],
            &c["values"]["rates.switching"],
        );
        let cfg = write(
            &dir,
            &format!("c{}.toml", c["index"]),
            &format!(
                "[sim]\nduration = 1.0\n[plant]\ninductance = {l}\n[rates]\nswitching = {sw}\n"
            ),
        );
        let out = dir.arg(&format!("sim{}", c["index"]));
        ok(supervisor(&[
            "sim",
            "--config",
            &cfg,
            "--controller",
            "sme",
            "--stiffness",
            "10000",
            "--out",
            &out,
        ]));
        let sim = read_json(&Path::new(&out).join("report.json"));
        assert_eq!(
            c["cases"][0]["tracking"], sim["cases"][0]["tracking"],
            "combination {}: every figure equal",
            c["index"]
        );
    }
    // The CSV: a header and one row per combination and case.
    let csv = std::fs::read_to_string(dir.path().join("sweep/sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert!(csv.starts_with("combination,plant.inductance,rates.switching,controller"));
}

#[test]
fn shards_and_workers_give_the_same_files() {
    let dir = Scratch::new("sweep-shards");
    let file = write(&dir, "sweep.toml", SWEEP);
    let bin = fjstack_tests::bin("supervisor");
    // The shards as separate processes, at once, as a scheduler would start them.
    let shards: Vec<_> = ["1/2", "2/2"]
        .iter()
        .map(|s| {
            Command::new(&bin)
                .args(["sweep", &file, "--shard", s, "--progress", "none", "--out"])
                .arg(dir.path().join(format!("shard{}", &s[..1])))
                .output()
        })
        .collect();
    for s in shards {
        ok(s.unwrap());
    }
    let part = read_json(&dir.path().join("shard1/sweep.json"));
    assert_eq!(part["shard"], "1/2");
    assert_eq!(part["combinations"].as_array().unwrap().len(), 2);
    ok(supervisor(&[
        "sweep",
        "--merge",
        &dir.arg("shard1"),
        &dir.arg("shard2"),
        "--out",
        &dir.arg("merged"),
    ]));
    for jobs in ["1", "2"] {
        ok(supervisor(&[
            "sweep",
            &file,
            "--jobs",
            jobs,
            "--progress",
            "none",
            "--out",
            &dir.arg(&format!("jobs{jobs}")),
        ]));
    }
    for f in ["sweep.json", "sweep.csv"] {
        let whole = std::fs::read(dir.path().join("jobs1").join(f)).unwrap();
        for other in ["jobs2", "merged"] {
            let b = std::fs::read(dir.path().join(other).join(f)).unwrap();
            assert!(whole == b, "{other}/{f} differs from a one-worker run");
        }
    }
    // A shard missing is refused.
    let o = supervisor(&[
        "sweep",
        "--merge",
        &dir.arg("shard1"),
        "--out",
        &dir.arg("half"),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing"));
}

#[test]
fn bad_sweep_files_are_refused_before_anything_runs() {
    let dir = Scratch::new("sweep-bad");
    let cases = [
        (
            "unknown key",
            "[vary]\n\"plant.inductancex\" = [0.004]\n",
            "plant.inductancex",
        ),
        (
            "empty list",
            "[vary]\n\"plant.inductance\" = []\n",
            "plant.inductance",
        ),
        (
            "out of range",
            "[vary]\n\"plant.inductance\" = [0.004, -1.0]\n",
            "combination 1 (plant.inductance = -1.0)",
        ),
        (
            "rates that do not divide",
            "[vary]\n\"rates.switching\" = [20000, 25000]\n",
            "combination 1 (rates.switching = 25000)",
        ),
        (
            "an unknown table",
            "[varry]\n\"plant.inductance\" = [0.004]\n",
            "varry",
        ),
    ];
    for (what, text, named) in cases {
        let file = write(&dir, "bad.toml", text);
        let out = dir.arg("out");
        let o = supervisor(&["sweep", &file, "--out", &out]);
        assert_eq!(o.status.code(), Some(2), "{what}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(named), "{what}: {err}");
        assert!(!Path::new(&out).exists(), "{what}: nothing written");
    }
    let file = write(&dir, "good.toml", SWEEP);
    let o = supervisor(&["sweep", &file, "--shard", "3/2", "--out", &dir.arg("out")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("3/2"));
    assert!(!dir.path().join("out").exists());
}
