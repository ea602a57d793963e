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

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::traj::model::camera_axis_of;
use crate::traj::{CaptureKind, SampledTrajectory, Trajectory, TrajectorySample, ViewEvent};
use crate::views::camera::{Frustum, Pose};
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
    /// Continuous acquisition first: an image each time the share of the
    /// last image's footprint still in the frame would drop below this
    /// (0..1; 0 disables).
    pub front_overlap: f64,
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
    /// Of `images`, those of the continuous acquisition (the rest fill gaps).
    pub overlap_images: usize,
    /// The least front overlap between consecutive images while the target
    /// is in view, % (None without two such images).
    pub min_front_overlap_pct: Option<f64>,
}

/// The camera pose of a trajectory sample: at its position, looking along
/// its camera axis (heading pitched by the camera pitch: the gimbal's, or the
/// body's for a body-fixed camera).
pub fn sample_camera_pose(s: &TrajectorySample) -> Option<Pose> {
    Pose::look_at(s.position_enu_m, s.position_enu_m + s.camera_dir_enu())
}

/// The camera poses `traj` reaches at the nodes of views `0..n_views`
/// (detour waypoints, ids ≥ `n_views`, excluded), in node order.
pub fn reached_view_poses(traj: &Trajectory, n_views: usize) -> Vec<Pose> {
    traj.view_nodes
        .iter()
        .filter(|&&(_, v)| v < n_views)
        .filter_map(|&(node, _)| {
            let x = &traj.states[node];
            let r = Point3::new(x[0], x[1], x[2]);
            Pose::look_at(r, r + camera_axis_of(&traj.model.camera, x))
        })
        .collect()
}

fn pose_of(s: &TrajectorySample) -> Option<Pose> {
    sample_camera_pose(s)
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
    let (overlap_poses, min_overlap) = if settings.front_overlap > 0.0 {
        add_overlap_images(sampled, first_id, model, settings)
    } else {
        (Vec::new(), None)
    };
    let first_id = first_id + overlap_poses.len();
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
    let covered_robust_by_views = covered_robust(&have);
    for p in &overlap_poses {
        for c in model.cells_seen(p) {
            if let Some(h) = have.get_mut(c as usize) {
                *h += 1;
            }
        }
    }
    let mut summary = InPassingSummary {
        coverable_cells,
        covered_by_views,
        covered_with_in_passing: covered(&have),
        covered_robust_by_views,
        covered_robust_with_in_passing: covered_robust(&have),
        images: overlap_poses.len(),
        candidates: 0,
        overlap_images: overlap_poses.len(),
        min_front_overlap_pct: min_overlap.map(|o| 100.0 * o),
    };
    let deficit: u32 = (0..n).map(|i| need_robust[i].saturating_sub(have[i])).sum();
    if settings.max_images == 0 || deficit == 0 || sampled.samples.len() < 2 {
        return (overlap_poses, summary);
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
    let mut poses = overlap_poses;
    push_in_passing(sampled, first_id, &chosen);
    poses.extend(chosen.iter().map(|&(_, p)| p));
    sampled.views.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    summary.images = poses.len();
    summary.covered_with_in_passing = covered(&have);
    summary.covered_robust_with_in_passing = covered_robust(&have);
    (poses, summary)
}

/// Adds `(sample index, pose)` images to `sampled.views` as in-passing
/// captures with ids `first_id, first_id + 1, …` (the caller re-sorts).
fn push_in_passing(sampled: &mut SampledTrajectory, first_id: usize, chosen: &[(usize, Pose)]) {
    for (m, &(i, pose)) in chosen.iter().enumerate() {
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
    }
}

/// The target surface an image at `pose` shows: the cells it sees, sorted.
fn footprint(model: &VisibilityModel, pose: &Pose) -> Vec<u32> {
    let mut cells = model.cells_seen(pose);
    cells.sort_unstable();
    cells
}

/// Share of `footprint` (sorted cells) that a camera at `pose` still sees:
/// in its frame, unoccluded, within its range and incidence limits — the
/// surface two images share, which a photogrammetric tie needs. (Frustum
/// containment alone would count a cell that has turned away or gone behind
/// the structure as shared.)
fn overlap(model: &VisibilityModel, footprint: &[u32], pose: &Pose) -> f64 {
    let seen = model.cells_seen(pose);
    let shared = seen
        .iter()
        .filter(|c| footprint.binary_search(c).is_ok())
        .count();
    shared as f64 / footprint.len().max(1) as f64
}

/// Whether [`overlap`] is at least `f`. What is seen is in the frame, so a
/// frame holding less than `f` of the footprint answers no at the cost of a
/// projection per cell instead of the visibility test.
fn overlaps_at_least(model: &VisibilityModel, footprint: &[u32], pose: &Pose, f: f64) -> bool {
    let fr = Frustum::new(&model.params.camera, pose);
    let in_frame = footprint
        .iter()
        .filter(|&&c| fr.contains(&Vector3::from(model.surface.cells[c as usize].centroid_m)))
        .count();
    in_frame as f64 >= f * footprint.len() as f64 && overlap(model, footprint, pose) >= f
}

/// The pose at the sample nearest in time to `t_s`.
fn pose_at(sampled: &SampledTrajectory, t_s: f64) -> Option<Pose> {
    let i = sampled.samples.partition_point(|s| s.t_s < t_s);
    let i = if i > 0
        && (i == sampled.samples.len()
            || (sampled.samples[i].t_s - t_s) > (t_s - sampled.samples[i - 1].t_s))
    {
        i - 1
    } else {
        i
    };
    sampled.samples.get(i).and_then(pose_of)
}

/// Continuous acquisition (step 0 of [`add_in_passing`]): walks the
/// trajectory at `scan_rate_hz`; wherever the target is in view, an image is
/// taken at the last sample whose frame still holds `front_overlap` of the
/// last image's footprint (the cells it saw), so consecutive images overlap
/// by at least that much on the target surface at the actual range and
/// heading (translation and rotation both count). The views are images too:
/// each resets the chain. At most one image per `min_interval_s`. Adds the
/// images to `sampled.views` (ids from `first_id`, in time order) and returns
/// their poses and the least overlap between consecutive images.
pub fn add_overlap_images(
    sampled: &mut SampledTrajectory,
    first_id: usize,
    model: &VisibilityModel,
    settings: &InPassingSettings,
) -> (Vec<Pose>, Option<f64>) {
    let f = settings.front_overlap;
    let step_s = 1.0 / settings.scan_rate_hz.max(1e-3);
    let mut view_times: Vec<f64> = sampled.views.iter().map(|v| v.t_s).collect();
    view_times.sort_by(f64::total_cmp);
    let mut next_view = 0;
    // (time, footprint) of the last image; (sample, pose) of the last sample
    // that still overlaps it enough.
    let mut last: Option<(f64, Vec<u32>)> = None;
    let mut ok_since_last: Option<(usize, Pose)> = None;
    let mut chosen: Vec<(usize, Pose)> = Vec::new();
    let mut next_t = 0.0;
    for (i, s) in sampled.samples.iter().enumerate() {
        while next_view < view_times.len() && view_times[next_view] <= s.t_s + 1e-9 {
            let t = view_times[next_view];
            next_view += 1;
            if let Some(p) = pose_at(sampled, t) {
                let fp = footprint(model, &p);
                last = (!fp.is_empty()).then_some((t, fp));
                ok_since_last = None;
            }
        }
        if s.t_s + 1e-9 < next_t {
            continue;
        }
        next_t = s.t_s + step_s;
        if settings
            .max_speed_m_s
            .is_some_and(|v| s.velocity_enu_m_s.norm() > v)
        {
            continue;
        }
        // Not within the trigger interval of a view (before or after it).
        let k = view_times.partition_point(|&t| t < s.t_s);
        let near_view = [k.checked_sub(1), Some(k)]
            .into_iter()
            .flatten()
            .filter_map(|k| view_times.get(k))
            .any(|&t| (t - s.t_s).abs() < settings.min_interval_s - 1e-9);
        if near_view {
            continue;
        }
        let Some(pose) = pose_of(s) else { continue };
        let take = match &last {
            None => true,
            Some((t_last, fp)) => {
                if overlaps_at_least(model, fp, &pose, f) {
                    ok_since_last = Some((i, pose));
                    false
                } else {
                    s.t_s - t_last >= settings.min_interval_s - 1e-9
                }
            }
        };
        if !take {
            continue;
        }
        // The last sample that still overlapped enough, if it is far enough
        // from the last image; else here.
        let (j, p) = match (ok_since_last.take(), &last) {
            (Some((j, p)), Some((t_last, _)))
                if sampled.samples[j].t_s - t_last >= settings.min_interval_s - 1e-9 =>
            {
                (j, p)
            }
            _ => (i, pose),
        };
        let fp = footprint(model, &p);
        if fp.is_empty() {
            // The target is not in view here: no image, no chain.
            last = None;
            continue;
        }
        chosen.push((j, p));
        last = Some((sampled.samples[j].t_s, fp));
        if j != i {
            if let Some((_, fp)) = &last {
                if overlaps_at_least(model, fp, &pose, f) {
                    ok_since_last = Some((i, pose));
                }
            }
        }
    }
    chosen.dedup_by_key(|(j, _)| *j);
    let poses: Vec<Pose> = chosen.iter().map(|&(_, p)| p).collect();
    push_in_passing(sampled, first_id, &chosen);
    sampled.views.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    let min_overlap = least_consecutive_overlap(sampled, model);
    (poses, min_overlap)
}

/// The least share of an image's footprint in the next image's frame, over
/// consecutive images (views and in passing) whose first sees the target.
fn least_consecutive_overlap(sampled: &SampledTrajectory, model: &VisibilityModel) -> Option<f64> {
    let poses: Vec<Pose> = sampled
        .views
        .iter()
        .filter_map(|v| pose_at(sampled, v.t_s))
        .collect();
    poses
        .windows(2)
        .filter_map(|w| {
            let fp = footprint(model, &w[0]);
            (!fp.is_empty()).then(|| overlap(model, &fp, &w[1]))
        })
        .min_by(f64::total_cmp)
}
