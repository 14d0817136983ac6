//! What a running stack shows while it runs: a progress bar with the trajectory time, the
//! innermost loop's deadline misses and the watchdog trips on a terminal, plain lines every few
//! seconds, or nothing. The monitor stores the figures (relaxed atomic stores, nothing else
//! on its thread); a thread of its own at the default policy draws them.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::time::Duration;

/// How progress is shown (`run --progress`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ProgressMode {
    /// A bar if stderr is a terminal, else nothing.
    Auto,
    /// Always a bar (on stderr).
    Bar,
    /// A plain line on stderr every 5 s (a quarter of the run if it is shorter).
    Lines,
    /// Nothing.
    None,
}

/// The figures the monitor publishes for the progress display.
#[derive(Debug, Default)]
pub struct Live {
    t_bits: AtomicU64,
    misses: AtomicU64,
    trips: AtomicU64,
    done: AtomicBool,
}

impl Live {
    /// Notes the trajectory time (s), the innermost loop's deadline misses and the plant's
    /// watchdog trips so far.
    pub fn set(&self, t_s: f64, misses: u64, trips: u64) {
        self.t_bits.store(t_s.max(0.0).to_bits(), Relaxed);
        self.misses.store(misses, Relaxed);
        self.trips.store(trips, Relaxed);
    }

    fn get(&self) -> (f64, u64, u64) {
        (
            f64::from_bits(self.t_bits.load(Relaxed)),
            self.misses.load(Relaxed),
            self.trips.load(Relaxed),
        )
    }
}

/// The drawing thread; dropping it ends the display.
pub struct Display {
    live: Arc<Live>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Display {
    /// Starts showing the progress of a run of `duration_s` named `what`, or nothing.
    pub fn start(mode: ProgressMode, what: &str, duration_s: f64) -> Self {
        let live = Arc::new(Live::default());
        let mode = match mode {
            ProgressMode::Auto if std::io::stderr().is_terminal() => ProgressMode::Bar,
            ProgressMode::Auto => ProgressMode::None,
            m => m,
        };
        let thread = (mode != ProgressMode::None).then(|| {
            let live = Arc::clone(&live);
            let what = what.to_owned();
            std::thread::spawn(move || draw(mode, &what, duration_s, &live))
        });
        Self { live, thread }
    }

    /// Where the monitor stores its figures.
    pub fn live(&self) -> Arc<Live> {
        Arc::clone(&self.live)
    }
}

impl Drop for Display {
    fn drop(&mut self) {
        self.live.done.store(true, Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One line of figures.
pub fn figures(t_s: f64, duration_s: f64, misses: u64, trips: u64) -> String {
    format!("t {t_s:.1} / {duration_s:.1} s, innermost misses {misses}, watchdog trips {trips}")
}

fn draw(mode: ProgressMode, what: &str, duration_s: f64, live: &Live) {
    let ms = (duration_s * 1e3).round() as u64;
    let bar = (mode == ProgressMode::Bar).then(|| {
        let b = indicatif::ProgressBar::with_draw_target(
            Some(ms),
            indicatif::ProgressDrawTarget::stderr(),
        );
        if let Ok(style) = indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {msg}") {
            b.set_style(style.progress_chars("=> "));
        }
        b.set_prefix(what.to_owned());
        b
    });
    let every = Duration::from_secs_f64((duration_s / 4.0).clamp(0.2, 5.0));
    let mut last_line = std::time::Instant::now();
    while !live.done.load(Relaxed) {
        std::thread::sleep(Duration::from_millis(200));
        let (t, misses, trips) = live.get();
        match &bar {
            Some(b) => {
                b.set_position(((t * 1e3) as u64).min(ms));
                b.set_message(figures(t, duration_s, misses, trips));
            }
            None if last_line.elapsed() >= every => {
                last_line = std::time::Instant::now();
                eprintln!("{what}: {}", figures(t, duration_s, misses, trips));
            }
            None => {}
        }
    }
    match bar {
        Some(b) => b.finish_and_clear(),
        None => {
            // The last figures, however short the run was.
            let (t, misses, trips) = live.get();
            eprintln!("{what}: {}", figures(t, duration_s, misses, trips));
        }
    }
}

/// Progress over the cases of `sim`: a bar that appears once the run has taken a second (a
/// short run shows nothing), or a line per finished case. Shared by the worker threads.
pub struct Cases {
    mode: ProgressMode,
    bar: indicatif::ProgressBar,
    started: std::time::Instant,
    shown: AtomicBool,
    total: usize,
}

impl Cases {
    /// Progress over `total` cases.
    pub fn start(mode: ProgressMode, total: usize) -> Self {
        let mode = match mode {
            ProgressMode::Auto if std::io::stderr().is_terminal() => ProgressMode::Bar,
            ProgressMode::Auto => ProgressMode::None,
            m => m,
        };
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(total as u64),
            indicatif::ProgressDrawTarget::hidden(),
        );
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("sim [{bar:30}] {pos}/{len} {msg}")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        Self {
            mode,
            bar,
            started: std::time::Instant::now(),
            shown: AtomicBool::new(false),
            total,
        }
    }

    /// A case has finished.
    pub fn case_done(&self, name: &str) {
        self.bar.inc(1);
        match self.mode {
            ProgressMode::Bar => {
                if self.started.elapsed() >= Duration::from_secs(1)
                    && !self.shown.swap(true, Relaxed)
                {
                    self.bar
                        .set_draw_target(indicatif::ProgressDrawTarget::stderr());
                }
                self.bar.set_message(format!("{name} done"));
            }
            ProgressMode::Lines => {
                eprintln!(
                    "sim: {}/{} cases done ({name})",
                    self.bar.position(),
                    self.total
                );
            }
            _ => {}
        }
    }
}

impl Drop for Cases {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}
