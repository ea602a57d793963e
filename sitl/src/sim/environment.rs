//! Wind (constant + gusts) and the position-estimate error, seeded and stepped in simulated
//! time so that two runs with one seed and the same call sequence are identical.
//!
//! Gusts: an Ornstein–Uhlenbeck process per NED axis (first-order, Dryden-like) with standard
//! deviation `gust_m_s` and correlation time [`GUST_TAU_S`]; the air velocity is the constant
//! wind plus the gust. Estimate error: the same process with standard deviation `gps_noise_m`
//! (1.5× vertically) and correlation time [`EST_TAU_S`], added to the position that the
//! controller, the mission logic, the fence and the position telemetry see.
use nalgebra::Vector3;
use rand::Rng;

use super::Sim;

/// Gust correlation time, s.
pub const GUST_TAU_S: f64 = 2.0;
/// Position-estimate error correlation time, s.
pub const EST_TAU_S: f64 = 5.0;

/// One standard-normal draw (Box–Muller).
fn normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// One exact OU step of `x` over `h` with stationary std `sigma` and time constant `tau`.
fn ou(x: f64, h: f64, sigma: f64, tau: f64, rng: &mut impl Rng) -> f64 {
    let a = (-h / tau).exp();
    a * x + sigma * (1.0 - a * a).sqrt() * normal(rng)
}

/// One [`ou`] step of each axis of `x`, axis `i` with std `sigma[i]`; nothing while the
/// horizontal std (`sigma[0]`) is not positive (that noise is off).
fn ou3(x: &mut Vector3<f64>, h: f64, sigma: [f64; 3], tau: f64, rng: &mut impl Rng) {
    if sigma[0] > 0.0 {
        for (i, s) in sigma.into_iter().enumerate() {
            x[i] = ou(x[i], h, s, tau, rng);
        }
    }
}

impl Sim {
    /// Advances wind gusts and the estimate error by `h` s and hands them to the model.
    pub(super) fn step_environment(&mut self, h: f64) {
        let (g, n) = (self.cfg.gust_m_s, self.cfg.gps_noise_m);
        let rng = &mut self.env_rng;
        ou3(&mut self.gust_ned_m_s, h, [g, g, 0.5 * g], GUST_TAU_S, rng);
        ou3(&mut self.est_err_ned_m, h, [n, n, 1.5 * n], EST_TAU_S, rng);
        self.quad.wind_ned_m_s = self.cfg.wind_ned_m_s + self.gust_ned_m_s;
        self.quad.pos_err_ned_m = self.est_err_ned_m;
    }

    /// Current air velocity (wind + gust), NED m/s.
    pub fn wind_ned_m_s(&self) -> Vector3<f64> {
        self.cfg.wind_ned_m_s + self.gust_ned_m_s
    }

    /// The true position, NED m from home (the estimate is [`Sim::position_estimate_ned_m`]).
    pub fn true_pos_ned_m(&self) -> Vector3<f64> {
        self.quad.state.pos_ned_m
    }

    /// The position estimate the autopilot flies on, NED m from home.
    pub fn position_estimate_ned_m(&self) -> Vector3<f64> {
        self.quad.state.pos_ned_m + self.est_err_ned_m
    }
}
