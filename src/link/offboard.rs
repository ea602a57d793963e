//! Offboard streaming: a [`SetpointStream`] sent on a steady real-time clock.
//!
//! 1. The first setpoint is streamed for `pre_stream_s` (PX4 refuses OFFBOARD
//!    without a live stream: ≥ 2 Hz in the last second), and after the mode
//!    switch until the vehicle's heading (GLOBAL_POSITION_INT.hdg) is within
//!    `settle_heading_deg` of the first setpoint's yaw, at most
//!    `settle_timeout`: a vehicle that took off facing elsewhere turns on the
//!    spot before the trajectory (and its first images) start.
//! 2. MAV_CMD_DO_SET_MODE OFFBOARD (PX4) / GUIDED (ArduPilot) is sent from
//!    inside the loop, so the stream never pauses while the ACK is awaited
//!    (resent after each timeout, at most `retries` times; a refusal stops).
//! 3. Setpoint k goes out at `start + k / rate_hz` (absolute deadlines: no
//!    drift); gimbal commands every `gimbal_every` setpoints and at views,
//!    IMAGE_START_CAPTURE at the view setpoints.
//!    Camera triggers are DO_DIGICAM_CONTROL to the autopilot (what both
//!    accept from a GCS); before the first, the stream takes gimbal control
//!    (DO_GIMBAL_MANAGER_CONFIGURE with our own ids: PX4 denies gimbal
//!    commands from anyone not in control).
//! 4. Watched throughout: vehicle HEARTBEAT age (stop with
//!    [`LinkError::TelemetryLost`]), armed state (a disarm stops with
//!    [`LinkError::Disarmed`] at once) and, once the vehicle reported the
//!    mode, the mode itself (stop with [`LinkError::ModeLost`]). A raised
//!    `stop` flag (Ctrl-C) ends the stream early.
//! 5. At the end (or on `stop`) the vehicle is switched to the mode
//!    [`StreamConfig::end`] asks for (hold by default). Every camera and gimbal
//!    command's COMMAND_ACK is counted; any refusal is then an error
//!    ([`LinkError::PayloadRefused`], naming the parameter to set).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, MavModeFlag, MavResult};

use super::command::{command_long, FlightMode};
use super::{Link, LinkError, Vehicle};
use crate::frames::{AltitudeFrame, LocalFrame};
use crate::mavlink_out::setpoints::{
    capture_command, gimbal_command, gimbal_configure_command, global_int_message,
    local_ned_message, SetpointStream,
};
use crate::mavlink_out::Flavour;

/// Streaming options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamConfig {
    /// Send SET_POSITION_TARGET_GLOBAL_INT in this altitude frame instead of _LOCAL_NED.
    pub global: Option<AltitudeFrame>,
    /// Seconds of the first setpoint before the mode switch.
    pub pre_stream_s: f64,
    /// Stop when the vehicle's HEARTBEAT is older than this.
    pub telemetry_timeout: Duration,
    /// What the vehicle does when the stream ends.
    pub end: StreamEnd,
    /// Hold the first setpoint until the heading is within this of its yaw,
    /// degrees (None: no wait).
    pub settle_heading_deg: Option<f64>,
    /// The longest such wait.
    pub settle_timeout: Duration,
}

/// What the vehicle is told when a stream ends (or is stopped).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum StreamEnd {
    /// Hold position (PX4 AUTO.LOITER, ArduPilot LOITER).
    Hold,
    /// Land where it is (PX4 AUTO.LAND, ArduPilot LAND).
    Land,
    /// Return to launch and land (PX4 AUTO.RTL, ArduPilot RTL).
    Rtl,
    /// Nothing: stay in the offboard mode (PX4 then holds after its timeout).
    Leave,
}

impl StreamEnd {
    /// The mode to switch to, if any.
    pub fn mode(self) -> Option<FlightMode> {
        match self {
            StreamEnd::Hold => Some(FlightMode::Hold),
            StreamEnd::Land => Some(FlightMode::Land),
            StreamEnd::Rtl => Some(FlightMode::Rtl),
            StreamEnd::Leave => None,
        }
    }
}

impl Default for StreamConfig {
    fn default() -> Self {
        Self {
            global: None,
            pre_stream_s: 1.0,
            telemetry_timeout: Duration::from_secs(3),
            end: StreamEnd::Hold,
            settle_heading_deg: Some(10.0),
            settle_timeout: Duration::from_secs(10),
        }
    }
}

/// What a stream did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StreamReport {
    /// Setpoints sent (including the pre-stream).
    pub setpoints_sent: usize,
    /// Trajectory setpoints sent (of `SetpointStream::setpoints`).
    pub trajectory_setpoints_sent: usize,
    /// Camera triggers sent.
    pub captures_sent: usize,
    /// Camera triggers the vehicle accepted (COMMAND_ACK ACCEPTED).
    pub captures_accepted: usize,
    /// Gimbal commands sent.
    pub gimbal_sent: usize,
    /// Gimbal commands the vehicle accepted.
    pub gimbal_accepted: usize,
    /// Mean period, ms.
    pub period_mean_ms: f64,
    /// Standard deviation of the period (jitter), ms.
    pub period_std_ms: f64,
    /// Largest lateness against the deadline, ms.
    pub max_late_ms: f64,
    /// Whether the stream was stopped by the `stop` flag.
    pub interrupted: bool,
}

fn stats(sent_at: &[Instant]) -> (f64, f64) {
    if sent_at.len() < 3 {
        return (0.0, 0.0);
    }
    let d: Vec<f64> = sent_at
        .windows(2)
        .map(|w| (w[1] - w[0]).as_secs_f64() * 1e3)
        .collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (d.len() - 1) as f64;
    (mean, var.sqrt())
}

fn sleep_until(t: Instant) {
    loop {
        let now = Instant::now();
        if now >= t {
            return;
        }
        let left = t - now;
        if left > Duration::from_micros(1500) {
            std::thread::sleep(left - Duration::from_micros(1000));
        } else {
            std::hint::spin_loop();
        }
    }
}

/// Where an offboard stream stands: its clock and send times, the mode
/// switch, the next camera trigger and the report so far.
struct StreamState {
    start: Instant,
    sent_at: Vec<Instant>,
    max_late_ms: f64,
    /// DO_SET_MODE sent so far.
    mode_attempts: u32,
    /// When DO_SET_MODE was last sent.
    mode_sent_at: Option<Instant>,
    /// The vehicle accepted the mode switch.
    mode_acked: bool,
    /// The vehicle has reported the offboard mode since.
    mode_seen: bool,
    /// When the heading wait began (the first check after the mode switch).
    settle_since: Option<Instant>,
    /// Index of the next trigger in `SetpointStream::triggers`.
    next_trigger: usize,
    capture_seq: u32,
    report: StreamReport,
}

impl StreamState {
    fn new(total: usize) -> Self {
        Self {
            start: Instant::now(),
            sent_at: Vec::with_capacity(total),
            max_late_ms: 0.0,
            mode_attempts: 0,
            mode_sent_at: None,
            mode_acked: false,
            mode_seen: false,
            settle_since: None,
            next_trigger: 0,
            capture_seq: 0,
            report: StreamReport {
                setpoints_sent: 0,
                trajectory_setpoints_sent: 0,
                captures_sent: 0,
                captures_accepted: 0,
                gimbal_sent: 0,
                gimbal_accepted: 0,
                period_mean_ms: 0.0,
                period_std_ms: 0.0,
                max_late_ms: 0.0,
                interrupted: false,
            },
        }
    }
}

/// What an offboard stream sends: the setpoints, how, to whom.
struct StreamPlan<'a> {
    stream: &'a SetpointStream,
    frame: &'a LocalFrame,
    cfg: &'a StreamConfig,
    vehicle: Vehicle,
    /// Setpoints of the first one before the trajectory's.
    pre: usize,
}

impl StreamPlan<'_> {
    fn target(&self) -> (u8, u8) {
        (self.vehicle.sysid, self.vehicle.compid)
    }
}

impl Link {
    /// Streams `stream` to the vehicle (which must be armed and flying for the
    /// trajectory to be flown) and reports timing; see the module doc.
    pub fn stream_offboard(
        &mut self,
        stream: &SetpointStream,
        frame: &LocalFrame,
        cfg: &StreamConfig,
        stop: &AtomicBool,
    ) -> Result<StreamReport, LinkError> {
        let vehicle = self.vehicle()?;
        if stream.setpoints.is_empty() {
            return Err(LinkError::Invalid("empty setpoint stream".into()));
        }
        let plan = StreamPlan {
            stream,
            frame,
            cfg,
            vehicle,
            pre: (cfg.pre_stream_s * stream.rate_hz).ceil() as usize,
        };
        if !stream.triggers.is_empty() || stream.gimbal_every > 0 {
            self.take_gimbal_control()?;
        }
        self.drain()?;
        let first_ack = self.state.acks.len();
        if !self.state.armed {
            return Err(LinkError::Disarmed {
                during: "offboard stream (not armed when it was to start)",
                relative_alt_m: self.state.relative_alt_m,
                text: self.last_statustext(),
            });
        }
        let mut s = StreamState::new(plan.pre + stream.setpoints.len());
        let result = self.stream_setpoints(&plan, &mut s, stop);
        let mut report = s.report;
        (report.period_mean_ms, report.period_std_ms) = stats(&s.sent_at);
        report.max_late_ms = s.max_late_ms;
        result?;
        if let Some(mode) = cfg.end.mode() {
            self.set_mode(mode)?;
        }
        // Late answers to the last commands.
        self.idle(Duration::from_millis(300))?;
        self.check_payload_acks(first_ack, &mut report)?;
        Ok(report)
    }

    /// The stream's loop: setpoint k (the first one during the pre-stream)
    /// at `start + k / rate_hz`, its payload commands, the mode switch once
    /// the pre-stream is out, what the vehicle says; until the end, `stop`
    /// or an error.
    fn stream_setpoints(
        &mut self,
        plan: &StreamPlan,
        s: &mut StreamState,
        stop: &AtomicBool,
    ) -> Result<(), LinkError> {
        let stream = plan.stream;
        let target = plan.target();
        let period = Duration::from_secs_f64(1.0 / stream.rate_hz);
        // the first trajectory setpoint's index k (None: still holding the first)
        let mut traj_start: Option<usize> = None;
        let mut k = 0usize;
        loop {
            if stop.load(Ordering::Relaxed) {
                s.report.interrupted = true;
                break;
            }
            if traj_start.is_none() && k >= plan.pre && s.mode_acked && self.settled(plan, s) {
                traj_start = Some(k);
            }
            let traj_k = traj_start.map(|k0| k - k0);
            if traj_k.is_some_and(|i| i >= stream.setpoints.len()) {
                break;
            }
            let deadline = s.start + period * k as u32;
            k += 1;
            sleep_until(deadline);
            s.max_late_ms = s
                .max_late_ms
                .max((Instant::now() - deadline).as_secs_f64() * 1e3);
            let sp = &stream.setpoints[traj_k.unwrap_or(0)];
            let t_ms = (deadline - s.start).as_millis() as u32;
            let msg = match plan.cfg.global {
                None => local_ned_message(sp, stream.fields, t_ms, target),
                Some(alt) => global_int_message(sp, stream.fields, plan.frame, alt, t_ms, target),
            };
            self.send(&msg)?;
            s.sent_at.push(Instant::now());
            s.report.setpoints_sent += 1;
            if let Some(i) = traj_k {
                s.report.trajectory_setpoints_sent += 1;
                self.send_payload_commands(plan, s, i)?;
            }
            // Mode switch, from inside the loop.
            if k >= plan.pre && !s.mode_acked {
                self.send_mode_switch(plan, s)?;
            }
            self.watch_during_stream(plan, s)?;
            let age = self.heartbeat_age_s();
            if age > plan.cfg.telemetry_timeout.as_secs_f64() {
                return Err(LinkError::TelemetryLost { silent_s: age });
            }
        }
        Ok(())
    }

    /// Whether the trajectory may start: the vehicle's heading within
    /// `settle_heading_deg` of the first setpoint's yaw, or unknown, or the
    /// wait since the mode was acknowledged past `settle_timeout`.
    fn settled(&self, plan: &StreamPlan, s: &mut StreamState) -> bool {
        let Some(tol_deg) = plan.cfg.settle_heading_deg else {
            return true;
        };
        let Some(heading_deg) = self.state.heading_deg else {
            return true;
        };
        let since = *s.settle_since.get_or_insert_with(Instant::now);
        let want_deg = plan.stream.setpoints[0].yaw_ned_rad.to_degrees();
        let off_deg = (heading_deg - want_deg + 180.0).rem_euclid(360.0) - 180.0;
        off_deg.abs() <= tol_deg || since.elapsed() >= plan.cfg.settle_timeout
    }

    /// After trajectory setpoint `i`: a gimbal command and a camera trigger
    /// for every trigger due by it, and the periodic gimbal command.
    fn send_payload_commands(
        &mut self,
        plan: &StreamPlan,
        s: &mut StreamState,
        i: usize,
    ) -> Result<(), LinkError> {
        let (stream, target) = (plan.stream, plan.target());
        while let Some(tr) = stream.triggers.get(s.next_trigger) {
            if tr.setpoint_index > i {
                break;
            }
            self.send(&gimbal_command(
                tr.gimbal_pitch_rad,
                tr.gimbal_yaw_rad,
                target,
            ))?;
            s.capture_seq += 1;
            self.send(&capture_command(s.capture_seq, target))?;
            s.report.gimbal_sent += 1;
            s.report.captures_sent += 1;
            s.next_trigger += 1;
        }
        if stream.gimbal_every > 0 && i.is_multiple_of(stream.gimbal_every) {
            let sp = &stream.setpoints[i];
            self.send(&gimbal_command(
                sp.gimbal_pitch_rad,
                sp.gimbal_yaw_rad,
                target,
            ))?;
            s.report.gimbal_sent += 1;
        }
        Ok(())
    }

    /// Sends DO_SET_MODE OFFBOARD / GUIDED when none is awaited or the last
    /// one timed out; a timeout after `retries` resends is an error.
    fn send_mode_switch(
        &mut self,
        plan: &StreamPlan,
        s: &mut StreamState,
    ) -> Result<(), LinkError> {
        let (timeout, retries) = (self.config().timeout, self.config().retries);
        if s.mode_sent_at.is_some_and(|t| t.elapsed() < timeout) {
            return Ok(());
        }
        if s.mode_attempts > retries {
            return Err(LinkError::Timeout {
                what: "COMMAND_ACK for MAV_CMD_DO_SET_MODE (offboard)".into(),
                attempts: s.mode_attempts,
                timeout_ms: timeout.as_millis() as u64,
            });
        }
        let (main, sub) = FlightMode::Offboard.main_sub(plan.vehicle.flavour);
        let base = f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits());
        self.send(&command_long(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [base, main as f32, sub as f32, 0.0, 0.0, 0.0, 0.0],
            plan.target(),
            s.mode_attempts.min(255) as u8,
        ))?;
        s.mode_attempts += 1;
        s.mode_sent_at = Some(Instant::now());
        Ok(())
    }

    /// Everything the vehicle sent meanwhile: the mode switch's ACK, and from
    /// its HEARTBEATs a disarm or a lost offboard mode (the last such error
    /// of the batch is the one returned).
    fn watch_during_stream(
        &mut self,
        plan: &StreamPlan,
        s: &mut StreamState,
    ) -> Result<(), LinkError> {
        let v = plan.vehicle;
        let mut result = Ok(());
        while let Some((h, m)) = self.recv_timeout(Duration::ZERO)? {
            if h.system_id != u32::from(v.sysid) {
                continue;
            }
            if let MavMessage::COMMAND_ACK(a) = &m {
                if a.command == MavCmd::MAV_CMD_DO_SET_MODE && !s.mode_acked {
                    match a.result {
                        MavResult::MAV_RESULT_ACCEPTED => s.mode_acked = true,
                        MavResult::MAV_RESULT_IN_PROGRESS => {}
                        r => {
                            result = Err(LinkError::CommandRejected {
                                command: MavCmd::MAV_CMD_DO_SET_MODE,
                                result: r,
                                text: self.last_statustext(),
                            });
                        }
                    }
                }
            }
            if let MavMessage::HEARTBEAT(hb) = &m {
                if h.component_id == v.compid && !self.state.armed {
                    result = Err(LinkError::Disarmed {
                        during: "offboard stream",
                        relative_alt_m: self.state.relative_alt_m,
                        text: self.last_statustext(),
                    });
                }
                if h.component_id == v.compid {
                    let in_mode = FlightMode::Offboard.matches(v.flavour, hb.custom_mode);
                    if s.mode_acked && in_mode {
                        s.mode_seen = true;
                    } else if s.mode_seen && !in_mode {
                        result = Err(LinkError::ModeLost {
                            expected: format!("{:?} offboard mode", v.flavour),
                            custom_mode: hb.custom_mode,
                        });
                    }
                }
            }
        }
        result
    }

    /// DO_GIMBAL_MANAGER_CONFIGURE: this ground station takes primary control
    /// of the gimbals. PX4 must accept it (else gimbal commands are denied:
    /// the error names MNT_MODE_IN); ArduPilot gives control without it, so
    /// its answer is not needed.
    pub fn take_gimbal_control(&mut self) -> Result<(), LinkError> {
        let v = self.vehicle()?;
        let me = (self.config().sysid, self.config().compid);
        let MavMessage::COMMAND_LONG(c) = gimbal_configure_command(me, (v.sysid, v.compid)) else {
            unreachable!("gimbal_configure_command builds a COMMAND_LONG")
        };
        let params = [
            c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
        ];
        match (self.command(c.command, params), v.flavour) {
            (Ok(()), _) | (Err(_), Flavour::ArduPilot) => Ok(()),
            (Err(LinkError::CommandRejected { result, text, .. }), Flavour::Px4) => {
                Err(LinkError::PayloadRefused {
                    what: "gimbal control requests (DO_GIMBAL_MANAGER_CONFIGURE)",
                    refused: 1,
                    sent: 1,
                    result,
                    text,
                    hint: "; PX4 runs its gimbal manager only with MNT_MODE_IN = 4 (MAVLink gimbal v2)".into(),
                })
            }
            (Err(e), Flavour::Px4) => Err(e),
        }
    }

    /// Counts the COMMAND_ACKs since `first_ack` of the stream's camera and
    /// gimbal commands into `report`; a refusal is [`LinkError::PayloadRefused`].
    fn check_payload_acks(
        &self,
        first_ack: usize,
        report: &mut StreamReport,
    ) -> Result<(), LinkError> {
        let flavour = self.vehicle()?.flavour;
        let acks = &self.state.acks[first_ack.min(self.state.acks.len())..];
        let of = |cmd: MavCmd| acks.iter().filter(move |(c, _)| *c == cmd).map(|(_, r)| *r);
        let ok = |r: &MavResult| *r == MavResult::MAV_RESULT_ACCEPTED;
        report.captures_accepted = of(MavCmd::MAV_CMD_DO_DIGICAM_CONTROL).filter(ok).count();
        report.gimbal_accepted = of(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW)
            .filter(ok)
            .count();
        let text = self.last_statustext();
        let refusal = |cmd, what, sent, hint: &str| -> Result<(), LinkError> {
            let refused: Vec<MavResult> = of(cmd).filter(|r| !ok(r)).collect();
            match refused.first() {
                None => Ok(()),
                Some(&result) => Err(LinkError::PayloadRefused {
                    what,
                    refused: refused.len(),
                    sent,
                    result,
                    text: text.clone(),
                    hint: hint.to_string(),
                }),
            }
        };
        let (camera_hint, gimbal_hint) = match flavour {
            Flavour::Px4 => (
                "; PX4 triggers the camera only with TRIG_MODE > 0 (4: MAVLink) and TRIG_INTERFACE set",
                "; PX4 needs MNT_MODE_IN = 4 and gimbal control taken (DO_GIMBAL_MANAGER_CONFIGURE)",
            ),
            Flavour::ArduPilot => (
                "; ArduPilot needs a camera: CAM1_TYPE ≠ 0",
                "; ArduPilot needs a mount: MNT1_TYPE ≠ 0",
            ),
        };
        refusal(
            MavCmd::MAV_CMD_DO_DIGICAM_CONTROL,
            "camera triggers (DO_DIGICAM_CONTROL)",
            report.captures_sent,
            camera_hint,
        )?;
        refusal(
            MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            "gimbal commands (DO_GIMBAL_MANAGER_PITCHYAW)",
            report.gimbal_sent,
            gimbal_hint,
        )
    }
}
