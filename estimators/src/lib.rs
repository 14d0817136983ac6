//! Derivative estimators for sampled, noisy, quantised signals (MODEL.md section 11): what the
//! laws need that sensors do not give (tau', tau'', the link speed). Pure: a struct per
//! estimator with `step(&mut self, sample, dt)`, no allocation, no clock; the same code runs
//! offline, in lockstep and in real time.

/// The backward difference through a first-order low-pass of time constant `t_s`: the
/// derivative estimate of a sampled signal, its noise traded against a lag of about `t_s`.
#[derive(Debug, Clone, Copy)]
pub struct FilteredDifference {
    t_s: f64,
    last: Option<f64>,
    y: f64,
}

impl FilteredDifference {
    /// An estimator with low-pass time constant `t_s` (s); 0 is the bare backward difference.
    pub fn new(t_s: f64) -> Self {
        Self {
            t_s,
            last: None,
            y: 0.0,
        }
    }

    /// The derivative after sample `x`, taken `dt` seconds (> 0) after the previous one;
    /// 0 until there are two samples.
    pub fn step(&mut self, x: f64, dt: f64) -> f64 {
        if let Some(last) = self.last.filter(|_| dt > 0.0) {
            // Exact discretisation of the low-pass over the sample interval.
            let a = if self.t_s > 0.0 {
                1.0 - (-dt / self.t_s).exp()
            } else {
                1.0
            };
            self.y += a * ((x - last) / dt - self.y);
        }
        self.last = Some(x);
        self.y
    }
}

/// Levant's second-order robust exact differentiator (A. Levant, "Higher-order sliding modes,
/// differentiation and output-feedback control", Int. J. Control 76, 2003): for a signal whose
/// third derivative is bounded by `l`, it converges in finite time to the signal and its first
/// two derivatives exactly in continuous time; sampled at period tau its errors are of order
/// l tau^3, l tau^2 and l tau for f, f' and f'', and with noise of size eps of order eps,
/// eps^(2/3) l^(1/3), eps^(1/3) l^(2/3).
///
/// z0' = v0,  v0 = -3 l^(1/3) |z0 - f|^(2/3) sign(z0 - f) + z1
/// z1' = v1,  v1 = -1.5 l^(1/2) |z1 - v0|^(1/2) sign(z1 - v0) + z2
/// z2' = -1.1 l sign(z2 - v1)
///
/// integrated with explicit Euler steps of at most `h_max` within each sample interval. One
/// step per sample (`h_max` at least the sample period) is the discretisation the accuracy
/// orders above refer to; more steps on a held sample add the hold's staircase as noise.
#[derive(Debug, Clone, Copy)]
pub struct Levant2 {
    l: f64,
    h_max: f64,
    z: Option<[f64; 3]>,
}

impl Levant2 {
    /// A differentiator for signals with |f'''| <= `l`, integrating in steps of at most `h_max`
    /// (s).
    pub fn new(l: f64, h_max: f64) -> Self {
        Self { l, h_max, z: None }
    }

    /// The estimates (f, f', f'') after sample `f`, taken `dt` seconds after the previous one:
    /// as Euler integrates them, they are those of the next sample instant (a one-step
    /// prediction, dt ahead). The first sample starts the estimate at (f, 0, 0).
    pub fn step(&mut self, f: f64, dt: f64) -> [f64; 3] {
        let Some(mut z) = self.z else {
            self.z = Some([f, 0.0, 0.0]);
            return [f, 0.0, 0.0];
        };
        let n = (dt / self.h_max).ceil().max(1.0);
        let h = dt / n;
        let (l3, l2) = (self.l.cbrt(), self.l.sqrt());
        for _ in 0..n as u32 {
            let e0 = z[0] - f;
            let v0 = -3.0 * l3 * e0.abs().powf(2.0 / 3.0) * e0.signum() + z[1];
            let e1 = z[1] - v0;
            let v1 = -1.5 * l2 * e1.abs().sqrt() * e1.signum() + z[2];
            let e2 = z[2] - v1;
            // With the Taylor term of z2 (Livne and Levant 2014), so that the f' estimate
            // carries no lag of order h f'' from the integration.
            z[0] += h * v0 + 0.5 * h * h * z[2];
            z[1] += h * v1;
            z[2] += h * (-1.1 * self.l * e2.signum());
        }
        self.z = Some(z);
        z
    }
}

#[cfg(test)]
mod tests;
