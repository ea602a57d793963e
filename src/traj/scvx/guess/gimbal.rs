//! The gimbal's part of the first guess: at every node the pitch that points
//! the camera at what it should see there (the view's look-at at a view's
//! node, the target elsewhere), within the gimbal's range, and the pitch
//! rates by central differences over the guess's segment times (zero at the
//! ends, within the rate limit). A body-fixed camera keeps φ = φ̇ = 0.

use nalgebra::Vector3;

use crate::traj::model::{Model, PHI, PHI_RATE};
use crate::traj::problem::{CameraMount, TrajectoryProblem};
use crate::traj::scvx::variables::Iterate;

/// Sets φ and φ̇ of `init` (segment times s_k Δτ, `dtau` = Δτ).
pub(super) fn aim(
    init: &mut Iterate,
    p: &TrajectoryProblem,
    model: &Model,
    view_nodes: &[(usize, usize)],
    dtau: f64,
) {
    let CameraMount::Gimbal {
        pitch_min_rad,
        pitch_max_rad,
        max_rate_rad_s,
    } = model.camera
    else {
        return;
    };
    let n = init.x.len();
    for k in 0..n {
        let r = init.x[k].fixed_rows::<3>(0).into_owned();
        let aim_at = view_nodes
            .iter()
            .find(|(kv, _)| *kv == k)
            .map_or(model.target_m, |&(_, v)| p.views[v].look_at_m.coords);
        init.x[k][PHI] = elevation_rad(&(aim_at - r)).clamp(pitch_min_rad, pitch_max_rad);
    }
    for k in 0..n {
        init.u[k][PHI_RATE] = if k == 0 || k == n - 1 {
            0.0
        } else {
            let dt = (init.s[k - 1] + init.s[k]) * dtau;
            ((init.x[k + 1][PHI] - init.x[k - 1][PHI]) / dt.max(1e-9))
                .clamp(-max_rate_rad_s, max_rate_rad_s)
        };
    }
}

/// The elevation of `d` above the horizon, rad.
fn elevation_rad(d: &Vector3<f64>) -> f64 {
    d.z.atan2(d.xy().norm())
}
