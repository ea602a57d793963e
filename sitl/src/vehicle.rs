//! 6-DoF quadrotor: rigid-body dynamics and a cascaded position → velocity → attitude → rate
//! controller.
//!
//! Frames: world NED (x north, y east, z down, metres, origin at home on the ground), body FRD
//! (x forward, y right, z down). Attitude is the unit quaternion rotating body FRD vectors into
//! NED (scalar-first, Hamilton). Thrust acts along body −z.
//!
//! Dynamics (integrated semi-implicitly at the physics rate, ≥ 200 Hz):
//! - m·v̇ = R(q)·(0, 0, −T) + m·g·e_z − c_d·(v − w), with w the air velocity (wind), NED
//! - J·ω̇ = τ − ω × (J·ω) − c_ω·ω,  q̇ = ½ q ⊗ (0, ω)
//! - T and τ follow their commands through a first-order motor lag and are clamped to
//!   [0, T_max] and ±τ_max.
//!
//! The ground is the plane z = 0: the vehicle cannot sink below it and rests level there while
//! thrust is below weight.
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Standard gravity, m/s².
pub const GRAVITY_M_S2: f64 = 9.806_65;

/// Physical parameters of the quadrotor.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadParams {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Principal moments of inertia about body x, y, z, kg·m².
    pub inertia_kg_m2: Vector3<f64>,
    /// Maximum collective thrust, N.
    pub max_thrust_n: f64,
    /// Maximum body torques about x, y, z, N·m.
    pub max_torque_nm: Vector3<f64>,
    /// Linear drag coefficient, N per m/s.
    pub drag_n_per_m_s: f64,
    /// Rotational drag coefficient, N·m per rad/s.
    pub rot_drag_nm_per_rad_s: f64,
    /// Motor (thrust and torque) time constant, s.
    pub motor_tau_s: f64,
}

impl Default for QuadParams {
    fn default() -> Self {
        let mass_kg = 1.5;
        Self {
            mass_kg,
            inertia_kg_m2: Vector3::new(0.029, 0.029, 0.055),
            max_thrust_n: 2.2 * mass_kg * GRAVITY_M_S2,
            max_torque_nm: Vector3::new(1.5, 1.5, 0.4),
            drag_n_per_m_s: 0.25,
            rot_drag_nm_per_rad_s: 0.005,
            motor_tau_s: 0.02,
        }
    }
}

/// Rigid-body state.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidState {
    /// Position, NED metres from home.
    pub pos_ned_m: Vector3<f64>,
    /// Velocity, NED m/s.
    pub vel_ned_m_s: Vector3<f64>,
    /// Attitude, body FRD → NED.
    pub att: UnitQuaternion<f64>,
    /// Angular rate in body FRD, rad/s.
    pub rate_frd_rad_s: Vector3<f64>,
}

impl Default for RigidState {
    fn default() -> Self {
        Self {
            pos_ned_m: Vector3::zeros(),
            vel_ned_m_s: Vector3::zeros(),
            att: UnitQuaternion::identity(),
            rate_frd_rad_s: Vector3::zeros(),
        }
    }
}

impl RigidState {
    /// Roll, pitch, yaw (ZYX Euler, NED/FRD), radians.
    pub fn euler_rad(&self) -> (f64, f64, f64) {
        self.att.euler_angles()
    }
    /// Heading (yaw), radians in (−π, π], 0 = north, positive clockwise seen from above.
    pub fn yaw_rad(&self) -> f64 {
        self.att.euler_angles().2
    }
}

/// What the controller is asked to track, per axis (NED). `None` means "not commanded".
#[derive(Debug, Clone, PartialEq)]
pub struct Setpoint {
    /// Position target per axis, NED metres.
    pub pos_ned_m: [Option<f64>; 3],
    /// Velocity target or feed-forward per axis, NED m/s.
    pub vel_ned_m_s: [Option<f64>; 3],
    /// Acceleration feed-forward per axis, NED m/s².
    pub acc_ned_m_s2: [Option<f64>; 3],
    /// Heading target, radians (NED, 0 = north).
    pub yaw_rad: f64,
    /// Horizontal speed limit, m/s.
    pub max_speed_h_m_s: f64,
    /// Climb speed limit, m/s (positive).
    pub max_climb_m_s: f64,
    /// Descent speed limit, m/s (positive).
    pub max_descent_m_s: f64,
}

impl Setpoint {
    /// Hold the position `p` with heading `yaw_rad`.
    pub fn hold(p: Vector3<f64>, yaw_rad: f64) -> Self {
        Self {
            pos_ned_m: [Some(p.x), Some(p.y), Some(p.z)],
            vel_ned_m_s: [None; 3],
            acc_ned_m_s2: [None; 3],
            yaw_rad,
            max_speed_h_m_s: 5.0,
            max_climb_m_s: 3.0,
            max_descent_m_s: 1.5,
        }
    }
}

/// Gains of the cascaded controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// Position P gain, 1/s.
    pub pos_p: f64,
    /// Velocity P gain, 1/s.
    pub vel_p: f64,
    /// Velocity I gain, 1/s².
    pub vel_i: f64,
    /// Attitude P gain (roll/pitch), 1/s.
    pub att_p: f64,
    /// Attitude P gain (yaw), 1/s.
    pub yaw_p: f64,
    /// Rate P gain, 1/s.
    pub rate_p: f64,
    /// Maximum tilt, radians.
    pub max_tilt_rad: f64,
    /// Maximum roll/pitch rate command, rad/s.
    pub max_rate_rp_rad_s: f64,
    /// Maximum yaw rate command, rad/s.
    pub max_rate_yaw_rad_s: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            pos_p: 0.95,
            vel_p: 2.2,
            vel_i: 0.4,
            att_p: 7.0,
            yaw_p: 2.5,
            rate_p: 20.0,
            max_tilt_rad: 35f64.to_radians(),
            max_rate_rp_rad_s: 4.0,
            max_rate_yaw_rad_s: 1.6,
        }
    }
}

/// The quadrotor: parameters, state, motor state and controller memory.
#[derive(Debug, Clone)]
pub struct Quadrotor {
    /// Physical parameters.
    pub params: QuadParams,
    /// Controller gains.
    pub gains: Gains,
    /// Current rigid-body state.
    pub state: RigidState,
    /// Actual collective thrust after the motor lag, N.
    pub thrust_n: f64,
    /// Air velocity (wind + gust), NED m/s: drag acts on the velocity relative to it.
    pub wind_ned_m_s: Vector3<f64>,
    /// Position-estimate error, NED m: the controller flies on `pos + pos_err`.
    pub pos_err_ned_m: Vector3<f64>,
    torque_nm: Vector3<f64>,
    vel_int: Vector3<f64>,
    on_ground: bool,
}

fn clamp_norm_xy(v: &mut Vector3<f64>, max: f64) {
    let n = (v.x * v.x + v.y * v.y).sqrt();
    if n > max && n > 0.0 {
        v.x *= max / n;
        v.y *= max / n;
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let mut x = (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI);
    if x <= 0.0 {
        x += 2.0 * std::f64::consts::PI;
    }
    x - std::f64::consts::PI
}

impl Quadrotor {
    /// A quadrotor resting on the ground at home, heading north.
    pub fn new(params: QuadParams) -> Self {
        Self {
            params,
            gains: Gains::default(),
            state: RigidState::default(),
            thrust_n: 0.0,
            wind_ned_m_s: Vector3::zeros(),
            pos_err_ned_m: Vector3::zeros(),
            torque_nm: Vector3::zeros(),
            vel_int: Vector3::zeros(),
            on_ground: true,
        }
    }

    /// Whether the vehicle is resting on the ground.
    pub fn on_ground(&self) -> bool {
        self.on_ground
    }

    /// Clears the controller's integrator (on arming / mode changes).
    pub fn reset_controller(&mut self) {
        self.vel_int = Vector3::zeros();
    }

    /// Commanded collective thrust (N) and body torque (N·m) for `sp`, from the cascade.
    pub fn control(&mut self, sp: &Setpoint, dt_s: f64) -> (f64, Vector3<f64>) {
        let g = &self.gains;
        let s = &self.state;
        let p = &self.params;
        // Position → velocity.
        let mut v_cmd = Vector3::zeros();
        for i in 0..3 {
            let ff = sp.vel_ned_m_s[i].unwrap_or(0.0);
            v_cmd[i] = match sp.pos_ned_m[i] {
                Some(target) => g.pos_p * (target - s.pos_ned_m[i] - self.pos_err_ned_m[i]) + ff,
                None => ff,
            };
        }
        clamp_norm_xy(&mut v_cmd, sp.max_speed_h_m_s);
        v_cmd.z = v_cmd.z.clamp(-sp.max_climb_m_s, sp.max_descent_m_s);
        // Velocity → acceleration.
        let v_err = v_cmd - s.vel_ned_m_s;
        let mut a_cmd = g.vel_p * v_err + g.vel_i * self.vel_int;
        for i in 0..3 {
            a_cmd[i] += sp.acc_ned_m_s2[i].unwrap_or(0.0);
        }
        let a_h_max = GRAVITY_M_S2 * g.max_tilt_rad.tan();
        clamp_norm_xy(&mut a_cmd, a_h_max);
        let a_up_max = (p.max_thrust_n / p.mass_kg - GRAVITY_M_S2) * 0.8;
        a_cmd.z = a_cmd.z.clamp(-a_up_max, 0.7 * GRAVITY_M_S2);
        // Anti-windup: integrate only while not saturated and not resting on the ground.
        if !self.on_ground {
            self.vel_int += v_err * dt_s;
            let lim = 3.0;
            self.vel_int = self.vel_int.map(|x| x.clamp(-lim, lim));
        }
        // Acceleration → thrust vector (compensating the known drag).
        let f = p.mass_kg * (a_cmd - Vector3::new(0.0, 0.0, GRAVITY_M_S2))
            + p.drag_n_per_m_s * s.vel_ned_m_s;
        let b3 = if f.norm() > 1e-6 {
            -f.normalize()
        } else {
            Vector3::z()
        };
        let c1 = Vector3::new(sp.yaw_rad.cos(), sp.yaw_rad.sin(), 0.0);
        let b2 = b3.cross(&c1);
        let b2 = if b2.norm() > 1e-6 {
            b2.normalize()
        } else {
            Vector3::y()
        };
        let b1 = b2.cross(&b3);
        let r_des = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[b1, b2, b3]));
        let q_des = UnitQuaternion::from_rotation_matrix(&r_des);
        let body_z_ned = s.att * Vector3::z();
        let thrust = (-f.dot(&body_z_ned)).clamp(0.0, p.max_thrust_n);
        // Attitude → rate.
        let q_err = s.att.inverse() * q_des;
        let sign = if q_err.w < 0.0 { -1.0 } else { 1.0 };
        let e = q_err.imag() * (2.0 * sign);
        let rate_cmd = Vector3::new(
            (g.att_p * e.x).clamp(-g.max_rate_rp_rad_s, g.max_rate_rp_rad_s),
            (g.att_p * e.y).clamp(-g.max_rate_rp_rad_s, g.max_rate_rp_rad_s),
            (g.yaw_p * e.z).clamp(-g.max_rate_yaw_rad_s, g.max_rate_yaw_rad_s),
        );
        // Rate → torque.
        let j = p.inertia_kg_m2;
        let w = s.rate_frd_rad_s;
        let jw = j.component_mul(&w);
        let torque = j.component_mul(&((rate_cmd - w) * g.rate_p)) + w.cross(&jw);
        let torque = Vector3::new(
            torque.x.clamp(-p.max_torque_nm.x, p.max_torque_nm.x),
            torque.y.clamp(-p.max_torque_nm.y, p.max_torque_nm.y),
            torque.z.clamp(-p.max_torque_nm.z, p.max_torque_nm.z),
        );
        (thrust, torque)
    }

    /// Advances the rigid body by `dt_s` with commanded thrust (N) and torque (N·m).
    pub fn integrate(&mut self, thrust_cmd_n: f64, torque_cmd_nm: Vector3<f64>, dt_s: f64) {
        let p = &self.params;
        let alpha = (dt_s / p.motor_tau_s).min(1.0);
        self.thrust_n += alpha * (thrust_cmd_n.clamp(0.0, p.max_thrust_n) - self.thrust_n);
        self.torque_nm += alpha * (torque_cmd_nm - self.torque_nm);
        let s = &mut self.state;
        let weight = p.mass_kg * GRAVITY_M_S2;
        if self.on_ground && self.thrust_n <= weight * 1.02 {
            // Resting: the ground carries the rest of the weight; stay level, keep heading.
            let yaw = s.yaw_rad();
            s.att = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
            s.vel_ned_m_s = Vector3::zeros();
            s.rate_frd_rad_s = Vector3::zeros();
            s.pos_ned_m.z = 0.0;
            return;
        }
        let thrust_ned = s.att * Vector3::new(0.0, 0.0, -self.thrust_n);
        let acc = (thrust_ned - p.drag_n_per_m_s * (s.vel_ned_m_s - self.wind_ned_m_s)) / p.mass_kg
            + Vector3::new(0.0, 0.0, GRAVITY_M_S2);
        let j = p.inertia_kg_m2;
        let w = s.rate_frd_rad_s;
        let wdot = (self.torque_nm - w.cross(&j.component_mul(&w)) - p.rot_drag_nm_per_rad_s * w)
            .component_div(&j);
        s.vel_ned_m_s += acc * dt_s;
        s.pos_ned_m += s.vel_ned_m_s * dt_s;
        s.rate_frd_rad_s += wdot * dt_s;
        s.att *= UnitQuaternion::from_scaled_axis(s.rate_frd_rad_s * dt_s);
        if s.pos_ned_m.z >= 0.0 {
            s.pos_ned_m.z = 0.0;
            if s.vel_ned_m_s.z > 0.0 {
                // Touchdown: the legs absorb the impact.
                s.vel_ned_m_s = Vector3::zeros();
            }
            self.on_ground = true;
        } else {
            self.on_ground = false;
        }
    }

    /// Motors off: thrust decays and the vehicle falls or rests.
    pub fn step_disarmed(&mut self, dt_s: f64) {
        self.vel_int = Vector3::zeros();
        self.integrate(0.0, Vector3::zeros(), dt_s);
    }

    /// One closed-loop step toward `sp`.
    pub fn step(&mut self, sp: &Setpoint, dt_s: f64) {
        let (t, tau) = self.control(sp, dt_s);
        self.integrate(t, tau, dt_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fly(q: &mut Quadrotor, sp: &Setpoint, seconds: f64) {
        let dt = 1.0 / 250.0;
        for _ in 0..(seconds / dt) as usize {
            q.step(sp, dt);
            assert!(q.state.pos_ned_m.iter().all(|x| x.is_finite()));
        }
    }

    #[test]
    fn climbs_to_and_holds_an_altitude() {
        let mut q = Quadrotor::new(QuadParams::default());
        let sp = Setpoint::hold(Vector3::new(0.0, 0.0, -10.0), 0.0);
        fly(&mut q, &sp, 12.0);
        assert!(!q.on_ground());
        let e = (q.state.pos_ned_m - Vector3::new(0.0, 0.0, -10.0)).norm();
        assert!(e < 0.15, "hover error {e} m");
        assert!(q.state.vel_ned_m_s.norm() < 0.1);
        let hover = q.params.mass_kg * GRAVITY_M_S2;
        assert!((q.thrust_n - hover).abs() / hover < 0.05);
    }

    #[test]
    fn flies_to_a_point_within_speed_and_tilt_limits_and_turns() {
        let mut q = Quadrotor::new(QuadParams::default());
        fly(
            &mut q,
            &Setpoint::hold(Vector3::new(0.0, 0.0, -10.0), 0.0),
            8.0,
        );
        let mut sp = Setpoint::hold(Vector3::new(40.0, 30.0, -15.0), 1.5);
        sp.max_speed_h_m_s = 6.0;
        let dt = 1.0 / 250.0;
        let mut max_speed: f64 = 0.0;
        let mut max_tilt: f64 = 0.0;
        for _ in 0..(25.0 / dt) as usize {
            q.step(&sp, dt);
            let v = q.state.vel_ned_m_s;
            max_speed = max_speed.max((v.x * v.x + v.y * v.y).sqrt());
            let z = q.state.att * Vector3::z();
            max_tilt = max_tilt.max(z.z.clamp(-1.0, 1.0).acos());
        }
        let e = (q.state.pos_ned_m - Vector3::new(40.0, 30.0, -15.0)).norm();
        assert!(e < 0.3, "position error {e}");
        assert!(max_speed < 6.0 * 1.15, "speed {max_speed}");
        assert!(max_tilt < 40f64.to_radians(), "tilt {max_tilt}");
        assert!((wrap_pi(q.state.yaw_rad() - 1.5)).abs() < 0.03);
    }

    #[test]
    fn rests_on_the_ground_without_thrust() {
        let mut q = Quadrotor::new(QuadParams::default());
        for _ in 0..500 {
            q.step_disarmed(0.004);
        }
        assert!(q.on_ground());
        assert_eq!(q.state.pos_ned_m.z, 0.0);
    }

    #[test]
    fn wrap_pi_wraps() {
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(-0.5) + 0.5).abs() < 1e-12);
    }
}
