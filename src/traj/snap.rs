//! Piecewise minimum-snap polynomials through waypoints (Mellinger & Kumar
//! 2011; the closed form of Richter, Bry & Roy 2016 without the QP).
//!
//! Each leg i between waypoints w_i and w_{i+1} is a 7th-order polynomial in
//! the normalised time τ = t / T_i ∈ [0, 1], per axis:
//!
//! ```text
//! p_i(τ) = Σ_{j=0..7} c_ij τ^j,   dʳp/dtʳ = T_i^{−r} Σ_j j!/(j−r)! c_ij τ^{j−r}
//! ```
//!
//! The minimiser of Σ_i ∫ ‖p⁽⁴⁾‖² dt with the waypoints fixed is C⁶ at every
//! interior waypoint, so with rest (v = a = j = 0) at both ends the 8M
//! coefficients of M legs solve the square linear system
//!
//! ```text
//! p_i(0) = w_i, p_i(1) = w_{i+1}                        (2M rows)
//! dʳp_0(0) = 0, dʳp_{M−1}(1) = 0,          r = 1, 2, 3    (6 rows)
//! dʳp_{i−1}(1) = dʳp_i(0) at w_i,          r = 1..6       (6(M−1) rows)
//! ```
//!
//! A waypoint may instead fix its acceleration a*: the r = 2 and r = 5
//! continuity rows become p''_{i−1}(1) = a* and p''_i(0) = a* (the count stays
//! 8 per waypoint; the optimality conditions let the 5th derivative jump
//! where the 2nd is fixed, as the 7th jumps where the position is). The matrix is the same for the three axes: one LU, three
//! right-hand sides. Rows are scaled to unit ∞-norm.

use nalgebra::{DMatrix, Vector3};

use super::error::TrajectoryError;

/// Coefficients per leg: `[axis][j]` for τ^j.
type Leg = [[f64; 8]; 3];

/// A piecewise minimum-snap polynomial in ENU metres against seconds.
#[derive(Debug, Clone)]
pub struct Snap {
    legs: Vec<Leg>,
    /// Duration of each leg, s.
    pub durations_s: Vec<f64>,
}

/// Position and its first three time derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatOutput {
    /// Position, ENU m.
    pub position_m: Vector3<f64>,
    /// Velocity, ENU m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Acceleration, ENU m/s².
    pub accel_m_s2: Vector3<f64>,
}

/// j!/(j−r)! (0 when r > j).
fn falling(j: usize, r: usize) -> f64 {
    if r > j {
        return 0.0;
    }
    ((j - r + 1)..=j).map(|x| x as f64).product()
}

/// Row of dʳ/dτʳ of the basis at τ (τ = 0 or 1 only).
fn basis_row(r: usize, tau_is_one: bool) -> [f64; 8] {
    let mut row = [0.0; 8];
    for (j, v) in row.iter_mut().enumerate() {
        *v = if tau_is_one || j == r {
            falling(j, r)
        } else {
            0.0
        };
    }
    row
}

/// The linear system of the coefficients, filled one row at a time.
struct System<'a> {
    durations_s: &'a [f64],
    dim: usize,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    row: usize,
}

impl<'a> System<'a> {
    fn new(durations_s: &'a [f64]) -> Self {
        let dim = 8 * durations_s.len();
        Self {
            durations_s,
            dim,
            a: DMatrix::zeros(dim, dim),
            b: DMatrix::zeros(dim, 3),
            row: 0,
        }
    }

    /// One row: Σ sign · dʳ/dtʳ of the basis at τ = 0 or 1 of each `(leg, r,
    /// τ is 1, sign)` term (scaled by T^−r) = `rhs` per axis, scaled to unit
    /// ∞-norm.
    fn put(&mut self, terms: &[(usize, usize, bool, f64)], rhs: Vector3<f64>) {
        let (row, dim) = (self.row, self.dim);
        for &(leg, r, one, sign) in terms {
            let scale = sign / self.durations_s[leg].powi(r as i32);
            for (j, v) in basis_row(r, one).iter().enumerate() {
                self.a[(row, 8 * leg + j)] += v * scale;
            }
        }
        let norm = (0..dim).map(|c| self.a[(row, c)].abs()).fold(0.0, f64::max);
        let s = if norm > 0.0 { 1.0 / norm } else { 1.0 };
        for c in 0..dim {
            self.a[(row, c)] *= s;
        }
        for ax in 0..3 {
            self.b[(row, ax)] = rhs[ax] * s;
        }
        self.row += 1;
    }
}

impl Snap {
    /// The minimum-snap polynomial through `waypoints_m` (≥ 2) with leg
    /// durations `durations_s` (one fewer, each > 0), at rest at both ends;
    /// `accel_m_s2[i]` fixes the acceleration at interior waypoint i.
    pub fn through(
        waypoints_m: &[Vector3<f64>],
        durations_s: &[f64],
        accel_m_s2: &[Option<Vector3<f64>>],
    ) -> Result<Self, TrajectoryError> {
        let m = durations_s.len();
        if waypoints_m.len() != m + 1 || m == 0 || accel_m_s2.len() != m + 1 {
            return Err(TrajectoryError::Guess(format!(
                "{} waypoints, {} durations, {} accelerations: expected n, n − 1, n with n ≥ 2",
                waypoints_m.len(),
                m,
                accel_m_s2.len()
            )));
        }
        if let Some(t) = durations_s.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
            return Err(TrajectoryError::Guess(format!(
                "a leg duration is {t} s, expected > 0"
            )));
        }
        let mut sys = System::new(durations_s);
        for leg in 0..m {
            sys.put(&[(leg, 0, false, 1.0)], waypoints_m[leg]);
            sys.put(&[(leg, 0, true, 1.0)], waypoints_m[leg + 1]);
        }
        for r in 1..=3 {
            sys.put(&[(0, r, false, 1.0)], Vector3::zeros());
            sys.put(&[(m - 1, r, true, 1.0)], Vector3::zeros());
        }
        for (w, &fixed) in accel_m_s2.iter().enumerate().take(m).skip(1) {
            for r in 1..=6 {
                match (fixed, r) {
                    (Some(acc), 2) => sys.put(&[(w - 1, 2, true, 1.0)], acc),
                    (Some(acc), 5) => sys.put(&[(w, 2, false, 1.0)], acc),
                    _ => sys.put(
                        &[(w - 1, r, true, 1.0), (w, r, false, -1.0)],
                        Vector3::zeros(),
                    ),
                }
            }
        }
        debug_assert_eq!(sys.row, sys.dim);
        let x =
            sys.a.lu().solve(&sys.b).ok_or_else(|| {
                TrajectoryError::Guess("the minimum-snap system is singular".into())
            })?;
        let legs = (0..m)
            .map(|leg| {
                let mut c = [[0.0; 8]; 3];
                for (ax, ca) in c.iter_mut().enumerate() {
                    for (j, v) in ca.iter_mut().enumerate() {
                        *v = x[(8 * leg + j, ax)];
                    }
                }
                c
            })
            .collect();
        Ok(Self {
            legs,
            durations_s: durations_s.to_vec(),
        })
    }

    /// Total duration, s.
    pub fn duration_s(&self) -> f64 {
        self.durations_s.iter().sum()
    }

    /// Start time of each leg, s.
    pub fn leg_starts_s(&self) -> Vec<f64> {
        let mut t = 0.0;
        self.durations_s
            .iter()
            .map(|d| {
                let s = t;
                t += d;
                s
            })
            .collect()
    }

    /// The r-th time derivative on `leg` at normalised time τ.
    fn derivative(&self, leg: usize, tau: f64, r: usize) -> Vector3<f64> {
        let tl = self.durations_s[leg];
        let mut out = Vector3::zeros();
        for ax in 0..3 {
            let c = &self.legs[leg][ax];
            let mut s = 0.0;
            for j in (r..8).rev() {
                s = s * tau + falling(j, r) * c[j];
            }
            out[ax] = s / tl.powi(r as i32);
        }
        out
    }

    /// Position, velocity and acceleration at time `t_s` (clamped to the span).
    pub fn at(&self, t_s: f64) -> FlatOutput {
        let (leg, tau) = self.locate(t_s);
        FlatOutput {
            position_m: self.derivative(leg, tau, 0),
            velocity_m_s: self.derivative(leg, tau, 1),
            accel_m_s2: self.derivative(leg, tau, 2),
        }
    }

    fn locate(&self, t_s: f64) -> (usize, f64) {
        let mut t = t_s.max(0.0);
        for (leg, &d) in self.durations_s.iter().enumerate() {
            if t <= d || leg + 1 == self.durations_s.len() {
                return (leg, (t / d).clamp(0.0, 1.0));
            }
            t -= d;
        }
        (0, 0.0)
    }

    /// Largest speed, climb and descent rate and horizontal acceleration on
    /// each leg (sampled 40 times per leg).
    pub fn leg_peaks(&self) -> Vec<LegPeaks> {
        (0..self.legs.len())
            .map(|leg| {
                let mut pk = LegPeaks::default();
                for i in 0..=40 {
                    let tau = i as f64 / 40.0;
                    let v = self.derivative(leg, tau, 1);
                    let a = self.derivative(leg, tau, 2);
                    pk.speed_m_s = pk.speed_m_s.max(v.norm());
                    pk.climb_m_s = pk.climb_m_s.max(v.z);
                    pk.descent_m_s = pk.descent_m_s.max(-v.z);
                    pk.accel_xy_m_s2 = pk.accel_xy_m_s2.max(a.xy().norm());
                }
                pk
            })
            .collect()
    }
}

/// Peaks of one leg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegPeaks {
    /// Largest speed, m/s.
    pub speed_m_s: f64,
    /// Largest climb rate, m/s.
    pub climb_m_s: f64,
    /// Largest descent rate, m/s.
    pub descent_m_s: f64,
    /// Largest horizontal acceleration, m/s².
    pub accel_xy_m_s2: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_rests_and_is_smooth() {
        let w = [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(5.0, 1.0, 3.0),
            Vector3::new(8.0, -4.0, 2.0),
            Vector3::new(2.0, -6.0, 1.0),
        ];
        let d = [2.0, 1.5, 3.0];
        let acc = [None, Some(Vector3::new(1.0, -2.0, 0.0)), None, None];
        let s = Snap::through(&w, &d, &acc).unwrap();
        let starts = s.leg_starts_s();
        for (i, wp) in w.iter().enumerate() {
            let t = if i < 3 { starts[i] } else { s.duration_s() };
            assert!((s.at(t).position_m - wp).norm() < 1e-9, "waypoint {i}");
        }
        assert!(s.at(0.0).velocity_m_s.norm() < 1e-9);
        assert!(s.at(s.duration_s()).accel_m_s2.norm() < 1e-9);
        // the fixed acceleration, from both sides
        let t1 = starts[1];
        for tt in [t1 - 1e-9, t1 + 1e-9] {
            assert!((s.at(tt).accel_m_s2 - Vector3::new(1.0, -2.0, 0.0)).norm() < 1e-6);
        }
        // velocity continuous at a free waypoint
        let t2 = starts[2];
        let dv = s.at(t2 - 1e-7).velocity_m_s - s.at(t2 + 1e-7).velocity_m_s;
        assert!(dv.norm() < 1e-5, "{dv}");
        // velocity = derivative of position
        let t = 2.7;
        let fd = (s.at(t + 1e-6).position_m - s.at(t - 1e-6).position_m) / 2e-6;
        assert!((fd - s.at(t).velocity_m_s).norm() < 1e-5);
    }

    #[test]
    fn stays_near_the_waypoints_over_many_legs() {
        let w: Vec<Vector3<f64>> = [
            [-12.2, 27.2, 4.3],
            [-7.8, 24.7, 19.4],
            [16.3, 22.7, 2.5],
            [25.0, 17.8, 9.8],
            [21.9, 8.9, 16.3],
            [12.2, -15.2, 4.3],
            [4.7, -15.0, 17.4],
            [-11.1, -10.9, 11.8],
            [-24.5, 6.0, 4.3],
            [-20.0, 20.0, 2.0],
        ]
        .iter()
        .map(|a| Vector3::new(a[0], a[1], a[2]))
        .collect();
        let d: Vec<f64> = w.windows(2).map(|p| (p[1] - p[0]).norm() / 4.0).collect();
        let acc = vec![None; w.len()];
        let s = Snap::through(&w, &d, &acc).unwrap();
        let mut worst: f64 = 0.0;
        for i in 0..=1000 {
            let t = s.duration_s() * i as f64 / 1000.0;
            worst = worst.max(s.at(t).velocity_m_s.norm());
        }
        assert!(worst < 15.0, "peak speed {worst} m/s");
    }

    #[test]
    fn refuses_bad_durations() {
        let w = [Vector3::zeros(), Vector3::x()];
        assert!(Snap::through(&w, &[0.0], &[None, None]).is_err());
        assert!(Snap::through(&w, &[1.0, 1.0], &[None, None]).is_err());
    }
}
