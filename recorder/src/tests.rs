//! The feed's pairing, counting and silences on made-up samples.

use crate::{Actuation, Feed, Recorder, Timebase};
use fjstack_contract::config::Profile;
use fjstack_contract::messages::{Header, RoleId, SampleRef, SensorSample, TorqueSetpoint};
use fjstack_contract::trajectory::Circle;
use fjstack_contract::Config;

fn config() -> Config {
    let mut c = Config::preset(Profile::Default);
    c.sim.duration = 0.01;
    c
}

/// Sensor sample `seq` at base tick `tick` (20 kHz), stamped `stamp_ns`, on the reference
/// plus `offset` rad.
fn sensor(c: &Config, seq: u64, tick: u64, stamp_ns: u64, offset: f64) -> SensorSample {
    let t = tick as f64 / f64::from(c.rates.switching);
    let circle = Circle::new(c.trajectory.clone(), c.plant.link_length);
    let q_d = circle.angles_at(t);
    let me = SampleRef { tick, stamp_ns };
    let mut h = Header::new(RoleId::Plant, seq, tick, me, me);
    h.stamp_ns = stamp_ns;
    SensorSample {
        header: h,
        t,
        q: [q_d[0] + offset, q_d[1]],
        dq: [0.0; 2],
        theta: [0.0; 2],
        dtheta: [0.0; 2],
        tau: [1.0, 2.0],
        dtau: [0.0; 2],
        ddtau: [0.0; 2],
        i_d: [0.0; 2],
        i_q: [0.5, 0.25],
        theta_e: [0.0; 2],
    }
}

/// Command `seq` for tick `tick`, stamped `stamp_ns`, behind samples stamped `origin_ns`
/// (position loop) and `input_ns` (innermost loop), with tau_d_in = `tau_d`.
fn command(
    seq: u64,
    tick: u64,
    stamp_ns: u64,
    origin_ns: u64,
    input_ns: u64,
    tau_d: f64,
) -> Actuation {
    let input = SampleRef {
        tick,
        stamp_ns: input_ns,
    };
    let origin = SampleRef {
        tick,
        stamp_ns: origin_ns,
    };
    let mut header = Header::new(RoleId::Current, seq, tick, input, origin);
    header.stamp_ns = stamp_ns;
    Actuation {
        header,
        tau_d_in: [tau_d, tau_d],
        tau_ref: [0.0; 2],
        i_q_ref: [0.0; 2],
    }
}

#[test]
fn lockstep_pairs_each_sample_with_its_ticks_command_in_any_arrival_order() {
    let c = config();
    // The reference: the recorder fed in tick order, sample then command.
    let mut direct = Recorder::new(&c);
    let circle = Circle::new(c.trajectory.clone(), c.plant.link_length);
    let mut feed = Feed::new(&c, Timebase::Simulated);
    let n = 200u64;
    for k in 0..n {
        let s = sensor(&c, k + 1, k, 0, 1e-3 * k as f64);
        let a = command(k + 1, k, 0, 0, 0, k as f64);
        direct.on_tick(&s, &a, circle.angles_at(s.t));
        // The feed gets samples in bursts and commands one tick late, as a drain sees them.
        feed.sensor(&s);
        if k > 0 {
            feed.actuation(command(k, k - 1, 0, 0, 0, (k - 1) as f64));
        }
        if k % 7 == 0 {
            feed.settle();
        }
    }
    feed.actuation(command(n, n - 1, 0, 0, 0, (n - 1) as f64));
    let rec = feed.finish();
    let (tracking, rows) = direct.finish();
    assert_eq!(rec.tracking, tracking);
    assert_eq!(rec.rows, rows);
    assert_eq!(rows.len(), 20, "every 10th tick at 2 kHz");
    assert_eq!(
        rows[3].tau_d,
        [30.0, 30.0],
        "row of tick 30 has tick 30's command"
    );
    assert_eq!((rec.sensors.received, rec.sensors.missed), (n, 0));
    assert_eq!((rec.commands.received, rec.missed_rows), (n, 0));
}

#[test]
fn realtime_takes_the_newest_command_published_before_the_sample() {
    let c = config();
    let mut feed = Feed::new(&c, Timebase::Realtime);
    const US: u64 = 1_000;
    let t0 = 1_000_000 * US;
    // Samples every 50 us; commands 10 us after each sample, behind it.
    for k in 0..40u64 {
        let at = t0 + k * 50 * US;
        feed.sensor(&sensor(&c, k + 1, k, at, 0.0));
        feed.actuation(command(k + 1, k, at + 10 * US, at - 60 * US, at, k as f64));
        feed.settle();
    }
    let rec = feed.finish();
    // Row of tick 10 (500 us): the command stamped at 460 us, computed from tick 9's sample.
    let row = rec
        .rows
        .iter()
        .find(|r| (r.t - 5e-4).abs() < 1e-12)
        .unwrap();
    assert_eq!(row.tau_d, [9.0, 9.0]);
    let inner = rec.timers.h[fjstack_contract::messages::hist::CASCADE_INNER].summary();
    assert_eq!(inner.count, 40);
    assert!((9_990..=10_010).contains(&inner.p50), "{inner:?}");
    let position = rec.timers.h[fjstack_contract::messages::hist::CASCADE_POSITION].summary();
    assert!((69_900..=70_100).contains(&position.p50), "{position:?}");
    assert_eq!(rec.silences, 0);
}

#[test]
fn gaps_in_sequence_count_as_missed_and_long_command_gaps_as_silences() {
    let c = config();
    let mut feed = Feed::new(&c, Timebase::Realtime);
    const US: u64 = 1_000;
    let t0 = 1_000_000 * US;
    for k in (0..100u64).filter(|k| !(31..=52).contains(k)) {
        let at = t0 + k * 50 * US;
        feed.sensor(&sensor(&c, k + 1, k, at, 0.0));
        // The commands stop for 0.5 ms after tick 60 (the watchdog window is 100 us).
        if !(61..70).contains(&k) {
            feed.actuation(command(k + 1, k, at + 10 * US, 0, 0, 0.0));
        }
        feed.settle();
    }
    let rec = feed.finish();
    assert_eq!(rec.sensors.missed, 22);
    // Ticks 31..=52 carried the rows of ticks 40 and 50.
    assert_eq!(rec.missed_rows, 2);
    assert_eq!(rec.commands.missed, 9 + 22, "published but not seen");
    assert_eq!(
        rec.silences, 2,
        "over the lost stretch and over the silence"
    );
    // The second watchdog ran out 100 us after the command of tick 60 (3.01 ms).
    let t = rec.silence_t_s[1];
    assert!((t - 3.11e-3).abs() < 1e-9, "{t}");
}

#[test]
fn a_diverged_run_stops_recording_where_the_offline_recorder_stops() {
    let c = config();
    let mut feed = Feed::new(&c, Timebase::Simulated);
    let limit = c.sim.divergence_limit;
    for k in 0..50u64 {
        let off = if k >= 20 { 2.0 * limit } else { 0.0 };
        feed.sensor(&sensor(&c, k + 1, k, 0, off));
        // A setpoint at every tick, saturated after tick 30: after the divergence, not counted.
        let mut h = Header::new(
            RoleId::Position,
            k + 1,
            k,
            SampleRef::default(),
            SampleRef::default(),
        );
        h.tick = k;
        feed.setpoint(&TorqueSetpoint {
            header: h,
            sample_t: 1.0,
            tau_d: [if k > 30 { 1e9 } else { 0.0 }; 2],
            saturated: [0; 2],
            _pad: [0; 6],
        });
        feed.actuation(command(k + 1, k, 0, 0, 0, 0.0));
        feed.settle();
        assert_eq!(feed.diverged(), k >= 20);
    }
    let rec = feed.finish();
    assert!(rec.tracking.diverged);
    assert_eq!(rec.tracking.t_end_s, 19.0 / 20_000.0);
    assert_eq!(rec.tracking.tau_d_saturation_episodes, 0);
    assert_eq!(rec.rows.len(), 2);
}
