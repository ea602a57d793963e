//! The trajectory CSV (`trajectory.csv`): write and read a [`SampledTrajectory`]
//! with its view events, losslessly (floats in Rust's shortest round-trip form).
//!
//! ```text
//! # scanplan trajectory v1; frame ENU m about origin lat_deg=47.6573 lon_deg=-122.3076 alt_amsl_m=50
//! # home_enu_m=-30.5 2.25 0
//! kind,index,t_s,r_e_m,r_n_m,r_u_m,v_e_m_s,…,look_at_u_m
//! sample,0,0,…
//! node,0,0,…
//! view,3,4.25,…
//! ```
//!
//! Lines starting with `#` before the header are metadata (`key=value` words;
//! the origin of the local ENU frame and the home point, both optional). Rows,
//! one of four kinds (column `kind`):
//! - `sample` — the trajectory at the sample rate (and at the final time):
//!   every column but `look_at_*`; `index` is the sample number. ω and τ are
//!   empty when the file was written without the optimiser's [`Trajectory`];
//! - `node` — the optimiser's nodes (exact node states and controls; `index` =
//!   node). Read back they are checked but not part of the [`SampledTrajectory`];
//! - `view` — a planned view: `index` = view id, `t_s`, position `r_*` and
//!   `look_at_*`; the other columns empty;
//! - `capture` — an image taken in passing ([`CaptureKind::InPassing`]), laid
//!   out as `view` (its `index` follows the views' ids).
//!
//! Columns: q is the attitude body FLU → ENU (w, x, y, z); ω body rate (FLU),
//! rad/s; thrust body (0, 0, T) N; torque body N·m; `cam_*` the camera axis
//! in ENU (the heading pitched by the camera pitch: a gimbal's, or body x);
//! yaw ENU rad (heading of body x, from east, counter-clockwise); camera
//! pitch rad from the horizon (negative down). Rows of each kind in increasing time.

use std::path::{Path, PathBuf};

use nalgebra::{Point3, UnitQuaternion, Vector3};

use super::model::{boresight, camera_axis_of, rotation, Control, State};
use super::sampled::{interpolate, CaptureKind, SampledTrajectory, TrajectorySample, ViewEvent};
use super::scvx::Trajectory;
use crate::frames::Geodetic;
use crate::output::{write_atomic, OutputError};

/// The header line.
pub const COLUMNS: [&str; 34] = [
    "kind",
    "index",
    "t_s",
    "r_e_m",
    "r_n_m",
    "r_u_m",
    "v_e_m_s",
    "v_n_m_s",
    "v_u_m_s",
    "a_e_m_s2",
    "a_n_m_s2",
    "a_u_m_s2",
    "q_w",
    "q_x",
    "q_y",
    "q_z",
    "omega_x_rad_s",
    "omega_y_rad_s",
    "omega_z_rad_s",
    "thrust_x_n",
    "thrust_y_n",
    "thrust_z_n",
    "torque_x_nm",
    "torque_y_nm",
    "torque_z_nm",
    "cam_e",
    "cam_n",
    "cam_u",
    "yaw_enu_rad",
    "yaw_rate_rad_s",
    "camera_pitch_rad",
    "look_at_e_m",
    "look_at_n_m",
    "look_at_u_m",
];

/// A trajectory CSV that could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be read.
    #[error("cannot read trajectory CSV {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A line is malformed.
    #[error("trajectory CSV {path}, line {line}, column {column} ({name}): {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The column's name.
        name: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The file has no sample rows (or only one).
    #[error("trajectory CSV {path}: {samples} sample rows, expected at least 2")]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Sample rows found.
        samples: usize,
    },
    /// Writing failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// The metadata lines.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CsvMeta {
    /// Geodetic origin of the ENU frame of the file.
    pub origin: Option<Geodetic>,
    /// The take-off (home) ground point, ENU m.
    pub home_enu_m: Option<Point3<f64>>,
}

/// What [`read`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryFile {
    /// Metadata.
    pub meta: CsvMeta,
    /// Samples and view events.
    pub trajectory: SampledTrajectory,
    /// Node rows read (checked, not otherwise used).
    pub nodes: usize,
}

fn num(x: f64) -> String {
    format!("{x}")
}

/// The state and control at time `t` by the same rule as [`Trajectory::sampled`]
/// (linear interpolation of [`Trajectory::dense`]).
struct Dense {
    fine: Vec<(f64, State, Control)>,
}

impl Dense {
    fn of(tr: &Trajectory) -> Self {
        Self { fine: tr.dense() }
    }

    fn at(&self, t: f64) -> Option<(State, Control)> {
        let f = &self.fine;
        if f.is_empty() {
            return None;
        }
        let j = f.partition_point(|e| e.0 < t).saturating_sub(1);
        Some(interpolate(f, j, t))
    }
}

/// Writes `traj` (and, given the optimiser's `nodes`, its body rates, torques
/// and node rows) to `path`, atomically.
pub fn write(
    path: &Path,
    traj: &SampledTrajectory,
    nodes: Option<&Trajectory>,
    meta: &CsvMeta,
) -> Result<(), CsvError> {
    let mut text = String::new();
    text.push_str("# scanplan trajectory v1; frame ENU m");
    if let Some(o) = meta.origin {
        text.push_str(&format!(
            " about origin lat_deg={} lon_deg={} alt_amsl_m={}",
            o.lat_deg, o.lon_deg, o.alt_amsl_m
        ));
    }
    text.push('\n');
    if let Some(h) = meta.home_enu_m {
        text.push_str(&format!("# home_enu_m={} {} {}\n", h.x, h.y, h.z));
    }
    let dense = nodes.map(Dense::of);
    let mut lines = vec![COLUMNS.join(",")];
    lines.extend(
        traj.samples
            .iter()
            .enumerate()
            .map(|(i, s)| sample_row(i, s, dense.as_ref())),
    );
    if let Some(tr) = nodes {
        lines.extend((0..tr.states.len()).map(|k| node_row(tr, k)));
    }
    lines.extend(traj.views.iter().map(view_row));
    for l in lines {
        text.push_str(&l);
        text.push('\n');
    }
    write_atomic(path, |w| w.write_all(text.as_bytes()))?;
    Ok(())
}

fn empty3() -> [String; 3] {
    ["", "", ""].map(String::from)
}

/// The `sample` row of sample `i` (ω and τ from `dense` when given).
fn sample_row(i: usize, s: &TrajectorySample, dense: Option<&Dense>) -> String {
    let (om, tq) = match dense.and_then(|d| d.at(s.t_s)) {
        Some((x, u)) => ([x[10], x[11], x[12]].map(num), [u[1], u[2], u[3]].map(num)),
        None => (empty3(), empty3()),
    };
    let c = s.camera_dir_enu();
    let mut f: Vec<String> = vec!["sample".into(), i.to_string(), num(s.t_s)];
    f.extend(s.position_enu_m.iter().map(|x| num(*x)));
    f.extend(s.velocity_enu_m_s.iter().map(|x| num(*x)));
    f.extend(s.accel_enu_m_s2.iter().map(|x| num(*x)));
    f.extend(s.attitude_wxyz.iter().map(|x| num(*x)));
    f.extend(om);
    f.extend([num(0.0), num(0.0), num(s.thrust_n)]);
    f.extend(tq);
    f.extend(c.iter().map(|x| num(*x)));
    f.extend([s.yaw_enu_rad, s.yaw_rate_rad_s, s.camera_pitch_rad].map(num));
    f.extend(empty3());
    f.join(",")
}

/// The `node` row of node `k` of the optimiser's trajectory.
fn node_row(tr: &Trajectory, k: usize) -> String {
    let (x, u) = (&tr.states[k], &tr.controls[k]);
    let q = x.fixed_rows::<4>(6).into_owned();
    let qn = q / q.norm();
    let uq = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qn[0], qn[1], qn[2], qn[3]));
    let (c, _) = boresight(&qn);
    let om = x.fixed_rows::<3>(10).into_owned();
    let cdot = rotation(&qn) * Vector3::new(0.0, om.z, -om.y);
    let h2 = (c.x * c.x + c.y * c.y).max(1e-12);
    let acc = tr.model.f(x, u).fixed_rows::<3>(3).into_owned();
    let mut f: Vec<String> = vec!["node".into(), k.to_string(), num(tr.node_times_s[k])];
    f.extend((0..6).map(|i| num(x[i])));
    f.extend(acc.iter().map(|x| num(*x)));
    f.extend([uq.w, uq.i, uq.j, uq.k].map(num));
    f.extend(om.iter().map(|x| num(*x)));
    f.extend([num(0.0), num(0.0), num(u[0])]);
    f.extend((1..4).map(|i| num(u[i])));
    let cam = camera_axis_of(&tr.model.camera, x);
    f.extend(cam.iter().map(|x| num(*x)));
    f.extend([
        num(c.y.atan2(c.x)),
        num((c.x * cdot.y - c.y * cdot.x) / h2),
        num(cam.z.atan2(cam.xy().norm())),
    ]);
    f.extend(empty3());
    f.join(",")
}

/// The `view` or `capture` row of a view event.
fn view_row(v: &ViewEvent) -> String {
    let kind = match v.kind {
        CaptureKind::View => "view",
        CaptureKind::InPassing => "capture",
    };
    let mut f: Vec<String> = vec![kind.into(), v.view_id.to_string(), num(v.t_s)];
    f.extend(v.position_enu_m.iter().map(|x| num(*x)));
    f.extend(std::iter::repeat_n(String::new(), 25));
    f.extend(v.look_at_enu_m.iter().map(|x| num(*x)));
    f.join(",")
}

struct Row<'a> {
    path: &'a Path,
    line: usize,
    fields: Vec<&'a str>,
}

impl Row<'_> {
    fn err(&self, col: usize, message: String) -> CsvError {
        CsvError::Parse {
            path: self.path.to_path_buf(),
            line: self.line,
            column: col + 1,
            name: COLUMNS[col].into(),
            message,
        }
    }

    fn f(&self, col: usize) -> Result<f64, CsvError> {
        let s = self.fields[col].trim();
        let x: f64 = s
            .parse()
            .map_err(|_| self.err(col, format!("{s:?} is not a number")))?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(col, format!("{s:?} is not finite")))
        }
    }

    fn opt(&self, col: usize) -> Result<Option<f64>, CsvError> {
        if self.fields[col].trim().is_empty() {
            Ok(None)
        } else {
            self.f(col).map(Some)
        }
    }

    fn v3(&self, col: usize) -> Result<Vector3<f64>, CsvError> {
        Ok(Vector3::new(
            self.f(col)?,
            self.f(col + 1)?,
            self.f(col + 2)?,
        ))
    }

    fn index(&self) -> Result<usize, CsvError> {
        let s = self.fields[1].trim();
        s.parse()
            .map_err(|_| self.err(1, format!("{s:?} is not a non-negative integer")))
    }

    fn empty(&self, cols: std::ops::Range<usize>, kind: &str) -> Result<(), CsvError> {
        for c in cols {
            if !self.fields[c].trim().is_empty() {
                return Err(self.err(c, format!("expected empty in a {kind} row")));
            }
        }
        Ok(())
    }
}

fn parse_meta(path: &Path, line: usize, text: &str, meta: &mut CsvMeta) -> Result<(), CsvError> {
    let bad = |message: String| CsvError::Parse {
        path: path.to_path_buf(),
        line,
        column: 1,
        name: "#".into(),
        message,
    };
    let words: Vec<&str> = text.split_whitespace().collect();
    let value = |key: &str| -> Result<Option<Vec<f64>>, CsvError> {
        let Some(i) = words.iter().position(|w| w.starts_with(&format!("{key}="))) else {
            return Ok(None);
        };
        let mut vals = vec![&words[i][key.len() + 1..]];
        vals.extend(
            words[i + 1..]
                .iter()
                .take_while(|w| !w.contains('='))
                .copied(),
        );
        vals.iter()
            .filter(|v| !v.is_empty())
            .map(|v| {
                v.trim_end_matches([';', ','])
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| bad(format!("{key}: {v:?} is not a number")))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    };
    if let (Some(lat), Some(lon), Some(alt)) =
        (value("lat_deg")?, value("lon_deg")?, value("alt_amsl_m")?)
    {
        meta.origin = Some(Geodetic {
            lat_deg: lat[0],
            lon_deg: lon[0],
            alt_amsl_m: alt[0],
        });
    }
    if let Some(h) = value("home_enu_m")? {
        let [x, y, z] = h[..] else {
            return Err(bad(format!(
                "home_enu_m has {} numbers, expected 3",
                h.len()
            )));
        };
        meta.home_enu_m = Some(Point3::new(x, y, z));
    }
    Ok(())
}

/// Reads a trajectory CSV written by [`write()`] (or by hand with the same
/// header). Errors name the file, line and column.
pub fn read(path: &Path) -> Result<TrajectoryFile, CsvError> {
    let text = std::fs::read_to_string(path).map_err(|source| CsvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut r = Reader {
        path,
        meta: CsvMeta::default(),
        header_seen: false,
        samples: Vec::new(),
        views: Vec::new(),
        view_lines: Vec::new(),
        nodes: 0,
        last_node_t: f64::NEG_INFINITY,
    };
    for (i, raw) in text.lines().enumerate() {
        let l = raw.trim_end_matches('\r');
        if !l.trim().is_empty() {
            r.line(i + 1, l)?;
        }
    }
    r.finish(text.lines().count())
}

/// What [`read`] has read so far.
struct Reader<'a> {
    path: &'a Path,
    meta: CsvMeta,
    header_seen: bool,
    samples: Vec<TrajectorySample>,
    views: Vec<ViewEvent>,
    /// The line of each view.
    view_lines: Vec<usize>,
    nodes: usize,
    last_node_t: f64,
}

impl Reader<'_> {
    fn parse_err(&self, line: usize, column: usize, name: &str, message: String) -> CsvError {
        CsvError::Parse {
            path: self.path.to_path_buf(),
            line,
            column,
            name: name.into(),
            message,
        }
    }

    /// One non-empty line `l` (number `line`).
    fn line(&mut self, line: usize, l: &str) -> Result<(), CsvError> {
        if !self.header_seen {
            if let Some(m) = l.strip_prefix('#') {
                return parse_meta(self.path, line, m, &mut self.meta);
            }
            self.header(line, l)?;
            self.header_seen = true;
            return Ok(());
        }
        let fields: Vec<&str> = l.split(',').collect();
        if fields.len() != COLUMNS.len() {
            return Err(self.parse_err(
                line,
                fields.len().min(COLUMNS.len()),
                COLUMNS[fields.len().clamp(1, COLUMNS.len()) - 1],
                format!("{} fields, expected {}", fields.len(), COLUMNS.len()),
            ));
        }
        let row = Row {
            path: self.path,
            line,
            fields,
        };
        let kind = row.fields[0].trim();
        match kind {
            "sample" | "node" => self.state_row(&row, kind),
            "view" | "capture" => self.view_row(&row, kind),
            other => Err(row.err(
                0,
                format!("{other:?}, expected sample, node, view or capture"),
            )),
        }
    }

    /// The header line: exactly [`COLUMNS`].
    fn header(&self, line: usize, l: &str) -> Result<(), CsvError> {
        let got: Vec<&str> = l.split(',').map(str::trim).collect();
        for (c, want) in COLUMNS.iter().enumerate() {
            if got.get(c) != Some(want) {
                return Err(self.parse_err(
                    line,
                    c + 1,
                    want,
                    format!(
                        "header has {:?}, expected {want:?} (header: {})",
                        got.get(c).copied().unwrap_or(""),
                        COLUMNS.join(",")
                    ),
                ));
            }
        }
        if got.len() != COLUMNS.len() {
            return Err(self.parse_err(
                line,
                COLUMNS.len() + 1,
                "(end)",
                format!(
                    "header has {} columns, expected {}",
                    got.len(),
                    COLUMNS.len()
                ),
            ));
        }
        Ok(())
    }

    /// A `sample` or `node` row.
    fn state_row(&mut self, row: &Row<'_>, kind: &str) -> Result<(), CsvError> {
        let (idx, sample) = parse_state(row, kind)?;
        let t_s = sample.t_s;
        if kind == "node" {
            if idx != self.nodes {
                return Err(row.err(1, format!("node {idx}, expected {}", self.nodes)));
            }
            if t_s < self.last_node_t {
                return Err(row.err(2, format!("t_s {t_s} decreases from {}", self.last_node_t)));
            }
            self.last_node_t = t_s;
            self.nodes += 1;
            return Ok(());
        }
        if idx != self.samples.len() {
            return Err(row.err(1, format!("sample {idx}, expected {}", self.samples.len())));
        }
        if let Some(prev) = self.samples.last() {
            if t_s <= prev.t_s {
                return Err(row.err(2, format!("t_s {t_s} does not increase from {}", prev.t_s)));
            }
        }
        self.samples.push(sample);
        Ok(())
    }

    /// A `view` or `capture` row.
    fn view_row(&mut self, row: &Row<'_>, kind: &str) -> Result<(), CsvError> {
        let view_id = row.index()?;
        let t_s = row.f(2)?;
        let r = row.v3(3)?;
        row.empty(6..31, kind)?;
        let look = row.v3(31)?;
        if let Some(prev) = self.views.last() {
            if t_s < prev.t_s {
                return Err(row.err(2, format!("t_s {t_s} decreases from {}", prev.t_s)));
            }
        }
        self.view_lines.push(row.line);
        self.views.push(ViewEvent {
            t_s,
            view_id,
            position_enu_m: Point3::from(r),
            look_at_enu_m: Point3::from(look),
            kind: if kind == "view" {
                CaptureKind::View
            } else {
                CaptureKind::InPassing
            },
        });
        Ok(())
    }

    /// The file after its last line (`n_lines` lines).
    fn finish(self, n_lines: usize) -> Result<TrajectoryFile, CsvError> {
        if !self.header_seen {
            return Err(self.parse_err(
                n_lines.max(1),
                1,
                "kind",
                format!("no header line (expected {})", COLUMNS.join(",")),
            ));
        }
        if self.samples.len() < 2 {
            return Err(CsvError::TooShort {
                path: self.path.to_path_buf(),
                samples: self.samples.len(),
            });
        }
        let tf = self.samples.last().map_or(0.0, |s| s.t_s);
        if let Some(i) = self.views.iter().position(|v| v.t_s > tf + 1e-9) {
            let v = &self.views[i];
            return Err(self.parse_err(
                self.view_lines[i],
                3,
                "t_s",
                format!(
                    "view {} at {} s is after the last sample ({tf} s)",
                    v.view_id, v.t_s
                ),
            ));
        }
        Ok(TrajectoryFile {
            meta: self.meta,
            trajectory: SampledTrajectory {
                samples: self.samples,
                views: self.views,
            },
            nodes: self.nodes,
        })
    }
}

/// The index and the sample of a `sample` or `node` row, every column checked.
fn parse_state(row: &Row<'_>, kind: &str) -> Result<(usize, TrajectorySample), CsvError> {
    let idx = row.index()?;
    let t_s = row.f(2)?;
    let r = row.v3(3)?;
    let v = row.v3(6)?;
    let a = row.v3(9)?;
    let q = [row.f(12)?, row.f(13)?, row.f(14)?, row.f(15)?];
    let qn = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if (qn - 1.0).abs() > 1e-6 {
        return Err(row.err(12, format!("quaternion norm {qn}, expected 1")));
    }
    for c in 16..19 {
        row.opt(c)?;
    }
    row.f(19)?;
    row.f(20)?;
    let thrust_n = row.f(21)?;
    if thrust_n < 0.0 {
        return Err(row.err(21, format!("thrust {thrust_n} N, expected >= 0")));
    }
    for c in 22..25 {
        row.opt(c)?;
    }
    row.v3(25)?;
    let yaw = row.f(28)?;
    let yaw_rate = row.f(29)?;
    let pitch = row.f(30)?;
    row.empty(31..34, kind)?;
    let sample = TrajectorySample {
        t_s,
        position_enu_m: Point3::from(r),
        velocity_enu_m_s: v,
        accel_enu_m_s2: a,
        attitude_wxyz: q,
        yaw_enu_rad: yaw,
        yaw_rate_rad_s: yaw_rate,
        thrust_n,
        camera_pitch_rad: pitch,
    };
    Ok((idx, sample))
}
