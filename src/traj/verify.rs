//! Verification of a plan between its nodes.
//!
//! From every node the nonlinear dynamics (eqs. 4.1–4.4) are integrated by RK4
//! with the first-order-hold controls at ≥ 100 Hz (`Tolerances::check_dt_s`),
//! independently of the optimiser's discretisation. At every sample the path
//! constraints are evaluated; the report keeps, per constraint, the sample
//! with the largest excess (value − limit), its time and value. The node-wise
//! defect is the distance between the propagated end of a segment and the next
//! node. Also reported: final time, path length, energy ∫‖T‖² dt.
//! [`check`] refuses a plan whose excess is above the tolerance with
//! [`TrajectoryError::Infeasible`].
//!
//! In the triggered line-of-sight mode (Problem 2 / 4) `line_of_sight` is the
//! worst c₁ over the samples inside a trigger zone (within
//! `los.trigger_radius_m` of a view; the optimiser works with a zone
//! [`ZONE_MARGIN`](super::model::ZONE_MARGIN) times larger) and
//! `slow_zone_speed` the largest speed there against `los.slow_speed_m_s`;
//! `zone_samples` counts those samples.

use nalgebra::{Vector3, Vector4};

use super::discretize::propagate;
use super::error::TrajectoryError;
use super::model::{camera_axis_of, los_value, Control, Model, State, PHI, PHI_RATE};
use super::problem::{LosMode, TrajectoryProblem, VehicleParams};

/// Allowed excess of each constraint and the check step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Largest check step, s (≤ 0.01 for 100 Hz).
    pub check_dt_s: f64,
    /// Keep-out: allowed depth inside an ellipsoid, metres (checked as
    /// 1 − (r − c)ᵀQ⁻¹(r − c) ≤ 2·depth / (its smallest semi-axis), the
    /// first-order depth of a point just inside). The ellipsoids already
    /// carry the scene's keep-out margin; the safety gate checks the real
    /// clearance to the hulls.
    pub keep_out_m: f64,
    /// Line of sight: allowed c₁ = cos ψ_max − cos ψ.
    pub line_of_sight: f64,
    /// Speed, m/s.
    pub speed_m_s: f64,
    /// Body rate, rad/s.
    pub rate_rad_s: f64,
    /// Tilt, rad.
    pub tilt_rad: f64,
    /// Altitude, m.
    pub altitude_m: f64,
    /// Position defect at a node, m.
    pub defect_m: f64,
    /// Attitude defect at a node (quaternion components).
    pub defect_q: f64,
    /// View position, m.
    pub view_m: f64,
    /// View look-at angle, rad.
    pub view_rad: f64,
    /// Thrust, torque and thrust-rate bounds, relative.
    pub control_rel: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            check_dt_s: 0.01,
            keep_out_m: 0.05,
            line_of_sight: 1e-3,
            speed_m_s: 0.02,
            rate_rad_s: 0.02,
            tilt_rad: 0.005,
            altitude_m: 0.01,
            defect_m: 0.01,
            defect_q: 1e-3,
            view_m: 0.01,
            view_rad: 0.005,
            control_rel: 1e-4,
        }
    }
}

/// The worst sample of one constraint.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// Constraint name.
    pub constraint: String,
    /// Its value at the worst sample.
    pub value: f64,
    /// Its limit (value ≤ limit is satisfied).
    pub limit: f64,
    /// Time of the worst sample, s.
    pub t_s: f64,
    /// Allowed excess.
    pub tolerance: f64,
}

impl Violation {
    /// value − limit (positive is a violation).
    pub fn excess(&self) -> f64 {
        self.value - self.limit
    }
}

/// What the verification found.
#[derive(Debug, Clone, PartialEq)]
pub struct VerificationReport {
    /// The worst sample of every constraint.
    pub constraints: Vec<Violation>,
    /// Final time, s.
    pub final_time_s: f64,
    /// Length of the integrated path, m.
    pub path_length_m: f64,
    /// ∫‖T‖² dt, N²·s.
    pub energy_n2_s: f64,
    /// Number of samples checked.
    pub samples: usize,
    /// Number of samples inside a trigger zone (triggered mode; 0 otherwise).
    pub zone_samples: usize,
}

impl VerificationReport {
    /// The entry of a constraint.
    pub fn get(&self, name: &str) -> Option<&Violation> {
        self.constraints.iter().find(|v| v.constraint == name)
    }
}

struct Worst(Vec<Violation>);

impl Worst {
    fn see(&mut self, name: &str, value: f64, limit: f64, t_s: f64, tolerance: f64) {
        match self.0.iter_mut().find(|v| v.constraint == name) {
            Some(v) => {
                if value - limit > v.value - v.limit {
                    *v = Violation {
                        constraint: name.into(),
                        value,
                        limit,
                        t_s,
                        tolerance,
                    };
                }
            }
            None => self.0.push(Violation {
                constraint: name.into(),
                value,
                limit,
                t_s,
                tolerance,
            }),
        }
    }
}

fn tilt_of(q: &Vector4<f64>) -> f64 {
    let qn = q / q.norm();
    (1.0 - 2.0 * (qn[1] * qn[1] + qn[2] * qn[2]))
        .clamp(-1.0, 1.0)
        .acos()
}

/// Integrates from every node and measures every constraint between nodes.
pub fn verify(
    p: &TrajectoryProblem,
    model: &Model,
    x: &[State],
    u: &[Control],
    dt_s: &[f64],
    view_nodes: &[(usize, usize)],
    tol: &Tolerances,
) -> VerificationReport {
    // 1 − (1 − δ/a)² ≈ 2δ/a for a depth δ inside the smallest semi-axis a = 1/√λ_max(Q⁻¹).
    let keep_out_tol: Vec<f64> = model
        .keep_outs
        .iter()
        .map(|(_, qi)| {
            let lambda_max = qi.symmetric_eigenvalues().max().max(1e-12);
            2.0 * tol.keep_out_m * lambda_max.sqrt()
        })
        .collect();
    let mut c = Checker {
        p,
        model,
        tol,
        keep_out_tol,
        w: Worst(Vec::new()),
        length: 0.0,
        energy: 0.0,
        samples: 0,
        zone_samples: 0,
    };
    let mut t0 = 0.0;
    for k in 0..dt_s.len() {
        c.segment(&x[k], &x[k + 1], &u[k], &u[k + 1], dt_s[k], t0);
        t0 += dt_s[k];
    }
    let node_t = |k: usize| dt_s[..k].iter().sum::<f64>();
    for &(k, v) in view_nodes {
        c.view(&x[k], v, node_t(k));
    }
    VerificationReport {
        constraints: c.w.0,
        final_time_s: t0,
        path_length_m: c.length,
        energy_n2_s: c.energy,
        samples: c.samples,
        zone_samples: c.zone_samples,
    }
}

/// The running verification: the worst sample of every constraint so far,
/// and the path length and energy.
struct Checker<'a> {
    p: &'a TrajectoryProblem,
    model: &'a Model,
    tol: &'a Tolerances,
    /// The keep-out tolerance of each ellipsoid (in units of its constraint).
    keep_out_tol: Vec<f64>,
    w: Worst,
    length: f64,
    energy: f64,
    samples: usize,
    zone_samples: usize,
}

impl Checker<'_> {
    /// The segment from `x0` (at `t0`, s) over `dt` s with the FOH controls
    /// `u0` → `u1`, integrated at ≥ 1 / `check_dt_s`; `x1` is the next node.
    fn segment(&mut self, x0: &State, x1: &State, u0: &Control, u1: &Control, dt: f64, t0: f64) {
        let (p, model, tol) = (self.p, self.model, *self.tol);
        let veh = &p.vehicle;
        let steps = (dt / tol.check_dt_s).ceil().max(1.0) as usize;
        let h = dt / steps as f64;
        let mut prev_r: Option<Vector3<f64>> = None;
        let mut prev_t2: Option<f64> = None;
        let end = propagate(model, x0, u0, u1, dt, steps, |t, xs, us| {
            self.sample(t0 + t, xs, us);
            let r = xs.fixed_rows::<3>(0).into_owned();
            let tn = us[0];
            if let Some(pr) = prev_r {
                self.length += (r - pr).norm();
            }
            if let Some(p2) = prev_t2 {
                self.energy += 0.5 * (p2 + tn * tn) * h;
            }
            prev_r = Some(r);
            prev_t2 = Some(tn * tn);
        });
        let rate = (u1[0] - u0[0]).abs() / dt;
        self.w.see(
            "thrust_rate",
            rate,
            veh.max_thrust_rate_n_s,
            t0,
            tol.control_rel * veh.max_thrust_rate_n_s,
        );
        let dr = (end.fixed_rows::<3>(0) - x1.fixed_rows::<3>(0)).norm();
        self.w
            .see("defect_position", dr, 0.0, t0 + dt, tol.defect_m);
        let dq = (end.fixed_rows::<4>(6) - x1.fixed_rows::<4>(6)).amax();
        self.w
            .see("defect_attitude", dq, 0.0, t0 + dt, tol.defect_q);
    }

    /// Every path and control constraint at one sample (time `ts`, s).
    fn sample(&mut self, ts: f64, xs: &State, us: &Control) {
        let (p, model, tol) = (self.p, self.model, *self.tol);
        let veh = &p.vehicle;
        let w = &mut self.w;
        self.samples += 1;
        let r = xs.fixed_rows::<3>(0).into_owned();
        let v = xs.fixed_rows::<3>(3).into_owned();
        let q = xs.fixed_rows::<4>(6).into_owned();
        let om = xs.fixed_rows::<3>(10).into_owned();
        for (i, (c, qi)) in model.keep_outs.iter().enumerate() {
            let d = r - c;
            w.see(
                &format!("keep_out[{i}]"),
                1.0 - d.dot(&(qi * d)),
                0.0,
                ts,
                self.keep_out_tol[i],
            );
        }
        let qn = q / q.norm();
        let (g, _) = los_value(
            &model.camera,
            model.cos_los,
            &model.target_m,
            &r,
            &qn,
            xs[PHI],
        );
        if let crate::traj::CameraMount::Gimbal {
            pitch_min_rad,
            pitch_max_rad,
            max_rate_rad_s,
        } = model.camera
        {
            w.see("gimbal_pitch_max", xs[PHI], pitch_max_rad, ts, tol.tilt_rad);
            w.see(
                "gimbal_pitch_min",
                -xs[PHI],
                -pitch_min_rad,
                ts,
                tol.tilt_rad,
            );
            w.see(
                "gimbal_rate",
                us[PHI_RATE].abs(),
                max_rate_rad_s,
                ts,
                tol.rate_rad_s,
            );
        }
        if p.los.mode == LosMode::Triggered {
            let inside = p
                .views
                .iter()
                .any(|pv| (r - pv.position_m.coords).norm() < p.los.trigger_radius_m);
            if inside {
                self.zone_samples += 1;
                w.see("line_of_sight", g, 0.0, ts, tol.line_of_sight);
                w.see(
                    "slow_zone_speed",
                    v.norm(),
                    p.los.slow_speed_m_s,
                    ts,
                    tol.speed_m_s,
                );
            }
        } else {
            w.see("line_of_sight", g, 0.0, ts, tol.line_of_sight);
        }
        if p.max_altitude_m.is_finite() {
            w.see(
                "altitude_max",
                r.z - p.max_altitude_m,
                0.0,
                ts,
                tol.altitude_m,
            );
        }
        w.see("speed", v.norm(), veh.max_speed_m_s, ts, tol.speed_m_s);
        if veh.max_climb_m_s.is_finite() {
            w.see("climb_rate", v.z, veh.max_climb_m_s, ts, tol.speed_m_s);
        }
        if veh.max_descent_m_s.is_finite() {
            w.see("descent_rate", -v.z, veh.max_descent_m_s, ts, tol.speed_m_s);
        }
        w.see("rate", om.norm(), veh.max_rate_rad_s, ts, tol.rate_rad_s);
        w.see("tilt", tilt_of(&q), veh.max_tilt_rad, ts, tol.tilt_rad);
        w.see("altitude", p.min_altitude_m - r.z, 0.0, ts, tol.altitude_m);
        see_controls(w, veh, &tol, ts, us);
    }

    /// The position and look-at of view `v` at its node `x` (time `t_s`, s).
    fn view(&mut self, x: &State, v: usize, t_s: f64) {
        let (p, tol) = (self.p, self.tol);
        let r = x.fixed_rows::<3>(0).into_owned();
        let view = &p.views[v];
        let d = (r - view.position_m.coords).norm();
        self.w
            .see("view_position", d, p.view_tolerance_m, t_s, tol.view_m);
        let c = camera_axis_of(&p.vehicle.camera, x);
        let dir = (view.look_at_m.coords - r).normalize();
        let ang = c.dot(&dir).clamp(-1.0, 1.0).acos();
        self.w
            .see("view_look", ang, p.los.view_psi_rad, t_s, tol.view_rad);
    }
}

/// Thrust and torque bounds at one sample.
fn see_controls(w: &mut Worst, veh: &VehicleParams, tol: &Tolerances, ts: f64, us: &Control) {
    let tn = us[0];
    let crel = tol.control_rel;
    w.see(
        "thrust_max",
        tn,
        veh.thrust_max_n,
        ts,
        crel * veh.thrust_max_n,
    );
    w.see(
        "thrust_min",
        -tn,
        -veh.thrust_min_n,
        ts,
        crel * veh.thrust_max_n,
    );
    let tq = us.fixed_rows::<3>(1).amax();
    w.see(
        "torque",
        tq,
        veh.max_torque_nm,
        ts,
        crel * veh.max_torque_nm,
    );
}

/// Refuses a plan with any constraint above its tolerance (the worst one, by
/// excess relative to tolerance, is reported).
pub fn check(report: &VerificationReport, _tol: &Tolerances) -> Result<(), TrajectoryError> {
    let worst = report
        .constraints
        .iter()
        .filter(|v| v.excess() > v.tolerance)
        .max_by(|a, b| (a.excess() / a.tolerance).total_cmp(&(b.excess() / b.tolerance)));
    match worst {
        Some(v) => Err(TrajectoryError::Infeasible {
            constraint: v.constraint.clone(),
            t_s: v.t_s,
            value: v.value,
            limit: v.limit,
        }),
        None => Ok(()),
    }
}
