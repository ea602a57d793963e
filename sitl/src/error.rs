//! Typed errors of the emulator library.
use std::path::PathBuf;

/// Everything that can go wrong in the emulator library.
#[derive(Debug, thiserror::Error)]
pub enum SitlError {
    /// The `--listen` address is not of the form `udpin:HOST:PORT`, `tcpin:HOST:PORT` or
    /// `serial:PATH:BAUD`.
    #[error("invalid listen address {address:?}: {reason}")]
    InvalidAddress {
        /// The address as given.
        address: String,
        /// Why it was refused.
        reason: &'static str,
    },
    /// Binding or accepting on the listen address failed.
    #[error("cannot listen on {address}: {source}")]
    Listen {
        /// The address as given.
        address: String,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The serial device of `--listen serial:PATH:BAUD` could not be opened.
    #[error("cannot open serial port {path} at {baud} baud: {source}")]
    Serial {
        /// The device path.
        path: PathBuf,
        /// The baud rate asked for.
        baud: u32,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// Sending a MAVLink frame failed.
    #[error("MAVLink send failed: {0}")]
    Send(String),
    /// Receiving from the transport failed for a reason other than a timeout or a bad frame.
    #[error("MAVLink receive failed: {0}")]
    Recv(String),
    /// The flight log could not be created or written.
    #[error("flight log {path}: {source}")]
    Log {
        /// The log file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// A configuration value is out of its valid range.
    #[error("invalid configuration {field} = {value}: {reason}")]
    Config {
        /// Which field.
        field: &'static str,
        /// The offending value, printed.
        value: String,
        /// Why it was refused.
        reason: &'static str,
    },
    /// A signing key file is missing or malformed.
    #[error("signing key {path}: {reason}")]
    SigningKey {
        /// The key file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}
