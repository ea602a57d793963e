//! MAVLink 2 message signing on the vehicle side
//! (<https://mavlink.io/en/guide/message_signing.html>).
//!
//! A signed frame carries 13 extra bytes: link id (1), timestamp (6, little endian, units of
//! 10 µs since 2015-01-01 00:00 UTC) and signature (6) = the first 48 bits of
//! SHA-256(secret_key ‖ 0xFD ‖ header ‖ payload ‖ crc ‖ link id ‖ timestamp).
//!
//! [`Signing`] checks each incoming frame, in this order:
//! 1. unsigned (MAVLink 1 or no IFLAG_SIGNED) → [`Rejection::Unsigned`] if signing is required
//!    (accepted otherwise);
//! 2. signature not matching the key → [`Rejection::BadSignature`] (also when not required:
//!    a frame that claims a signature must carry a valid one);
//! 3. replay: per stream (link id, system id, component id) the timestamp must grow strictly
//!    ([`Rejection::Replay`]); a new stream more than one minute older than the vehicle's
//!    clock (the larger of wall time and the newest accepted timestamp) is
//!    [`Rejection::Stale`].
//!
//! Outgoing frames are signed with the same key (link id [`VEHICLE_LINK_ID`]) once a key is
//! set. SETUP_SIGNING (only when it passed these checks) replaces the key and raises the clock
//! to its `initial_timestamp`; an all-zero key disables signing, as the spec says.
//!
//! Key files ([`load_key`]): either exactly 32 raw bytes, or text holding exactly 64 hex
//! digits (surrounding whitespace and an optional `0x` allowed). Anything else is a
//! [`SitlError::SigningKey`] naming the file.
use std::collections::BTreeMap;
use std::path::Path;
use std::time::SystemTime;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MAVLinkMessageRaw, MAVLinkV1MessageRaw, MAVLinkV2MessageRaw, MavHeader, Message};

use crate::error::SitlError;

/// The link id the vehicle signs its own frames with.
pub const VEHICLE_LINK_ID: u8 = 0;
/// A new stream's first timestamp may lag the clock by at most this (10 µs units: 1 min).
pub const STALE_LIMIT: u64 = 60 * 100_000;
/// Incompatibility flag: the frame is signed.
const IFLAG_SIGNED: u8 = 0x01;

/// Seconds between 1970-01-01 and 2015-01-01 (the signing epoch).
const EPOCH_2015_UNIX_S: u64 = 1_420_070_400;

/// Now as a signing timestamp: 10 µs units since 2015-01-01 00:00 UTC.
pub fn timestamp_now() -> u64 {
    let us = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map(|d| d.as_micros())
        .unwrap_or(0);
    (us.saturating_sub(u128::from(EPOCH_2015_UNIX_S) * 1_000_000) / 10) as u64
}

/// Reads a 32-byte signing key from `path` (raw 32 bytes, or 64 hex digits).
pub fn load_key(path: &Path) -> Result<[u8; 32], SitlError> {
    let bad = |reason: String| SitlError::SigningKey {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    parse_key(&bytes).map_err(bad)
}

/// Parses key file contents (see [`load_key`]).
pub fn parse_key(bytes: &[u8]) -> Result<[u8; 32], String> {
    if let Ok(text) = std::str::from_utf8(bytes) {
        let t = text.trim();
        let t = t
            .strip_prefix("0x")
            .or_else(|| t.strip_prefix("0X"))
            .unwrap_or(t);
        if t.len() == 64 && t.bytes().all(|b| b.is_ascii_hexdigit()) {
            let mut key = [0u8; 32];
            for (i, k) in key.iter_mut().enumerate() {
                // 2 hex digits, checked above.
                *k = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).map_err(|e| e.to_string())?;
            }
            return Ok(key);
        }
    }
    if bytes.len() == 32 {
        let mut key = [0u8; 32];
        key.copy_from_slice(bytes);
        return Ok(key);
    }
    Err(format!(
        "expected 32 raw bytes or 64 hex digits, found {} bytes",
        bytes.len()
    ))
}

/// One received frame, undecoded (the crate's `MAVLinkMessageRaw`, but copyable so the fault
/// injector can duplicate it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawFrame {
    /// MAVLink 1.
    V1(MAVLinkV1MessageRaw),
    /// MAVLink 2.
    V2(MAVLinkV2MessageRaw),
}

impl From<MAVLinkMessageRaw> for RawFrame {
    fn from(m: MAVLinkMessageRaw) -> Self {
        match m {
            MAVLinkMessageRaw::V1(f) => RawFrame::V1(f),
            MAVLinkMessageRaw::V2(f) => RawFrame::V2(f),
        }
    }
}

impl RawFrame {
    /// The encoded frame bytes, mutable (for corruption).
    pub fn bytes_mut(&mut self) -> &mut [u8] {
        match self {
            RawFrame::V1(f) => {
                let n = f.raw_bytes().len();
                &mut f.as_mut_slice()[..n]
            }
            RawFrame::V2(f) => {
                let n = f.raw_bytes().len();
                &mut f.as_mut_slice()[..n]
            }
        }
    }

    /// Whether the CRC still matches (false after most corruptions).
    pub fn crc_ok(&self) -> bool {
        match self {
            RawFrame::V1(f) => f.has_valid_crc::<MavMessage>(),
            RawFrame::V2(f) => f.has_valid_crc::<MavMessage>(),
        }
    }

    fn header(&self) -> MavHeader {
        match self {
            RawFrame::V1(f) => MavHeader {
                system_id: u32::from(f.system_id()),
                component_id: f.component_id(),
                sequence: f.sequence(),
            },
            RawFrame::V2(f) => MavHeader {
                system_id: f.system_id(),
                component_id: f.component_id(),
                sequence: f.sequence(),
            },
        }
    }

    fn parse(&self) -> Option<MavMessage> {
        match self {
            RawFrame::V1(f) => MavMessage::parse(
                mavlink::MavlinkVersion::V1,
                u32::from(f.message_id()),
                f.payload(),
            )
            .ok(),
            RawFrame::V2(f) => {
                MavMessage::parse(mavlink::MavlinkVersion::V2, f.message_id(), f.payload()).ok()
            }
        }
    }
}

/// Why an incoming frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// Unsigned (or MAVLink 1) while signing is required.
    Unsigned,
    /// The signature does not match the key (or no key is set).
    BadSignature,
    /// Timestamp not newer than the last accepted one of its stream.
    Replay {
        /// The frame's timestamp.
        timestamp: u64,
        /// The stream's last accepted timestamp.
        last: u64,
    },
    /// A new stream whose timestamp lags the vehicle clock by more than a minute.
    Stale {
        /// The frame's timestamp.
        timestamp: u64,
        /// The vehicle clock.
        clock: u64,
    },
}

/// Counters of the signing checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SigningStats {
    /// Correctly signed frames accepted.
    pub accepted_signed: u64,
    /// Unsigned frames accepted (signing not required).
    pub accepted_unsigned: u64,
    /// Unsigned frames refused.
    pub rejected_unsigned: u64,
    /// Frames with a wrong signature refused.
    pub rejected_bad_signature: u64,
    /// Replayed frames refused.
    pub rejected_replay: u64,
    /// Stale new streams refused.
    pub rejected_stale: u64,
    /// SETUP_SIGNING messages applied.
    pub setups: u64,
}

/// Signing configuration of the emulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SigningConfig {
    /// The key, if any (also settable by SETUP_SIGNING).
    pub key: Option<[u8; 32]>,
    /// Refuse unsigned frames.
    pub require: bool,
}

/// The vehicle's signing state: key, per-stream timestamps, clock, counters.
#[derive(Debug, Clone)]
pub struct Signing {
    key: Option<[u8; 32]>,
    require: bool,
    streams: BTreeMap<(u8, u32, u8), u64>,
    clock: u64,
    /// What the checks did.
    pub stats: SigningStats,
}

impl Signing {
    /// The state for `cfg`.
    pub fn new(cfg: SigningConfig) -> Self {
        Self {
            key: cfg.key,
            require: cfg.require,
            streams: BTreeMap::new(),
            clock: 0,
            stats: SigningStats::default(),
        }
    }

    /// Whether outgoing frames are signed.
    pub fn active(&self) -> bool {
        self.key.is_some()
    }

    /// Checks `raw`; on success parses it into header and message (`Ok(None)`: a frame that
    /// passed but does not parse, e.g. an unknown message).
    pub fn accept(&mut self, raw: &RawFrame) -> Result<Option<(MavHeader, MavMessage)>, Rejection> {
        match raw {
            RawFrame::V2(f) if f.incompatibility_flags() & IFLAG_SIGNED != 0 => {
                self.check_signed(f)?;
                self.stats.accepted_signed += 1;
            }
            _ if self.require => {
                self.stats.rejected_unsigned += 1;
                return Err(Rejection::Unsigned);
            }
            _ => self.stats.accepted_unsigned += 1,
        }
        let header = raw.header();
        let parsed = raw.parse();
        if let Some(MavMessage::SETUP_SIGNING(s)) = &parsed {
            self.key = if s.secret_key.iter().all(|b| *b == 0) {
                None
            } else {
                Some(s.secret_key)
            };
            self.clock = self.clock.max(s.initial_timestamp);
            self.streams.clear();
            self.stats.setups += 1;
        }
        Ok(parsed.map(|m| (header, m)))
    }

    fn check_signed(&mut self, f: &MAVLinkV2MessageRaw) -> Result<(), Rejection> {
        let Some(key) = self.key else {
            self.stats.rejected_bad_signature += 1;
            return Err(Rejection::BadSignature);
        };
        let mut sig = [0u8; 6];
        f.calculate_signature(&key, &mut sig);
        if sig != f.signature_value() {
            self.stats.rejected_bad_signature += 1;
            return Err(Rejection::BadSignature);
        }
        self.clock = self.clock.max(timestamp_now());
        let ts = f.signature_timestamp();
        let stream = (f.signature_link_id(), f.system_id(), f.component_id());
        match self.streams.get(&stream) {
            Some(&last) if ts <= last => {
                self.stats.rejected_replay += 1;
                return Err(Rejection::Replay {
                    timestamp: ts,
                    last,
                });
            }
            None if ts + STALE_LIMIT < self.clock => {
                self.stats.rejected_stale += 1;
                return Err(Rejection::Stale {
                    timestamp: ts,
                    clock: self.clock,
                });
            }
            _ => {}
        }
        self.streams.insert(stream, ts);
        self.clock = self.clock.max(ts);
        Ok(())
    }

    /// `msg` as a frame signed with the current key (None without a key).
    pub fn sign(&mut self, header: MavHeader, msg: &MavMessage) -> Option<MAVLinkV2MessageRaw> {
        let key = self.key?;
        self.clock = self.clock.max(timestamp_now()) + 1;
        Some(sign_frame(&key, VEHICLE_LINK_ID, self.clock, header, msg))
    }
}

/// Builds a MAVLink 2 frame of `msg` signed with `key`, `link_id` and `timestamp`
/// (10 µs units since 2015-01-01).
pub fn sign_frame(
    key: &[u8; 32],
    link_id: u8,
    timestamp: u64,
    header: MavHeader,
    msg: &MavMessage,
) -> MAVLinkV2MessageRaw {
    let mut f = MAVLinkV2MessageRaw::new();
    f.serialize_message_for_signing(header, msg);
    *f.signature_link_id_mut() = link_id;
    f.signature_timestamp_bytes_mut()
        .copy_from_slice(&timestamp.to_le_bytes()[..6]);
    let mut sig = [0u8; 6];
    f.calculate_signature(key, &mut sig);
    f.signature_value_mut().copy_from_slice(&sig);
    f
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{MavCmd, COMMAND_LONG_DATA};

    fn msg() -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
            param1: 148.0,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        })
    }

    fn hdr() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 7,
        }
    }

    const KEY: [u8; 32] = [7u8; 32];

    #[test]
    fn keys_parse_from_hex_or_raw_and_bad_ones_say_why() {
        let hex = "07".repeat(32);
        assert_eq!(parse_key(hex.as_bytes()).unwrap(), KEY);
        assert_eq!(parse_key(format!(" 0x{hex}\n").as_bytes()).unwrap(), KEY);
        assert_eq!(parse_key(&KEY).unwrap(), KEY);
        assert!(parse_key(b"abc").unwrap_err().contains("found 3 bytes"));
        assert!(parse_key("zz".repeat(32).as_bytes()).is_err());
        let e = load_key(Path::new("/nonexistent/key"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/key"), "{e}");
    }

    #[test]
    fn required_signing_rejects_unsigned_wrong_key_replay_and_stale() {
        let mut s = Signing::new(SigningConfig {
            key: Some(KEY),
            require: true,
        });
        let mut unsigned = MAVLinkV2MessageRaw::new();
        unsigned.serialize_message(hdr(), &msg());
        assert_eq!(
            s.accept(&RawFrame::V2(unsigned)).unwrap_err(),
            Rejection::Unsigned
        );
        let now = timestamp_now();
        let wrong = sign_frame(&[8u8; 32], 1, now, hdr(), &msg());
        assert_eq!(
            s.accept(&RawFrame::V2(wrong)).unwrap_err(),
            Rejection::BadSignature
        );
        let good = sign_frame(&KEY, 1, now, hdr(), &msg());
        let (h, m) = s.accept(&RawFrame::V2(good)).unwrap().unwrap();
        assert_eq!((h.system_id, m), (255, msg()));
        assert!(matches!(
            s.accept(&RawFrame::V2(good)).unwrap_err(),
            Rejection::Replay { .. }
        ));
        let stale = sign_frame(&KEY, 2, now - 2 * STALE_LIMIT, hdr(), &msg());
        assert!(matches!(
            s.accept(&RawFrame::V2(stale)).unwrap_err(),
            Rejection::Stale { .. }
        ));
        let newer = sign_frame(&KEY, 1, now + 1, hdr(), &msg());
        assert!(s.accept(&RawFrame::V2(newer)).is_ok());
        assert_eq!(s.stats.accepted_signed, 2);
        assert_eq!(
            (
                s.stats.rejected_unsigned,
                s.stats.rejected_bad_signature,
                s.stats.rejected_replay,
                s.stats.rejected_stale
            ),
            (1, 1, 1, 1)
        );
    }

    #[test]
    fn outgoing_frames_verify_with_the_key_and_timestamps_grow() {
        let mut s = Signing::new(SigningConfig {
            key: Some(KEY),
            require: false,
        });
        let a = s.sign(hdr(), &msg()).unwrap();
        let b = s.sign(hdr(), &msg()).unwrap();
        assert!(b.signature_timestamp() > a.signature_timestamp());
        assert!(a.signature_timestamp().abs_diff(timestamp_now()) < 100_000);
        let mut other = Signing::new(SigningConfig {
            key: Some(KEY),
            require: true,
        });
        assert!(other.accept(&RawFrame::V2(a)).is_ok());
        assert!(other.accept(&RawFrame::V2(b)).is_ok());
    }
}
