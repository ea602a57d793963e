//! Images in passing: after the trajectory is optimised, fill the gaps its
//! views leave in the coverage with pictures taken on the way.
//!
//! The set cover chose views for the *candidate* poses, but the optimiser
//! only holds each view's position within `trajectory.view_tolerance_m` and
//! its camera axis within `trajectory.view_look_deg` of the candidate's; the
//! cells seen at the edges of a view's frame or at a grazing angle can be
//! lost. In Problem-1 mode the camera is on the target for the whole flight
//! (line of sight, eq. 4.10), so the way between views is full of usable
//! poses. This stage scores them with the views stage's own visibility model
//! and adds, greedily, the image that recovers the most missing cells:
//!
//! 1. `have_i` = number of images (the trajectory's poses at its view nodes,
//!    camera = body x) that see cell i; `need_i` = min(k, views_per_cell_i)
//!    over the coverable cells (those some candidate sees), as the cover
//!    counts them.
//! 2. Candidates: the samples of the trajectory every `1 / scan_rate_hz` s,
//!    at least `min_interval_s` from every image already planned (a camera's
//!    trigger interval); in triggered (Problem-2) mode only where the speed
//!    is within the slow-zone limit (the reason for slow zones is sharp
//!    pictures).
//! 3. Repeat: take the candidate whose cells cover the most of the remaining
//!    deficit Σ max(0, need_i − have_i); stop when it adds fewer than
//!    `min_new_cells` or after `max_images` images.
//! 4. Then, with the images left, the same for redundancy: `need_i` =
//!    min(`robust_k`, views_per_cell_i). A minimum cover sees most cells
//!    once; a second image of a cell keeps it when a flown picture lands a
//!    little off (wind, position error) — the baselines' hundreds of images
//!    have that margin by their overlap.
//!
//! This is the greedy set-cover step (ln n-approximate) on the residual
//! instance whose columns are the trajectory's own poses. The trajectory and
//! its flight time do not change; each image becomes a pass-through waypoint
//! with a camera trigger in the mission (no hold) and a trigger in the
//! offboard stream.

use nalgebra::{Point3, Quaternion, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::traj::{CaptureKind, SampledTrajectory, Trajectory, TrajectorySample, ViewEvent};
use crate::views::camera::Pose;
use crate::views::visibility::VisibilityModel;

/// How images in passing are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct InPassingSettings {
    /// At most this many images in passing (0 disables the stage).
    pub max_images: usize,
    /// Shortest time between two images (views or in passing), seconds.
    pub min_interval_s: f64,
    /// Candidate poses per second of flight.
    pub scan_rate_hz: f64,
    /// An image must add at least this many missing cells.
    pub min_new_cells: usize,
    /// Only where the speed is at most this, m/s (`None`: anywhere).
    pub max_speed_m_s: Option<f64>,
    /// After the k-coverage gaps, fill towards this many images per cell
    /// (≤ k: no second pass).
    pub robust_k: u32,
}

/// What the stage found, for the plan report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InPassingSummary {
    /// Coverable cells (rows of A with a nonzero).
    pub coverable_cells: usize,
    /// Cells covered (≥ min(k, views per cell) images) by the views alone, as
    /// the trajectory reaches them.
    pub covered_by_views: usize,
    /// Cells covered with the images in passing added.
    pub covered_with_in_passing: usize,
    /// Cells seen by ≥ min(robust_k, views per cell) images with the images
    /// in passing.
    pub covered_robust_with_in_passing: usize,
    /// Cells seen so by the views alone.
    pub covered_robust_by_views: usize,
    /// Images in passing added.
    pub images: usize,
    /// Candidate poses scored.
    pub candidates: usize,
}

/// The camera pose of a trajectory state: at the position, looking along the
/// body x axis (the body-fixed camera the optimiser keeps on the target).
pub fn body_camera_pose(position_m: &Point3<f64>, attitude_wxyz: &[f64; 4]) -> Option<Pose> {
    let [w, x, y, z] = *attitude_wxyz;
    let q = UnitQuaternion::try_new(Quaternion::new(w, x, y, z), 1e-12)?;
    Pose::look_at(*position_m, position_m + q * Vector3::x())
}

/// The camera poses `traj` reaches at the nodes of views `0..n_views`
/// (detour waypoints, ids ≥ `n_views`, excluded), in node order.
pub fn reached_view_poses(traj: &Trajectory, n_views: usize) -> Vec<Pose> {
    traj.view_nodes
        .iter()
        .filter(|&&(_, v)| v < n_views)
        .filter_map(|&(node, _)| {
            let x = &traj.states[node];
            body_camera_pose(&Point3::new(x[0], x[1], x[2]), &[x[6], x[7], x[8], x[9]])
        })
        .collect()
}

fn pose_of(s: &TrajectorySample) -> Option<Pose> {
    body_camera_pose(&s.position_enu_m, &s.attitude_wxyz)
}

/// Adds images in passing to `sampled.views` (kind
/// [`CaptureKind::InPassing`], ids `first_id, first_id + 1, …`, in time
/// order with the views) and returns their camera poses, in id order, with
/// the summary. `view_poses` are the camera poses the trajectory reaches at
/// its views ([`reached_view_poses`]); `k` the required views per cell;
/// `views_per_cell` the row counts of A.
pub fn add_in_passing(
    sampled: &mut SampledTrajectory,
    first_id: usize,
    view_poses: &[Pose],
    model: &VisibilityModel,
    views_per_cell: &[u32],
    k: u32,
    settings: &InPassingSettings,
) -> (Vec<Pose>, InPassingSummary) {
    let n = views_per_cell.len();
    let need: Vec<u32> = views_per_cell.iter().map(|&v| v.min(k)).collect();
    let need_robust: Vec<u32> = views_per_cell
        .iter()
        .map(|&v| v.min(settings.robust_k.max(k)))
        .collect();
    let mut have = vec![0u32; n];
    for p in view_poses {
        for c in model.cells_seen(p) {
            if let Some(h) = have.get_mut(c as usize) {
                *h += 1;
            }
        }
    }
    let covered = |have: &[u32]| {
        (0..n)
            .filter(|&i| need[i] > 0 && have[i] >= need[i])
            .count()
    };
    let covered_robust = |have: &[u32]| {
        (0..n)
            .filter(|&i| need_robust[i] > 0 && have[i] >= need_robust[i])
            .count()
    };
    let coverable_cells = need.iter().filter(|&&x| x > 0).count();
    let covered_by_views = covered(&have);
    let mut summary = InPassingSummary {
        coverable_cells,
        covered_by_views,
        covered_with_in_passing: covered_by_views,
        covered_robust_by_views: covered_robust(&have),
        covered_robust_with_in_passing: covered_robust(&have),
        images: 0,
        candidates: 0,
    };
    let deficit: u32 = (0..n).map(|i| need_robust[i].saturating_sub(have[i])).sum();
    if settings.max_images == 0 || deficit == 0 || sampled.samples.len() < 2 {
        return (Vec::new(), summary);
    }

    let mut taken_s: Vec<f64> = sampled.views.iter().map(|v| v.t_s).collect();
    let far_from = |taken: &[f64], t: f64| {
        taken
            .iter()
            .all(|&u| (u - t).abs() >= settings.min_interval_s - 1e-9)
    };
    // Candidates: (sample index, pose, cells seen).
    let step_s = 1.0 / settings.scan_rate_hz.max(1e-3);
    let mut candidates: Vec<(usize, Pose, Vec<u32>)> = Vec::new();
    let mut next_t = 0.0;
    for (i, s) in sampled.samples.iter().enumerate() {
        if s.t_s + 1e-9 < next_t {
            continue;
        }
        next_t = s.t_s + step_s;
        if !far_from(&taken_s, s.t_s) {
            continue;
        }
        if let Some(v_max) = settings.max_speed_m_s {
            if s.velocity_enu_m_s.norm() > v_max {
                continue;
            }
        }
        let Some(pose) = pose_of(s) else { continue };
        let cells = model.cells_seen(&pose);
        if cells
            .iter()
            .any(|&c| (c as usize) < n && have[c as usize] < need_robust[c as usize])
        {
            candidates.push((i, pose, cells));
        }
    }
    summary.candidates = candidates.len();

    let mut chosen: Vec<(usize, Pose)> = Vec::new();
    while chosen.len() < settings.max_images {
        // (k-coverage gain, redundancy gain), compared in that order.
        let gain = |cells: &[u32]| {
            let short = |need: &[u32]| {
                cells
                    .iter()
                    .filter(|&&c| (c as usize) < n && have[c as usize] < need[c as usize])
                    .count()
            };
            (short(&need), short(&need_robust))
        };
        let best = candidates
            .iter()
            .enumerate()
            .filter(|(_, (i, _, _))| far_from(&taken_s, sampled.samples[*i].t_s))
            .map(|(j, (_, _, cells))| (j, gain(cells)))
            .max_by_key(|&(j, g)| (g, std::cmp::Reverse(j)));
        let Some((j, (g, g_robust))) = best else {
            break;
        };
        let min_new = settings.min_new_cells.max(1);
        if g < min_new && g_robust < min_new {
            break;
        }
        let (i, pose, cells) = candidates.swap_remove(j);
        for c in cells {
            if let Some(h) = have.get_mut(c as usize) {
                *h += 1;
            }
        }
        taken_s.push(sampled.samples[i].t_s);
        chosen.push((i, pose));
    }
    chosen.sort_by_key(|&(i, _)| i);
    let mut poses = Vec::with_capacity(chosen.len());
    for (m, (i, pose)) in chosen.into_iter().enumerate() {
        let s = &sampled.samples[i];
        let (f, _, _) = pose.axes();
        sampled.views.push(ViewEvent {
            t_s: s.t_s,
            view_id: first_id + m,
            position_enu_m: s.position_enu_m,
            // Any point on the camera axis gives the gimbal its direction.
            look_at_enu_m: s.position_enu_m + f * 10.0,
            kind: CaptureKind::InPassing,
        });
        poses.push(pose);
    }
    sampled.views.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    summary.images = poses.len();
    summary.covered_with_in_passing = covered(&have);
    summary.covered_robust_with_in_passing = covered_robust(&have);
    (poses, summary)
}
