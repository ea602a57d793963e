//! What `export`, `upload`, `fly` and `stream` fly ([`FlightSource`]: a
//! trajectory CSV, a mission planned first, or a synthetic orbit), and
//! `scanplan export`.

use anyhow::{Context, Result};
use nalgebra::Point3;

use scanplan::flight;
use scanplan::frames::LocalFrame;
use scanplan::mavlink_out::synthetic::orbit;
use scanplan::mavlink_out::{MissionConfig, MissionEnd, SetpointConfig};
use scanplan::mission::Mission;
use scanplan::scene;
use scanplan::traj::SampledTrajectory;

use crate::args::{ExportArgs, FlightSource};
use crate::exit::note_fallback;

/// `scanplan export`.
pub fn export(args: ExportArgs) -> Result<()> {
    let (traj, o, _, _) = args.source.build()?;
    let files = flight::export_all(&args.out, &traj, &o)?;
    println!(
        "{} mission items ({:?}), {} waypoints within {:.2} m of the trajectory, {} setpoints at {} Hz",
        o.plan.items.len(),
        o.plan.flavour,
        o.plan.waypoints_enu_m.len(),
        o.plan.max_deviation_m,
        o.stream.setpoints.len(),
        o.stream.rate_hz
    );
    println!("{}", serde_json::to_string_pretty(&files)?);
    Ok(())
}

impl FlightSource {
    /// The trajectory in the frame of its home, that frame, and where the home
    /// lies in the mission frame (the safety gate's).
    pub fn trajectory(&self) -> Result<(SampledTrajectory, LocalFrame, Point3<f64>)> {
        if let Some(path) = &self.trajectory {
            return self.of_csv(path);
        }
        if let Some(path) = &self.plan {
            return self.planned(path);
        }
        let Some(orbit_spec) = &self.orbit else {
            anyhow::bail!("nothing to fly: give --trajectory FILE (from `scanplan plan`), --plan MISSION or --orbit radius_m,alt_m,duration_s,views");
        };
        let f: Vec<f64> = orbit_spec
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("--orbit {orbit_spec:?}: expected four numbers"))?;
        let [r, alt, dur, views] = f[..] else {
            anyhow::bail!("--orbit {orbit_spec:?}: expected radius_m,alt_m,duration_s,views");
        };
        if !(r > 0.0 && alt > 0.0 && dur > 0.0 && views >= 0.0) {
            anyhow::bail!("--orbit {orbit_spec:?}: radius, altitude and duration must be positive");
        }
        Ok((
            orbit(r, alt, dur, views as usize),
            self.mission_frame()?,
            Point3::origin(),
        ))
    }

    /// The frame at `--mission`'s origin (default: the built-in mission's).
    fn mission_frame(&self) -> Result<LocalFrame> {
        Ok(match &self.mission {
            Some(p) => LocalFrame::from_origin(&Mission::from_file(p)?.origin),
            None => LocalFrame::from_origin(&Mission::builtin().origin),
        })
    }

    /// `--trajectory FILE`: about the home it names, in the frame it names.
    fn of_csv(
        &self,
        path: &std::path::Path,
    ) -> Result<(SampledTrajectory, LocalFrame, Point3<f64>)> {
        let f = scanplan::traj::csv::read(path)?;
        let frame = match f.meta.origin {
            Some(o) => LocalFrame::new(o),
            None => self.mission_frame()?,
        };
        Ok(match f.meta.home_enu_m {
            Some(h) => (
                scanplan::plan::shifted(&f.trajectory, &h),
                scanplan::plan::home_frame(&frame, &h),
                h,
            ),
            None => (f.trajectory, frame, Point3::origin()),
        })
    }

    /// `--plan MISSION`: planned now, about its home.
    fn planned(
        &self,
        path: &std::path::Path,
    ) -> Result<(SampledTrajectory, LocalFrame, Point3<f64>)> {
        let m = Mission::from_file(path)?;
        let opts = scanplan::plan::PlanOptions {
            strict: self.strict,
            ..scanplan::plan::PlanOptions::default()
        };
        let o =
            scanplan::plan::run(&m, &opts).with_context(|| format!("--plan {}", path.display()))?;
        note_fallback(&o);
        let frame = LocalFrame::from_origin(&m.origin);
        Ok((
            scanplan::plan::shifted(&o.sampled, &o.home_enu_m),
            scanplan::plan::home_frame(&frame, &o.home_enu_m),
            o.home_enu_m,
        ))
    }

    /// The trajectory (about its home), its MAVLink outputs, the mission
    /// settings, and the guard (safety gate, fence) about the same home; with
    /// `--mission` and `geofence.upload` the fence is in the outputs too.
    pub fn build(
        &self,
    ) -> Result<(
        SampledTrajectory,
        flight::FlightOutputs,
        MissionConfig,
        flight::Guard,
    )> {
        let (traj, frame, home_enu_m) = self.trajectory()?;
        let mut mc = MissionConfig::new(self.flavour);
        mc.max_deviation_m = self.max_deviation_m;
        if self.land {
            mc.end = MissionEnd::Land;
        }
        let sc = SetpointConfig {
            rate_hz: self.rate_hz,
            ..SetpointConfig::default()
        };
        let mut out = flight::build(&traj, frame, &mc, &sc)?;
        let guard = self.guard(home_enu_m)?;
        out.fence = flight::fence_for(&traj, &out.frame, &guard)?;
        Ok((traj, out, mc, guard))
    }

    /// The safety gate's context: with `--mission`, its [geofence] and
    /// [vehicle] over its scene (ground, keep-outs), and its fence uploaded
    /// when `geofence.upload`; without, the defaults over flat ground, no fence.
    fn guard(&self, home_enu_m: Point3<f64>) -> Result<flight::Guard> {
        let Some(p) = &self.mission else {
            let m = Mission::builtin();
            return Ok(flight::Guard {
                safety: scanplan::safety::SafetyContext::new(&m.geofence, &m.vehicle, None),
                fence: None,
                home_enu_m,
                home_tolerance_m: Some(flight::HOME_TOLERANCE_M),
            });
        };
        let m = Mission::from_file(p)?;
        let scene = scene::pipeline::process_section(&m.scene, &m.base_dir)?;
        let g = &m.geofence;
        Ok(flight::Guard {
            safety: scanplan::safety::SafetyContext::new(g, &m.vehicle, Some(&scene)),
            fence: g.upload.then_some((g.keep_outs, g.action)),
            home_enu_m,
            home_tolerance_m: Some(flight::HOME_TOLERANCE_M),
        })
    }
}
