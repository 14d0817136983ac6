//! Allocation-free latency statistics: HdrHistograms sized at start-up (1 ns to 10 s, three
//! significant digits), recorded with saturation, summarised for the wire.

use fjstack_contract::messages::{hist, HistSummary};
use hdrhistogram::Histogram;

/// One latency histogram (ns).
#[derive(Debug, Clone)]
pub struct LatencyHist {
    h: Histogram<u64>,
}

impl Default for LatencyHist {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHist {
    /// An empty histogram; all its memory is allocated here.
    pub fn new() -> Self {
        Self {
            h: Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid bounds"),
        }
    }

    /// Records `ns` (values beyond the bounds are clamped). No allocation.
    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.h.saturating_record(ns.max(1));
    }

    /// The percentile summary.
    pub fn summary(&self) -> HistSummary {
        if self.h.is_empty() {
            return HistSummary::default();
        }
        let q = |f| self.h.value_at_quantile(f);
        HistSummary {
            p50: q(0.5),
            p90: q(0.9),
            p99: q(0.99),
            p999: q(0.999),
            max: self.h.max(),
            count: self.h.len(),
        }
    }

    /// Adds `other`'s values (the same bounds: never fails).
    pub fn add(&mut self, other: &LatencyHist) {
        self.h.add(&other.h).expect("histograms with equal bounds");
    }

    /// The underlying histogram (for interval logs).
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.h
    }
}

/// The histograms every role keeps, by the slots of [`hist`].
#[derive(Debug, Clone)]
pub struct Timers {
    /// Slots as in [`hist`].
    pub h: [LatencyHist; hist::COUNT],
    /// Previous wake (ns), for the period.
    pub last_wake_ns: Option<u64>,
    /// Off: nothing is recorded (to measure what the measuring costs).
    pub enabled: bool,
}

impl Default for Timers {
    fn default() -> Self {
        Self {
            h: Default::default(),
            last_wake_ns: None,
            enabled: true,
        }
    }
}

impl Timers {
    /// Empty histograms.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records slot `slot`.
    #[inline]
    pub fn record(&mut self, slot: usize, ns: u64) {
        if self.enabled {
            self.h[slot].record(ns);
        }
    }

    /// Records a wake: its lateness and the period since the previous one.
    #[inline]
    pub fn wake(&mut self, deadline_ns: u64, woke_ns: u64) {
        if !self.enabled {
            return;
        }
        self.h[hist::WAKE_LATENESS].record(woke_ns.saturating_sub(deadline_ns));
        if let Some(last) = self.last_wake_ns {
            self.h[hist::PERIOD].record(woke_ns.saturating_sub(last));
        }
        self.last_wake_ns = Some(woke_ns);
    }

    /// The summaries of all slots.
    pub fn summaries(&self) -> [HistSummary; hist::COUNT] {
        std::array::from_fn(|i| self.h[i].summary())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1..=1000 us recorded once each: p50 = 500 us, p90 = 900 us, p99 = 990 us,
    /// p99.9 = 999 us, max = 1000 us, within the histogram's 3 significant digits.
    #[test]
    fn known_input_gives_known_percentiles() {
        let mut h = LatencyHist::new();
        for us in 1..=1000u64 {
            h.record(us * 1000);
        }
        let s = h.summary();
        let close = |got: u64, want: u64| (got as f64 - want as f64).abs() <= want as f64 * 1e-3;
        assert!(close(s.p50, 500_000), "{s:?}");
        assert!(close(s.p90, 900_000), "{s:?}");
        assert!(close(s.p99, 990_000), "{s:?}");
        assert!(close(s.p999, 999_000), "{s:?}");
        assert!(close(s.max, 1_000_000), "{s:?}");
        assert_eq!(s.count, 1000);
        assert_eq!(LatencyHist::new().summary(), HistSummary::default());
    }

    /// Synthetic wakes 1 ms apart, each 10 us late: lateness p50 = 10 us, period = 1 ms.
    #[test]
    fn wakes_give_lateness_and_period() {
        let mut t = Timers::new();
        for n in 0..100u64 {
            let deadline = 1_000_000 * n;
            t.wake(deadline, deadline + 10_000);
        }
        let s = t.summaries();
        assert_eq!(s[hist::WAKE_LATENESS].count, 100);
        assert!((s[hist::WAKE_LATENESS].p50 as i64 - 10_000).abs() <= 10);
        assert_eq!(s[hist::PERIOD].count, 99);
        assert!((s[hist::PERIOD].max as i64 - 1_000_000).abs() <= 1000);
    }
}

/// Tags of the [`hist`] slots in interval logs and plots.
pub const TAGS: [&str; hist::COUNT] = [
    "wake_lateness",
    "compute",
    "period",
    "hop_sensors",
    "hop_upstream",
    "cascade_position",
    "cascade_inner",
];

/// Writes the non-empty histograms of `timers` as an HdrHistogram interval log (V2,
/// compressed; values in ns; one interval covering the run, tagged by slot), readable by
/// HdrHistogram's HistogramLogProcessor and the plotting tools. Called once, after the run.
pub fn write_hlog(
    path: &std::path::Path,
    role: &str,
    timers: &Timers,
    run_s: f64,
) -> std::io::Result<()> {
    use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
    use hdrhistogram::serialization::V2DeflateSerializer;
    let mut out = Vec::new();
    let mut ser = V2DeflateSerializer::new();
    let mut builder = IntervalLogWriterBuilder::new();
    builder.add_comment(&format!(
        "fjstack {role}: latency in ns, one interval for the whole run"
    ));
    let mut w = builder
        .begin_log_with(&mut out, &mut ser)
        .map_err(std::io::Error::other)?;
    for (slot, tag) in TAGS.iter().enumerate() {
        let h = timers.h[slot].histogram();
        if !h.is_empty() {
            let len = std::time::Duration::from_secs_f64(run_s.max(0.0));
            w.write_histogram(h, std::time::Duration::ZERO, len, Tag::new(tag))
                .map_err(|e| std::io::Error::other(format!("{e:?}")))?;
        }
    }
    drop(w);
    std::fs::write(path, out)
}

/// Reads an interval log written by [`write_hlog`]: the histograms by tag.
pub fn read_hlog(bytes: &[u8]) -> Result<Vec<(String, Histogram<u64>)>, String> {
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    use hdrhistogram::serialization::Deserializer;
    let mut de = Deserializer::new();
    let mut out = Vec::new();
    for entry in IntervalLogIterator::new(bytes) {
        if let LogEntry::Interval(ilh) = entry.map_err(|e| format!("{e:?}"))? {
            let raw = base64_decode(ilh.encoded_histogram())?;
            let h: Histogram<u64> = de
                .deserialize(&mut raw.as_slice())
                .map_err(|e| format!("{e:?}"))?;
            out.push((
                ilh.tag().map_or(String::new(), |t| t.as_str().to_owned()),
                h,
            ));
        }
    }
    Ok(out)
}

fn base64_decode(s: &str) -> Result<Vec<u8>, String> {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD
        .decode(s)
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod hlog_tests {
    use super::*;

    #[test]
    fn interval_log_round_trips() {
        let mut t = Timers::new();
        for v in 1..=500u64 {
            t.record(hist::COMPUTE, v * 1000);
        }
        t.record(hist::CASCADE_POSITION, 42_000);
        let path = std::env::temp_dir().join(format!("fjstack-hlog-{}.hlog", std::process::id()));
        write_hlog(&path, "test", &t, 1.5).unwrap();
        let text = std::fs::read(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        let hs = read_hlog(&text).unwrap();
        assert_eq!(hs.len(), 2);
        assert_eq!(hs[0].0, "compute");
        assert_eq!(hs[0].1.len(), 500);
        assert_eq!(
            hs[0].1.value_at_quantile(0.5),
            t.h[hist::COMPUTE].histogram().value_at_quantile(0.5)
        );
        assert_eq!(hs[1].0, "cascade_position");
    }
}
