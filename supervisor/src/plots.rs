//! Plots of a case, each as SVG and as PNG: link angle against reference and link error per
//! joint (the paper's Figs 4-7), joint-1 torque against its reference over 1-2 s (Fig 8), and
//! the latency distributions of a real-time run. The PNG's text is drawn with a font built
//! into the binary (DejaVu Sans), so it is readable on a machine without fonts.

use fjstack_recorder::TelemetryRow;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    path: String,
    message: String,
}

/// DejaVu Sans (its license: assets/DejaVuSans.LICENSE), for the bitmap backend.
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // A font built in cannot fail to load but by a corrupt build; SVG text is unaffected.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The PNG drawn next to the SVG at `svg`.
pub fn png_of(svg: &Path) -> PathBuf {
    svg.with_extension("png")
}

/// The plot files of a case (SVG paths) with their PNGs, as the report lists them.
pub fn with_png(svgs: Vec<String>) -> Vec<String> {
    svgs.into_iter()
        .flat_map(|s| {
            let png = png_of(Path::new(&s)).display().to_string();
            [s, png]
        })
        .collect()
}

type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// A tick label as a person writes it: decimals enough for the axis' step between 1e-3 and
/// 1e5, else two significant digits in scientific notation (34 Nm reads "34", not "3.400e1").
fn tick(v: f64, lo: f64, hi: f64) -> String {
    let span = (hi - lo).abs();
    let big = lo.abs().max(hi.abs());
    if v == 0.0 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&big) || span <= 0.0 {
        return format!("{v:.1e}");
    }
    let step = span / 5.0;
    let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
    format!("{v:.decimals$}")
}

/// A tick label of a log axis: as few decimals as the value needs (0.01, 0.1, 1, 10, 100).
fn log_tick(v: f64) -> String {
    if v >= 1.0 {
        format!("{v:.0}")
    } else {
        let decimals = (-v.log10()).ceil().clamp(0.0, 6.0) as usize;
        format!("{v:.decimals$}")
    }
}

fn range_of(series: &[Series]) -> (f64, f64, f64, f64) {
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
        (0.0, 1.0, 0.0, 1.0)
    } else {
        (x0, x1, y0, y1)
    }
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    series: &[Series],
) -> Result<(), String> {
    let (x0, x1, y0, y1) = range_of(series);
    let pad = ((y1 - y0) * 0.05).max(1e-12);
    let (lo, hi) = (y0 - pad, y1 + pad);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1.max(x0 + 1e-9), lo..hi)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_desc)
        .x_label_formatter(&|v| tick(*v, x0, x1))
        .y_label_formatter(&|v| tick(*v, lo, hi))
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

/// Draws `draw` on an SVG at `path` and on a PNG next to it, both `size` pixels.
fn both(
    path: &Path,
    size: (u32, u32),
    draw: impl Fn(Canvas) -> Result<(), String>,
) -> Result<(), PlotError> {
    let fail = |p: &Path| {
        let path = p.display().to_string();
        move |message| PlotError { path, message }
    };
    // Text is laid out with the built-in font's metrics on both canvases.
    register_font();
    draw(Canvas::Svg(path, size)).map_err(fail(path))?;
    let png = png_of(path);
    draw(Canvas::Png(&png, size)).map_err(fail(&png))
}

/// Where a plot goes.
enum Canvas<'a> {
    Svg(&'a Path, (u32, u32)),
    Png(&'a Path, (u32, u32)),
}

/// Runs `f` on the canvas's root area, then writes the file.
macro_rules! on_canvas {
    ($canvas:expr, |$root:ident| $body:expr) => {
        match $canvas {
            Canvas::Svg(p, size) => {
                let $root = SVGBackend::new(p, size).into_drawing_area();
                $body?;
                $root.present().map_err(|e| e.to_string())
            }
            Canvas::Png(p, size) => {
                let $root = BitMapBackend::new(p, size).into_drawing_area();
                $body?;
                $root.present().map_err(|e| e.to_string())
            }
        }
    };
}

fn tracking_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    rows: &[TelemetryRow],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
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
        )?;
        panel(
            &areas[2 + j],
            &format!("joint {n}: link error"),
            &format!("q_e{n} [rad]"),
            &[("q - q_d", BLUE, qe)],
        )?;
    }
    Ok(())
}

/// Link angle vs reference (top) and link error (bottom), per joint: `path` (SVG) and its PNG.
pub fn tracking(path: &Path, title: &str, rows: &[TelemetryRow]) -> Result<(), PlotError> {
    both(path, (1200, 800), |canvas| {
        on_canvas!(canvas, |root| tracking_on(&root, title, rows))
    })
}

fn torque_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    rows: &[TelemetryRow],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let w: Vec<_> = rows.iter().filter(|r| (1.0..=2.0).contains(&r.t)).collect();
    let pick = |f: fn(&TelemetryRow) -> f64| w.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>();
    panel(
        root,
        title,
        "tau1 [Nm]",
        &[
            ("tau_d1 (received)", RED, pick(|r| r.tau_d[0])),
            ("tau_ref1", GREEN, pick(|r| r.tau_ref[0])),
            ("tau1", BLUE, pick(|r| r.tau[0])),
        ],
    )
}

/// Joint-1 torque, the setpoint the inner loop received and the shaped reference, on 1-2 s:
/// `path` (SVG) and its PNG.
pub fn torque(path: &Path, title: &str, rows: &[TelemetryRow]) -> Result<(), PlotError> {
    both(path, (1200, 500), |canvas| {
        on_canvas!(canvas, |root| torque_on(&root, title, rows))
    })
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

fn latency_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[(String, Vec<Distribution>)],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|x| x.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|x| x.to_string())?;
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
            .map_err(|x| x.to_string())?;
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
            .y_label_formatter(&|v| log_tick(*v))
            .draw()
            .map_err(|x| x.to_string())?;
        for (i, (label, pts)) in dists.iter().enumerate() {
            let c = colors[i % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|(q, v)| (to_x(*q), v.max(0.01))),
                    c,
                ))
                .map_err(|x| x.to_string())?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .draw()
            .map_err(|x| x.to_string())?;
    }
    Ok(())
}

/// HdrHistogram-style percentile plot: latency (log scale) against the percentile on a log
/// axis of 1 / (1 - p), one panel per group: `path` (SVG) and its PNG.
pub fn latency(
    path: &Path,
    title: &str,
    panels: &[(String, Vec<Distribution>)],
) -> Result<(), PlotError> {
    let size = (1200, 400 * panels.len().max(1) as u32);
    both(path, size, |canvas| {
        on_canvas!(canvas, |root| latency_on(&root, title, panels))
    })
}

/// The margins of one criterion over two axes of a sweep (value / limit, below 1 holds), one
/// cell per pair of values, coloured green below 0.8, amber up to 1, red from 1 on, grey where
/// not judged; the worst over the sweep's other axes.
pub fn margin_grid(
    path: &Path,
    title: &str,
    (x_name, xs): (&str, &[String]),
    (y_name, ys): (&str, &[String]),
    cells: &[Vec<Option<f64>>],
) -> Result<(), PlotError> {
    both(path, (1000, 700), |canvas| {
        on_canvas!(canvas, |root| margin_grid_on(
            &root, title, x_name, xs, y_name, ys, cells
        ))
    })
}

fn margin_grid_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_name: &str,
    xs: &[String],
    y_name: &str,
    ys: &[String],
    cells: &[Vec<Option<f64>>],
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (w, h) = root.dim_in_pixel();
    let (left, top, right, bottom) = (170i32, 70i32, 30i32, 90i32);
    let (cw, ch) = (
        (w as i32 - left - right) / xs.len().max(1) as i32,
        (h as i32 - top - bottom) / ys.len().max(1) as i32,
    );
    let text = |size: f64| ("sans-serif", size).into_font().color(&BLACK);
    root.draw(&Text::new(title.to_owned(), (left, 20), text(22.0)))
        .map_err(e)?;
    for (yi, y) in ys.iter().enumerate() {
        let y0 = top + yi as i32 * ch;
        root.draw(&Text::new(y.clone(), (20, y0 + ch / 2 - 8), text(16.0)))
            .map_err(e)?;
        for (xi, _) in xs.iter().enumerate() {
            let x0 = left + xi as i32 * cw;
            let m = cells.get(yi).and_then(|r| r.get(xi)).copied().flatten();
            let colour = match m {
                None => RGBColor(200, 200, 200),
                Some(m) if m < 0.8 => RGBColor(120, 200, 120),
                Some(m) if m < 1.0 => RGBColor(240, 200, 90),
                Some(_) => RGBColor(230, 100, 90),
            };
            root.draw(&Rectangle::new(
                [(x0 + 2, y0 + 2), (x0 + cw - 2, y0 + ch - 2)],
                colour.filled(),
            ))
            .map_err(e)?;
            let label = m.map_or("n/a".to_owned(), |m| format!("{m:.2}"));
            root.draw(&Text::new(
                label,
                (x0 + cw / 2 - 18, y0 + ch / 2 - 8),
                text(18.0),
            ))
            .map_err(e)?;
        }
    }
    for (xi, x) in xs.iter().enumerate() {
        let x0 = left + xi as i32 * cw;
        root.draw(&Text::new(
            x.clone(),
            (x0 + cw / 2 - 25, h as i32 - bottom + 10),
            text(16.0),
        ))
        .map_err(e)?;
    }
    root.draw(&Text::new(
        format!("{x_name} (across), {y_name} (down); worst value / limit over the other axes"),
        (left, h as i32 - 40),
        text(16.0),
    ))
    .map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{log_tick, tick};

    #[test]
    fn ticks_read_as_people_write_them() {
        assert_eq!(tick(34.0, 20.0, 40.0), "34");
        assert_eq!(tick(1.5, 0.0, 2.0), "1.5");
        assert_eq!(tick(0.002, -0.004, 0.004), "0.002");
        assert_eq!(tick(2e-5, -4e-5, 4e-5), "2.0e-5");
        assert_eq!(tick(0.0, -1.0, 1.0), "0");
        assert_eq!(tick(250000.0, 0.0, 300000.0), "2.5e5");
        assert_eq!(log_tick(0.01), "0.01");
        assert_eq!(log_tick(100.0), "100");
    }
}
