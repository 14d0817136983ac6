//! Third-order critically damped state-variable filter for tau_d (MODEL.md 4.2):
//! r''' = w^3 (tau_d - r) - 3 w^2 r' - 3 w r'', discretised exactly for a held input.

use nalgebra::{Matrix3, Matrix4, Vector3};

/// A shaped reference: value and two derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shaped {
    /// tau_ref (Nm).
    pub r: f64,
    /// tau_ref' (Nm/s).
    pub dr: f64,
    /// tau_ref'' (Nm/s2).
    pub ddr: f64,
}

/// One joint's filter. The state is kept scaled, z = (r, r'/w, r''/w^2), so that the matrix
/// exponential is well conditioned at any w Ts.
#[derive(Debug, Clone)]
pub struct ShapingFilter {
    omega: f64,
    ad: Matrix3<f64>,
    bd: Vector3<f64>,
    z: Vector3<f64>,
}

impl ShapingFilter {
    /// A filter of bandwidth `omega` (rad/s) stepped every `ts` seconds, at rest at 0.
    pub fn new(omega: f64, ts: f64) -> Self {
        // Scaled: z' = w (A_n z + b_n u), A_n = [[0,1,0],[0,0,1],[-1,-3,-3]], b_n = (0,0,1).
        // ZOH: exp([[A, B], [0, 0]] Ts) = [[Ad, Bd], [0, 1]].
        let h = omega * ts;
        #[rustfmt::skip]
        let aug = Matrix4::new(
            0.0, h, 0.0, 0.0,
            0.0, 0.0, h, 0.0,
            -h, -3.0 * h, -3.0 * h, h,
            0.0, 0.0, 0.0, 0.0,
        );
        let e = aug.exp();
        let ad = e.fixed_view::<3, 3>(0, 0).into_owned();
        let bd = e.fixed_view::<3, 1>(0, 3).into_owned();
        Self {
            omega,
            ad,
            bd,
            z: Vector3::zeros(),
        }
    }

    /// Puts the filter at rest at `value`: state (value, 0, 0).
    pub fn reset(&mut self, value: f64) {
        self.z = Vector3::new(value, 0.0, 0.0);
    }

    /// The output at this tick (the state before the update), then the update with input
    /// `tau_d` held over the coming period.
    pub fn step(&mut self, tau_d: f64) -> Shaped {
        let w = self.omega;
        let out = Shaped {
            r: self.z[0],
            dr: w * self.z[1],
            ddr: w * w * self.z[2],
        };
        self.z = self.ad * self.z + self.bd * tau_d;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The step response of (w/(s+w))^3 is 1 - e^{-wt} (1 + wt + (wt)^2/2); exact at the
    /// samples because the input is held.
    #[test]
    fn step_response_is_exact() {
        let (w, ts) = (1000.0, 1e-4);
        let mut f = ShapingFilter::new(w, ts);
        for k in 0..100 {
            let y = f.step(1.0);
            let x = w * ts * k as f64;
            let want = 1.0 - (-x).exp() * (1.0 + x + 0.5 * x * x);
            let dwant = w * (-x).exp() * 0.5 * x * x;
            assert!((y.r - want).abs() < 1e-12, "k {k}: {} vs {want}", y.r);
            assert!((y.dr - dwant).abs() < 1e-9 * w);
        }
    }

    #[test]
    fn rest_state_is_kept() {
        let mut f = ShapingFilter::new(2000.0, 5e-5);
        f.reset(30.0);
        for _ in 0..10 {
            let y = f.step(30.0);
            assert!((y.r - 30.0).abs() < 1e-10 && y.dr.abs() < 1e-7 && y.ddr.abs() < 1e-3);
        }
    }
}
