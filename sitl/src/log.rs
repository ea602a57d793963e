//! Flight log: state samples (CSV, ≥ 50 Hz sim time) and events (mode changes, mission
//! progress, captures, protocol outcomes).
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::SitlError;

/// One sampled vehicle state.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSample {
    /// Simulated time since boot, s.
    pub t_s: f64,
    /// Flight mode name in the personality's vocabulary.
    pub mode: &'static str,
    /// Whether the motors are armed.
    pub armed: bool,
    /// Position, NED m from home.
    pub pos_ned_m: [f64; 3],
    /// Velocity, NED m/s.
    pub vel_ned_m_s: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy_rad: [f64; 3],
    /// Collective thrust, N.
    pub thrust_n: f64,
    /// Latitude, longitude (deg), altitude AMSL (m).
    pub lat_deg: f64,
    /// Longitude, deg.
    pub lon_deg: f64,
    /// Altitude AMSL, m.
    pub alt_m: f64,
    /// Current mission item.
    pub mission_seq: u16,
}

/// A discrete event.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Simulated time, s.
    pub t_s: f64,
    /// Event kind: `mode`, `arm`, `disarm`, `mission_current`, `item_reached`, `mission_done`,
    /// `capture`, `upload`, `statustext`, `command`.
    pub kind: &'static str,
    /// Free text (no commas).
    pub detail: String,
}

/// A log record.
#[derive(Debug, Clone, PartialEq)]
pub enum LogRecord {
    /// A state sample.
    State(StateSample),
    /// An event.
    Event(Event),
}

/// Writes state samples to `FILE` and events to `FILE` with `.events.csv` appended to the
/// stem (e.g. `flight.csv` → `flight.events.csv`).
pub struct FlightLogWriter {
    states: std::io::BufWriter<std::fs::File>,
    events: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
    events_path: PathBuf,
}

/// Path of the events file that goes with a state log at `path`.
pub fn events_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "flight".into());
    path.with_file_name(format!("{stem}.events.csv"))
}

impl FlightLogWriter {
    /// Creates (truncates) both files and writes their headers.
    pub fn create(path: &Path) -> Result<Self, SitlError> {
        let events_path = events_path(path);
        let open = |p: &Path| {
            std::fs::File::create(p)
                .map(std::io::BufWriter::new)
                .map_err(|source| SitlError::Log {
                    path: p.to_path_buf(),
                    source,
                })
        };
        let mut w = Self {
            states: open(path)?,
            events: open(&events_path)?,
            path: path.to_path_buf(),
            events_path,
        };
        let r1 = writeln!(
            w.states,
            "t_s,mode,armed,n_m,e_m,d_m,vn_m_s,ve_m_s,vd_m_s,roll_rad,pitch_rad,yaw_rad,thrust_n,lat_deg,lon_deg,alt_m,mission_seq"
        );
        let r2 = writeln!(w.events, "t_s,kind,detail");
        w.check(r1, false)?;
        w.check(r2, true)?;
        Ok(w)
    }

    fn check(&self, r: std::io::Result<()>, events: bool) -> Result<(), SitlError> {
        r.map_err(|source| SitlError::Log {
            path: if events {
                self.events_path.clone()
            } else {
                self.path.clone()
            },
            source,
        })
    }

    /// Appends records.
    pub fn write(&mut self, records: &[LogRecord]) -> Result<(), SitlError> {
        for r in records {
            match r {
                LogRecord::State(s) => {
                    let res = writeln!(
                        self.states,
                        "{:.4},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.4},{:.4},{:.2},{:.8},{:.8},{:.3},{}",
                        s.t_s,
                        s.mode,
                        u8::from(s.armed),
                        s.pos_ned_m[0],
                        s.pos_ned_m[1],
                        s.pos_ned_m[2],
                        s.vel_ned_m_s[0],
                        s.vel_ned_m_s[1],
                        s.vel_ned_m_s[2],
                        s.rpy_rad[0],
                        s.rpy_rad[1],
                        s.rpy_rad[2],
                        s.thrust_n,
                        s.lat_deg,
                        s.lon_deg,
                        s.alt_m,
                        s.mission_seq
                    );
                    self.check(res, false)?;
                }
                LogRecord::Event(e) => {
                    let res = writeln!(
                        self.events,
                        "{:.4},{},{}",
                        e.t_s,
                        e.kind,
                        e.detail.replace(',', ";")
                    );
                    self.check(res, true)?;
                }
            }
        }
        Ok(())
    }

    /// Flushes both files.
    pub fn flush(&mut self) -> Result<(), SitlError> {
        let r = self.states.flush();
        self.check(r, false)?;
        let r = self.events.flush();
        self.check(r, true)
    }
}
