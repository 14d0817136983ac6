//! docs/report.schema.json: it compiles, it names exactly the keys docs/REPORT.md documents,
//! and it tells a valid report from broken ones.

use fjstack_tests::{documented_keys, report_schema, schema_keys, validate_report};
use serde_json::{json, Value};
use std::collections::BTreeSet;

fn hist() -> Value {
    json!({ "p50": 1.0, "p90": 2.0, "p99": 3.0, "p999": 4.0, "max": 5.0, "count": 10 })
}

fn bench_report() -> Value {
    json!({
        "schema": "fjstack.report.v2", "profile": "default", "clock": "bench",
        "bench": { "iceoryx2_poll_hop_ns": hist(), "iceoryx2_event_hop_ns": hist(),
                   "uds_poll_hop_ns": hist(), "atomic_hop_ns": hist(),
                   "iceoryx2_poll_sample_hop_ns": hist(),
                   "iceoryx2_blackboard_sample_hop_ns": hist() },
        "floor": { "waker_lateness_us": { "plant": hist() },
                   "waker_deadlines": { "plant": { "cycles": 10, "skipped": 1, "misses": 2 } },
                   "handoff_ns": hist() }
    })
}

#[test]
fn schema_and_prose_document_the_same_keys() {
    let mut schema = BTreeSet::new();
    schema_keys(&report_schema(), &mut schema);
    let prose = documented_keys();
    let only_schema: Vec<_> = schema.difference(&prose).collect();
    let only_prose: Vec<_> = prose.difference(&schema).collect();
    assert!(
        only_schema.is_empty() && only_prose.is_empty(),
        "only in report.schema.json: {only_schema:?}; only in REPORT.md: {only_prose:?}"
    );
}

#[test]
fn schema_tells_valid_from_broken_reports() {
    validate_report(&bench_report()).expect("a valid bench report");
    type Mutation = fn(&mut Value);
    let broken: [(&str, Mutation); 5] = [
        ("hist without count", |r| {
            r["bench"]["atomic_hop_ns"]
                .as_object_mut()
                .unwrap()
                .remove("count");
        }),
        ("unknown clock", |r| r["clock"] = json!("wallclock")),
        ("unknown key", |r| r["bench"]["extra_ns"] = hist()),
        ("negative percentile", |r| {
            r["bench"]["uds_poll_hop_ns"]["p99"] = json!(-1.0)
        }),
        ("bench report without floor", |r| {
            r.as_object_mut().unwrap().remove("floor");
        }),
    ];
    for (what, mutate) in broken {
        let mut r = bench_report();
        mutate(&mut r);
        assert!(validate_report(&r).is_err(), "{what} passed validation");
    }
    // A sim report needs its cases, criteria and configuration.
    let sim = json!({ "schema": "fjstack.report.v2", "profile": "default", "clock": "offline" });
    assert!(validate_report(&sim).is_err());
}
