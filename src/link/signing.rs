//! MAVLink 2 message signing on the ground-station side
//! (<https://mavlink.io/en/guide/message_signing.html>).
//!
//! With a [`LinkSigning`] in [`super::LinkConfig::signing`] every frame the link sends is
//! signed: link id, a 48-bit timestamp (10 µs units since 2015-01-01 00:00 UTC, strictly
//! increasing per link) and the first 6 bytes of SHA-256(key ‖ frame ‖ link id ‖ timestamp)
//! (the `mavlink` crate's `mav2-message-signing` implementation). Incoming frames are verified
//! with the same key; unsigned ones are dropped unless `accept_unsigned` is set.
//!
//! [`Link::setup_signing`] provisions a vehicle with SETUP_SIGNING (send it over a link you
//! trust; the message carries the key in clear). The protocol has no acknowledgement: check it
//! took by reconnecting with the key and discovering the vehicle again.
//!
//! Key files ([`load_key`]): exactly 32 raw bytes, or text with exactly 64 hex digits
//! (surrounding whitespace and an optional `0x` allowed). Anything else is
//! [`LinkError::SigningKey`] naming the file.

use std::path::Path;

use mavlink::dialects::ardupilotmega::{MavMessage, SETUP_SIGNING_DATA};

use super::{Link, LinkError};

/// A 32-byte signing secret (its Debug output does not show it).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct SigningKey(pub [u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(<32 bytes, hidden>)")
    }
}

/// Signing options of a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkSigning {
    /// The shared secret.
    pub key: SigningKey,
    /// Our link id (one per physical channel of this GCS).
    pub link_id: u8,
    /// Also accept unsigned incoming frames (e.g. a vehicle not yet provisioned).
    pub accept_unsigned: bool,
}

impl LinkSigning {
    /// Signing with `key` on link id 0, unsigned frames refused.
    pub fn new(key: SigningKey) -> Self {
        Self {
            key,
            link_id: 0,
            accept_unsigned: false,
        }
    }
}

/// Seconds between 1970-01-01 and 2015-01-01 (the signing epoch).
const EPOCH_2015_UNIX_S: u64 = 1_420_070_400;

/// Now as a signing timestamp: 10 µs units since 2015-01-01 00:00 UTC.
pub fn timestamp_now() -> u64 {
    let us = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros())
        .unwrap_or(0);
    (us.saturating_sub(u128::from(EPOCH_2015_UNIX_S) * 1_000_000) / 10) as u64
}

/// Reads a signing key file (32 raw bytes or 64 hex digits).
pub fn load_key(path: &Path) -> Result<SigningKey, LinkError> {
    let bad = |reason: String| LinkError::SigningKey {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    parse_key(&bytes).map_err(bad)
}

/// Parses key file contents (see [`load_key`]).
pub fn parse_key(bytes: &[u8]) -> Result<SigningKey, String> {
    if let Ok(text) = std::str::from_utf8(bytes) {
        let t = text.trim();
        let t = t
            .strip_prefix("0x")
            .or_else(|| t.strip_prefix("0X"))
            .unwrap_or(t);
        if t.len() == 64 && t.bytes().all(|b| b.is_ascii_hexdigit()) {
            let mut key = [0u8; 32];
            for (i, k) in key.iter_mut().enumerate() {
                *k = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).map_err(|e| e.to_string())?;
            }
            return Ok(SigningKey(key));
        }
    }
    if bytes.len() == 32 {
        let mut key = [0u8; 32];
        key.copy_from_slice(bytes);
        return Ok(SigningKey(key));
    }
    Err(format!(
        "expected 32 raw bytes or 64 hex digits, found {} bytes",
        bytes.len()
    ))
}

impl Link {
    /// Sends SETUP_SIGNING with `key` and the current timestamp to the discovered vehicle
    /// (three times: there is no acknowledgement). An all-zero key disables signing.
    pub fn setup_signing(&mut self, key: &SigningKey) -> Result<(), LinkError> {
        let (sys, comp) = self.target()?;
        let msg = MavMessage::SETUP_SIGNING(SETUP_SIGNING_DATA {
            initial_timestamp: timestamp_now(),
            target_system: sys,
            target_component: comp,
            secret_key: key.0,
        });
        for _ in 0..3 {
            self.send(&msg)?;
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_files_hex_or_raw_and_errors_name_the_file() {
        let hex = "a5".repeat(32);
        assert_eq!(parse_key(hex.as_bytes()).unwrap(), SigningKey([0xa5; 32]));
        assert_eq!(
            parse_key(format!("0x{hex}\n").as_bytes()).unwrap(),
            SigningKey([0xa5; 32])
        );
        assert_eq!(parse_key(&[3u8; 32]).unwrap(), SigningKey([3; 32]));
        assert!(parse_key(&[3u8; 31])
            .unwrap_err()
            .contains("found 31 bytes"));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("short.key");
        std::fs::write(&p, "abcd").unwrap();
        let e = load_key(&p).unwrap_err().to_string();
        assert!(
            e.contains("short.key") && e.contains("64 hex digits"),
            "{e}"
        );
        assert!(!format!("{:?}", SigningKey([0xa5; 32])).contains("165"));
    }

    #[test]
    fn timestamps_count_10_us_since_2015() {
        let t = timestamp_now();
        // 2026 is about 11 years after 2015: 11 × 365.25 × 86400 × 1e5 ≈ 3.5e13.
        assert!((3.0e13..6.0e13).contains(&(t as f64)), "{t}");
    }
}
