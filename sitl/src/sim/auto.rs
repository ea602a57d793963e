//! AUTO / AUTO.MISSION: executes the stored mission item by item.
//!
//! Items run strictly in order. A NAV item holds the vehicle until it completes (position
//! reached within the acceptance radius, then the hold time); DO items between two NAV items
//! run the moment the preceding NAV item completes, in their order; ArduPilot's CONDITION_YAW
//! turns on the spot and completes when the heading is within 2°. Supported: NAV_TAKEOFF,
//! NAV_WAYPOINT (param1 hold s, param2 acceptance radius m, param4 yaw deg — PX4 only; NaN =
//! face the next waypoint), NAV_LOITER_TIME, NAV_LOITER_UNLIM, NAV_LAND, NAV_RETURN_TO_LAUNCH,
//! DO_CHANGE_SPEED, DO_GIMBAL_MANAGER_PITCHYAW, DO_MOUNT_CONTROL, IMAGE_START/STOP_CAPTURE,
//! DO_DIGICAM_CONTROL, DO_SET_CAM_TRIGG_DIST, CONDITION_YAW (ArduPilot).
//!
//! Pass-through waypoints (as PX4's and ArduPilot's waypoint navigation fly them, not as a
//! stop at each): a NAV_WAYPOINT with no hold whose next NAV item is another waypoint with
//! no CONDITION_YAW between them is flown with a velocity command toward it of
//! v = min(cruise, √(v_turn² + 2·a_brake·max(0, d − r_acc))), d the distance to go, so the
//! vehicle brakes only as much as the corner needs: v_turn = √(a_turn · R) with R = r_acc /
//! tan(α/2) the radius of the arc tangent to both legs at the acceptance radius (α the
//! deflection between the legs; straight on: cruise), a_turn = 2.5 m/s², a_brake = 2.5 m/s².
//! A waypoint with a hold, the last one, or one before a CONDITION_YAW is still stopped at.
use mavlink::dialects::ardupilotmega::{
    GimbalManagerFlags, MavCmd, MavSeverity, MissionState, MISSION_ITEM_INT_DATA,
};
use nalgebra::Vector3;

use super::{Guidance, Sim};
use crate::geo::GeoPoint;
use crate::mission::{is_global_frame, is_nav_command, is_relative_frame};
use crate::personality::{FlightMode, Personality};
use crate::vehicle::{wrap_pi, Setpoint};

/// Lateral acceleration allowed through a pass-through corner, m/s².
const PASS_TURN_M_S2: f64 = 2.5;
/// Braking toward a pass-through corner, m/s².
const PASS_BRAKE_M_S2: f64 = 2.5;

/// Phase of the current mission item.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AutoPhase {
    /// The item has not been started.
    #[default]
    Start,
    /// Flying to / performing the item.
    Active,
    /// Position reached; waiting out the hold time.
    Holding,
    /// The mission has no further items.
    Done,
}

#[derive(Debug, Clone, Default)]
pub(super) struct AutoState {
    pub phase: AutoPhase,
    pub target: Vector3<f64>,
    pub yaw: f64,
    pub hold_until_s: f64,
    pub accept_m: f64,
    /// ArduPilot: earliest completion of the current waypoint, s. AC_WPNav calls a
    /// waypoint reached when its own target, moving along the leg at the
    /// speed limit, has come within WPNAV_RADIUS — never at the instant the
    /// leg starts, even when the vehicle is already that close.
    pub leg_done_s: f64,
    /// Speed at which the current waypoint may be passed, m/s (0 = stop there).
    pub pass_m_s: f64,
    pub descending: bool,
    pub idle_on_ground: bool,
    /// ArduPilot: the DO / condition items of the current leg not yet run (run beside the
    /// NAV item; dropped when it completes).
    pub do_queue: std::collections::VecDeque<u16>,
    /// ArduPilot: the front of `do_queue` has been started (CONDITION_YAW / _DELAY wait).
    pub do_started: bool,
    /// ArduPilot: end of a CONDITION_DELAY, simulated s.
    pub do_until_s: f64,
    /// ArduPilot: heading held by CONDITION_YAW until the next NAV item starts (slewing
    /// toward `fixed_yaw_target` at `fixed_yaw_rate` rad/s, 0 = at once).
    pub fixed_yaw: Option<f64>,
    pub fixed_yaw_target: f64,
    pub fixed_yaw_rate: f64,
    /// PX4: the mission's NAV_RETURN_TO_LAUNCH hands over to the RTL mode.
    pub px4_rtl: bool,
}

impl Sim {
    fn first_item(&self) -> u16 {
        match self.cfg.personality {
            Personality::Px4 => 0,
            Personality::ArduPilot => 1,
        }
    }

    /// A new mission was stored or cleared: restart from the first item.
    pub(super) fn mission_reset(&mut self) {
        let n = self.missions.mission().len();
        self.mission_state = if n == 0 {
            MissionState::MISSION_STATE_NO_MISSION
        } else {
            MissionState::MISSION_STATE_NOT_STARTED
        };
        self.auto.phase = AutoPhase::Start;
        let first = self.first_item();
        self.set_mission_seq(first);
        if self.mode == FlightMode::Mission {
            self.enter_mode(FlightMode::Hold);
        }
    }

    /// MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT.
    pub(super) fn set_current_item(&mut self, seq: u16) -> Result<(), ()> {
        let n = self.missions.mission().len();
        if usize::from(seq) >= n {
            return Err(());
        }
        let seq = seq.max(self.first_item());
        self.auto.phase = AutoPhase::Start;
        if self.mission_state == MissionState::MISSION_STATE_COMPLETE {
            self.mission_state = MissionState::MISSION_STATE_NOT_STARTED;
        }
        self.set_mission_seq(seq);
        Ok(())
    }

    pub(super) fn auto_enter(&mut self) {
        if self.mission_state == MissionState::MISSION_STATE_COMPLETE
            || usize::from(self.mission_seq) >= self.missions.mission().len()
        {
            let first = self.first_item();
            self.set_mission_seq(first);
        }
        self.mission_seq = self.mission_seq.max(self.first_item());
        self.auto.phase = AutoPhase::Start;
        self.auto.idle_on_ground = false;
        self.mission_state = MissionState::MISSION_STATE_ACTIVE;
        self.hold_pos = self.pos();
        self.hold_yaw = self.yaw();
    }

    fn item_position(&self, it: &MISSION_ITEM_INT_DATA) -> Vector3<f64> {
        let p = self.pos();
        let has_latlon = is_global_frame(it.frame) && (it.x != 0 || it.y != 0);
        let alt_amsl = if is_relative_frame(it.frame) {
            f64::from(it.z) + self.cfg.home.alt_m
        } else {
            f64::from(it.z)
        };
        let ned = self.origin.to_ned(&GeoPoint {
            lat_deg: f64::from(it.x) * 1e-7,
            lon_deg: f64::from(it.y) * 1e-7,
            alt_m: alt_amsl,
        });
        if has_latlon {
            ned
        } else {
            Vector3::new(p.x, p.y, ned.z)
        }
    }

    /// ArduPilot (`AP_Mission::advance_current_nav_cmd`): from item `from` on, the DO /
    /// condition items up to the next NAV item become the leg's DO queue (what was left of
    /// the previous one is dropped) and that NAV item becomes current. Without a further NAV
    /// item the first DO item found still starts, the rest are not run, and the mission ends.
    fn ap_load_leg(&mut self, from: u16) {
        for seq in std::mem::take(&mut self.auto.do_queue) {
            self.event("do_dropped", seq.to_string());
        }
        self.auto.do_started = false;
        self.auto.fixed_yaw = None;
        let items = self.missions.mission();
        let nav = items
            .iter()
            .skip(usize::from(from))
            .find(|x| is_nav_command(x.command))
            .map(|x| x.seq);
        let end = nav.map_or(items.len(), usize::from);
        let queue: Vec<u16> = (usize::from(from)..end).map(|i| i as u16).collect();
        self.auto.phase = AutoPhase::Start;
        match nav {
            Some(seq) => {
                self.auto.do_queue = queue.into();
                self.set_mission_seq(seq);
            }
            None => {
                if let Some(&first) = queue.first() {
                    self.auto.do_queue = [first].into();
                    self.ap_run_do_queue(0.0);
                    for &seq in &queue[1..] {
                        self.event("do_dropped", seq.to_string());
                    }
                    self.auto.do_queue.clear();
                }
                self.mission_seq = self.missions.mission().len().saturating_sub(1) as u16;
                self.finish_mission();
            }
        }
    }

    /// ArduPilot: runs the leg's DO queue in order; CONDITION_YAW (until the heading is
    /// within 2°) and CONDITION_DELAY block the items behind them. Copter reports
    /// MISSION_ITEM_REACHED for the DO items its own `verify_command` completes (speed,
    /// mount, ROI, conditions), not for the camera / gimbal-manager ones AP_Mission verifies.
    fn ap_run_do_queue(&mut self, h: f64) {
        use MavCmd::*;
        while let Some(&seq) = self.auto.do_queue.front() {
            let Some(it) = self.missions.mission().get(usize::from(seq)).cloned() else {
                self.auto.do_queue.clear();
                return;
            };
            let p = [it.param1, it.param2, it.param3, it.param4].map(f64::from);
            let start = !self.auto.do_started;
            self.auto.do_started = true;
            let done = match it.command {
                MAV_CMD_CONDITION_YAW => {
                    if start {
                        let cur = self.yaw();
                        let mut target = p[0].to_radians();
                        if p[3] >= 1.0 {
                            let dir = if p[2] < 0.0 { -1.0 } else { 1.0 };
                            target = cur + dir * target;
                        }
                        // Copter's set_fixed_yaw: the target slews at param2 deg/s (0 =
                        // the vehicle's own rate).
                        self.auto.fixed_yaw_target = wrap_pi(target);
                        self.auto.fixed_yaw_rate = p[1].max(0.0).to_radians();
                        self.auto.fixed_yaw = Some(if self.auto.fixed_yaw_rate > 0.0 {
                            cur
                        } else {
                            self.auto.fixed_yaw_target
                        });
                    }
                    let goal = self.auto.fixed_yaw_target;
                    let mut y = self.auto.fixed_yaw.unwrap_or(goal);
                    let rest = wrap_pi(goal - y);
                    let step = self.auto.fixed_yaw_rate * h;
                    y = if self.auto.fixed_yaw_rate <= 0.0 || rest.abs() <= step {
                        goal
                    } else {
                        wrap_pi(y + step * rest.signum())
                    };
                    self.auto.fixed_yaw = Some(y);
                    y == goal && wrap_pi(self.yaw() - goal).abs() < 2f64.to_radians()
                }
                MAV_CMD_CONDITION_DELAY => {
                    if start {
                        self.auto.do_until_s = self.time_s + p[0].max(0.0);
                    }
                    self.time_s >= self.auto.do_until_s
                }
                _ => self.run_do(&it),
            };
            if !done {
                return;
            }
            self.auto.do_queue.pop_front();
            self.auto.do_started = false;
            let ap_mission_verifies = matches!(
                it.command,
                MAV_CMD_DO_GRIPPER
                    | MAV_CMD_DO_SET_SERVO
                    | MAV_CMD_DO_SET_RELAY
                    | MAV_CMD_DO_REPEAT_SERVO
                    | MAV_CMD_DO_REPEAT_RELAY
                    | MAV_CMD_DO_DIGICAM_CONFIGURE
                    | MAV_CMD_DO_DIGICAM_CONTROL
                    | MAV_CMD_DO_SET_CAM_TRIGG_DIST
                    | MAV_CMD_DO_PARACHUTE
                    | MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
                    | MAV_CMD_JUMP_TAG
                    | MAV_CMD_IMAGE_START_CAPTURE
                    | MAV_CMD_IMAGE_STOP_CAPTURE
                    | MAV_CMD_SET_CAMERA_ZOOM
                    | MAV_CMD_SET_CAMERA_FOCUS
                    | MAV_CMD_SET_CAMERA_SOURCE
                    | MAV_CMD_VIDEO_START_CAPTURE
                    | MAV_CMD_VIDEO_STOP_CAPTURE
            );
            if !ap_mission_verifies {
                self.item_reached(seq);
            }
        }
    }

    fn finish_mission(&mut self) {
        self.auto.phase = AutoPhase::Done;
        self.mission_state = MissionState::MISSION_STATE_COMPLETE;
        self.event("mission_done", self.mission_seq.to_string());
        let airborne = self.airborne;
        let text = if self.cfg.personality == Personality::Px4 {
            if airborne {
                "Mission finished, loitering"
            } else {
                "Mission finished, landed"
            }
        } else {
            "Mission complete"
        };
        self.statustext(MavSeverity::MAV_SEVERITY_INFO, text);
        self.hold_pos = self.pos();
        self.hold_yaw = self.yaw();
        if self.cfg.personality == Personality::Px4 && std::mem::take(&mut self.auto.px4_rtl) {
            // The mission's RTL item: commander switches to AUTO.RTL ("Returning to launch").
            self.statustext(MavSeverity::MAV_SEVERITY_INFO, "Returning to launch");
            self.enter_mode(FlightMode::Rtl);
        } else if self.cfg.personality == Personality::Px4 && airborne {
            self.enter_mode(FlightMode::Hold);
        }
        self.outbox.push(self.mission_current_msg());
    }

    fn advance(&mut self) {
        if self.cfg.personality == Personality::ArduPilot {
            let from = self.mission_seq + 1;
            self.ap_load_leg(from);
            return;
        }
        let next = self.mission_seq + 1;
        self.auto.phase = AutoPhase::Start;
        if usize::from(next) >= self.missions.mission().len() {
            self.finish_mission();
        } else {
            self.set_mission_seq(next);
        }
    }

    /// Runs one DO item; returns `true` if it completed now.
    fn run_do(&mut self, it: &MISSION_ITEM_INT_DATA) -> bool {
        use MavCmd::*;
        let p = [it.param1, it.param2, it.param3, it.param4].map(f64::from);
        let px4 = self.cfg.personality == Personality::Px4;
        let own = (self.cfg.sysid, self.cfg.compid);
        let gimbal = self.gimbal_enabled();
        let camera = self.camera_enabled();
        match it.command {
            // speed type 0 / 1 (air / ground) is horizontal
            MAV_CMD_DO_CHANGE_SPEED if p[1] > 0.0 && p[1].is_finite() && p[0] < 2.0 => {
                self.cruise_speed_m_s = p[1].min(super::MAX_CRUISE_M_S);
                self.event("speed", format!("{:.2}", p[1]));
            }
            MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE if px4 && gimbal => {
                // The navigator sends it as the autopilot itself.
                self.gimbal_configure(it.param1, it.param2, own);
            }
            MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW if gimbal => {
                if px4 && self.gimbal_primary != own {
                    self.event(
                        "gimbal",
                        format!(
                            "mission PITCHYAW {} denied, in control: {}/{}",
                            it.seq, self.gimbal_primary.0, self.gimbal_primary.1
                        ),
                    );
                } else {
                    let flags = GimbalManagerFlags::from_bits_retain(it.x as u32);
                    let lock = flags.contains(GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_YAW_LOCK)
                        || flags
                            .contains(GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME);
                    self.set_gimbal(p[0], p[1], lock);
                }
            }
            MAV_CMD_DO_MOUNT_CONTROL if gimbal => {
                if px4 {
                    // navigator: acquire_gimbal_control(); the v2 input moves only in
                    // MAVLINK_TARGETING (z = 2).
                    self.gimbal_configure(-2.0, -2.0, own);
                    if it.z.round() == 2.0 {
                        self.set_gimbal(p[0], p[2], false);
                    }
                } else {
                    self.set_gimbal(p[0], p[2], false);
                }
            }
            MAV_CMD_IMAGE_START_CAPTURE if camera => self.start_capture(p[1], p[2].max(0.0) as u32),
            MAV_CMD_IMAGE_STOP_CAPTURE => self.camera.interval_s = 0.0,
            MAV_CMD_DO_DIGICAM_CONTROL if camera && it.x == 1 => self.capture(),
            MAV_CMD_DO_SET_CAM_TRIGG_DIST if camera => {
                self.camera.trigger_dist_m = p[0].max(0.0);
                self.camera.last_trigger_pos = Some(self.pos());
                if p[2] >= 1.0 {
                    self.capture();
                }
            }
            _ => {}
        }
        true
    }

    pub(super) fn auto_guidance(&mut self, h: f64) -> Guidance {
        // Process DO items (and finished NAV items) until a NAV item needs flying.
        for _ in 0..64 {
            if self.auto.phase == AutoPhase::Done {
                break;
            }
            let Some(it) = self
                .missions
                .mission()
                .get(usize::from(self.mission_seq))
                .cloned()
            else {
                self.auto.phase = AutoPhase::Done;
                break;
            };
            let ap = self.cfg.personality == Personality::ArduPilot;
            if ap && !is_nav_command(it.command) && self.auto.phase == AutoPhase::Start {
                // Started (or set current) on a DO item: it heads the leg's DO queue.
                self.ap_load_leg(it.seq);
                continue;
            }
            match self.nav_step(&it) {
                Some(g) => {
                    if ap {
                        self.ap_run_do_queue(h);
                    }
                    return self.with_fixed_yaw(g);
                }
                None => self.advance(),
            }
        }
        self.auto.idle_on_ground = !self.airborne;
        if self.airborne {
            let g = Guidance::Track(Setpoint::hold(self.hold_pos, self.hold_yaw));
            self.with_fixed_yaw(g)
        } else {
            Guidance::Idle
        }
    }

    /// ArduPilot: a CONDITION_YAW heading overrides the NAV item's for the rest of the leg.
    fn with_fixed_yaw(&self, g: Guidance) -> Guidance {
        match (g, self.auto.fixed_yaw) {
            (Guidance::Track(mut sp), Some(y)) => {
                sp.yaw_rad = y;
                Guidance::Track(sp)
            }
            (g, _) => g,
        }
    }

    /// The speed at which waypoint `it` (at `t`, flown to from `p`) may be passed, m/s: 0
    /// when it holds, is the last NAV item, or a CONDITION_YAW / non-waypoint NAV item
    /// follows; else the corner speed of the module doc.
    fn pass_speed_m_s(
        &self,
        it: &MISSION_ITEM_INT_DATA,
        t: Vector3<f64>,
        p: Vector3<f64>,
        accept_m: f64,
    ) -> f64 {
        use MavCmd::*;
        if it.param1 > 0.0 {
            return 0.0;
        }
        let items = self.missions.mission();
        // the next NAV item (DO / condition items do not stop the vehicle)
        let next = items
            .iter()
            .skip(usize::from(it.seq) + 1)
            .find(|x| is_nav_command(x.command));
        let Some(next) = next else { return 0.0 };
        if next.command != MAV_CMD_NAV_WAYPOINT {
            return 0.0;
        }
        let t_next = self.item_position(next);
        let (Some(a), Some(b)) = (
            (t - p).try_normalize(1e-6),
            (t_next - t).try_normalize(1e-6),
        ) else {
            return 0.0;
        };
        let alpha = a.dot(&b).clamp(-1.0, 1.0).acos();
        if alpha < 1e-3 {
            return self.cruise_speed_m_s;
        }
        let radius_m = accept_m / (0.5 * alpha).tan();
        (PASS_TURN_M_S2 * radius_m)
            .sqrt()
            .min(self.cruise_speed_m_s)
    }

    /// Flies the item `it`; returns guidance while it runs, `None` when it completed.
    fn nav_step(&mut self, it: &MISSION_ITEM_INT_DATA) -> Option<Guidance> {
        use MavCmd::*;
        let start = self.auto.phase == AutoPhase::Start;
        match it.command {
            MAV_CMD_NAV_TAKEOFF => self.nav_takeoff(it, start),
            MAV_CMD_NAV_WAYPOINT | MAV_CMD_NAV_LOITER_TIME | MAV_CMD_NAV_LOITER_UNLIM => {
                if start {
                    self.start_waypoint(it);
                }
                self.nav_waypoint(it)
            }
            MAV_CMD_NAV_LAND => self.nav_land(it, start),
            MAV_CMD_NAV_RETURN_TO_LAUNCH if self.cfg.personality == Personality::Px4 => {
                // PX4: reached at once; the commander switches to AUTO.RTL, which ends the
                // mission (climb to RTL_RETURN_ALT, return, land, disarm).
                self.item_reached(it.seq);
                self.auto.px4_rtl = true;
                self.mission_seq = self.missions.mission().len().saturating_sub(1) as u16;
                None
            }
            MAV_CMD_NAV_DELAY => self.nav_delay(it, start),
            MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                if start {
                    self.rtl_start();
                    self.auto.phase = AutoPhase::Active;
                }
                if !self.airborne && self.has_flown {
                    self.item_reached(it.seq);
                    self.auto.idle_on_ground = true;
                    return None;
                }
                Some(self.rtl_guidance())
            }
            _ => {
                // A DO / condition item.
                if self.run_do(it) {
                    None
                } else {
                    let sp = Setpoint::hold(self.auto.target, self.auto.yaw);
                    Some(Guidance::Track(sp))
                }
            }
        }
    }

    /// NAV_TAKEOFF: climbs straight up to the item's altitude (at least 1 m),
    /// keeping the heading it started with.
    fn nav_takeoff(&mut self, it: &MISSION_ITEM_INT_DATA, start: bool) -> Option<Guidance> {
        let p = self.pos();
        if start {
            let mut t = self.item_position(it);
            t.x = p.x;
            t.y = p.y;
            t.z = t.z.min(-1.0);
            self.auto.target = t;
            self.auto.yaw = self.yaw();
            self.auto.phase = AutoPhase::Active;
            if !self.armed {
                return Some(Guidance::Idle);
            }
        }
        if p.z <= self.auto.target.z + 0.5 {
            self.hold_pos = Vector3::new(p.x, p.y, self.auto.target.z);
            self.hold_yaw = self.auto.yaw;
            self.item_reached(it.seq);
            return None;
        }
        Some(Guidance::Track(
            self.climb_setpoint(self.auto.target, self.auto.yaw),
        ))
    }

    /// Starts a NAV_WAYPOINT / NAV_LOITER_TIME / NAV_LOITER_UNLIM: its target,
    /// acceptance radius, earliest completion (ArduPilot), pass-through speed
    /// and heading (param4 on PX4, else toward the target).
    fn start_waypoint(&mut self, it: &MISSION_ITEM_INT_DATA) {
        use MavCmd::*;
        let p = self.pos();
        let yaw_now = self.yaw();
        let t = self.item_position(it);
        self.auto.target = t;
        let accept = if it.command == MAV_CMD_NAV_WAYPOINT && it.param2 > 0.0 {
            f64::from(it.param2)
        } else {
            self.accept_radius_m()
        };
        self.auto.accept_m = accept;
        self.auto.leg_done_s = match self.cfg.personality {
            // The target covers the leg up to the radius at the speed
            // limit, and never in less than 0.5 s.
            Personality::ArduPilot => {
                let leg = ((t - p).norm() - accept).max(0.0);
                self.time_s + (leg / self.cruise_speed_m_s.max(0.1)).max(0.5)
            }
            Personality::Px4 => self.time_s,
        };
        self.auto.pass_m_s = if it.command == MAV_CMD_NAV_WAYPOINT {
            self.pass_speed_m_s(it, t, p, accept)
        } else {
            0.0
        };
        let d = t - p;
        let toward = if d.x.hypot(d.y) > 1.0 {
            d.y.atan2(d.x)
        } else {
            yaw_now
        };
        let px4_yaw = it.command == MAV_CMD_NAV_WAYPOINT
            && self.cfg.personality == Personality::Px4
            && it.param4.is_finite();
        let loiter_yaw = it.command == MAV_CMD_NAV_LOITER_TIME
            && self.cfg.personality == Personality::Px4
            && it.param4.is_finite();
        self.auto.yaw = if px4_yaw || loiter_yaw {
            wrap_pi(f64::from(it.param4).to_radians())
        } else {
            toward
        };
        self.auto.phase = AutoPhase::Active;
    }

    /// A started waypoint or loiter: flies to its target, holds there for
    /// param1 s (a NAV_LOITER_UNLIM for ever) and then completes.
    fn nav_waypoint(&mut self, it: &MISSION_ITEM_INT_DATA) -> Option<Guidance> {
        use MavCmd::*;
        let p = self.pos();
        let t = self.auto.target;
        let d = t - p;
        if self.auto.phase == AutoPhase::Active
            && d.x.hypot(d.y) <= self.auto.accept_m
            && d.z.abs() <= 1.0
            && self.time_s >= self.auto.leg_done_s
        {
            self.auto.phase = AutoPhase::Holding;
            let hold = match it.command {
                MAV_CMD_NAV_LOITER_UNLIM => f64::INFINITY,
                _ => f64::from(it.param1).max(0.0),
            };
            self.auto.hold_until_s = self.time_s + hold;
        }
        if self.auto.phase == AutoPhase::Holding && self.time_s >= self.auto.hold_until_s {
            // Both firmwares report the waypoint when its hold time is over.
            self.item_reached(it.seq);
            self.hold_pos = t;
            self.hold_yaw = self.auto.yaw;
            return None;
        }
        if !self.airborne && !self.armed {
            return Some(Guidance::Idle);
        }
        Some(Guidance::Track(self.waypoint_setpoint(d)))
    }

    /// The setpoint toward the waypoint target `d` away (NED, metres): hold
    /// at the target or, on a pass-through leg, the velocity of the braking
    /// profile of the module doc within the climb and descent limits.
    fn waypoint_setpoint(&self, d: Vector3<f64>) -> Setpoint {
        let mut sp = Setpoint::hold(self.auto.target, self.auto.yaw);
        sp.max_speed_h_m_s = self.cruise_speed_m_s;
        sp.max_climb_m_s = self.auto_climb_m_s();
        sp.max_descent_m_s = self.auto_descent_m_s();
        let dist = d.norm();
        if !(self.auto.phase == AutoPhase::Active && self.auto.pass_m_s > 0.0 && dist > 1e-6) {
            return sp;
        }
        let v = (self.auto.pass_m_s.powi(2)
            + 2.0 * PASS_BRAKE_M_S2 * (dist - self.auto.accept_m).max(0.0))
        .sqrt()
        .min(self.cruise_speed_m_s);
        // Velocity toward the waypoint (it homes on it from wherever the
        // vehicle is), no position term: the speed is the profile's.
        let u = d / dist;
        // the vertical part within the climb / descent limits
        let vz_max = if u.z < 0.0 {
            sp.max_climb_m_s
        } else {
            sp.max_descent_m_s
        };
        let v = if u.z.abs() * v > vz_max {
            vz_max / u.z.abs()
        } else {
            v
        };
        sp.pos_ned_m = [None; 3];
        sp.vel_ned_m_s = [Some(u.x * v), Some(u.y * v), Some(u.z * v)];
        if v < self.cruise_speed_m_s && dist > self.auto.accept_m {
            // On the braking curve: its deceleration as feed-forward, so the
            // velocity loop does not lag the profile into the corner.
            let a = -u * PASS_BRAKE_M_S2;
            sp.acc_ned_m_s2 = [Some(a.x), Some(a.y), Some(a.z)];
        }
        sp
    }

    /// NAV_LAND: flies over the item's position (if it has one, else stays),
    /// then descends and completes on touchdown.
    fn nav_land(&mut self, it: &MISSION_ITEM_INT_DATA, start: bool) -> Option<Guidance> {
        let p = self.pos();
        if start {
            let t = self.item_position(it);
            let has_xy = is_global_frame(it.frame) && (it.x != 0 || it.y != 0);
            self.auto.target = if has_xy {
                Vector3::new(t.x, t.y, p.z)
            } else {
                p
            };
            self.auto.yaw = self.yaw();
            self.auto.descending = false;
            self.auto.phase = AutoPhase::Active;
        }
        if !self.airborne && self.has_flown {
            self.item_reached(it.seq);
            self.auto.idle_on_ground = true;
            return None;
        }
        let t = self.auto.target;
        if !self.auto.descending {
            if (t - p).xy().norm() < 1.0 {
                self.auto.descending = true;
            } else {
                let mut sp = Setpoint::hold(t, self.auto.yaw);
                sp.max_speed_h_m_s = self.cruise_speed_m_s;
                return Some(Guidance::Track(sp));
            }
        }
        Some(Guidance::Track(
            self.land_setpoint((t.x, t.y), self.auto.yaw),
        ))
    }

    /// NAV_DELAY: holds where the vehicle is for param1 s.
    fn nav_delay(&mut self, it: &MISSION_ITEM_INT_DATA, start: bool) -> Option<Guidance> {
        if start {
            self.auto.target = self.hold_pos;
            self.auto.yaw = self.hold_yaw;
            self.auto.hold_until_s = self.time_s + f64::from(it.param1).max(0.0);
            self.auto.phase = AutoPhase::Active;
        }
        if self.time_s >= self.auto.hold_until_s {
            self.item_reached(it.seq);
            return None;
        }
        if !self.airborne {
            return Some(Guidance::Idle);
        }
        Some(Guidance::Track(Setpoint::hold(
            self.auto.target,
            self.auto.yaw,
        )))
    }
}
