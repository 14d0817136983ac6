//! The telemetry recording, in two forms: CSV (PlotJuggler, pandas, spreadsheets) and MCAP
//! (Foxglove, PlotJuggler), one JSON message per row on the topic [`TOPIC`]. Numbers are
//! written in Rust's shortest round-trip form, so the same configuration gives byte-identical
//! files.

use crate::record::TelemetryRow;
use std::fmt::Write;

/// The MCAP topic of the telemetry rows.
pub const TOPIC: &str = "/fjstack/telemetry";

/// Column names, in order.
pub const COLUMNS: &str = "t_s,q_d1_rad,q_d2_rad,q1_rad,q2_rad,q_e1_rad,q_e2_rad,tau1_nm,tau2_nm,\
tau_d1_nm,tau_d2_nm,tau_ref1_nm,tau_ref2_nm,i_q1_a,i_q2_a,i_q_ref1_a,i_q_ref2_a,i_d1_a,i_d2_a";

/// A row's values, in the order of [`COLUMNS`].
fn fields(r: &TelemetryRow) -> [f64; 19] {
    let e = r.q_e();
    [
        r.t,
        r.q_d[0],
        r.q_d[1],
        r.q[0],
        r.q[1],
        e[0],
        e[1],
        r.tau[0],
        r.tau[1],
        r.tau_d[0],
        r.tau_d[1],
        r.tau_ref[0],
        r.tau_ref[1],
        r.i_q[0],
        r.i_q[1],
        r.i_q_ref[0],
        r.i_q_ref[1],
        r.i_d[0],
        r.i_d[1],
    ]
}

/// The CSV text of a recording.
pub fn to_csv(rows: &[TelemetryRow]) -> String {
    let mut s = String::with_capacity(rows.len() * 320 + COLUMNS.len() + 1);
    s.push_str(COLUMNS);
    s.push('\n');
    for r in rows {
        for (i, v) in fields(r).iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            let _ = write!(s, "{v:e}");
        }
        s.push('\n');
    }
    s
}

/// The JSON Schema of one MCAP message: every column a number (its unit in the name).
fn json_schema() -> String {
    let props: Vec<String> = COLUMNS
        .split(',')
        .map(|c| format!("\"{c}\":{{\"type\":\"number\"}}"))
        .collect();
    format!(
        "{{\"title\":\"fjstack telemetry row\",\"type\":\"object\",\"properties\":{{{}}}}}",
        props.join(",")
    )
}

/// The MCAP file of a recording: schema `fjstack.TelemetryRow` (JSON Schema), one JSON
/// message per row on [`TOPIC`], log and publish time the row's trajectory time (ns), in
/// zstd-compressed chunks.
pub fn to_mcap(rows: &[TelemetryRow]) -> Result<Vec<u8>, mcap::McapError> {
    // zstd-compressed chunks: the JSON rows shrink several times over, and every MCAP reader
    // (Foxglove, PlotJuggler, the mcap CLI) decompresses them.
    let mut w = mcap::WriteOptions::new()
        .library("fjstack")
        .compression(Some(mcap::Compression::Zstd))
        .create(std::io::Cursor::new(Vec::new()))?;
    let schema = w.add_schema(
        "fjstack.TelemetryRow",
        "jsonschema",
        json_schema().as_bytes(),
    )?;
    let channel = w.add_channel(schema, TOPIC, "json", &Default::default())?;
    let names: Vec<&str> = COLUMNS.split(',').collect();
    let mut msg = String::with_capacity(640);
    for (i, r) in rows.iter().enumerate() {
        msg.clear();
        msg.push('{');
        for (k, v) in fields(r).iter().enumerate() {
            if k > 0 {
                msg.push(',');
            }
            // JSON has no NaN or infinity: a diverged run's non-finite values become null.
            if v.is_finite() {
                let _ = write!(msg, "\"{}\":{v:e}", names[k]);
            } else {
                let _ = write!(msg, "\"{}\":null", names[k]);
            }
        }
        msg.push('}');
        let t_ns = (r.t.max(0.0) * 1e9).round() as u64;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: i as u32,
                log_time: t_ns,
                publish_time: t_ns,
            },
            msg.as_bytes(),
        )?;
    }
    w.finish()?;
    Ok(w.into_inner().into_inner())
}

/// Parses a recording written by [`to_csv`] (for plots of runs recorded by another process).
pub fn from_csv(text: &str) -> Result<Vec<TelemetryRow>, String> {
    let mut lines = text.lines();
    match lines.next() {
        Some(h) if h == COLUMNS => {}
        _ => return Err("not an fjstack telemetry file (header differs)".into()),
    }
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let mut v = [0.0; 19];
        let mut n = 0;
        for (k, f) in line.split(',').enumerate() {
            if k >= 19 {
                return Err(format!("row {}: too many fields", i + 1));
            }
            v[k] = f
                .parse()
                .map_err(|_| format!("row {}: bad number '{f}'", i + 1))?;
            n += 1;
        }
        if n != 19 {
            return Err(format!("row {}: {n} fields", i + 1));
        }
        rows.push(TelemetryRow {
            t: v[0],
            q_d: [v[1], v[2]],
            q: [v[3], v[4]],
            tau: [v[7], v[8]],
            tau_d: [v[9], v[10]],
            tau_ref: [v[11], v[12]],
            i_q: [v[13], v[14]],
            i_q_ref: [v[15], v[16]],
            i_d: [v[17], v[18]],
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row with time `t`, reference `q_d` and link angles `q`; the rest fixed.
    fn row(t: f64, q_d: [f64; 2], q: [f64; 2]) -> TelemetryRow {
        TelemetryRow {
            t,
            q_d,
            q,
            tau: [1.5, 2.5],
            tau_d: [3.0, 4.0],
            tau_ref: [5.0, 6.0],
            i_q: [7.0, 8.0],
            i_q_ref: [9.0, 10.0],
            i_d: [11.0, 12.0],
        }
    }

    #[test]
    fn header_matches_fields_and_values_round_trip() {
        let r = row(0.1, [1.0 / 3.0, 2.0], [1e-300, -0.0]);
        let csv = to_csv(&[r]);
        let mut lines = csv.lines();
        let n = lines.next().unwrap().split(',').count();
        let values: Vec<f64> = lines
            .next()
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(values.len(), n);
        assert_eq!(values[1], 1.0 / 3.0);
        assert_eq!(values[3], 1e-300);
        assert_eq!(from_csv(&csv).unwrap(), vec![r]);
        assert!(from_csv("a,b\n").is_err());
    }

    #[test]
    fn mcap_holds_one_json_message_per_row() {
        let row = |t: f64| row(t, [t, 2.0], [0.5, f64::NAN]);
        let rows = [row(0.0), row(5e-4), row(1e-3)];
        let bytes = to_mcap(&rows).unwrap();
        assert_eq!(to_mcap(&rows).unwrap(), bytes, "deterministic");
        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(messages.len(), rows.len());
        for (m, r) in messages.iter().zip(&rows) {
            assert_eq!(m.channel.topic, TOPIC);
            assert_eq!(m.log_time, (r.t * 1e9).round() as u64);
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(v["q_d1_rad"].as_f64(), Some(r.t));
            assert_eq!(v["tau_ref2_nm"].as_f64(), Some(6.0));
            assert!(v["q2_rad"].is_null(), "NaN is written as null");
            assert_eq!(v.as_object().unwrap().len(), COLUMNS.split(',').count());
        }
        let schema = messages[0].channel.schema.as_ref().unwrap();
        let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(s["properties"]["t_s"]["type"], "number");
    }
}
