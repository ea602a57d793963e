//! The pure, steppable vehicle: state, personality, mission stores, mode machine.
//!
//! Two clocks run inside a [`Sim`]: simulated time (`time_s`, physics, pre-arm settling,
//! mission timing) and link time (`link_s` = simulated time / speed-up, i.e. wall-clock time
//! when run by the [`crate::server::Server`]). Everything the GCS perceives as a timeout or a
//! rate — mission re-requests, offboard setpoint loss, telemetry stream intervals — runs on
//! link time so that a sped-up vehicle still talks at normal protocol rates.
// Several MAVLink items used here (legacy messages, *_INT frames, DO_MOUNT_CONTROL) are
// deprecated in the XML but still spoken by real autopilots: emulating them is the point.
#![allow(deprecated)]

mod auto;
mod commands;
mod environment;
mod geofence;
mod param_handlers;
mod telemetry;

use std::collections::VecDeque;

use mavlink::dialects::ardupilotmega::{
    MavMessage, MavMissionType, MavSeverity, MissionState, PositionTargetTypemask,
    MISSION_ITEM_REACHED_DATA, STATUSTEXT_DATA,
};
use mavlink::MavHeader;
use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::fence::{Breach, Zone};
use crate::geo::{GeoOrigin, GeoPoint};
use crate::log::{Event, LogRecord, StateSample};
use crate::mission::{item_from_float, MissionEvent, MissionServer, Peer};
use crate::params::Params;
use crate::personality::{FlightMode, Personality};
use crate::vehicle::{wrap_pi, QuadParams, Quadrotor, Setpoint};

pub use auto::AutoPhase;
pub use geofence::FenceAction;
pub use telemetry::{default_streams, StreamId};

/// Most pictures one IMAGE_START_CAPTURE with interval 0 takes.
pub const MAX_BURST: u32 = 10;
/// Shortest capture interval, s (simulated time).
pub const MIN_CAPTURE_INTERVAL_S: f64 = 0.1;
/// Highest cruise speed DO_CHANGE_SPEED / parameters can set, m/s.
pub const MAX_CRUISE_M_S: f64 = 20.0;

/// Configuration of a simulated vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Firmware personality.
    pub personality: Personality,
    /// Our MAVLink system id.
    pub sysid: u8,
    /// Our MAVLink component id.
    pub compid: u8,
    /// Seed of every random choice (sensor noise).
    pub seed: u64,
    /// Home (and local NED origin), on the ground.
    pub home: GeoPoint,
    /// Simulated seconds per link (wall) second; ≥ 1 speeds the vehicle up.
    pub speedup: f64,
    /// Simulated seconds until GPS fix / EKF settle make the vehicle armable.
    pub prearm_settle_s: f64,
    /// Items per store (mission, fence, rally).
    pub mission_capacity: usize,
    /// Mission upload re-request timeout, link (wall) seconds (protocol default 1.5).
    pub mission_retry_timeout_s: f64,
    /// Physics and control rate, Hz (≥ 200).
    pub physics_hz: f64,
    /// Flight-log state sample rate, Hz (0 = no state samples).
    pub log_rate_hz: f64,
    /// Return altitude above home for RTL, m.
    pub rtl_alt_m: f64,
    /// Default horizontal cruise speed in missions, m/s.
    pub cruise_speed_m_s: f64,
    /// Quadrotor parameters.
    pub quad: QuadParams,
    /// Constant wind (air velocity), NED m/s.
    pub wind_ned_m_s: Vector3<f64>,
    /// Gust standard deviation (horizontal; half of it vertical), m/s; 0 = no gusts.
    pub gust_m_s: f64,
    /// Position-estimate error standard deviation (horizontal; 1.5× vertical), m; 0 = perfect.
    pub gps_noise_m: f64,
}

impl SimConfig {
    /// Defaults for a personality: home at the University of Washington, 1× speed.
    pub fn new(personality: Personality) -> Self {
        Self {
            personality,
            sysid: 1,
            compid: 1,
            seed: 0,
            home: GeoPoint {
                lat_deg: 47.655_000,
                lon_deg: -122.308_000,
                alt_m: 30.0,
            },
            speedup: 1.0,
            prearm_settle_s: 5.0,
            mission_capacity: 1000,
            mission_retry_timeout_s: crate::mission::RETRY_TIMEOUT_S,
            physics_hz: 250.0,
            log_rate_hz: 50.0,
            rtl_alt_m: match personality {
                Personality::Px4 => 30.0,
                Personality::ArduPilot => 15.0,
            },
            // PX4 MPC_XY_CRUISE 5 m/s, ArduPilot WPNAV_SPEED 1000 cm/s (firmware defaults).
            cruise_speed_m_s: match personality {
                Personality::Px4 => 5.0,
                Personality::ArduPilot => 10.0,
            },
            quad: QuadParams::default(),
            wind_ned_m_s: Vector3::zeros(),
            gust_m_s: 0.0,
            gps_noise_m: 0.0,
        }
    }
}

/// One recorded image capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// Image index (0-based, increasing).
    pub index: i32,
    /// Simulated time, s.
    pub t_s: f64,
    /// Camera position, NED m from home.
    pub pos_ned_m: Vector3<f64>,
    /// Camera position, geodetic.
    pub geo: GeoPoint,
    /// Camera orientation (boresight = body x of this frame), NED, scalar-first.
    pub cam_att: UnitQuaternion<f64>,
    /// Vehicle heading at capture, rad.
    pub vehicle_yaw_rad: f64,
    /// Gimbal pitch (negative = down), rad.
    pub gimbal_pitch_rad: f64,
    /// Camera heading in the world, rad.
    pub cam_yaw_rad: f64,
}

/// Gimbal state: pitch and yaw commanded by gimbal-manager or mount commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gimbal {
    /// Pitch, rad, negative = down.
    pub pitch_rad: f64,
    /// Yaw, rad: relative to the vehicle, or in the world when `yaw_lock`.
    pub yaw_rad: f64,
    /// Yaw is held in the earth frame.
    pub yaw_lock: bool,
}

/// An external setpoint (SET_POSITION_TARGET_*), already in local NED.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalSetpoint {
    /// Position per axis, NED m.
    pub pos: [Option<f64>; 3],
    /// Velocity per axis, NED m/s.
    pub vel: [Option<f64>; 3],
    /// Acceleration per axis, NED m/s².
    pub acc: [Option<f64>; 3],
    /// Heading, rad.
    pub yaw: Option<f64>,
    /// Heading rate, rad/s.
    pub yaw_rate: Option<f64>,
}

impl ExternalSetpoint {
    /// What a SET_POSITION_TARGET_* with type mask `m` asks for: each axis of
    /// `pos`, `vel`, `acc` (NED) and the yaw and yaw rate (`yaw`, rad and
    /// rad/s) that the mask does not ignore and that is finite.
    fn masked(
        m: PositionTargetTypemask,
        pos: Vector3<f64>,
        vel: Vector3<f64>,
        acc: Vector3<f64>,
        yaw: [f32; 2],
    ) -> Self {
        use PositionTargetTypemask as M;
        let pick = |v: Vector3<f64>, bits: [M; 3]| {
            [0, 1, 2].map(|i| (!m.contains(bits[i]) && v[i].is_finite()).then_some(v[i]))
        };
        let [yaw, yaw_rate] = yaw;
        Self {
            pos: pick(
                pos,
                [
                    M::POSITION_TARGET_TYPEMASK_X_IGNORE,
                    M::POSITION_TARGET_TYPEMASK_Y_IGNORE,
                    M::POSITION_TARGET_TYPEMASK_Z_IGNORE,
                ],
            ),
            vel: pick(
                vel,
                [
                    M::POSITION_TARGET_TYPEMASK_VX_IGNORE,
                    M::POSITION_TARGET_TYPEMASK_VY_IGNORE,
                    M::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
                ],
            ),
            acc: pick(
                acc,
                [
                    M::POSITION_TARGET_TYPEMASK_AX_IGNORE,
                    M::POSITION_TARGET_TYPEMASK_AY_IGNORE,
                    M::POSITION_TARGET_TYPEMASK_AZ_IGNORE,
                ],
            ),
            yaw: (!m.contains(M::POSITION_TARGET_TYPEMASK_YAW_IGNORE) && yaw.is_finite())
                .then_some(wrap_pi(yaw.into())),
            yaw_rate: (!m.contains(M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
                && yaw_rate.is_finite())
            .then_some(yaw_rate.into()),
        }
    }
}

#[derive(Debug, Clone)]
struct CachedAck {
    peer: Peer,
    sequence: u8,
    command: u32,
    params: [u32; 7],
    confirmation: u8,
    link_s: f64,
    reply: Vec<MavMessage>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RtlPhase {
    Climb,
    Return,
    Descend,
}

/// What guidance asks of the motors this step.
enum Guidance {
    Off,
    Idle,
    Track(Setpoint),
}

#[derive(Debug, Clone, Default)]
struct CaptureState {
    interval_s: f64,
    remaining: Option<u32>,
    next_s: f64,
    trigger_dist_m: f64,
    last_trigger_pos: Option<Vector3<f64>>,
}

/// The emulated vehicle.
pub struct Sim {
    cfg: SimConfig,
    origin: GeoOrigin,
    rng: ChaCha8Rng,
    time_s: f64,
    link_s: f64,
    quad: Quadrotor,
    mode: FlightMode,
    armed: bool,
    airborne: bool,
    ground_idle_s: f64,
    has_flown: bool,
    home_set: bool,
    missions: MissionServer,
    mission_seq: u16,
    mission_state: MissionState,
    auto: auto::AutoState,
    hold_pos: Vector3<f64>,
    hold_yaw: f64,
    takeoff_target: Option<Vector3<f64>>,
    land_xy: (f64, f64),
    rtl_phase: RtlPhase,
    rtl_climb: Vector3<f64>,
    external: Option<ExternalSetpoint>,
    external_rx: VecDeque<f64>,
    external_yaw: f64,
    gimbal: Gimbal,
    camera: CaptureState,
    captures: Vec<Capture>,
    cruise_speed_m_s: f64,
    streams: Vec<telemetry::Stream>,
    cached_ack: Option<CachedAck>,
    peer: Peer,
    outbox: Vec<MavMessage>,
    log: Vec<LogRecord>,
    next_log_s: f64,
    consumed_mah: f64,
    params: Params,
    fence_zones: Vec<Zone>,
    fence_breached: Option<Breach>,
    env_rng: ChaCha8Rng,
    gust_ned_m_s: Vector3<f64>,
    est_err_ned_m: Vector3<f64>,
    /// Set by a command handler when nothing on the firmware would answer (no COMMAND_ACK).
    no_ack: bool,
    /// PX4 gimbal manager primary control (sysid, compid); (0, 0) = nobody.
    gimbal_primary: Peer,
    /// PX4: last reached mission item, its repeats sent and when the next is due (link s).
    reached_repeat: Option<(u16, u32, f64)>,
}

impl Sim {
    /// A vehicle on the ground at home, disarmed, in the personality's boot mode.
    pub fn new(cfg: SimConfig) -> Self {
        let origin = GeoOrigin::new(cfg.home);
        let mut missions = MissionServer::new(cfg.personality, cfg.mission_capacity);
        missions.set_retry_timeout_s(cfg.mission_retry_timeout_s);
        missions.set_home(
            cfg.home.lat_deg_e7(),
            cfg.home.lon_deg_e7(),
            cfg.home.alt_m as f32,
        );
        Self {
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            origin,
            time_s: 0.0,
            link_s: 0.0,
            quad: Quadrotor::new(cfg.quad.clone()),
            mode: cfg.personality.boot_mode(),
            armed: false,
            airborne: false,
            ground_idle_s: 0.0,
            has_flown: false,
            home_set: false,
            missions,
            mission_seq: 0,
            mission_state: MissionState::MISSION_STATE_NO_MISSION,
            auto: auto::AutoState::default(),
            hold_pos: Vector3::zeros(),
            hold_yaw: 0.0,
            takeoff_target: None,
            land_xy: (0.0, 0.0),
            rtl_phase: RtlPhase::Climb,
            rtl_climb: Vector3::zeros(),
            external: None,
            external_rx: VecDeque::new(),
            external_yaw: 0.0,
            gimbal: Gimbal {
                pitch_rad: 0.0,
                yaw_rad: 0.0,
                yaw_lock: false,
            },
            camera: CaptureState::default(),
            captures: Vec::new(),
            cruise_speed_m_s: cfg.cruise_speed_m_s,
            streams: telemetry::streams_from_defaults(),
            cached_ack: None,
            peer: (255, 190),
            outbox: Vec::new(),
            log: Vec::new(),
            next_log_s: 0.0,
            consumed_mah: 0.0,
            params: Params::new(cfg.personality, cfg.cruise_speed_m_s, cfg.rtl_alt_m),
            fence_zones: Vec::new(),
            fence_breached: None,
            env_rng: ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x5749_4e44_0000_0000),
            gust_ned_m_s: Vector3::zeros(),
            est_err_ned_m: Vector3::zeros(),
            no_ack: false,
            gimbal_primary: (0, 0),
            reached_repeat: None,
            cfg,
        }
    }

    // ----- accessors ------------------------------------------------------------------

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }
    /// Simulated time since boot, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }
    /// Link (wall) time since boot, s.
    pub fn link_s(&self) -> f64 {
        self.link_s
    }
    /// Current flight mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }
    /// Whether the motors are armed.
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// Whether the vehicle is in the air (left the ground and has not landed since).
    pub fn airborne(&self) -> bool {
        self.airborne
    }
    /// Whether GPS fix and estimator have settled (home is set, arming possible).
    pub fn prearm_ok(&self) -> bool {
        self.home_set
    }
    /// The quadrotor (state, parameters).
    pub fn quad(&self) -> &Quadrotor {
        &self.quad
    }
    /// The geodetic origin (home).
    pub fn origin(&self) -> &GeoOrigin {
        &self.origin
    }
    /// The mission stores.
    pub fn missions(&self) -> &MissionServer {
        &self.missions
    }
    /// Current mission sequence number.
    pub fn mission_seq(&self) -> u16 {
        self.mission_seq
    }
    /// Mission progress.
    pub fn mission_state(&self) -> MissionState {
        self.mission_state
    }
    /// Images captured so far.
    pub fn captures(&self) -> &[Capture] {
        &self.captures
    }
    /// Gimbal state.
    pub fn gimbal(&self) -> Gimbal {
        self.gimbal
    }
    /// Current cruise speed, m/s.
    pub fn cruise_speed_m_s(&self) -> f64 {
        self.cruise_speed_m_s
    }
    /// The parameter table.
    pub fn params(&self) -> &Params {
        &self.params
    }
    /// The compiled fence zones (local NE m).
    pub fn fence_zones(&self) -> &[Zone] {
        &self.fence_zones
    }
    /// The fence breach in progress, if any.
    pub fn fence_breach(&self) -> Option<Breach> {
        self.fence_breached
    }
    /// Takes the accumulated log records.
    pub fn drain_log(&mut self) -> Vec<LogRecord> {
        std::mem::take(&mut self.log)
    }

    // ----- events ------------------------------------------------------------------------

    fn event(&mut self, kind: &'static str, detail: String) {
        self.log.push(LogRecord::Event(Event {
            t_s: self.time_s,
            kind,
            detail,
        }));
    }

    fn statustext(&mut self, severity: MavSeverity, text: &str) {
        // STATUSTEXT carries 50 bytes; cut at a character boundary (names echoed from the
        // GCS may hold any UTF-8, found by the receive-path property tests).
        let mut cut = text.len().min(50);
        while !text.is_char_boundary(cut) {
            cut -= 1;
        }
        let t = text[..cut].to_string();
        self.event("statustext", t.clone());
        self.outbox.push(MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity,
            text: t.as_str().into(),
            id: 0,
            chunk_seq: 0,
        }));
    }

    fn set_mission_seq(&mut self, seq: u16) {
        if seq != self.mission_seq {
            self.mission_seq = seq;
            self.event("mission_current", seq.to_string());
        }
        self.outbox.push(self.mission_current_msg());
    }

    fn item_reached(&mut self, seq: u16) {
        self.event("item_reached", seq.to_string());
        self.outbox.push(MavMessage::MISSION_ITEM_REACHED(
            MISSION_ITEM_REACHED_DATA { seq },
        ));
        if self.cfg.personality == Personality::Px4 {
            // PX4's mission manager repeats the last reached item at 1 Hz, 10 times.
            self.reached_repeat = Some((seq, 0, self.link_s + 1.0));
        }
    }

    fn repeat_item_reached(&mut self) {
        if let Some((seq, n, due)) = self.reached_repeat {
            if self.link_s + 1e-9 >= due {
                self.outbox.push(MavMessage::MISSION_ITEM_REACHED(
                    MISSION_ITEM_REACHED_DATA { seq },
                ));
                self.reached_repeat = (n + 1 < 10).then_some((seq, n + 1, due + 1.0));
            }
        }
    }

    // ----- mode machine -------------------------------------------------------------------

    /// The position the autopilot believes (truth + estimate error), NED m.
    fn pos(&self) -> Vector3<f64> {
        self.position_estimate_ned_m()
    }
    fn yaw(&self) -> f64 {
        self.quad.state.yaw_rad()
    }

    /// Whether the PX4 offboard setpoint stream is alive (≥ 2 Hz over the last second).
    fn external_stream_ok(&self) -> bool {
        let recent = self
            .external_rx
            .iter()
            .filter(|&&t| self.link_s - t <= 1.0)
            .count();
        recent >= 2
            && self
                .external_rx
                .back()
                .is_some_and(|&t| self.link_s - t <= 0.5)
    }

    /// Checks whether `mode` may be entered now; on refusal returns the STATUSTEXT.
    fn mode_allowed(&self, mode: FlightMode) -> Result<(), &'static str> {
        let needs_position = !matches!(
            mode,
            FlightMode::Manual | FlightMode::AltHold | FlightMode::Land
        );
        if needs_position && !self.home_set {
            return Err("Mode denied: no position estimate yet");
        }
        match mode {
            FlightMode::Mission => {
                let n = self.missions.mission().len();
                let usable = match self.cfg.personality {
                    Personality::Px4 => n > 0,
                    Personality::ArduPilot => n > 1,
                };
                if !usable {
                    return Err("Mode denied: no mission uploaded");
                }
            }
            FlightMode::Guided
                if self.cfg.personality == Personality::Px4 && !self.external_stream_ok() =>
            {
                return Err("Offboard denied: no setpoint stream (>=2 Hz)");
            }
            _ => {}
        }
        Ok(())
    }

    /// Switches mode (no checks), initialising the new mode's targets.
    fn enter_mode(&mut self, mode: FlightMode) {
        let p = self.pos();
        let yaw = self.yaw();
        match mode {
            FlightMode::Manual | FlightMode::AltHold | FlightMode::PosHold | FlightMode::Hold => {
                self.hold_pos = p;
                self.hold_yaw = yaw;
            }
            FlightMode::Land => self.land_xy = (p.x, p.y),
            FlightMode::Rtl => self.rtl_start(),
            FlightMode::Mission => self.auto_enter(),
            FlightMode::Guided => {
                self.hold_pos = p;
                self.hold_yaw = yaw;
                self.external_yaw = yaw;
                if self.cfg.personality == Personality::ArduPilot {
                    self.external = None;
                }
            }
            FlightMode::Takeoff => {
                if self.takeoff_target.is_none() {
                    let alt = self.default_takeoff_alt_m();
                    self.takeoff_target = Some(Vector3::new(p.x, p.y, p.z.min(-alt)));
                }
            }
        }
        if mode != FlightMode::Takeoff
            && !(mode == FlightMode::Guided && self.cfg.personality == Personality::ArduPilot)
        {
            self.takeoff_target = None;
        }
        if mode != self.mode {
            let name = mode.name(self.cfg.personality);
            self.event(
                "mode",
                format!("{} -> {}", self.mode.name(self.cfg.personality), name),
            );
            self.mode = mode;
        }
    }

    /// Requests a mode change as a GCS would; returns the refusal text if refused.
    pub fn request_mode(&mut self, mode: FlightMode) -> Result<(), &'static str> {
        if mode == self.mode {
            return Ok(());
        }
        if let Err(e) = self.mode_allowed(mode) {
            self.statustext(MavSeverity::MAV_SEVERITY_WARNING, e);
            return Err(e);
        }
        self.enter_mode(mode);
        Ok(())
    }

    fn arm(&mut self) {
        self.armed = true;
        self.ground_idle_s = 0.0;
        self.has_flown = false;
        self.quad.reset_controller();
        let p = self.pos();
        self.hold_pos = p;
        self.hold_yaw = self.yaw();
        self.event("arm", String::new());
        self.statustext(MavSeverity::MAV_SEVERITY_INFO, "Armed");
    }

    fn disarm(&mut self, why: &str) {
        self.armed = false;
        self.takeoff_target = None;
        self.camera.interval_s = 0.0;
        self.event("disarm", why.to_string());
        self.statustext(MavSeverity::MAV_SEVERITY_INFO, &format!("Disarmed ({why})"));
    }

    // ----- stepping ------------------------------------------------------------------------

    /// Advances simulated time by `dt_s` (sub-stepped at the physics rate); returns the
    /// messages the vehicle sends meanwhile (telemetry streams, re-requests, notifications).
    pub fn step(&mut self, dt_s: f64) -> Vec<MavMessage> {
        if dt_s > 0.0 && dt_s.is_finite() {
            let h_max = 1.0 / self.cfg.physics_hz.max(200.0);
            let n = (dt_s / h_max).ceil().max(1.0) as usize;
            let h = dt_s / n as f64;
            for _ in 0..n {
                self.substep(h);
            }
        }
        let (msgs, ev) = self.missions.tick(self.link_s);
        self.outbox.extend(msgs);
        if let Some(ev) = ev {
            self.on_mission_event(ev);
        }
        self.repeat_item_reached();
        self.run_streams();
        std::mem::take(&mut self.outbox)
    }

    fn substep(&mut self, h: f64) {
        self.time_s += h;
        self.link_s += h / self.cfg.speedup.max(1e-6);
        if !self.home_set && self.time_s >= self.cfg.prearm_settle_s {
            self.home_set = true;
            self.event("home", "GPS 3D fix; EKF settled; home set".into());
            self.statustext(MavSeverity::MAV_SEVERITY_INFO, "Home position set");
            self.outbox.push(self.home_position_msg());
        }
        self.check_offboard_loss();
        self.step_environment(h);
        let g = if self.armed {
            self.guidance(h)
        } else {
            Guidance::Off
        };
        match g {
            Guidance::Off => self.quad.step_disarmed(h),
            Guidance::Idle => {
                if self.quad.on_ground() {
                    self.quad.step_disarmed(h);
                } else {
                    // Idle requested in the air (should not happen): hold instead.
                    let sp = Setpoint::hold(self.hold_pos, self.hold_yaw);
                    self.quad.step(&sp, h);
                }
            }
            Guidance::Track(sp) => self.quad.step(&sp, h),
        }
        let on_ground = self.quad.on_ground();
        let true_z = self.true_pos_ned_m().z;
        if !self.airborne && !on_ground && true_z < -0.3 {
            self.airborne = true;
            self.has_flown = true;
            self.event("takeoff", format!("{:.1}", -true_z));
        }
        if self.airborne && on_ground {
            self.airborne = false;
            self.event("landed", String::new());
            self.statustext(MavSeverity::MAV_SEVERITY_INFO, "Landing detected");
        }
        // Auto-disarm: 2 s after landing, 10 s after arming without taking off.
        if self.armed && on_ground && !self.airborne {
            self.ground_idle_s += h;
            let limit = if self.has_flown { 2.0 } else { 10.0 };
            if self.ground_idle_s >= limit && self.idle_wanted() {
                self.disarm("auto disarm on ground");
            }
        } else {
            self.ground_idle_s = 0.0;
        }
        if self.armed {
            self.consumed_mah += self.quad.thrust_n * 0.9 * h / 3.6; // ≈ 11 A at hover.
        }
        self.check_fence();
        self.run_camera();
        if self.cfg.log_rate_hz > 0.0 && self.time_s >= self.next_log_s {
            self.next_log_s += 1.0 / self.cfg.log_rate_hz;
            self.log_state();
        }
    }

    /// Whether guidance is content to sit on the ground (so auto-disarm may run).
    fn idle_wanted(&self) -> bool {
        match self.mode {
            FlightMode::Takeoff => false,
            FlightMode::Guided => {
                self.takeoff_target.is_none()
                    && !self
                        .external
                        .as_ref()
                        .is_some_and(|e| e.pos[2].is_some_and(|z| z < -0.3))
            }
            FlightMode::Mission => self.auto.idle_on_ground,
            _ => true,
        }
    }

    fn log_state(&mut self) {
        let s = &self.quad.state;
        let (r, p, y) = s.euler_rad();
        let g = self.origin.to_geo(&s.pos_ned_m);
        self.log.push(LogRecord::State(StateSample {
            t_s: self.time_s,
            mode: self.mode.name(self.cfg.personality),
            armed: self.armed,
            pos_ned_m: [s.pos_ned_m.x, s.pos_ned_m.y, s.pos_ned_m.z],
            vel_ned_m_s: [s.vel_ned_m_s.x, s.vel_ned_m_s.y, s.vel_ned_m_s.z],
            rpy_rad: [r, p, y],
            thrust_n: self.quad.thrust_n,
            lat_deg: g.lat_deg,
            lon_deg: g.lon_deg,
            alt_m: g.alt_m,
            mission_seq: self.mission_seq,
        }));
    }

    fn check_offboard_loss(&mut self) {
        if self.mode != FlightMode::Guided {
            return;
        }
        let last = self.external_rx.back().copied();
        let timeout_s = self.external_timeout_s();
        let stale = last.is_none_or(|t| self.link_s - t > timeout_s);
        match self.cfg.personality {
            Personality::Px4 if stale => {
                self.statustext(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "Failsafe: offboard signal lost, holding",
                );
                self.enter_mode(FlightMode::Hold);
            }
            Personality::ArduPilot => {
                // GUIDED velocity commands time out after 3 s: stop and hold.
                let vel_only = self
                    .external
                    .as_ref()
                    .is_some_and(|e| e.pos.iter().all(Option::is_none));
                if vel_only && last.is_some_and(|t| self.link_s - t > timeout_s) {
                    self.external = None;
                    self.hold_pos = self.pos();
                    self.hold_yaw = self.yaw();
                }
            }
            _ => {}
        }
    }

    fn climb_setpoint(&self, target: Vector3<f64>, yaw: f64) -> Setpoint {
        let mut sp = Setpoint::hold(target, yaw);
        sp.max_climb_m_s = 2.5;
        sp.max_speed_h_m_s = self.cruise_speed_m_s;
        sp
    }

    /// Descend at the landing speed above `xy`.
    fn land_setpoint(&self, xy: (f64, f64), yaw: f64) -> Setpoint {
        let alt = -self.pos().z;
        let speed = if alt > 10.0 { 1.5 } else { 0.7 };
        let mut sp = Setpoint::hold(Vector3::new(xy.0, xy.1, 0.0), yaw);
        sp.pos_ned_m[2] = None;
        sp.vel_ned_m_s[2] = Some(speed);
        sp.max_descent_m_s = speed;
        sp
    }

    fn guidance(&mut self, h: f64) -> Guidance {
        let p = self.pos();
        let yaw = self.yaw();
        match self.mode {
            FlightMode::Manual | FlightMode::AltHold | FlightMode::PosHold | FlightMode::Hold => {
                if !self.airborne {
                    Guidance::Idle
                } else {
                    Guidance::Track(Setpoint::hold(self.hold_pos, self.hold_yaw))
                }
            }
            FlightMode::Takeoff => self.takeoff_guidance(yaw),
            FlightMode::Land => {
                if !self.airborne && (self.has_flown || self.quad.on_ground()) {
                    Guidance::Idle
                } else {
                    Guidance::Track(self.land_setpoint(self.land_xy, self.hold_yaw))
                }
            }
            FlightMode::Rtl => self.rtl_guidance(),
            FlightMode::Mission => self.auto_guidance(h),
            FlightMode::Guided => {
                if self.takeoff_target.is_some() {
                    return self.takeoff_guidance(yaw);
                }
                let Some(e) = self.external.clone() else {
                    if !self.airborne {
                        return Guidance::Idle;
                    }
                    return Guidance::Track(Setpoint::hold(self.hold_pos, self.hold_yaw));
                };
                if let Some(y) = e.yaw {
                    self.external_yaw = y;
                } else if let Some(r) = e.yaw_rate {
                    self.external_yaw = wrap_pi(self.external_yaw + r * h);
                }
                let mut sp = Setpoint::hold(p, self.external_yaw);
                sp.pos_ned_m = e.pos;
                sp.vel_ned_m_s = e.vel;
                sp.acc_ned_m_s2 = e.acc;
                sp.max_speed_h_m_s = 12.0;
                if !self.airborne
                    && e.pos[2].is_none_or(|z| z > -0.3)
                    && e.vel[2].is_none_or(|v| v >= 0.0)
                {
                    return Guidance::Idle;
                }
                Guidance::Track(sp)
            }
        }
    }

    fn takeoff_guidance(&mut self, yaw: f64) -> Guidance {
        let Some(t) = self.takeoff_target else {
            return Guidance::Idle;
        };
        if (self.pos().z - t.z).abs() < 0.3 {
            self.takeoff_target = None;
            self.statustext(MavSeverity::MAV_SEVERITY_INFO, "Takeoff complete");
            if self.cfg.personality == Personality::Px4 {
                self.enter_mode(FlightMode::Hold);
            }
            self.hold_pos = t;
            self.hold_yaw = yaw;
            match self.cfg.personality {
                Personality::Px4 => {}
                Personality::ArduPilot => {
                    self.external = Some(ExternalSetpoint {
                        pos: [Some(t.x), Some(t.y), Some(t.z)],
                        vel: [None; 3],
                        acc: [None; 3],
                        yaw: Some(yaw),
                        yaw_rate: None,
                    });
                }
            }
        }
        Guidance::Track(self.climb_setpoint(t, yaw))
    }

    /// RTL entry: climb in place to max(RTL altitude, current altitude), fly home, land.
    fn rtl_start(&mut self) {
        let p = self.pos();
        self.rtl_phase = RtlPhase::Climb;
        self.rtl_climb = Vector3::new(p.x, p.y, -(self.rtl_alt_m().max(-p.z)));
    }

    fn rtl_guidance(&mut self) -> Guidance {
        let p = self.pos();
        let yaw = self.yaw();
        loop {
            match self.rtl_phase {
                RtlPhase::Climb => {
                    if !self.airborne && self.has_flown {
                        return Guidance::Idle;
                    }
                    let target = self.rtl_climb;
                    if p.z <= target.z + 0.5 {
                        self.rtl_phase = RtlPhase::Return;
                        self.hold_pos = Vector3::new(0.0, 0.0, target.z);
                        continue;
                    }
                    return Guidance::Track(Setpoint::hold(target, yaw));
                }
                RtlPhase::Return => {
                    let d = (p.x * p.x + p.y * p.y).sqrt();
                    if d < 1.0 {
                        self.rtl_phase = RtlPhase::Descend;
                        self.hold_yaw = yaw;
                        continue;
                    }
                    let heading = p.y.atan2(p.x) + std::f64::consts::PI;
                    let mut sp = Setpoint::hold(self.hold_pos, heading);
                    sp.max_speed_h_m_s = self.cruise_speed_m_s;
                    return Guidance::Track(sp);
                }
                RtlPhase::Descend => {
                    if !self.airborne {
                        return Guidance::Idle;
                    }
                    return Guidance::Track(self.land_setpoint((0.0, 0.0), self.hold_yaw));
                }
            }
        }
    }

    // ----- camera ----------------------------------------------------------------------------

    fn camera_attitude(&self) -> (UnitQuaternion<f64>, f64) {
        let vy = self.yaw();
        let cam_yaw = if self.gimbal.yaw_lock {
            self.gimbal.yaw_rad
        } else {
            wrap_pi(vy + self.gimbal.yaw_rad)
        };
        (
            UnitQuaternion::from_euler_angles(0.0, self.gimbal.pitch_rad, cam_yaw),
            cam_yaw,
        )
    }

    /// Takes one picture now: records the camera pose and announces CAMERA_IMAGE_CAPTURED.
    fn capture(&mut self) {
        let (q, cam_yaw) = self.camera_attitude();
        // Where the picture was really taken (not where the estimator thinks).
        let p = self.true_pos_ned_m();
        let c = Capture {
            index: self.captures.len() as i32,
            t_s: self.time_s,
            pos_ned_m: p,
            geo: self.origin.to_geo(&p),
            cam_att: q,
            vehicle_yaw_rad: self.yaw(),
            gimbal_pitch_rad: self.gimbal.pitch_rad,
            cam_yaw_rad: cam_yaw,
        };
        self.event(
            "capture",
            format!(
                "{} n={:.2} e={:.2} d={:.2} cam_yaw_deg={:.1} pitch_deg={:.1}",
                c.index,
                p.x,
                p.y,
                p.z,
                cam_yaw.to_degrees(),
                c.gimbal_pitch_rad.to_degrees()
            ),
        );
        match self.cfg.personality {
            Personality::Px4 => {
                // camera_trigger: CAMERA_TRIGGER, then the capture feedback.
                self.outbox.push(MavMessage::CAMERA_TRIGGER(
                    mavlink::dialects::ardupilotmega::CAMERA_TRIGGER_DATA {
                        time_usec: (c.t_s * 1e6) as u64,
                        seq: c.index as u32,
                    },
                ));
                let msg = self.image_captured_msg(&c);
                self.outbox.push(msg);
            }
            Personality::ArduPilot => {
                // AP_Camera sends CAMERA_FEEDBACK (image index from 1, the vehicle's
                // attitude, not the camera's) and never CAMERA_IMAGE_CAPTURED.
                let (r, pt, y) = self.quad.state.euler_rad();
                let img_idx = (c.index + 1).clamp(0, i32::from(u16::MAX)) as u16;
                self.event(
                    "camera_feedback",
                    format!(
                        "img_idx={} lat={} lon={} alt_msl={:.2} alt_rel={:.2} roll={:.1} pitch={:.1} yaw={:.1}",
                        img_idx,
                        c.geo.lat_deg_e7(),
                        c.geo.lon_deg_e7(),
                        c.geo.alt_m,
                        -c.pos_ned_m.z,
                        r.to_degrees(),
                        pt.to_degrees(),
                        y.to_degrees()
                    ),
                );
                self.outbox.push(MavMessage::CAMERA_FEEDBACK(
                    mavlink::dialects::ardupilotmega::CAMERA_FEEDBACK_DATA {
                        time_usec: (c.t_s * 1e6) as u64,
                        lat: c.geo.lat_deg_e7(),
                        lng: c.geo.lon_deg_e7(),
                        alt_msl: c.geo.alt_m as f32,
                        alt_rel: (-c.pos_ned_m.z) as f32,
                        roll: r.to_degrees() as f32,
                        pitch: pt.to_degrees() as f32,
                        yaw: y.to_degrees() as f32,
                        foc_len: 0.0,
                        img_idx,
                        target_system: 0,
                        cam_idx: 0,
                        flags: mavlink::dialects::ardupilotmega::CameraFeedbackFlags::CAMERA_FEEDBACK_PHOTO,
                        completed_captures: img_idx,
                    },
                ));
            }
        }
        self.captures.push(c);
    }

    fn run_camera(&mut self) {
        if self.camera.interval_s > 0.0 && self.time_s >= self.camera.next_s {
            self.capture();
            self.camera.next_s += self.camera.interval_s;
            if let Some(r) = &mut self.camera.remaining {
                *r = r.saturating_sub(1);
                if *r == 0 {
                    self.camera.interval_s = 0.0;
                    self.camera.remaining = None;
                }
            }
        }
        if self.camera.trigger_dist_m > 0.0 {
            let p = self.pos();
            let last = *self.camera.last_trigger_pos.get_or_insert(p);
            if (p - last).norm() >= self.camera.trigger_dist_m {
                self.camera.last_trigger_pos = Some(p);
                self.capture();
            }
        }
    }

    /// IMAGE_START_CAPTURE semantics: `interval_s` 0 → `count` (≥1) pictures now; else a
    /// picture every `interval_s` (simulated time), `count` 0 = until stopped.
    fn start_capture(&mut self, interval_s: f64, count: u32) {
        if !interval_s.is_finite() {
            return;
        }
        if interval_s <= 0.0 {
            // A burst; bounded so that a bogus count cannot exhaust memory.
            for _ in 0..count.clamp(1, MAX_BURST) {
                self.capture();
            }
            return;
        }
        self.camera.interval_s = interval_s.max(MIN_CAPTURE_INTERVAL_S);
        self.camera.remaining = (count > 0).then_some(count);
        self.camera.next_s = self.time_s;
        self.run_camera();
    }

    fn set_gimbal(&mut self, pitch_deg: f64, yaw_deg: f64, yaw_lock: bool) {
        if pitch_deg.is_finite() {
            self.gimbal.pitch_rad = pitch_deg.clamp(-90.0, 30.0).to_radians();
        }
        if yaw_deg.is_finite() {
            self.gimbal.yaw_rad = wrap_pi(yaw_deg.to_radians());
        }
        self.gimbal.yaw_lock = yaw_lock;
        self.event(
            "gimbal",
            format!(
                "pitch_deg={:.1} yaw_deg={:.1} lock={}",
                self.gimbal.pitch_rad.to_degrees(),
                self.gimbal.yaw_rad.to_degrees(),
                yaw_lock
            ),
        );
    }

    // ----- incoming messages -------------------------------------------------------------

    fn on_mission_event(&mut self, ev: MissionEvent) {
        match ev {
            MissionEvent::Replaced(t) => {
                self.event(
                    "upload",
                    format!(
                        "{t:?} accepted ({} items)",
                        self.missions.store(t).items.len()
                    ),
                );
                if t == MavMissionType::MAV_MISSION_TYPE_MISSION {
                    self.mission_reset();
                }
                if t == MavMissionType::MAV_MISSION_TYPE_FENCE {
                    self.fence_reload();
                }
            }
            MissionEvent::Cleared(t) => {
                self.event("upload", format!("{t:?} cleared"));
                if matches!(
                    t,
                    MavMissionType::MAV_MISSION_TYPE_MISSION | MavMissionType::MAV_MISSION_TYPE_ALL
                ) {
                    self.mission_reset();
                }
                if matches!(
                    t,
                    MavMissionType::MAV_MISSION_TYPE_FENCE | MavMissionType::MAV_MISSION_TYPE_ALL
                ) {
                    self.fence_reload();
                }
            }
            MissionEvent::UploadFailed(t, r) => {
                self.event("upload", format!("{t:?} failed: {r:?}; old list kept"));
            }
        }
    }

    /// Answers one incoming message; returns the vehicle's replies.
    pub fn handle(&mut self, msg: &MavMessage, header: &MavHeader) -> Vec<MavMessage> {
        use mavlink::Message;
        if let Some(ts) = msg.target_system_id() {
            if ts != 0 && ts != self.cfg.sysid {
                return std::mem::take(&mut self.outbox);
            }
        }
        let peer: Peer = (header.system_id.min(255) as u8, header.component_id);
        self.peer = peer;
        let now = self.link_s;
        let mut out = Vec::new();
        match msg {
            MavMessage::MISSION_COUNT(d) => {
                let (m, ev) = self.missions.on_count(d, peer, now);
                out.extend(m);
                if let Some(ev) = ev {
                    self.on_mission_event(ev);
                }
            }
            MavMessage::MISSION_ITEM_INT(d) => {
                let (m, ev) = self.missions.on_item(d, peer, now);
                out.extend(m);
                if let Some(ev) = ev {
                    self.on_mission_event(ev);
                }
            }
            MavMessage::MISSION_ITEM(d) => {
                let (m, ev) = self.missions.on_item(&item_from_float(d), peer, now);
                out.extend(m);
                if let Some(ev) = ev {
                    self.on_mission_event(ev);
                }
            }
            MavMessage::MISSION_ACK(d) => {
                if let Some(ev) = self.missions.on_ack(d, peer) {
                    self.on_mission_event(ev);
                }
            }
            MavMessage::MISSION_REQUEST_LIST(d) => {
                out.extend(self.missions.on_request_list(d.mission_type, peer));
            }
            MavMessage::MISSION_REQUEST_INT(d) => {
                out.extend(self.missions.on_request(d.mission_type, d.seq, true, peer));
            }
            MavMessage::MISSION_REQUEST(d) => {
                out.extend(self.missions.on_request(d.mission_type, d.seq, false, peer));
            }
            MavMessage::MISSION_CLEAR_ALL(d) => {
                let (m, ev) = self.missions.on_clear_all(d.mission_type, peer);
                out.extend(m);
                self.on_mission_event(ev);
            }
            MavMessage::MISSION_SET_CURRENT(d) => {
                let ok = self.set_current_item(d.seq).is_ok();
                if !ok {
                    self.statustext(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Invalid mission sequence",
                    );
                }
            }
            MavMessage::COMMAND_LONG(d) => {
                let params = [
                    d.param1, d.param2, d.param3, d.param4, d.param5, d.param6, d.param7,
                ];
                out.extend(self.on_command(
                    d.command,
                    params,
                    None,
                    (d.confirmation, header.sequence),
                    peer,
                ));
            }
            MavMessage::COMMAND_INT(d) => {
                let params = [
                    d.param1, d.param2, d.param3, d.param4, d.x as f32, d.y as f32, d.z,
                ];
                out.extend(self.on_command(d.command, params, Some(d), (0, header.sequence), peer));
            }
            MavMessage::SET_MODE(d) => {
                if let Some(m) = self.cfg.personality.decode_custom_mode(d.custom_mode) {
                    let _ = self.request_mode(m);
                }
            }
            MavMessage::PARAM_REQUEST_LIST(_) => out.extend(self.on_param_request_list()),
            MavMessage::PARAM_REQUEST_READ(d) => out.extend(self.on_param_request_read(d)),
            MavMessage::PARAM_SET(d) => out.extend(self.on_param_set(d)),
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => self.on_local_target(d),
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(d) => self.on_global_target(d),
            MavMessage::GIMBAL_MANAGER_SET_PITCHYAW(d) => {
                // PX4: only from the primary controller (others are ignored, no answer).
                let allowed = self.gimbal_enabled()
                    && (self.cfg.personality == Personality::ArduPilot
                        || self.gimbal_primary == peer);
                if allowed {
                    use mavlink::dialects::ardupilotmega::GimbalManagerFlags as G;
                    let lock = d.flags.contains(G::GIMBAL_MANAGER_FLAGS_YAW_LOCK)
                        || d.flags.contains(G::GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME);
                    self.set_gimbal(
                        f64::from(d.pitch).to_degrees(),
                        f64::from(d.yaw).to_degrees(),
                        lock,
                    );
                } else {
                    self.event(
                        "gimbal",
                        format!(
                            "GIMBAL_MANAGER_SET_PITCHYAW from {}/{} ignored",
                            peer.0, peer.1
                        ),
                    );
                }
            }
            _ => {}
        }
        out.extend(std::mem::take(&mut self.outbox));
        out
    }

    fn record_external(&mut self, e: ExternalSetpoint) {
        self.external_rx.push_back(self.link_s);
        while self.external_rx.len() > 16 {
            self.external_rx.pop_front();
        }
        let accept = match self.cfg.personality {
            // PX4 buffers setpoints even outside OFFBOARD (needed before switching).
            Personality::Px4 => true,
            Personality::ArduPilot => self.mode == FlightMode::Guided && self.armed,
        };
        if accept && self.cfg.personality == Personality::ArduPilot && !self.airborne {
            // Copter GUIDED on the ground: a target cancels a take-off in progress, and
            // while landed the vehicle ignores it (it sits and auto-disarms).
            if self.takeoff_target.take().is_some() {
                self.event("guided", "take-off cancelled by a position target".into());
            } else {
                self.event("guided", "target ignored: landed".into());
            }
            return;
        }
        if accept {
            self.external = Some(e);
            if self.mode == FlightMode::Guided {
                self.takeoff_target = None;
            }
        }
    }

    fn on_local_target(
        &mut self,
        d: &mavlink::dialects::ardupilotmega::SET_POSITION_TARGET_LOCAL_NED_DATA,
    ) {
        use mavlink::dialects::ardupilotmega::{MavFrame, PositionTargetTypemask as M};
        let m = d.type_mask;
        let p = self.pos();
        let yaw = self.yaw();
        if self.cfg.personality == Personality::Px4
            && !matches!(
                d.coordinate_frame,
                MavFrame::MAV_FRAME_LOCAL_NED | MavFrame::MAV_FRAME_BODY_NED
            )
        {
            let text = format!(
                "SET_POSITION_TARGET_LOCAL_NED coordinate frame {} unsupported",
                d.coordinate_frame as u8
            );
            self.statustext(MavSeverity::MAV_SEVERITY_CRITICAL, &text);
            return;
        }
        let px4_body = self.cfg.personality == Personality::Px4
            && d.coordinate_frame == MavFrame::MAV_FRAME_BODY_NED;
        let (offset, rotate) = match d.coordinate_frame {
            MavFrame::MAV_FRAME_LOCAL_NED => (Vector3::zeros(), 0.0),
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED => (p, 0.0),
            MavFrame::MAV_FRAME_BODY_NED => (Vector3::zeros(), yaw),
            MavFrame::MAV_FRAME_BODY_OFFSET_NED | MavFrame::MAV_FRAME_BODY_FRD => (p, yaw),
            _ => return,
        };
        let rot = |v: Vector3<f64>| {
            let (s, c) = rotate.sin_cos();
            Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
        };
        let pos = rot(Vector3::new(d.x.into(), d.y.into(), d.z.into())) + offset;
        let vel = rot(Vector3::new(d.vx.into(), d.vy.into(), d.vz.into()));
        let acc = rot(Vector3::new(d.afx.into(), d.afy.into(), d.afz.into()));
        let mut e = ExternalSetpoint::masked(m, pos, vel, acc, [d.yaw, d.yaw_rate]);
        if m.contains(M::POSITION_TARGET_TYPEMASK_FORCE_SET) {
            e.acc = [None; 3];
        }
        if px4_body {
            // PX4 BODY_NED: velocity / acceleration only, the position is ignored.
            e.pos = [None; 3];
        }
        self.record_external(e);
    }

    fn on_global_target(
        &mut self,
        d: &mavlink::dialects::ardupilotmega::SET_POSITION_TARGET_GLOBAL_INT_DATA,
    ) {
        use mavlink::dialects::ardupilotmega::MavFrame;
        let px4 = self.cfg.personality == Personality::Px4;
        let rel = match d.coordinate_frame {
            // PX4 takes only the _INT frames (terrain = home-relative on flat ground).
            MavFrame::MAV_FRAME_GLOBAL_INT => false,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            | MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT
                if px4 =>
            {
                true
            }
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => true,
            MavFrame::MAV_FRAME_GLOBAL if !px4 => false,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT if !px4 => true,
            f if px4 => {
                let text = format!(
                    "SET_POSITION_TARGET_GLOBAL_INT invalid coordinate frame {}",
                    f as u8
                );
                self.statustext(MavSeverity::MAV_SEVERITY_CRITICAL, &text);
                return;
            }
            _ => return,
        };
        let alt = f64::from(d.alt) + if rel { self.cfg.home.alt_m } else { 0.0 };
        let ned = self.origin.to_ned(&GeoPoint {
            lat_deg: f64::from(d.lat_int) * 1e-7,
            lon_deg: f64::from(d.lon_int) * 1e-7,
            alt_m: alt,
        });
        let m = d.type_mask;
        let vel = Vector3::new(d.vx.into(), d.vy.into(), d.vz.into());
        let acc = Vector3::new(d.afx.into(), d.afy.into(), d.afz.into());
        let e = ExternalSetpoint::masked(m, ned, vel, acc, [d.yaw, d.yaw_rate]);
        self.record_external(e);
    }
}

/// Wraps `msg` as the vehicle would send it: a MAVLink header with our ids.
pub fn vehicle_header(cfg: &SimConfig) -> MavHeader {
    MavHeader {
        system_id: u32::from(cfg.sysid),
        component_id: cfg.compid,
        sequence: 0,
    }
}

#[cfg(test)]
mod robust_tests;
#[cfg(test)]
pub(crate) mod test_support;
#[cfg(test)]
mod tests;
