//! The transport loop: owns a MAVLink connection, receives and dispatches to a [`Sim`],
//! steps it in (sped-up) real time, sends its replies and telemetry, injects faults and
//! writes the flight log.
//!
//! `udpin` answers the last sender (the mavlink crate's behaviour); `tcpin` serves the first
//! client that connects; `serial:PATH:BAUD` opens a serial port (or a pty) and talks to whatever
//! is on its other end. MAVLink 2 is sent; MAVLink 1 and 2 are both accepted. Frames that fail
//! to parse (unknown messages, unknown enum values) are skipped.
use std::net::{SocketAddr, TcpListener, UdpSocket};
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::{MessageReadError, MessageWriteError};
use mavlink::{
    Connectable, MavConnection, MavHeader, MavlinkVersion, TcpConfig, UdpConfig, UdpMode,
};

use crate::error::SitlError;
use crate::fault::{FaultConfig, FaultStats, FaultyPipe};
use crate::log::{FlightLogWriter, LogRecord};
use crate::signing::{RawFrame, Signing, SigningConfig, SigningStats};
use crate::sim::{vehicle_header, Sim};

/// Where the emulator listens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ListenAddr {
    /// `udpin:HOST:PORT`
    UdpIn(SocketAddr),
    /// `tcpin:HOST:PORT`
    TcpIn(SocketAddr),
    /// `serial:PATH:BAUD` (a serial device or a pty; 8N1, no flow control).
    Serial {
        /// Device path, e.g. `/dev/ttyUSB0` or `/dev/pts/3`.
        path: String,
        /// Baud rate, bit/s.
        baud: u32,
    },
}

impl FromStr for ListenAddr {
    type Err = SitlError;
    fn from_str(s: &str) -> Result<Self, SitlError> {
        let bad = |reason| SitlError::InvalidAddress {
            address: s.to_string(),
            reason,
        };
        let (kind, rest) = s.split_once(':').ok_or(bad(
            "expected udpin:HOST:PORT, tcpin:HOST:PORT or serial:PATH:BAUD",
        ))?;
        if kind == "serial" {
            let (path, baud) = rest
                .rsplit_once(':')
                .ok_or(bad("expected serial:PATH:BAUD"))?;
            let baud: u32 = baud
                .parse()
                .map_err(|_| bad("BAUD must be a positive integer (bit/s)"))?;
            if path.is_empty() || baud == 0 {
                return Err(bad(
                    "serial:PATH:BAUD needs a device path and a baud rate > 0",
                ));
            }
            return Ok(ListenAddr::Serial {
                path: path.to_string(),
                baud,
            });
        }
        let addr: SocketAddr = rest
            .parse()
            .map_err(|_| bad("HOST:PORT must be a numeric IP address and port"))?;
        match kind {
            "udpin" => Ok(ListenAddr::UdpIn(addr)),
            "tcpin" => Ok(ListenAddr::TcpIn(addr)),
            _ => Err(bad("only udpin:, tcpin: and serial: are supported")),
        }
    }
}

impl std::fmt::Display for ListenAddr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ListenAddr::UdpIn(a) => write!(f, "udpin:{a}"),
            ListenAddr::TcpIn(a) => write!(f, "tcpin:{a}"),
            ListenAddr::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
        }
    }
}

/// Transport-side configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct ServerConfig {
    /// Listen address.
    pub listen: ListenAddr,
    /// Flight-log path (states; events go next to it), if any.
    pub log: Option<PathBuf>,
    /// Faults on messages the vehicle receives.
    pub fault_in: FaultConfig,
    /// Faults on messages the vehicle sends.
    pub fault_out: FaultConfig,
    /// Loop period, wall seconds.
    pub tick_s: f64,
    /// Stop after this much simulated time, if set.
    pub max_sim_s: Option<f64>,
    /// MAVLink 2 signing (key, required or not); see [`crate::signing`].
    pub signing: SigningConfig,
}

impl ServerConfig {
    /// Defaults: no log, no faults, 5 ms loop.
    pub fn new(listen: ListenAddr) -> Self {
        Self {
            listen,
            log: None,
            fault_in: FaultConfig::default(),
            fault_out: FaultConfig::default(),
            tick_s: 0.005,
            max_sim_s: None,
            signing: SigningConfig::default(),
        }
    }
}

type Conn = Arc<dyn MavConnection<MavMessage> + Send + Sync>;

enum Transport {
    /// A connection to talk on (UDP socket, serial port).
    Ready(Conn),
    TcpPending(TcpListener),
}

/// Summary of a finished run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Simulated seconds run.
    pub sim_s: f64,
    /// Messages received and handed to the vehicle.
    pub received: u64,
    /// Messages sent.
    pub sent: u64,
    /// Inbound fault counters.
    pub fault_in: FaultStats,
    /// Outbound fault counters.
    pub fault_out: FaultStats,
    /// Signing checks of incoming frames.
    pub signing: SigningStats,
    /// Incoming frames dropped for a bad CRC after injected corruption.
    pub corrupt_dropped: u64,
}

/// The emulator's transport loop around a [`Sim`].
pub struct Server {
    cfg: ServerConfig,
    sim: Sim,
    transport: Option<Transport>,
    local: SocketAddr,
    link_cut: Arc<AtomicBool>,
    memory_log: Option<Vec<LogRecord>>,
}

fn configure(conn: &mut (dyn MavConnection<MavMessage> + Send + Sync)) {
    conn.set_protocol_version(MavlinkVersion::V2);
    conn.set_allow_recv_any_version(true);
}

impl Server {
    /// Binds the listen address (port 0 picks a free port; see [`Server::local_addr`]).
    pub fn bind(cfg: ServerConfig, sim: Sim) -> Result<Self, SitlError> {
        cfg.fault_in.validate("in")?;
        cfg.fault_out.validate("out")?;
        let listen_err = |source| SitlError::Listen {
            address: cfg.listen.to_string(),
            source,
        };
        let (transport, local) = match &cfg.listen {
            ListenAddr::UdpIn(a) => {
                let sock = UdpSocket::bind(a).map_err(listen_err)?;
                let local = sock.local_addr().map_err(listen_err)?;
                let udp = UdpConfig::from_socket(sock, UdpMode::Udpin)
                    .map_err(listen_err)?
                    .read_timeout(Duration::from_millis(50));
                let mut conn = udp.connect::<MavMessage>().map_err(listen_err)?;
                configure(&mut conn);
                (Transport::Ready(Arc::new(conn)), local)
            }
            ListenAddr::TcpIn(a) => {
                let l = TcpListener::bind(a).map_err(listen_err)?;
                let local = l.local_addr().map_err(listen_err)?;
                (Transport::TcpPending(l), local)
            }
            ListenAddr::Serial { path, baud } => {
                let mut conn =
                    crate::serial::SerialLink::open(path, *baud, Duration::from_millis(50))
                        .map_err(|source| SitlError::Serial {
                            path: PathBuf::from(path),
                            baud: *baud,
                            source,
                        })?;
                configure(&mut conn);
                let none = SocketAddr::from(([0, 0, 0, 0], 0));
                (Transport::Ready(Arc::new(conn)), none)
            }
        };
        Ok(Self {
            cfg,
            sim,
            transport: Some(transport),
            local,
            link_cut: Arc::new(AtomicBool::new(false)),
            memory_log: None,
        })
    }

    /// The bound address (with the real port); `0.0.0.0:0` for a serial port.
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// The bound address in `udpin:`/`tcpin:`/`serial:` form.
    pub fn local_url(&self) -> String {
        match &self.cfg.listen {
            ListenAddr::UdpIn(_) => format!("udpin:{}", self.local),
            ListenAddr::TcpIn(_) => format!("tcpin:{}", self.local),
            s @ ListenAddr::Serial { .. } => s.to_string(),
        }
    }

    /// A switch that, while set, drops every incoming frame (the radio link is down, e.g. to
    /// cut an offboard stream); clone it before [`Server::run`].
    pub fn link_cut(&self) -> Arc<AtomicBool> {
        self.link_cut.clone()
    }

    /// The vehicle.
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// Also keeps every flight-log record in memory (for an in-process caller,
    /// e.g. scanplan's dry run); [`Server::take_log`] returns them.
    pub fn keep_log_in_memory(&mut self) {
        self.memory_log.get_or_insert_with(Vec::new);
    }

    /// The records kept since [`Server::keep_log_in_memory`] (empty if it was not called).
    pub fn take_log(&mut self) -> Vec<LogRecord> {
        self.memory_log
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn connect(&mut self, stop: &AtomicBool) -> Result<Option<Conn>, SitlError> {
        let listen_err = |source| SitlError::Listen {
            address: self.cfg.listen.to_string(),
            source,
        };
        match self.transport.take() {
            Some(Transport::Ready(c)) => Ok(Some(c)),
            Some(Transport::TcpPending(l)) => {
                l.set_nonblocking(true).map_err(listen_err)?;
                loop {
                    if stop.load(Ordering::Relaxed) {
                        return Ok(None);
                    }
                    match l.accept() {
                        Ok((stream, _)) => {
                            stream.set_nonblocking(false).map_err(listen_err)?;
                            stream
                                .set_read_timeout(Some(Duration::from_millis(50)))
                                .map_err(listen_err)?;
                            stream.set_nodelay(true).map_err(listen_err)?;
                            let cfg = TcpConfig::from_stream(stream).map_err(listen_err)?;
                            let mut conn = cfg.connect::<MavMessage>().map_err(listen_err)?;
                            configure(&mut conn);
                            return Ok(Some(Arc::new(conn)));
                        }
                        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                            std::thread::sleep(Duration::from_millis(10));
                        }
                        Err(e) => return Err(listen_err(e)),
                    }
                }
            }
            None => Ok(None),
        }
    }

    /// Runs until `stop` is set, the simulated-time limit is reached or a TCP client leaves.
    ///
    /// Each tick: take in what came (with the inbound faults and the signing
    /// check) and hand it to the vehicle, step the vehicle, send what is due
    /// (with the outbound faults), write the log, then wait for the next tick
    /// or the next message.
    pub fn run(&mut self, stop: Arc<AtomicBool>) -> Result<RunSummary, SitlError> {
        let mut log = match &self.cfg.log {
            Some(p) => Some(FlightLogWriter::create(p)?),
            None => None,
        };
        let Some(conn) = self.connect(&stop)? else {
            return Ok(RunSummary {
                sim_s: self.sim.time_s(),
                received: 0,
                sent: 0,
                fault_in: FaultStats::default(),
                fault_out: FaultStats::default(),
                signing: SigningStats::default(),
                corrupt_dropped: 0,
            });
        };
        let (reader, rx) = spawn_reader(conn.clone(), stop.clone());
        let mut link = self.open_link(conn, rx);
        let speedup = self.sim.config().speedup;
        let (mut last, mut last_flush) = (link.start, link.start);
        while !stop.load(Ordering::Relaxed) && !reader.is_finished() {
            let now = Instant::now();
            let now_s = (now - link.start).as_secs_f64();
            self.receive(&mut link, now_s);
            let dt_wall = (now - last).as_secs_f64().min(0.1);
            last = now;
            for m in self.sim.step(dt_wall * speedup) {
                link.outbound.push(m, now_s);
            }
            if !self.send_due(&mut link, now_s) {
                break; // The TCP client is gone.
            }
            let flush = (now - last_flush).as_secs_f64() > 0.5;
            self.record(&mut log, flush)?;
            if flush {
                last_flush = now;
            }
            if self.cfg.max_sim_s.is_some_and(|m| self.sim.time_s() >= m) {
                break;
            }
            link.wait_for_tick(now, self.cfg.tick_s, &self.link_cut);
        }
        stop.store(true, Ordering::Relaxed);
        let reader_result = reader.join();
        self.record(&mut log, true)?;
        match reader_result {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(SitlError::Recv(e)),
            Err(_) => return Err(SitlError::Recv("receiver thread panicked".into())),
        }
        Ok(RunSummary {
            sim_s: self.sim.time_s(),
            received: link.received,
            sent: link.sent,
            fault_in: link.inbound.stats,
            fault_out: link.outbound.stats,
            signing: link.signing.stats,
            corrupt_dropped: link.corrupt_dropped,
        })
    }

    /// The state of a run's link on `conn`, frames arriving on `rx`: the
    /// faulty pipes (seeded from the vehicle's seed), the header and the
    /// signing.
    fn open_link(&self, conn: Conn, rx: mpsc::Receiver<RawFrame>) -> RunLink {
        let seed = self.sim.config().seed;
        RunLink {
            conn,
            rx,
            inbound: FaultyPipe::new(self.cfg.fault_in, seed ^ 0x1111_1111),
            outbound: FaultyPipe::new(self.cfg.fault_out, seed ^ 0x2222_2222),
            header: vehicle_header(self.sim.config()),
            signing: Signing::new(self.cfg.signing),
            start: Instant::now(),
            received: 0,
            sent: 0,
            corrupt_dropped: 0,
        }
    }

    /// Takes the frames that came (none while the link is cut) into the
    /// inbound pipe, and hands those due at `now_s` that survive their
    /// corruption and the signing check to the vehicle; its replies go to
    /// the outbound pipe.
    fn receive(&mut self, link: &mut RunLink, now_s: f64) {
        let cut = self.link_cut.load(Ordering::Relaxed);
        while let Ok(m) = link.rx.try_recv() {
            if !cut {
                link.inbound.push(m, now_s);
            }
        }
        for (mut raw, mark) in link.inbound.pop_due_marked(now_s) {
            if let Some(mark) = mark {
                crate::fault::corrupt(raw.bytes_mut(), mark);
                if !raw.crc_ok() {
                    link.corrupt_dropped += 1;
                    continue;
                }
            }
            let Ok(Some((h, m))) = link.signing.accept(&raw) else {
                continue; // Refused by the signing check (counted), or does not parse.
            };
            link.received += 1;
            for r in self.sim.handle(&m, &h) {
                link.outbound.push(r, now_s);
            }
        }
    }

    /// Sends the messages due at `now_s`; false when the TCP client is gone.
    fn send_due(&mut self, link: &mut RunLink, now_s: f64) -> bool {
        for (m, mark) in link.outbound.pop_due_marked(now_s) {
            // UDP before the first client: nothing to send to (Ok(0)); send errors of a
            // vanished UDP client are not fatal either. A broken TCP stream ends the run.
            match link.send(&m, mark) {
                Ok(n) if n > 0 => link.sent += 1,
                Ok(_) => {}
                Err(_) => {
                    if matches!(self.cfg.listen, ListenAddr::TcpIn(_)) {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Writes the vehicle's new log records to `log` (flushed if `flush`)
    /// and keeps them in memory if asked to.
    fn record(&mut self, log: &mut Option<FlightLogWriter>, flush: bool) -> Result<(), SitlError> {
        let records = self.sim.drain_log();
        if let Some(w) = log {
            w.write(&records)?;
            if flush {
                w.flush()?;
            }
        }
        if let Some(m) = &mut self.memory_log {
            m.extend(records);
        }
        Ok(())
    }
}

/// Starts the thread that reads raw frames from `conn` into the returned
/// channel until `stop` is set or a TCP client leaves; frames that do not
/// parse are skipped.
fn spawn_reader(
    conn: Conn,
    stop: Arc<AtomicBool>,
) -> (
    std::thread::JoinHandle<Result<(), String>>,
    mpsc::Receiver<RawFrame>,
) {
    let (tx, rx) = mpsc::channel::<RawFrame>();
    let reader = std::thread::spawn(move || -> Result<(), String> {
        while !stop.load(Ordering::Relaxed) {
            // Raw frames: the signing check needs the signature bytes.
            match conn.recv_raw() {
                Ok(m) => {
                    if tx.send(RawFrame::from(m)).is_err() {
                        return Ok(());
                    }
                }
                Err(MessageReadError::Parse(_)) => continue,
                Err(MessageReadError::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue
                }
                Err(MessageReadError::Io(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                    return Ok(()); // TCP client closed.
                }
                Err(MessageReadError::Io(e)) if e.kind() == std::io::ErrorKind::ConnectionReset => {
                    continue; // UDP: ICMP port unreachable from a vanished client.
                }
                Err(e) => return Err(e.to_string()),
            }
        }
        Ok(())
    });
    (reader, rx)
}

/// One run's link: the connection, the frames the reader thread passes on,
/// the faulty pipes each way, the signing and the counters of the summary.
struct RunLink {
    conn: Conn,
    rx: mpsc::Receiver<RawFrame>,
    inbound: FaultyPipe<RawFrame>,
    outbound: FaultyPipe<MavMessage>,
    header: MavHeader,
    signing: Signing,
    /// When the run started (the pipes' clock counts from it).
    start: Instant,
    received: u64,
    sent: u64,
    corrupt_dropped: u64,
}

impl RunLink {
    /// Sends `m`, encoded here when it is signed or has a byte flipped
    /// (`mark`); the bytes written.
    fn send(&mut self, m: &MavMessage, mark: Option<u32>) -> Result<usize, MessageWriteError> {
        if !(self.signing.active() || mark.is_some()) {
            return self.conn.send(&self.header, m);
        }
        self.header.sequence = self.header.sequence.wrapping_add(1);
        let mut f = self.signing.sign(self.header, m).unwrap_or_else(|| {
            let mut f = mavlink::MAVLinkV2MessageRaw::new();
            f.serialize_message(self.header, m);
            f
        });
        if let Some(mark) = mark {
            let n = f.raw_bytes().len();
            crate::fault::corrupt(&mut f.as_mut_slice()[..n], mark);
        }
        self.conn.send_raw(&mavlink::MAVLinkMessageRaw::V2(f))
    }

    /// Waits for the tick after `now` (`tick_s` wall seconds), but wakes as
    /// soon as a message arrives, so a reply never waits for the tick (a
    /// mission transfer is one round trip per item); the message is taken
    /// in unless the link is cut.
    fn wait_for_tick(&mut self, now: Instant, tick_s: f64, link_cut: &AtomicBool) {
        let next = now + Duration::from_secs_f64(tick_s);
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            if let Ok(m) = self.rx.recv_timeout(d) {
                if !link_cut.load(Ordering::Relaxed) {
                    self.inbound
                        .push(m, (Instant::now() - self.start).as_secs_f64());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_listen_addresses() {
        assert_eq!(
            "udpin:127.0.0.1:0".parse::<ListenAddr>().unwrap(),
            ListenAddr::UdpIn("127.0.0.1:0".parse().unwrap())
        );
        assert!(matches!(
            "tcpin:127.0.0.1:5760".parse::<ListenAddr>(),
            Ok(ListenAddr::TcpIn(_))
        ));
        assert!("udpout:127.0.0.1:1".parse::<ListenAddr>().is_err());
        assert!("udpin:localhost".parse::<ListenAddr>().is_err());
        assert_eq!(
            "serial:/dev/ttyUSB0:57600".parse::<ListenAddr>().unwrap(),
            ListenAddr::Serial {
                path: "/dev/ttyUSB0".into(),
                baud: 57600
            }
        );
        assert_eq!(
            "serial:/dev/ttyUSB0:57600"
                .parse::<ListenAddr>()
                .unwrap()
                .to_string(),
            "serial:/dev/ttyUSB0:57600"
        );
        for bad in [
            "serial:/dev/ttyUSB0",
            "serial:/dev/ttyUSB0:fast",
            "serial::57600",
            "serial:/dev/x:0",
        ] {
            assert!(
                matches!(
                    bad.parse::<ListenAddr>(),
                    Err(SitlError::InvalidAddress { .. })
                ),
                "{bad}"
            );
        }
    }

    #[test]
    fn missing_serial_device_is_a_typed_error_naming_the_path() {
        let cfg = ServerConfig::new("serial:/dev/scanplan-no-such-tty:57600".parse().unwrap());
        let sim = Sim::new(crate::sim::SimConfig::new(crate::Personality::Px4));
        match Server::bind(cfg, sim) {
            Err(e @ SitlError::Serial { .. }) => {
                assert!(e.to_string().contains("/dev/scanplan-no-such-tty"), "{e}");
            }
            Err(e) => panic!("wrong error {e}"),
            Ok(_) => panic!("opened a device that does not exist"),
        }
    }
}
