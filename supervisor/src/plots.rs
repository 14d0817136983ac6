//! Plots of a case as SVG: link angle against reference and link error per joint (the
//! paper's Figs 4-7), and joint-1 torque against its reference over 1-2 s (Fig 8).

use fjstack_plant::TelemetryRow;
use plotters::prelude::*;
use std::path::Path;

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    path: String,
    message: String,
}

type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

fn panel(
    area: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    title: &str,
    y_desc: &str,
    series: &[Series],
) -> Result<(), String> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (_, _, pts) in series {
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.05).max(1e-12);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_desc)
        .y_label_formatter(&|v| format!("{v:.3e}"))
        .draw()
        .map_err(|e| e.to_string())?;
    for (name, color, pts) in series {
        let color = *color;
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color))
            .map_err(|e| e.to_string())?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

fn err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |message| PlotError {
        path: path.display().to_string(),
        message,
    }
}

/// Link angle vs reference (top) and link error (bottom), per joint.
pub fn tracking(path: &Path, title: &str, rows: &[TelemetryRow]) -> Result<(), PlotError> {
    let root = SVGBackend::new(path, (1200, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path)(e.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| err(path)(e.to_string()))?;
    let areas = root.split_evenly((2, 2));
    for j in 0..2 {
        let q: Vec<_> = rows.iter().map(|r| (r.t, r.q[j])).collect();
        let qd: Vec<_> = rows.iter().map(|r| (r.t, r.q_d[j])).collect();
        let qe: Vec<_> = rows.iter().map(|r| (r.t, r.q_e()[j])).collect();
        let n = j + 1;
        panel(
            &areas[j],
            &format!("joint {n}: link angle"),
            &format!("q{n} [rad]"),
            &[("q_d", RED, qd), ("q", BLUE, q)],
        )
        .map_err(err(path))?;
        panel(
            &areas[2 + j],
            &format!("joint {n}: link error"),
            &format!("q_e{n} [rad]"),
            &[("q - q_d", BLUE, qe)],
        )
        .map_err(err(path))?;
    }
    root.present().map_err(|e| err(path)(e.to_string()))
}

/// Joint-1 torque, the setpoint the inner loop received and the shaped reference, on 1-2 s.
pub fn torque(path: &Path, title: &str, rows: &[TelemetryRow]) -> Result<(), PlotError> {
    let root = SVGBackend::new(path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path)(e.to_string()))?;
    let w: Vec<_> = rows.iter().filter(|r| (1.0..=2.0).contains(&r.t)).collect();
    let pick = |f: fn(&TelemetryRow) -> f64| w.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>();
    panel(
        &root,
        title,
        "tau1 [Nm]",
        &[
            ("tau_d1 (received)", RED, pick(|r| r.tau_d[0])),
            ("tau_ref1", GREEN, pick(|r| r.tau_ref[0])),
            ("tau1", BLUE, pick(|r| r.tau[0])),
        ],
    )
    .map_err(err(path))?;
    root.present().map_err(|e| err(path)(e.to_string()))
}

/// One latency distribution to plot: a name and (percentile, value in us) points.
pub type Distribution = (String, Vec<(f64, f64)>);

/// The percentile points of an HdrHistogram of ns values, for [`latency`].
pub fn distribution(name: &str, h: &hdrhistogram::Histogram<u64>) -> Distribution {
    let pts = h
        .iter_quantiles(4)
        .map(|v| {
            (
                v.quantile_iterated_to(),
                v.value_iterated_to() as f64 * 1e-3,
            )
        })
        .filter(|(q, _)| *q < 1.0)
        .collect();
    (name.to_owned(), pts)
}

/// HdrHistogram-style percentile plot: latency (log scale) against the percentile on a log
/// axis of 1 / (1 - p), one panel per group.
pub fn latency(
    path: &Path,
    title: &str,
    panels: &[(String, Vec<Distribution>)],
) -> Result<(), PlotError> {
    let e = |m: String| PlotError {
        path: path.display().to_string(),
        message: m,
    };
    let root = SVGBackend::new(path, (1200, 400 * panels.len().max(1) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|x| e(x.to_string()))?;
    let areas = root.split_evenly((panels.len().max(1), 1));
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    for ((name, dists), area) in panels.iter().zip(areas.iter()) {
        let to_x = |q: f64| -(1.0 - q).max(1e-6).log10();
        let ymax = dists
            .iter()
            .flat_map(|d| d.1.iter().map(|p| p.1))
            .fold(1.0, f64::max)
            * 2.0;
        let mut chart = ChartBuilder::on(area)
            .caption(name, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..6.0, (0.01..ymax).log_scale())
            .map_err(|x| e(x.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc("latency [us]")
            .x_labels(7)
            .x_label_formatter(&|x| {
                let p = 100.0 * (1.0 - 10f64.powf(-x));
                format!("{p:.4}")
                    .trim_end_matches('0')
                    .trim_end_matches('.')
                    .to_owned()
                    + "%"
            })
            .draw()
            .map_err(|x| e(x.to_string()))?;
        for (i, (label, pts)) in dists.iter().enumerate() {
            let c = colors[i % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|(q, v)| (to_x(*q), v.max(0.01))),
                    c,
                ))
                .map_err(|x| e(x.to_string()))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .draw()
            .map_err(|x| e(x.to_string()))?;
    }
    root.present().map_err(|x| e(x.to_string()))
}
