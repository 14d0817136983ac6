use super::*;
use fjstack_contract::frames::Dq;

/// The motor of the default profile (4.45 mH, 0.68 ohm, 120 V) at 20 kHz.
fn params() -> FocParams {
    FocParams {
        resistance: 0.68,
        inductance: 4.45e-3,
        flux_linkage: 0.24,
        u_pole: 60.0,
        ts: 50e-6,
        bandwidth_hz: 1000.0,
        delay_periods: 1.0,
    }
}

/// The dq winding at standstill, each axis an RL circuit integrated exactly over a period,
/// with the voltage of period k applied over [k+1, k+2): one period of computation delay,
/// as in a drive that samples, computes and updates its PWM at the next period boundary.
struct Winding {
    i: Dq,
    pending: Dq,
}

impl Winding {
    fn period(&mut self, u_next: Dq, p: &FocParams) {
        let a = (-p.resistance / p.inductance * p.ts).exp();
        let step = |i: f64, u: f64| u / p.resistance + (i - u / p.resistance) * a;
        self.i = Dq {
            d: step(self.i.d, self.pending.d),
            q: step(self.i.q, self.pending.q),
        };
        self.pending = u_next;
    }
}

/// Steps i_q_ref from 0 to `target` and returns the q-current trace, one value per period.
fn step_response(target: f64, periods: usize) -> Vec<f64> {
    let p = params();
    let mut foc = FocCurrent::new(&p);
    let mut w = Winding {
        i: Dq::default(),
        pending: Dq::default(),
    };
    let mut trace = Vec::with_capacity(periods);
    for _ in 0..periods {
        let out = foc.step(w.i, Dq { d: 0.0, q: target }, 0.0, 0.0);
        assert!(out.duty.iter().all(|d| (0.0..=1.0).contains(d)));
        w.period(out.u_applied, &p);
        trace.push(w.i.q);
    }
    trace
}

/// Rise time (10-90 %, s) and overshoot (fraction) of a step to `target`.
fn rise_and_overshoot(trace: &[f64], target: f64, ts: f64) -> (f64, f64) {
    let first = |f: f64| trace.iter().position(|i| *i >= f * target).unwrap();
    let rise = (first(0.9) - first(0.1)) as f64 * ts;
    let peak = trace.iter().fold(0.0f64, |m, i| m.max(*i));
    (rise, peak / target - 1.0)
}

/// Measured: 0, 0.315, 0.631, 0.847, 0.963, 1.011, 1.023 (peak), 1.019, ... 1.000 A after
/// 11 periods. The loop per period is i(k+1) = i(k) + g (i_ref - i(k-1)) with g = wc Ts =
/// 0.31: poles z = 0.5 +- 0.25j, |z| = 0.56, so 10-90 % in three periods (0.15 ms, faster than
/// the continuous first-order estimate 2.2 / wc = 0.35 ms, because the delay lets two full
/// steps in before the error is seen) and 2.3 % overshoot.
#[test]
fn a_small_step_rises_in_three_periods_with_little_overshoot() {
    let p = params();
    // 1 A: kp x 1 A = 28 V, inside the hexagon, so the loop stays linear.
    let trace = step_response(1.0, 400);
    let (rise, overshoot) = rise_and_overshoot(&trace, 1.0, p.ts);
    assert!((0.10e-3..=0.20e-3).contains(&rise), "rise {rise} s");
    assert!((0.01..0.04).contains(&overshoot), "overshoot {overshoot}");
    // And it settles on the reference: the integrator removes the resistive drop.
    assert!((trace[399] - 1.0).abs() < 1e-3, "{}", trace[399]);
}

/// Without the computation delay (`current-loop-foc`: the plant applies its duty cycles from
/// their publication on) the loop per period is i(k+1) = i(k) + g (i_ref - i(k)), g = 0.31:
/// first order, pole 0.69, no overshoot, 10-90 % in ln 9 / -ln 0.69 = 5.9 periods (0.3 ms at
/// 20 kHz), still three times inside the 10-kHz torque loop's period.
#[test]
fn without_delay_a_small_step_rises_first_order_without_overshoot() {
    let mut p = params();
    p.delay_periods = 0.0;
    let mut foc = FocCurrent::new(&p);
    let a = (-p.resistance / p.inductance * p.ts).exp();
    let mut i = Dq::default();
    let mut trace = Vec::new();
    for _ in 0..400 {
        let u = foc.step(i, Dq { d: 0.0, q: 1.0 }, 0.0, 0.0).u_applied;
        // The voltage acts over the period that follows the sample at once.
        let step = |i: f64, u: f64| u / p.resistance + (i - u / p.resistance) * a;
        i = Dq {
            d: step(i.d, u.d),
            q: step(i.q, u.q),
        };
        trace.push(i.q);
    }
    let (rise, overshoot) = rise_and_overshoot(&trace, 1.0, p.ts);
    assert!((0.25e-3..=0.35e-3).contains(&rise), "rise {rise} s");
    assert!(overshoot < 0.005, "overshoot {overshoot}");
    assert!((trace[399] - 1.0).abs() < 1e-3, "{}", trace[399]);
}

#[test]
fn a_step_beyond_the_voltage_limit_does_not_wind_up() {
    let p = params();
    // 60 A needs kp * 60 = 1.7 kV at first: far beyond the hexagon, the voltage saturates.
    let trace = step_response(60.0, 2000);
    let (_, overshoot) = rise_and_overshoot(&trace, 60.0, p.ts);
    assert!(overshoot < 0.05, "overshoot {overshoot} after saturation");
    assert!((trace[1999] - 60.0).abs() < 1e-2);
    // While saturated the current rises as fast as the full voltage allows: the hexagon's
    // inscribed circle on the q axis, 2 u_pole / sqrt 3 = 69 V, into 4.45 mH is ~15.6 A/ms.
    let p10 = trace.iter().position(|i| *i >= 6.0).unwrap();
    let p50 = trace.iter().position(|i| *i >= 30.0).unwrap();
    let slope = 24.0 / ((p50 - p10) as f64 * p.ts);
    assert!((12e3..=20e3).contains(&slope), "{slope} A/s");
}

#[test]
fn svpwm_reproduces_voltages_inside_the_hexagon_and_clips_the_rest() {
    let u_pole = 60.0;
    for k in 0..36 {
        let theta = k as f64 * 0.1745;
        for mag in [10.0, 50.0, 69.0] {
            let u = Dq {
                d: mag * 0.6,
                q: mag * 0.8,
            };
            let m = svpwm(u, theta, u_pole);
            assert!(
                !m.saturated,
                "{mag} V at {theta} is inside the inscribed circle"
            );
            assert!((m.applied.d - u.d).abs() < 1e-9 && (m.applied.q - u.q).abs() < 1e-9);
        }
        let u = Dq { d: 0.0, q: 200.0 };
        let m = svpwm(u, theta, u_pole);
        assert!(m.saturated && m.duty.iter().all(|d| (0.0..=1.0).contains(d)));
        // Clipped along its own direction onto the hexagon: between the inscribed circle
        // (69.3 V) and a vertex (80 V), with no d component.
        let mag = m.applied.q.hypot(m.applied.d);
        assert!(
            (69.2..=80.01).contains(&mag) && m.applied.d.abs() < 1e-9,
            "{m:?}"
        );
    }
}

#[test]
fn decoupling_cancels_the_back_emf_at_speed() {
    let p = params();
    let mut foc = FocCurrent::new(&p);
    // At 1000 rad/s electrical with the currents on their references, the q voltage is the
    // back-EMF omega psi plus the cross term, feed-forward: no integrator needed for it.
    let out = foc.step(Dq { d: 0.0, q: 5.0 }, Dq { d: 0.0, q: 5.0 }, 1000.0, 0.3);
    assert!((out.u_ref.q - 240.0).abs() < 1e-9, "{:?}", out.u_ref);
    assert!((out.u_ref.d + 1000.0 * 4.45e-3 * 5.0).abs() < 1e-9);
}
