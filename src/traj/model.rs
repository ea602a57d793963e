//! The 6-DoF quadrotor model with the CTCS integral state (thesis eqs. 4.1–4.4,
//! 4.30–4.34), in local ENU with gravity along −z.
//!
//! State x ∈ ℝ¹⁴ (indices in brackets):
//! r [0..3] position ENU m, v [3..6] velocity ENU m/s, q [6..10] attitude
//! body FLU → ENU (scalar first, Hamilton), ω [10..13] body rate rad/s,
//! y \[13\] the CTCS integral of path-constraint violation, φ \[14\] the
//! gimbal's pitch from the horizon, rad (positive up; unused, 0, with a
//! body-fixed camera).
//! Control u ∈ ℝ⁵: T \[0\] collective thrust along body +z (T_B = (0, 0, T)), N;
//! τ [1..4] body torque N·m; φ̇ \[4\] the gimbal's pitch rate, rad/s. The
//! control is a first-order hold between nodes.
//!
//! ```text
//! ṙ = v                                   (4.1)
//! v̇ = R(q) T_B / m + g,  g = (0, 0, −g₀)   (4.2)
//! q̇ = ½ q ⊗ (0, ω)                        (4.3, with q/‖q‖ on the right)
//! ω̇ = J⁻¹ (τ − ω × J ω)                   (4.4)
//! ẏ = Σᵢ max(0, gᵢ(x))²                   (4.31, CTCS)
//! φ̇ = u₄                                  (gimbal pitch)
//! ```
//!
//! The camera axis c ([`camera_axis`]): body-fixed, c = R(q) e₁; on a
//! gimbal, c = (cos φ h, sin φ) with h the unit heading of R(q) e₁ in the
//! horizontal plane — a stabilised pitch axis, so the camera looks down
//! without the vehicle pitching. The gimbal's pitch range and rate are
//! bounds on φ and u₄ in the subproblem.
//!
//! The path constraints gᵢ(x) ≤ 0 in the CTCS sum, each made dimensionless:
//! keep-out 1 − (r − c)ᵀ Q⁻¹ (r − c) (4.9); line of sight
//! cos ψ_max − cᵀ (r_t − r)/‖r_t − r‖ with c the camera axis (eq. 4.12); speed ‖v‖²/v_max² − 1 (4.6); rate ‖ω‖²/ω_max² − 1 (4.8);
//! tilt (q_x² + q_y²)/sin²(θ_max/2) − 1, i.e. 1 − 2(q_x² + q_y²) ≥ cos θ_max
//! (4.7); altitude (z_min − z)/L; slow zone (triggered mode only); climb
//! v_z/v_up − 1 and descent −v_z/v_down − 1 (an autopilot's vertical speed
//! limits, e.g. PX4's MPC_Z_VEL_MAX_UP / _DN; the constant −1 when unlimited).
//! Jacobians are analytic (checked against finite differences in
//! `tests/it/traj.rs`).
//!
//! In the triggered mode (Problem 2 / 4, eqs. 4.22–4.26) the line-of-sight
//! term becomes the state-triggered constraint h = σ(r) · c_los(r, q) ≤ 0 with
//! the trigger σ(r) = maxᵥ max(0, 1 − ‖r − p_v‖²/R²) (−min(g, 0) of the zone
//! function g = ‖r − p_v‖²/R² − 1 of the nearest zone): where σ > 0, h ≤ 0
//! iff c_los ≤ 0; outside every zone h = 0. The slow zone is
//! σ(r) · (‖v‖²/v_slow² − 1) ≤ 0 in the same way. In the always mode the
//! slow-zone term is the constant −1.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector4};

use super::problem::{CameraMount, LosMode, TrajectoryProblem};

/// Number of states.
pub const NX: usize = 15;
/// Number of controls.
pub const NU: usize = 5;
/// Index of the CTCS integral y in the state.
pub const Y: usize = 13;
/// Index of the gimbal pitch φ in the state.
pub const PHI: usize = 14;
/// Index of the gimbal pitch rate φ̇ in the control.
pub const PHI_RATE: usize = 4;
/// Standard gravity, m/s².
pub const G0: f64 = 9.80665;

/// A state vector.
pub type State = SVector<f64, NX>;
/// A control vector.
pub type Control = SVector<f64, NU>;
/// ∂f/∂x.
pub type MatA = SMatrix<f64, NX, NX>;
/// ∂f/∂u.
pub type MatB = SMatrix<f64, NX, NU>;

/// The names of the path constraints in the CTCS sum, in [`Model::path_constraints`] order
/// after the keep-outs.
pub const PATH_NAMES: [&str; 8] = [
    "line_of_sight",
    "speed",
    "rate",
    "tilt",
    "altitude",
    "slow_zone",
    "climb_rate",
    "descent_rate",
];

/// Index of the slow-zone term after the keep-outs.
pub const SLOW_ZONE: usize = 5;

/// The optimiser's trigger zones are this much larger than the zones the
/// verification checks, so that the product form σ · c of the state-triggered
/// constraint is not weak where verification starts to require c ≤ 0.
pub const ZONE_MARGIN: f64 = 1.25;

/// Builds the model of a problem (keep-outs, target, limits).
pub fn model_of(p: &TrajectoryProblem) -> Model {
    let v = &p.vehicle;
    let mut span: f64 = 1.0;
    for q in p.views.iter().map(|v| v.position_m).chain([p.end_m]) {
        span = span.max((q - p.start_m).amax());
    }
    Model {
        mass_kg: v.mass_kg,
        inertia_kg_m2: Vector3::from(v.inertia_diag_kg_m2),
        keep_outs: p
            .keep_outs
            .iter()
            .map(|e| (Vector3::from(e.centre_m), e.shape_inverse()))
            .collect(),
        target_m: p.target_centre_m.coords,
        cos_los: p.los.psi_max_rad.cos(),
        max_speed_m_s: v.max_speed_m_s,
        max_rate_rad_s: v.max_rate_rad_s,
        sin2_half_tilt: (v.max_tilt_rad / 2.0).sin().powi(2),
        min_altitude_m: p.min_altitude_m,
        length_scale_m: span,
        zones_m: match p.los.mode {
            LosMode::Always => Vec::new(),
            LosMode::Triggered => p.views.iter().map(|v| v.position_m.coords).collect(),
        },
        zone_radius_m: ZONE_MARGIN * p.los.trigger_radius_m,
        slow_speed_m_s: p.los.slow_speed_m_s,
        max_climb_m_s: v.max_climb_m_s,
        max_descent_m_s: v.max_descent_m_s,
        camera: v.camera,
    }
}

/// The quadrotor and its path constraints.
#[derive(Debug, Clone)]
pub struct Model {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Principal moments of inertia (body FLU), kg·m².
    pub inertia_kg_m2: Vector3<f64>,
    /// Keep-out ellipsoids: centre (ENU m) and shape inverse Q⁻¹.
    pub keep_outs: Vec<(Vector3<f64>, Matrix3<f64>)>,
    /// The point the camera must keep in view, ENU m.
    pub target_m: Vector3<f64>,
    /// cos ψ_max of the line-of-sight cone.
    pub cos_los: f64,
    /// Speed limit, m/s.
    pub max_speed_m_s: f64,
    /// Body-rate limit, rad/s.
    pub max_rate_rad_s: f64,
    /// sin²(θ_max/2) of the tilt limit.
    pub sin2_half_tilt: f64,
    /// Lowest altitude, m (ENU z).
    pub min_altitude_m: f64,
    /// Length scale of the altitude constraint, m.
    pub length_scale_m: f64,
    /// Centres of the trigger zones (ENU m); empty: line of sight everywhere
    /// (Problem 1) and no slow zone.
    pub zones_m: Vec<Vector3<f64>>,
    /// Radius of the trigger zones the optimiser uses, m.
    pub zone_radius_m: f64,
    /// Speed limit inside a trigger zone, m/s.
    pub slow_speed_m_s: f64,
    /// Climb-rate limit (ENU v_z), m/s (infinite: none).
    pub max_climb_m_s: f64,
    /// Descent-rate limit (−v_z), m/s (infinite: none).
    pub max_descent_m_s: f64,
    /// How the camera is carried.
    pub camera: CameraMount,
}

/// Rotation matrix body → ENU of a unit quaternion [w, x, y, z].
pub fn rotation(q: &Vector4<f64>) -> Matrix3<f64> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// R(q) e₁ (the camera boresight in ENU) and its 3 × 4 Jacobian in q.
pub fn boresight(q: &Vector4<f64>) -> (Vector3<f64>, SMatrix<f64, 3, 4>) {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    let c = Vector3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y + w * z),
        2.0 * (x * z - w * y),
    );
    #[rustfmt::skip]
    let d = SMatrix::<f64, 3, 4>::new(
        0.0,       0.0,       -4.0 * y,  -4.0 * z,
        2.0 * z,   2.0 * y,   2.0 * x,   2.0 * w,
        -2.0 * y,  2.0 * z,   -2.0 * w,  2.0 * x,
    );
    (c, d)
}

/// R(q) e₃ (the thrust axis in ENU) and its 3 × 4 Jacobian in q.
pub fn thrust_axis(q: &Vector4<f64>) -> (Vector3<f64>, SMatrix<f64, 3, 4>) {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    let a = Vector3::new(
        2.0 * (x * z + w * y),
        2.0 * (y * z - w * x),
        1.0 - 2.0 * (x * x + y * y),
    );
    #[rustfmt::skip]
    let d = SMatrix::<f64, 3, 4>::new(
        2.0 * y,   2.0 * z,   2.0 * w,   2.0 * x,
        -2.0 * x,  -2.0 * w,  2.0 * z,   2.0 * y,
        0.0,       -4.0 * x,  -4.0 * y,  0.0,
    );
    (a, d)
}

/// The unit quaternion whose body x axis points along `dir` with no roll
/// (yaw then pitch).
pub fn look_quaternion(dir: &Vector3<f64>) -> Vector4<f64> {
    let yaw = dir.y.atan2(dir.x);
    let elev = dir.z.atan2(dir.xy().norm());
    let (cy, sy) = ((yaw / 2.0).cos(), (yaw / 2.0).sin());
    // pitch about body y by −elev: (cos(−e/2), 0, sin(−e/2), 0).
    let (cp, sp) = ((-elev / 2.0).cos(), (-elev / 2.0).sin());
    // qz(yaw) ⊗ qy(−elev)
    Vector4::new(cy * cp, -sy * sp, cy * sp, sy * cp)
}

/// The camera axis (unit, ENU) of a unit attitude `q` and gimbal pitch `phi`
/// (rad) on `mount`, with its Jacobians in q (3 × 4) and in φ.
pub fn camera_axis(
    mount: &CameraMount,
    q: &Vector4<f64>,
    phi: f64,
) -> (Vector3<f64>, SMatrix<f64, 3, 4>, Vector3<f64>) {
    let (b, db) = boresight(q);
    match mount {
        CameraMount::Body => (b, db, Vector3::zeros()),
        CameraMount::Gimbal { .. } => {
            // h = b_xy/‖b_xy‖ (‖b_xy‖ ≥ cos θ_max within the tilt limit)
            let nxy = b.xy().norm().max(1e-6);
            let h = b.xy() / nxy;
            let (sp, cp) = phi.sin_cos();
            let c = Vector3::new(cp * h.x, cp * h.y, sp);
            // ∂h/∂b_xy = (I − h hᵀ)/‖b_xy‖
            let ph = (nalgebra::Matrix2::identity() - h * h.transpose()) / nxy;
            let dh = ph * db.fixed_rows::<2>(0);
            let mut dc = SMatrix::<f64, 3, 4>::zeros();
            dc.fixed_rows_mut::<2>(0).copy_from(&(dh * cp));
            (c, dc, Vector3::new(-sp * h.x, -sp * h.y, cp))
        }
    }
}

/// The camera axis (unit, ENU) of state `x` on `mount` (q normalised).
pub fn camera_axis_of(mount: &CameraMount, x: &State) -> Vector3<f64> {
    let q = x.fixed_rows::<4>(6).into_owned();
    camera_axis(mount, &(q / q.norm().max(1e-9)), x[PHI]).0
}

/// The gradients of a line-of-sight value in r, q and φ.
pub type LosGradient = (Vector3<f64>, Vector4<f64>, f64);

/// Line-of-sight value cos ψ_max − cᵀ d/‖d‖ (d = target − r, c the camera
/// axis of q/‖q‖ and gimbal pitch φ on `mount`) and its gradients in r, q
/// and φ.
pub fn los_value(
    mount: &CameraMount,
    cos_max: f64,
    target: &Vector3<f64>,
    r: &Vector3<f64>,
    q: &Vector4<f64>,
    phi: f64,
) -> (f64, LosGradient) {
    let d = target - r;
    let n = d.norm().max(1e-6);
    let u = d / n;
    // the camera axis of the attitude q/‖q‖ (as the dynamics use): a convex
    // step may leave ‖q‖ ≠ 1 by ~1e-4, and near a 10° look cone the raw
    // quadratic form would then be off by ~0.5°
    let qn = q.norm().max(1e-9);
    let qh = q / qn;
    let (c, dc, dphi) = camera_axis(mount, &qh, phi);
    let g = cos_max - c.dot(&u);
    // ∂(cᵀu)/∂d = (I − u uᵀ) c / n and ∂d/∂r = −I;
    // ∂q̂/∂q = (I − q̂ q̂ᵀ) / ‖q‖.
    let gr = (c - u * u.dot(&c)) / n;
    let gqh = -(dc.transpose() * u);
    let gq = (gqh - qh * qh.dot(&gqh)) / qn;
    (g, (gr, gq, -dphi.dot(&u)))
}

impl Model {
    /// Number of CTCS path constraints (keep-outs first, then [`PATH_NAMES`]).
    pub fn n_path(&self) -> usize {
        self.keep_outs.len() + PATH_NAMES.len()
    }

    /// The trigger σ(r) ∈ [0, 1] of the nearest zone and its gradient in r
    /// (zero outside every zone).
    pub fn trigger(&self, r: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let r2 = self.zone_radius_m * self.zone_radius_m;
        let mut best = (0.0, Vector3::zeros());
        for c in &self.zones_m {
            let d = r - c;
            let s = 1.0 - d.norm_squared() / r2;
            if s > best.0 {
                best = (s, -2.0 * d / r2);
            }
        }
        best
    }

    /// Calls `visit(gᵢ(x), ∇gᵢ(x))` for every path constraint in order
    /// (keep-outs, then [`PATH_NAMES`]); g ≤ 0 is satisfied. No allocation.
    pub fn visit_path(&self, x: &State, mut visit: impl FnMut(f64, &State)) {
        let r = x.fixed_rows::<3>(0).into_owned();
        let v = x.fixed_rows::<3>(3).into_owned();
        let q = x.fixed_rows::<4>(6).into_owned();
        let w = x.fixed_rows::<3>(10).into_owned();
        for (c, qi) in &self.keep_outs {
            let d = r - c;
            let mut gx = State::zeros();
            gx.fixed_rows_mut::<3>(0).copy_from(&(-2.0 * qi * d));
            visit(1.0 - d.dot(&(qi * d)), &gx);
        }
        let triggered = !self.zones_m.is_empty();
        let (sig, dsig) = if triggered {
            self.trigger(&r)
        } else {
            (1.0, Vector3::zeros())
        };
        let (g, (gr, gq, gphi)) =
            los_value(&self.camera, self.cos_los, &self.target_m, &r, &q, x[PHI]);
        let mut gx = State::zeros();
        if sig > 0.0 {
            gx.fixed_rows_mut::<3>(0).copy_from(&(gr * sig + dsig * g));
            gx.fixed_rows_mut::<4>(6).copy_from(&(gq * sig));
            gx[PHI] = gphi * sig;
        }
        visit(sig * g, &gx);
        let vm2 = self.max_speed_m_s.powi(2);
        let mut gx = State::zeros();
        gx.fixed_rows_mut::<3>(3).copy_from(&(2.0 * v / vm2));
        visit(v.norm_squared() / vm2 - 1.0, &gx);
        let wm2 = self.max_rate_rad_s.powi(2);
        let mut gx = State::zeros();
        gx.fixed_rows_mut::<3>(10).copy_from(&(2.0 * w / wm2));
        visit(w.norm_squared() / wm2 - 1.0, &gx);
        let s2 = self.sin2_half_tilt;
        let mut gx = State::zeros();
        gx[7] = 2.0 * q[1] / s2;
        gx[8] = 2.0 * q[2] / s2;
        visit((q[1] * q[1] + q[2] * q[2]) / s2 - 1.0, &gx);
        let mut gx = State::zeros();
        gx[2] = -1.0 / self.length_scale_m;
        visit((self.min_altitude_m - r.z) / self.length_scale_m, &gx);
        let mut gx = State::zeros();
        if triggered && sig > 0.0 {
            let vs2 = self.slow_speed_m_s.powi(2);
            let c = v.norm_squared() / vs2 - 1.0;
            gx.fixed_rows_mut::<3>(0).copy_from(&(dsig * c));
            gx.fixed_rows_mut::<3>(3).copy_from(&(2.0 * sig * v / vs2));
            visit(sig * c, &gx);
        } else {
            visit(if triggered { 0.0 } else { -1.0 }, &gx);
        }
        for (limit, sign) in [(self.max_climb_m_s, 1.0), (self.max_descent_m_s, -1.0)] {
            let mut gx = State::zeros();
            if limit.is_finite() {
                gx[5] = sign / limit;
                visit(sign * v.z / limit - 1.0, &gx);
            } else {
                visit(-1.0, &gx);
            }
        }
    }

    /// The path-constraint values gᵢ(x) (≤ 0 is satisfied) with their
    /// gradients in x.
    pub fn path_constraints(&self, x: &State) -> Vec<(f64, State)> {
        let mut out = Vec::with_capacity(self.n_path());
        self.visit_path(x, |g, gx| out.push((g, *gx)));
        out
    }

    /// f(x, u) = ẋ in physical time.
    pub fn f(&self, x: &State, u: &Control) -> State {
        self.f_jac(x, u, false).0
    }

    /// f(x, u) and, when `jac`, its Jacobians A = ∂f/∂x and B = ∂f/∂u.
    pub fn f_jac(&self, x: &State, u: &Control, jac: bool) -> (State, MatA, MatB) {
        let v = x.fixed_rows::<3>(3).into_owned();
        let qraw = x.fixed_rows::<4>(6).into_owned();
        // the dynamics use q/‖q‖ (as OpenSCvx does): a convex step that leaves
        // ‖q‖ ≠ 1 then still means a rotation, and ‖q‖ is conserved
        let qnorm = qraw.norm().max(1e-9);
        let q = qraw / qnorm;
        let pn = (SMatrix::<f64, 4, 4>::identity() - q * q.transpose()) / qnorm;
        let w = x.fixed_rows::<3>(10).into_owned();
        let t = u[0];
        let tau = u.fixed_rows::<3>(1).into_owned();
        let m = self.mass_kg;
        let jd = self.inertia_kg_m2;
        let (a3, da3) = thrust_axis(&q);
        let mut f = State::zeros();
        f.fixed_rows_mut::<3>(0).copy_from(&v);
        f.fixed_rows_mut::<3>(3)
            .copy_from(&(a3 * (t / m) - Vector3::new(0.0, 0.0, G0)));
        let (qw, qx, qy, qz) = (q[0], q[1], q[2], q[3]);
        let (wx, wy, wz) = (w[0], w[1], w[2]);
        let qdot = 0.5
            * Vector4::new(
                -qx * wx - qy * wy - qz * wz,
                qw * wx + qy * wz - qz * wy,
                qw * wy + qz * wx - qx * wz,
                qw * wz + qx * wy - qy * wx,
            );
        f.fixed_rows_mut::<4>(6).copy_from(&qdot);
        let jw = jd.component_mul(&w);
        let wdot = (tau - w.cross(&jw)).component_div(&jd);
        f.fixed_rows_mut::<3>(10).copy_from(&wdot);
        let mut ysum = 0.0;
        let mut gy = State::zeros();
        self.visit_path(x, |g, gx| {
            if g > 0.0 {
                ysum += g * g;
                if jac {
                    gy += 2.0 * g * gx;
                }
            }
        });
        f[Y] = ysum;
        f[PHI] = u[PHI_RATE];
        let mut a = MatA::zeros();
        let mut b = MatB::zeros();
        if jac {
            for i in 0..3 {
                a[(i, 3 + i)] = 1.0;
            }
            a.fixed_view_mut::<3, 4>(3, 6)
                .copy_from(&(da3 * pn * (t / m)));
            #[rustfmt::skip]
            let omega = SMatrix::<f64, 4, 4>::new(
                0.0, -wx, -wy, -wz,
                wx,  0.0,  wz, -wy,
                wy, -wz,  0.0,  wx,
                wz,  wy, -wx,  0.0,
            );
            a.fixed_view_mut::<4, 4>(6, 6)
                .copy_from(&(0.5 * omega * pn));
            #[rustfmt::skip]
            let xi = SMatrix::<f64, 4, 3>::new(
                -qx, -qy, -qz,
                qw,  -qz,  qy,
                qz,   qw, -qx,
                -qy,  qx,  qw,
            );
            a.fixed_view_mut::<4, 3>(6, 10).copy_from(&(0.5 * xi));
            // ∂(ω × Jω)/∂ω = [ω]× J − [Jω]×
            let jm = Matrix3::from_diagonal(&jd);
            let dcross = w.cross_matrix() * jm - jw.cross_matrix();
            let jinv = Matrix3::from_diagonal(&jd.map(|j| 1.0 / j));
            a.fixed_view_mut::<3, 3>(10, 10)
                .copy_from(&(-(jinv * dcross)));
            a.fixed_view_mut::<1, NX>(Y, 0).copy_from(&gy.transpose());
            b.fixed_view_mut::<3, 1>(3, 0).copy_from(&(a3 / m));
            b.fixed_view_mut::<3, 3>(10, 1).copy_from(&jinv);
            b[(PHI, PHI_RATE)] = 1.0;
        }
        (f, a, b)
    }

    /// The CTCS path-constraint values alone (see [`Model::path_constraints`]).
    pub fn path_values(&self, x: &State) -> Vec<f64> {
        self.path_constraints(x)
            .into_iter()
            .map(|(g, _)| g)
            .collect()
    }
}
