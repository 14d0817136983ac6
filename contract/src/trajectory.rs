//! The reference trajectory: the circle of eq 18, its analytic derivatives and the inverse
//! kinematics of eq 19. Part of the contract: the position loop tracks it and a recorder
//! evaluates it to judge tracking, whichever roles run.

use crate::params::TrajectoryParams;

/// Joint-space reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointReference {
    /// q_d (rad).
    pub q: [f64; 2],
    /// q_d' (rad/s).
    pub dq: [f64; 2],
    /// q_d'' (rad/s2).
    pub ddq: [f64; 2],
}

/// Cartesian reference (position, velocity, acceleration of the tip, m and s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianReference {
    /// (x, y) (m).
    pub p: [f64; 2],
    /// (x', y') (m/s).
    pub v: [f64; 2],
    /// (x'', y'') (m/s2).
    pub a: [f64; 2],
}

/// The circle traversed once clockwise in `period` seconds with zero velocity and
/// acceleration at both ends; held at its end point afterwards.
#[derive(Debug, Clone)]
pub struct Circle {
    p: TrajectoryParams,
    links: [f64; 2],
}

impl Circle {
    /// A circle for an arm with link lengths `links` (m).
    pub fn new(p: TrajectoryParams, links: [f64; 2]) -> Self {
        Self { p, links }
    }

    /// Reference link angles q_d at time `t` only (cheaper than [`Self::at`]).
    pub fn angles_at(&self, t: f64) -> [f64; 2] {
        self.inverse_kinematics(self.cartesian(t).p)
    }

    /// Tip reference at time `t` (s), clamped to [0, period].
    pub fn cartesian(&self, t: f64) -> CartesianReference {
        let w = 2.0 * std::f64::consts::PI / self.p.period;
        let t = t.clamp(0.0, self.p.period);
        let (swt, cwt) = (w * t).sin_cos();
        let psi = w * t - swt;
        let dpsi = w * (1.0 - cwt);
        let ddpsi = w * w * swt;
        let (sp, cp) = psi.sin_cos();
        let r = self.p.radius;
        CartesianReference {
            p: [self.p.centre[0] + r * cp, self.p.centre[1] - r * sp],
            v: [-r * sp * dpsi, -r * cp * dpsi],
            a: [
                -r * cp * dpsi * dpsi - r * sp * ddpsi,
                r * sp * dpsi * dpsi - r * cp * ddpsi,
            ],
        }
    }

    /// Inverse kinematics with the elbow up (q2 > 0), eq 19.
    pub fn inverse_kinematics(&self, p: [f64; 2]) -> [f64; 2] {
        let [l1, l2] = self.links;
        let [x, y] = p;
        let c = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        let d = (1.0 - c * c).max(0.0).sqrt();
        let q2 = d.atan2(c);
        let q1 = y.atan2(x) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        [q1, q2]
    }

    /// Forward kinematics: tip position at link angles `q`.
    pub fn forward_kinematics(&self, q: [f64; 2]) -> [f64; 2] {
        let [l1, l2] = self.links;
        [
            l1 * q[0].cos() + l2 * (q[0] + q[1]).cos(),
            l1 * q[0].sin() + l2 * (q[0] + q[1]).sin(),
        ]
    }

    /// Joint reference at time `t`: q_d from the IK, q_d' = Ja^-1 v,
    /// q_d'' = Ja^-1 (a - Ja' q_d').
    pub fn at(&self, t: f64) -> JointReference {
        let c = self.cartesian(t);
        let q = self.inverse_kinematics(c.p);
        let [l1, l2] = self.links;
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let ja = [
            [-l1 * s1 - l2 * s12, -l2 * s12],
            [l1 * c1 + l2 * c12, l2 * c12],
        ];
        let det = ja[0][0] * ja[1][1] - ja[0][1] * ja[1][0];
        let solve = |b: [f64; 2]| {
            [
                (ja[1][1] * b[0] - ja[0][1] * b[1]) / det,
                (ja[0][0] * b[1] - ja[1][0] * b[0]) / det,
            ]
        };
        let dq = solve(c.v);
        let w12 = dq[0] + dq[1];
        let h = [
            -l1 * c1 * dq[0] * dq[0] - l2 * c12 * w12 * w12,
            -l1 * s1 * dq[0] * dq[0] - l2 * s12 * w12 * w12,
        ];
        let ddq = solve([c.a[0] - h[0], c.a[1] - h[1]]);
        JointReference { q, dq, ddq }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle() -> Circle {
        Circle::new(TrajectoryParams::default(), [0.5, 0.5])
    }

    #[test]
    fn forward_kinematics_of_ik_is_the_circle() {
        let c = circle();
        for i in 0..=400 {
            let t = i as f64 * 0.01;
            let p = c.cartesian(t).p;
            let back = c.forward_kinematics(c.at(t).q);
            assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
            let r = (p[0] - 0.5).hypot(p[1] - 0.5);
            assert!((r - 0.1).abs() < 1e-12);
        }
    }

    #[test]
    fn analytic_derivatives_match_finite_differences() {
        let c = circle();
        let h = 1e-5;
        for i in 1..400 {
            let t = i as f64 * 0.01;
            let (a, m, p) = (c.at(t), c.at(t - h), c.at(t + h));
            for j in 0..2 {
                let fd = (p.q[j] - m.q[j]) / (2.0 * h);
                let fdd = (p.dq[j] - m.dq[j]) / (2.0 * h);
                assert!(
                    (fd - a.dq[j]).abs() < 1e-6,
                    "t {t} j {j}: {fd} vs {}",
                    a.dq[j]
                );
                assert!(
                    (fdd - a.ddq[j]).abs() < 1e-6,
                    "t {t} j {j}: {fdd} vs {}",
                    a.ddq[j]
                );
            }
        }
    }

    #[test]
    fn matches_model_reference_values() {
        let c = circle();
        let r0 = c.at(0.0);
        assert!((r0.q[0] - 0.02025).abs() < 1e-5 && (r0.q[1] - 1.34898).abs() < 1e-5);
        assert_eq!(r0.dq, [0.0, 0.0]);
        let (mut max_dq, mut max_ddq) = ([0.0f64; 2], [0.0f64; 2]);
        for i in 0..=4000 {
            let r = c.at(i as f64 * 1e-3);
            for j in 0..2 {
                max_dq[j] = max_dq[j].max(r.dq[j].abs());
                max_ddq[j] = max_ddq[j].max(r.ddq[j].abs());
            }
        }
        assert!((max_dq[0] - 0.642).abs() < 2e-3 && (max_dq[1] - 0.858).abs() < 2e-3);
        assert!((max_ddq[0] - 1.97).abs() < 1e-2 && (max_ddq[1] - 2.75).abs() < 1e-2);
        // Held at rest after the period.
        let end = c.at(5.0);
        assert!(end.dq.iter().all(|v| v.abs() < 1e-12));
    }
}
