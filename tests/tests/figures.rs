//! The tracking figures, recomputed from the telemetry by independent code: with the telemetry
//! at the base rate every tick the recorder saw is a CSV row, so the windows' RMS and max
//! (MODEL.md section 8) can be taken again from the columns and must agree. A window the run
//! did not reach has no figure (null, printed n/a), not a 0.

use fjstack_tests::{read_json, supervisor, Scratch};

/// The CSV as columns by name.
fn columns(path: &std::path::Path) -> std::collections::HashMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(path).expect("telemetry.csv");
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for line in lines {
        for (c, v) in cols.iter_mut().zip(line.split(',')) {
            c.push(v.parse().expect("a number"));
        }
    }
    names.into_iter().zip(cols).collect()
}

/// (RMS, max |v|) of `v` over the rows whose time is in [lo, hi].
fn window(t: &[f64], v: &[f64], lo: f64, hi: f64) -> (f64, f64) {
    let inside: Vec<f64> = t
        .iter()
        .zip(v)
        .filter(|(t, _)| **t >= lo && **t <= hi)
        .map(|(_, v)| *v)
        .collect();
    assert!(!inside.is_empty());
    let sq: f64 = inside.iter().map(|v| v * v).sum();
    let max = inside.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    ((sq / inside.len() as f64).sqrt(), max)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn figures_agree_with_the_telemetry_recomputed() {
    let dir = Scratch::new("figures");
    std::fs::write(
        dir.path().join("tel.toml"),
        "[sim]\ntelemetry-rate = 20000\n",
    )
    .unwrap();
    for (ctrl, k) in [("erf", "10000"), ("sme", "1000"), ("spa", "10000")] {
        let out = dir.arg(&format!("{ctrl}-{k}"));
        let o = supervisor(&[
            "sim",
            "--controller",
            ctrl,
            "--stiffness",
            k,
            "--config",
            &dir.arg("tel.toml"),
            "--out",
            &out,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let case = std::path::Path::new(&out).join(format!("{ctrl}-k{k}"));
        let c = columns(&case.join("telemetry.csv"));
        assert_eq!(c["t_s"].len(), 80_000, "every base tick is a row");
        let r = read_json(&std::path::Path::new(&out).join("report.json"));
        let tr = &r["cases"][0]["tracking"];
        let fig = |key: &str, j: usize| tr[key][j].as_f64().unwrap();
        let t = &c["t_s"];
        for j in 0..2 {
            let qe = &c[&format!("q_e{}_rad", j + 1)];
            let (rms, max) = window(t, qe, 0.5, 4.0);
            assert!(
                close(rms, fig("rms_qe_w1_rad", j)),
                "{ctrl} {k} j{j}: RMS W1 {rms} against {}",
                tr["rms_qe_w1_rad"]
            );
            assert!(
                close(max, fig("max_qe_w1_rad", j)),
                "{ctrl} {k} j{j}: max W1 {max} against {}",
                tr["max_qe_w1_rad"]
            );
            let (all, _) = window(t, qe, 0.0, f64::INFINITY);
            assert!(
                close(all, fig("rms_qe_all_rad", j)),
                "{ctrl} {k} j{j}: RMS all"
            );
            let err: Vec<f64> = c[&format!("tau{}_nm", j + 1)]
                .iter()
                .zip(&c[&format!("tau_d{}_nm", j + 1)])
                .map(|(tau, tau_d)| tau - tau_d)
                .collect();
            let (rms_tau, _) = window(t, &err, 1.0, 2.0);
            assert!(
                close(rms_tau, fig("rms_tau_err_w2_nm", j)),
                "{ctrl} {k} j{j}: torque error W2 {rms_tau} against {}",
                tr["rms_tau_err_w2_nm"]
            );
            let (_, iq) = window(t, &c[&format!("i_q{}_a", j + 1)], 0.0, f64::INFINITY);
            assert!(
                close(iq, fig("max_abs_iq_a", j)),
                "{ctrl} {k} j{j}: max |i_q|"
            );
        }
        let (_, startup) = window(t, &c["q_e1_rad"], 0.0, 0.5);
        assert!(close(startup, tr["startup_max_qe1_rad"].as_f64().unwrap()));
        assert_eq!(tr["t_end_s"].as_f64(), t.last().copied());
    }
}

#[test]
fn a_window_the_run_did_not_reach_has_no_figure() {
    let dir = Scratch::new("short");
    std::fs::write(dir.path().join("short.toml"), "[sim]\nduration = 0.1\n").unwrap();
    let o = supervisor(&[
        "sim",
        "--controller",
        "sme",
        "--stiffness",
        "10000",
        "--config",
        &dir.arg("short.toml"),
        "--out",
        &dir.arg("out"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read_json(&dir.path().join("out/report.json"));
    fjstack_tests::assert_valid_report(&r);
    let tr = &r["cases"][0]["tracking"];
    for key in ["rms_qe_w1_rad", "max_qe_w1_rad", "rms_tau_err_w2_nm"] {
        assert!(tr[key].is_null(), "{key}: {}", tr[key]);
    }
    // The windows it did reach have their figures.
    assert!(tr["startup_max_qe1_rad"].as_f64() > Some(0.0));
    assert!(tr["rms_qe_all_rad"][0].as_f64() > Some(0.0));
    let printed = String::from_utf8_lossy(&o.stdout);
    let row = printed
        .lines()
        .find(|l| l.starts_with("sme "))
        .unwrap_or_else(|| panic!("{printed}"));
    assert_eq!(row.matches("n/a").count(), 6, "{row}");
}
