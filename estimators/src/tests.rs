//! Each estimator on signals with known derivatives.

use super::*;

/// A reproducible standard normal sequence (xorshift64* and Box-Muller): no dependency.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// f = 3 + 2 t + 5 t^2 - 4 t^3: f''' = -24 everywhere. With l = 50 >= 24 the differentiator
/// converges in finite time (here by 0.6 s); stepped once per sample at 10 kHz its errors are of
/// order l tau^3, l tau^2, l tau: 5e-11, 5e-7, 5e-3 times Levant's constants. After 0.7 s: f'
/// to 1e-5, f'' to 0.05 (twenty and ten times those orders, for the constants).
#[test]
fn levant_converges_on_a_polynomial() {
    let mut d = Levant2::new(50.0, 1e-4);
    let dt = 1e-4;
    let (mut e1, mut e2) = (0.0f64, 0.0f64);
    for k in 0..20_000 {
        let t = k as f64 * dt;
        let z = d.step(3.0 + 2.0 * t + 5.0 * t * t - 4.0 * t * t * t, dt);
        // The estimates are those of the next sample instant.
        let tn = t + dt;
        if t >= 0.7 {
            e1 = e1.max((z[1] - (2.0 + 10.0 * tn - 12.0 * tn * tn)).abs());
            e2 = e2.max((z[2] - (10.0 - 24.0 * tn)).abs());
        }
    }
    assert!(e1 < 1e-5, "f' error {e1}");
    assert!(e2 < 0.05, "f'' error {e2}");
}

/// A sine of 10 Nm at 5 Hz with white noise of 0.05 Nm (the torque sensor of MODEL.md 11),
/// sampled at 10 kHz, through the backward difference and a 0.5-ms low-pass. The error has two
/// parts: the lag, |1 - 1/(1 + j w T)| A w = A w^2 T at w T << 1 (amplitude 4.9 Nm/s, RMS 3.5),
/// and the noise: white samples differenced, (n_k - n_k-1) / dt, through the filter
/// y_k = b y_k-1 + a u_k with a = 1 - exp(-dt/T) = 0.18, b = 1 - a. Its impulse response on n
/// is a, then -a^2 b^(k-1): the sum of squares is 2 a^2 / (2 - a), so the RMS is
/// sigma / dt a sqrt(2 / (2 - a)) = 95 Nm/s. Together 95 Nm/s; the bound allows 15 % for the
/// estimate of an RMS over 1.5 s of samples.
#[test]
fn filtered_difference_on_a_noisy_sine_errs_by_its_lag_and_filtered_noise() {
    let (amp, w, sigma, dt, t_lp) = (10.0, std::f64::consts::TAU * 5.0, 0.05, 1e-4, 5e-4);
    let mut d = FilteredDifference::new(t_lp);
    let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
    let (mut sum, mut n) = (0.0, 0.0);
    for k in 0..20_000 {
        let t = k as f64 * dt;
        let y = d.step(amp * (w * t).sin() + sigma * noise.normal(), dt);
        if t >= 0.5 {
            let e = y - amp * w * (w * t).cos();
            sum += e * e;
            n += 1.0;
        }
    }
    let rms = (sum / n).sqrt();
    let a: f64 = 1.0 - (-dt / t_lp).exp();
    let noise_rms = sigma / dt * a * (2.0 / (2.0 - a)).sqrt();
    let lag_rms = amp * w * w * t_lp / 2f64.sqrt();
    let expected = (noise_rms * noise_rms + lag_rms * lag_rms).sqrt();
    assert!(
        (rms - expected).abs() < 0.15 * expected,
        "RMS error {rms} Nm/s, expected {expected}"
    );
    // Without noise only the lag is left.
    let mut d = FilteredDifference::new(t_lp);
    let mut worst = 0.0f64;
    for k in 0..20_000 {
        let t = k as f64 * dt;
        let y = d.step(amp * (w * t).sin(), dt);
        if t >= 0.5 {
            worst = worst.max((y - amp * w * (w * t).cos()).abs());
        }
    }
    let lag = amp * w * w * t_lp;
    assert!((worst - lag).abs() < 0.1 * lag, "lag {worst} against {lag}");
}

/// The same noisy sine through the Levant differentiator (l = 2e5 >= A w^3 = 3.1e4): its f'
/// error is of order eps^(2/3) l^(1/3) with eps the noise, 0.05^(2/3) (2e5)^(1/3) = 8 Nm/s
/// times its constant; the bound allows ten times that.
#[test]
fn levant_on_a_noisy_sine_errs_by_its_noise_order() {
    let (amp, w, sigma, dt) = (10.0, std::f64::consts::TAU * 5.0, 0.05, 1e-4);
    let mut d = Levant2::new(2e5, 1e-4);
    let mut noise = Noise(0x1234_5678_9ABC_DEF1);
    let (mut sum, mut n) = (0.0, 0.0);
    for k in 0..20_000 {
        let t = k as f64 * dt;
        let z = d.step(amp * (w * t).sin() + sigma * noise.normal(), dt);
        if t >= 0.5 {
            let e = z[1] - amp * w * (w * (t + dt)).cos();
            sum += e * e;
            n += 1.0;
        }
    }
    let rms = (sum / n).sqrt();
    let order = sigma.powf(2.0 / 3.0) * 2e5f64.cbrt();
    assert!(
        rms < 10.0 * order,
        "RMS f' error {rms} against order {order}"
    );
}
