//! A serial-port (or pty) MAVLink connection whose reads time out.
//!
//! The mavlink crate's own serial connection retries a timed-out read forever inside `recv`,
//! so the server's receiver thread could never notice a stop request; this one returns the
//! timeout to the caller (as the UDP and TCP connections do).
use std::io::Write;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::{MessageReadError, MessageWriteError};
use mavlink::{MAVLinkMessageRaw, MavConnection, MavHeader, MavlinkReader, MavlinkVersion};
use serialport::SerialPort;

/// MAVLink over a serial device, 8N1, no flow control.
pub struct SerialLink {
    reader: Mutex<MavlinkReader<Box<dyn SerialPort>>>,
    writer: Mutex<Box<dyn SerialPort>>,
    sequence: AtomicU8,
    version: MavlinkVersion,
    any_version: bool,
}

impl SerialLink {
    /// Opens `path` at `baud`; reads return `TimedOut` after `read_timeout`.
    pub fn open(path: &str, baud: u32, read_timeout: Duration) -> std::io::Result<Self> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(read_timeout)
            .open()
            .map_err(std::io::Error::from)?;
        let writer = port.try_clone().map_err(std::io::Error::from)?;
        Ok(Self {
            reader: Mutex::new(MavlinkReader::new(port)),
            writer: Mutex::new(writer),
            sequence: AtomicU8::new(0),
            version: MavlinkVersion::V2,
            any_version: true,
        })
    }

    fn read_raw(&self) -> Result<MAVLinkMessageRaw, MessageReadError> {
        let mut r = self.reader.lock().unwrap_or_else(|e| e.into_inner());
        if self.any_version {
            r.read_any_raw_message::<MavMessage>()
        } else {
            r.read_raw_message::<MavMessage>(self.version)
        }
    }

    fn write(&self, bytes: &[u8]) -> Result<usize, MessageWriteError> {
        let mut w = self.writer.lock().unwrap_or_else(|e| e.into_inner());
        w.write_all(bytes)?;
        Ok(bytes.len())
    }
}

impl MavConnection<MavMessage> for SerialLink {
    fn recv(&self) -> Result<(MavHeader, MavMessage), MessageReadError> {
        let mut r = self.reader.lock().unwrap_or_else(|e| e.into_inner());
        if self.any_version {
            r.read_any_message::<MavMessage>()
        } else {
            r.read_message::<MavMessage>(self.version)
        }
    }

    fn recv_raw(&self) -> Result<MAVLinkMessageRaw, MessageReadError> {
        self.read_raw()
    }

    fn try_recv(&self) -> Result<(MavHeader, MavMessage), MessageReadError> {
        self.recv()
    }

    fn send(&self, header: &MavHeader, data: &MavMessage) -> Result<usize, MessageWriteError> {
        let header = MavHeader {
            sequence: self.sequence.fetch_add(1, Ordering::Relaxed),
            ..*header
        };
        let mut buf = Vec::with_capacity(300);
        mavlink::write_versioned_msg(&mut buf, self.version, header, data)?;
        self.write(&buf)
    }

    fn send_raw(&self, data: &MAVLinkMessageRaw) -> Result<usize, MessageWriteError> {
        match data {
            MAVLinkMessageRaw::V1(m) => self.write(m.raw_bytes()),
            MAVLinkMessageRaw::V2(m) => self.write(m.raw_bytes()),
        }
    }

    fn set_protocol_version(&mut self, version: MavlinkVersion) {
        self.version = version;
    }

    fn protocol_version(&self) -> MavlinkVersion {
        self.version
    }

    fn set_allow_recv_any_version(&mut self, allow: bool) {
        self.any_version = allow;
    }

    fn allow_recv_any_version(&self) -> bool {
        self.any_version
    }

    /// Ignored: the server signs and checks frames itself ([`crate::signing`]), above the
    /// connection, for every transport.
    fn setup_signing(&mut self, _signing_data: Option<mavlink::SigningConfig>) {}
}
