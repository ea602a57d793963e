//! The link: scanplan as a MAVLink 2 ground station.
//!
//! - [`Address`]: `udpin:HOST:PORT` (listen; answers the last sender),
//!   `udpout:HOST:PORT`, `tcpout:HOST:PORT`, `serial:PORT:BAUD`.
//! - [`Link`]: the connection, a reader thread (frames that fail to parse —
//!   unknown messages, unknown enum values — are skipped), our own HEARTBEAT
//!   at 1 Hz (MAV_TYPE_GCS), and the vehicle's latest state.
//! - [`Link::discover`]: waits for a vehicle HEARTBEAT (optionally a given
//!   system id), maps MAV_AUTOPILOT to a [`Flavour`], asks for AUTOPILOT_VERSION
//!   (MAV_CMD_REQUEST_MESSAGE 148) and requires MISSION_INT.
//! - [`mission`]: the mission protocol client (mission, fence, rally): upload,
//!   download, verify, clear, set current.
//! - [`command`]: COMMAND_LONG with COMMAND_ACK and retries; arm, take-off,
//!   mode changes per flavour, mission start.
//! - [`offboard`]: the offboard setpoint streamer.
//! - [`telemetry`]: telemetry requests, the vehicle's home, parameters.
//! - [`stored`]: how each autopilot stores mission items (what verification compares).
//! - [`signing`]: MAVLink 2 signing (key files, signed links, SETUP_SIGNING).
//!
//! Timeouts follow the mission protocol: 1500 ms per wait, at most 5 retries.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavLandedState, MavMessage, MavMissionResult, MavMissionType,
    MavModeFlag, MavProtocolCapability, MavResult, MavState, MavType, HEARTBEAT_DATA,
};
use mavlink::error::MessageReadError;
use mavlink::{Connectable, MavConnection, MavHeader, MavlinkVersion};

use crate::frames::Geodetic;
use crate::mavlink_out::Flavour;

pub mod command;
pub mod mission;
pub mod offboard;
pub mod signing;
pub mod stored;
pub mod telemetry;

/// Protocol wait before a retry (mission protocol default).
pub const TIMEOUT: Duration = Duration::from_millis(1500);
/// Retries before giving up (mission protocol default).
pub const MAX_RETRIES: u32 = 5;

/// A failure on the link. Every variant names the message or field involved.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The connection string is malformed.
    #[error("address {address:?}: {reason}")]
    Address {
        /// The address given.
        address: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The connection could not be opened.
    #[error("cannot open {address}: {source}")]
    Connect {
        /// The address.
        address: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A message could not be sent.
    #[error("cannot send {message}: {reason}")]
    Send {
        /// The message name.
        message: &'static str,
        /// The error.
        reason: String,
    },
    /// The link closed (TCP peer left, serial port gone).
    #[error("link closed: {0}")]
    Closed(String),
    /// No vehicle HEARTBEAT arrived.
    #[error("no vehicle HEARTBEAT{} within {waited_s:.1} s", match .sysid { Some(s) => format!(" from system {s}"), None => String::new() })]
    NoVehicle {
        /// The system id that was waited for, if any.
        sysid: Option<u8>,
        /// Seconds waited.
        waited_s: f64,
    },
    /// The vehicle's autopilot type is not one we speak.
    #[error("HEARTBEAT.autopilot {0:?} is neither PX4 nor ArduPilot")]
    UnsupportedAutopilot(MavAutopilot),
    /// AUTOPILOT_VERSION lacks a capability we need.
    #[error("AUTOPILOT_VERSION.capabilities lacks {0}")]
    MissingCapability(&'static str),
    /// The vehicle did not answer within the retries.
    #[error("timeout: {what} (no answer after {attempts} attempts of {timeout_ms} ms)")]
    Timeout {
        /// What was waited for.
        what: String,
        /// Attempts made.
        attempts: u32,
        /// Wait per attempt, ms.
        timeout_ms: u64,
    },
    /// The vehicle refused or aborted a mission transfer with MISSION_ACK.
    #[error("{mission_type:?} {operation}: vehicle answered MISSION_ACK {result:?}{}", at.map(|s| format!(" at item {s}")).unwrap_or_default())]
    MissionRejected {
        /// Which list.
        mission_type: MavMissionType,
        /// upload / download / clear.
        operation: &'static str,
        /// The MISSION_ACK type.
        result: MavMissionResult,
        /// The last item requested, if any.
        at: Option<u16>,
    },
    /// A transfer ended early or out of order.
    #[error("{mission_type:?} {operation}: {reason}")]
    MissionProtocol {
        /// Which list.
        mission_type: MavMissionType,
        /// upload / download.
        operation: &'static str,
        /// What went wrong.
        reason: String,
    },
    /// A downloaded item differs from the uploaded one.
    #[error("{mission_type:?} verification: item {seq}: {detail}")]
    VerifyMismatch {
        /// Which list.
        mission_type: MavMissionType,
        /// Item sequence number.
        seq: u16,
        /// The differing field.
        detail: String,
    },
    /// COMMAND_ACK with a result other than ACCEPTED.
    #[error("COMMAND_ACK for {command:?}: {result:?}{}", if .text.is_empty() { String::new() } else { format!(" ({})", .text) })]
    CommandRejected {
        /// The command.
        command: MavCmd,
        /// The result.
        result: MavResult,
        /// The vehicle's last STATUSTEXT, if any.
        text: String,
    },
    /// The vehicle kept refusing a command it refuses while not ready (pre-arm
    /// checks, no position estimate) until the wait ran out.
    #[error("{command:?} still refused after {waited_s:.0} s ({result:?}{}): the vehicle is not ready — wait for its GPS fix and estimator, or fix what the message names", if .text.is_empty() { String::new() } else { format!(": {}", .text) })]
    NotReady {
        /// The command.
        command: MavCmd,
        /// Seconds spent asking.
        waited_s: f64,
        /// The last refusal.
        result: MavResult,
        /// The vehicle's last STATUSTEXT (the pre-arm reason), if any.
        text: String,
    },
    /// The vehicle disarmed while we still needed it flying.
    #[error("vehicle disarmed during {during}{}{}", .relative_alt_m.map(|h| format!(" at {h:.1} m above home")).unwrap_or_default(), if .text.is_empty() { String::new() } else { format!(" ({})", .text) })]
    Disarmed {
        /// What was going on: "take-off", "offboard stream", "mission".
        during: &'static str,
        /// Height above home when it was seen disarmed, metres.
        relative_alt_m: Option<f64>,
        /// The vehicle's last STATUSTEXT.
        text: String,
    },
    /// A take-off did not reach its height in time.
    #[error(
        "take-off to {target_m:.1} m above home reached only {reached_m:.1} m in {waited_s:.0} s"
    )]
    TakeoffStalled {
        /// Height asked for, metres above home.
        target_m: f64,
        /// Highest height seen, metres above home.
        reached_m: f64,
        /// Seconds waited.
        waited_s: f64,
    },
    /// The vehicle sends no message the job needs to watch it.
    #[error("the vehicle sends no {0}: cannot watch it (enable that telemetry stream)")]
    NoTelemetry(&'static str),
    /// Camera or gimbal commands of a stream were refused.
    #[error("{refused} of {sent} {what} refused by the vehicle (first: {result:?}{}){}", if .text.is_empty() { String::new() } else { format!(", {}", .text) }, .hint)]
    PayloadRefused {
        /// "camera triggers" / "gimbal commands".
        what: &'static str,
        /// How many were refused.
        refused: usize,
        /// How many were sent.
        sent: usize,
        /// The first refusal.
        result: MavResult,
        /// The vehicle's STATUSTEXT at the first refusal.
        text: String,
        /// What to change (a parameter to set), with a leading "; ".
        hint: String,
    },
    /// A parameter read failed or the vehicle lacks the parameter.
    #[error("parameter {name}: {reason}")]
    Param {
        /// The parameter id.
        name: String,
        /// What happened.
        reason: String,
    },
    /// The mode is not available for this flavour.
    #[error("mode {mode} does not exist on {flavour:?}")]
    UnsupportedMode {
        /// Mode asked for.
        mode: String,
        /// The flavour.
        flavour: Flavour,
    },
    /// The vehicle left the mode we were streaming in.
    #[error("vehicle left {expected} (HEARTBEAT.custom_mode now {custom_mode:#x})")]
    ModeLost {
        /// The mode we expected.
        expected: String,
        /// The custom mode reported.
        custom_mode: u32,
    },
    /// The vehicle's HEARTBEAT stopped.
    #[error("vehicle HEARTBEAT silent for {silent_s:.1} s")]
    TelemetryLost {
        /// Seconds since the last heartbeat.
        silent_s: f64,
    },
    /// A call needs [`Link::discover`] first.
    #[error("no vehicle discovered yet: call discover() first")]
    NotDiscovered,
    /// Bad input to a link call.
    #[error("{0}")]
    Invalid(String),
    /// A signing key file is missing or malformed.
    #[error("signing key {path}: {reason}")]
    SigningKey {
        /// The key file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

/// A parsed connection string.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    /// Listen on HOST:PORT; reply to the last sender.
    UdpIn(String),
    /// Send to HOST:PORT from an ephemeral port.
    UdpOut(String),
    /// Connect to a TCP server.
    TcpOut(String),
    /// A serial port.
    Serial {
        /// Device path.
        port: String,
        /// Baud rate.
        baud: u32,
    },
}

impl std::str::FromStr for Address {
    type Err = LinkError;
    fn from_str(s: &str) -> Result<Self, LinkError> {
        let bad = |reason: &str| LinkError::Address {
            address: s.to_string(),
            reason: reason.to_string(),
        };
        let (kind, rest) = s.split_once(':').ok_or_else(|| {
            bad("expected udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:PORT:BAUD")
        })?;
        let host_port = |r: &str| -> Result<String, LinkError> {
            let (h, p) = r
                .rsplit_once(':')
                .ok_or_else(|| bad("expected HOST:PORT"))?;
            if h.is_empty() {
                return Err(bad("empty host"));
            }
            p.parse::<u16>()
                .map_err(|_| bad("port must be a number 0..=65535"))?;
            Ok(r.to_string())
        };
        match kind {
            "udpin" => Ok(Address::UdpIn(host_port(rest)?)),
            "udpout" => Ok(Address::UdpOut(host_port(rest)?)),
            "tcpout" => Ok(Address::TcpOut(host_port(rest)?)),
            "serial" => {
                let (port, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| bad("expected serial:PORT:BAUD"))?;
                let baud = baud
                    .parse::<u32>()
                    .ok()
                    .filter(|b| *b > 0)
                    .ok_or_else(|| bad("baud must be a positive number"))?;
                if port.is_empty() {
                    return Err(bad("empty serial port"));
                }
                Ok(Address::Serial {
                    port: port.to_string(),
                    baud,
                })
            }
            _ => Err(bad("unknown kind: use udpin:, udpout:, tcpout: or serial:")),
        }
    }
}

impl std::fmt::Display for Address {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Address::UdpIn(a) => write!(f, "udpin:{a}"),
            Address::UdpOut(a) => write!(f, "udpout:{a}"),
            Address::TcpOut(a) => write!(f, "tcpout:{a}"),
            Address::Serial { port, baud } => write!(f, "serial:{port}:{baud}"),
        }
    }
}

/// Link options.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkConfig {
    /// Our system id (GCS convention: 255).
    pub sysid: u8,
    /// Our component id (MAV_COMP_ID_MISSIONPLANNER = 190).
    pub compid: u8,
    /// Our heartbeat period (None: no heartbeat thread).
    pub heartbeat: Option<Duration>,
    /// Per-wait protocol timeout.
    pub timeout: Duration,
    /// Retries per wait.
    pub retries: u32,
    /// MAVLink 2 signing of this link, if any.
    pub signing: Option<signing::LinkSigning>,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            sysid: 255,
            compid: 190,
            heartbeat: Some(Duration::from_secs(1)),
            timeout: TIMEOUT,
            retries: MAX_RETRIES,
            signing: None,
        }
    }
}

/// The vehicle found by [`Link::discover`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    /// System id.
    pub sysid: u8,
    /// Component id (the autopilot).
    pub compid: u8,
    /// HEARTBEAT.autopilot.
    pub autopilot: MavAutopilot,
    /// The flavour that follows from it.
    pub flavour: Flavour,
    /// AUTOPILOT_VERSION.capabilities.
    pub capabilities: MavProtocolCapability,
}

/// What the latest vehicle messages said.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VehicleState {
    /// When the last vehicle HEARTBEAT arrived.
    pub last_heartbeat: Option<Instant>,
    /// HEARTBEAT.custom_mode.
    pub custom_mode: u32,
    /// Armed (HEARTBEAT.base_mode SAFETY_ARMED).
    pub armed: bool,
    /// MISSION_CURRENT.seq.
    pub mission_current: Option<u16>,
    /// MISSION_ITEM_REACHED.seq values, in order.
    pub reached: Vec<u16>,
    /// STATUSTEXT texts, in order (chunked texts joined).
    pub statustexts: Vec<String>,
    /// The id of the last STATUSTEXT, when it was chunked.
    pub statustext_id: Option<u16>,
    /// Height above home, metres (GLOBAL_POSITION_INT.relative_alt).
    pub relative_alt_m: Option<f64>,
    /// Heading, degrees clockwise from north (GLOBAL_POSITION_INT.hdg; None
    /// while unknown).
    pub heading_deg: Option<f64>,
    /// EXTENDED_SYS_STATE.landed_state.
    pub landed: Option<MavLandedState>,
    /// The vehicle's home (HOME_POSITION), WGS84.
    pub home: Option<Geodetic>,
    /// Every COMMAND_ACK from the vehicle, in order.
    pub acks: Vec<(MavCmd, MavResult)>,
    /// Images the vehicle reported taken: CAMERA_IMAGE_CAPTURED (PX4, cameras)
    /// and CAMERA_FEEDBACK (ArduPilot), by image index.
    pub images: Vec<i32>,
}

impl VehicleState {
    /// Whether the vehicle is flying: EXTENDED_SYS_STATE says so, or (where the
    /// vehicle sends no landed state) it is armed and over 1 m above home.
    pub fn airborne(&self) -> bool {
        match self.landed {
            Some(MavLandedState::MAV_LANDED_STATE_IN_AIR)
            | Some(MavLandedState::MAV_LANDED_STATE_TAKEOFF)
            | Some(MavLandedState::MAV_LANDED_STATE_LANDING) => self.armed,
            Some(MavLandedState::MAV_LANDED_STATE_ON_GROUND) => false,
            _ => self.armed && self.relative_alt_m.is_some_and(|h| h > 1.0),
        }
    }

    /// MISSION_ITEM_REACHED seq values from index `from` on, each once, in the
    /// order first reported (PX4 repeats the last one about once a second).
    pub fn reached_distinct(&self, from: usize) -> Vec<u16> {
        let mut seen = std::collections::BTreeSet::new();
        self.reached[from.min(self.reached.len())..]
            .iter()
            .copied()
            .filter(|s| seen.insert(*s))
            .collect()
    }
}

type Conn = Arc<dyn MavConnection<MavMessage> + Send + Sync>;

/// An open link to (at most) one vehicle.
pub struct Link {
    conn: Conn,
    rx: Receiver<Result<(MavHeader, MavMessage), String>>,
    stop: Arc<AtomicBool>,
    cfg: LinkConfig,
    closed: Option<String>,
    /// The vehicle, once discovered.
    pub vehicle: Option<Vehicle>,
    /// The vehicle's latest state (updated by every receive).
    pub state: VehicleState,
    /// When `Some`, every message from the discovered vehicle is also appended
    /// here (the dry run records a connected vehicle's telemetry this way).
    pub tap: Option<Vec<MavMessage>>,
}

impl Drop for Link {
    fn drop(&mut self) {
        // The reader and heartbeat threads poll this flag (reads time out every 50 ms).
        self.stop.store(true, Ordering::Relaxed);
    }
}

fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// The name of a message, for errors.
pub fn message_name(m: &MavMessage) -> &'static str {
    use mavlink::Message;
    m.message_name()
}

fn open(addr: &Address) -> Result<Box<dyn MavConnection<MavMessage> + Send + Sync>, LinkError> {
    let err = |source| LinkError::Connect {
        address: addr.to_string(),
        source,
    };
    let read_timeout = Duration::from_millis(50);
    let conn: Box<dyn MavConnection<MavMessage> + Send + Sync> = match addr {
        Address::UdpIn(a) => Box::new(
            mavlink::UdpConfig::new(a.clone(), mavlink::UdpMode::Udpin)
                .read_timeout(read_timeout)
                .connect::<MavMessage>()
                .map_err(err)?,
        ),
        Address::UdpOut(a) => Box::new(
            mavlink::UdpConfig::new(a.clone(), mavlink::UdpMode::Udpout)
                .read_timeout(read_timeout)
                .connect::<MavMessage>()
                .map_err(err)?,
        ),
        Address::TcpOut(a) => {
            use std::net::ToSocketAddrs;
            let sa = a
                .to_socket_addrs()
                .map_err(err)?
                .next()
                .ok_or_else(|| err(std::io::Error::other("address resolves to nothing")))?;
            let stream =
                std::net::TcpStream::connect_timeout(&sa, Duration::from_secs(3)).map_err(err)?;
            stream.set_read_timeout(Some(read_timeout)).map_err(err)?;
            stream.set_nodelay(true).map_err(err)?;
            Box::new(
                mavlink::TcpConfig::from_stream(stream)
                    .map_err(err)?
                    .connect::<MavMessage>()
                    .map_err(err)?,
            )
        }
        Address::Serial { port, baud } => Box::new(
            mavlink::SerialConfig::new(port.clone(), *baud)
                .timeout(read_timeout)
                .connect::<MavMessage>()
                .map_err(err)?,
        ),
    };
    Ok(conn)
}

impl Link {
    /// Opens `address` (see [`Address`]) with default options.
    pub fn connect(address: &str) -> Result<Self, LinkError> {
        Self::connect_with(address, LinkConfig::default())
    }

    /// Opens `address` with `cfg`; starts the reader and heartbeat threads.
    pub fn connect_with(address: &str, cfg: LinkConfig) -> Result<Self, LinkError> {
        let addr: Address = address.parse()?;
        let mut conn = open(&addr)?;
        conn.set_protocol_version(MavlinkVersion::V2);
        conn.set_allow_recv_any_version(true);
        if let Some(s) = &cfg.signing {
            conn.setup_signing(Some(mavlink::SigningConfig::new(
                s.key.0,
                s.link_id,
                true,
                s.accept_unsigned,
            )));
        }
        let conn: Conn = Arc::from(conn);
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = mpsc::channel();
        {
            let (conn, stop) = (conn.clone(), stop.clone());
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    match conn.recv() {
                        Ok(m) => {
                            if tx.send(Ok(m)).is_err() {
                                return;
                            }
                        }
                        Err(MessageReadError::Parse(_)) => continue,
                        Err(MessageReadError::Io(e))
                            if matches!(
                                e.kind(),
                                std::io::ErrorKind::WouldBlock
                                    | std::io::ErrorKind::TimedOut
                                    | std::io::ErrorKind::Interrupted
                            ) =>
                        {
                            continue
                        }
                        Err(MessageReadError::Io(e)) => {
                            // UDP reports ICMP "connection refused" for a peer not yet
                            // listening: not fatal.
                            if e.kind() == std::io::ErrorKind::ConnectionRefused {
                                std::thread::sleep(Duration::from_millis(20));
                                continue;
                            }
                            let _ = tx.send(Err(e.to_string()));
                            return;
                        }
                    }
                }
            });
        }
        if let Some(period) = cfg.heartbeat {
            let (conn, stop) = (conn.clone(), stop.clone());
            let header = MavHeader {
                system_id: u32::from(cfg.sysid),
                component_id: cfg.compid,
                sequence: 0,
            };
            std::thread::spawn(move || {
                let hb = gcs_heartbeat();
                while !stop.load(Ordering::Relaxed) {
                    let _ = conn.send(&header, &hb);
                    let end = Instant::now() + period;
                    while Instant::now() < end && !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(Duration::from_millis(20));
                    }
                }
            });
        }
        Ok(Self {
            conn,
            rx,
            stop,
            cfg,
            closed: None,
            vehicle: None,
            state: VehicleState::default(),
            tap: None,
        })
    }

    /// The options this link was opened with.
    pub fn config(&self) -> &LinkConfig {
        &self.cfg
    }

    /// The discovered vehicle, or [`LinkError::NotDiscovered`].
    pub fn vehicle(&self) -> Result<Vehicle, LinkError> {
        self.vehicle.ok_or(LinkError::NotDiscovered)
    }

    /// (system, component) of the discovered vehicle.
    pub fn target(&self) -> Result<(u8, u8), LinkError> {
        self.vehicle().map(|v| (v.sysid, v.compid))
    }

    /// Sends one message with our header.
    pub fn send(&self, msg: &MavMessage) -> Result<(), LinkError> {
        let header = MavHeader {
            system_id: u32::from(self.cfg.sysid),
            component_id: self.cfg.compid,
            sequence: 0,
        };
        self.conn
            .send(&header, msg)
            .map(|_| ())
            .map_err(|e| LinkError::Send {
                message: message_name(msg),
                reason: e.to_string(),
            })
    }

    fn observe(&mut self, h: &MavHeader, m: &MavMessage) {
        let from_vehicle = match self.vehicle {
            Some(v) => h.system_id == u32::from(v.sysid),
            None => false,
        };
        if !from_vehicle {
            return;
        }
        if let Some(t) = &mut self.tap {
            t.push(m.clone());
        }
        match m {
            MavMessage::HEARTBEAT(hb)
                if self.vehicle.is_some_and(|v| v.compid == h.component_id) =>
            {
                self.state.last_heartbeat = Some(Instant::now());
                self.state.custom_mode = hb.custom_mode;
                self.state.armed = hb
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            }
            MavMessage::MISSION_CURRENT(c) => self.state.mission_current = Some(c.seq),
            MavMessage::COMMAND_ACK(a) => self.state.acks.push((a.command, a.result)),
            MavMessage::GLOBAL_POSITION_INT(g) => {
                self.state.relative_alt_m = Some(f64::from(g.relative_alt) * 1e-3);
                self.state.heading_deg = (g.hdg != u16::MAX).then(|| f64::from(g.hdg) / 100.0);
            }
            MavMessage::EXTENDED_SYS_STATE(e) => self.state.landed = Some(e.landed_state),
            MavMessage::HOME_POSITION(hp) => {
                self.state.home = Some(Geodetic {
                    lat_deg: f64::from(hp.latitude) * 1e-7,
                    lon_deg: f64::from(hp.longitude) * 1e-7,
                    alt_amsl_m: f64::from(hp.altitude) * 1e-3,
                })
            }
            MavMessage::CAMERA_IMAGE_CAPTURED(c) if !self.state.images.contains(&c.image_index) => {
                self.state.images.push(c.image_index)
            }
            MavMessage::CAMERA_FEEDBACK(c)
                if !self.state.images.contains(&i32::from(c.img_idx)) =>
            {
                self.state.images.push(i32::from(c.img_idx))
            }
            MavMessage::MISSION_ITEM_REACHED(r) => self.state.reached.push(r.seq),
            MavMessage::STATUSTEXT(t) => {
                let text = t.text.to_str().unwrap_or("").trim_end().to_string();
                // A long text comes in 50-byte chunks with one id (PX4 splits its
                // arming refusals): the later chunks continue the last text.
                match (t.id, self.state.statustext_id) {
                    (id, Some(last)) if id != 0 && id == last && t.chunk_seq > 0 => {
                        if let Some(prev) = self.state.statustexts.last_mut() {
                            prev.push_str(&text);
                        }
                    }
                    _ => self.state.statustexts.push(text),
                }
                self.state.statustext_id = (t.id != 0).then_some(t.id);
            }
            _ => {}
        }
    }

    /// Receives the next message within `timeout` (None on timeout).
    pub fn recv_timeout(
        &mut self,
        timeout: Duration,
    ) -> Result<Option<(MavHeader, MavMessage)>, LinkError> {
        if let Some(r) = &self.closed {
            return Err(LinkError::Closed(r.clone()));
        }
        match self.rx.recv_timeout(timeout) {
            Ok(Ok((h, m))) => {
                self.observe(&h, &m);
                Ok(Some((h, m)))
            }
            Ok(Err(reason)) => {
                self.closed = Some(reason.clone());
                Err(LinkError::Closed(reason))
            }
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => {
                self.closed = Some("reader stopped".into());
                Err(LinkError::Closed("reader stopped".into()))
            }
        }
    }

    /// Receives until `pred` returns Some (only messages from the discovered
    /// vehicle's system, if any), or until `timeout` passes (→ Ok(None)).
    pub fn recv_until<T>(
        &mut self,
        timeout: Duration,
        mut pred: impl FnMut(&MavHeader, &MavMessage) -> Option<T>,
    ) -> Result<Option<T>, LinkError> {
        let end = Instant::now() + timeout;
        loop {
            let now = Instant::now();
            if now >= end {
                return Ok(None);
            }
            let Some((h, m)) = self.recv_timeout(end - now)? else {
                return Ok(None);
            };
            if let Some(v) = self.vehicle {
                if h.system_id != u32::from(v.sysid) {
                    continue;
                }
            }
            if let Some(t) = pred(&h, &m) {
                return Ok(Some(t));
            }
        }
    }

    /// Drops everything queued (stale answers of an earlier exchange).
    pub fn drain(&mut self) -> Result<(), LinkError> {
        while self.recv_timeout(Duration::ZERO)?.is_some() {}
        Ok(())
    }

    /// Waits up to `timeout` for a vehicle HEARTBEAT (from `sysid` if given;
    /// GCSs, gimbals and cameras are ignored), asks for AUTOPILOT_VERSION and
    /// checks for MISSION_INT. Stores and returns the vehicle.
    pub fn discover(&mut self, sysid: Option<u8>, timeout: Duration) -> Result<Vehicle, LinkError> {
        let t0 = Instant::now();
        let found = self.recv_until(timeout, |h, m| match m {
            MavMessage::HEARTBEAT(hb)
                if hb.mavtype != MavType::MAV_TYPE_GCS
                    && hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
                    && sysid.is_none_or(|s| u32::from(s) == h.system_id) =>
            {
                Some((h.system_id as u8, h.component_id, hb.clone()))
            }
            _ => None,
        })?;
        let Some((sys, comp, hb)) = found else {
            return Err(LinkError::NoVehicle {
                sysid,
                waited_s: t0.elapsed().as_secs_f64(),
            });
        };
        let autopilot = hb.autopilot;
        // The state of that first HEARTBEAT: a job may act on it at once (PX4 in
        // OFFBOARD is put in Hold before arming).
        self.state.custom_mode = hb.custom_mode;
        self.state.armed = hb
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        let flavour = match autopilot {
            MavAutopilot::MAV_AUTOPILOT_PX4 => Flavour::Px4,
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Flavour::ArduPilot,
            other => return Err(LinkError::UnsupportedAutopilot(other)),
        };
        self.vehicle = Some(Vehicle {
            sysid: sys,
            compid: comp,
            autopilot,
            flavour,
            capabilities: MavProtocolCapability::empty(),
        });
        self.state.last_heartbeat = Some(Instant::now());
        let caps = self.request_capabilities()?;
        if let Some(v) = &mut self.vehicle {
            v.capabilities = caps;
        }
        if !caps.contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT) {
            return Err(LinkError::MissingCapability(
                "MAV_PROTOCOL_CAPABILITY_MISSION_INT",
            ));
        }
        self.request_telemetry()?;
        self.vehicle()
    }

    /// MAV_CMD_REQUEST_MESSAGE(AUTOPILOT_VERSION = 148), retried; returns the capabilities.
    fn request_capabilities(&mut self) -> Result<MavProtocolCapability, LinkError> {
        let target = self.target()?;
        for _attempt in 0..=self.cfg.retries {
            self.send(&command::command_long(
                MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                target,
                0,
            ))?;
            let got = self.recv_until(self.cfg.timeout, |_, m| match m {
                MavMessage::AUTOPILOT_VERSION(v) => Some(Ok(v.capabilities)),
                MavMessage::COMMAND_ACK(a)
                    if a.command == MavCmd::MAV_CMD_REQUEST_MESSAGE
                        && !matches!(
                            a.result,
                            MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS
                        ) =>
                {
                    Some(Err(a.result))
                }
                _ => None,
            })?;
            match got {
                Some(Ok(c)) => return Ok(c),
                Some(Err(result)) => {
                    return Err(LinkError::CommandRejected {
                        command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
                        result,
                        text: "AUTOPILOT_VERSION".into(),
                    })
                }
                None => continue,
            }
        }
        Err(LinkError::Timeout {
            what: "AUTOPILOT_VERSION after MAV_CMD_REQUEST_MESSAGE(148)".into(),
            attempts: self.cfg.retries + 1,
            timeout_ms: self.cfg.timeout.as_millis() as u64,
        })
    }

    /// Seconds since the vehicle's last HEARTBEAT (∞ if none).
    pub fn heartbeat_age_s(&self) -> f64 {
        self.state
            .last_heartbeat
            .map_or(f64::INFINITY, |t| t.elapsed().as_secs_f64())
    }

    /// The vehicle's last STATUSTEXT, or "".
    pub fn last_statustext(&self) -> String {
        self.state.statustexts.last().cloned().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_and_bad_ones_say_why() {
        assert_eq!(
            "udpin:127.0.0.1:14550".parse::<Address>().unwrap(),
            Address::UdpIn("127.0.0.1:14550".into())
        );
        assert_eq!(
            "serial:/dev/ttyACM0:57600".parse::<Address>().unwrap(),
            Address::Serial {
                port: "/dev/ttyACM0".into(),
                baud: 57600
            }
        );
        assert!("tcpout:localhost:5760".parse::<Address>().is_ok());
        for (bad, why) in [
            ("udp:1.2.3.4:5", "unknown kind"),
            ("udpout:1.2.3.4", "HOST:PORT"),
            ("udpout:1.2.3.4:99999", "port"),
            ("serial:/dev/ttyS0:fast", "baud"),
            ("nonsense", "expected"),
        ] {
            let e = bad.parse::<Address>().unwrap_err().to_string();
            assert!(e.contains(why) && e.contains(bad), "{bad}: {e}");
        }
    }
}
