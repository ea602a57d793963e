//! An SCvx iterate in physical units: the states and controls at the N nodes
//! and the dilation s_k of each segment (segment k lasts s_k Δτ seconds), and
//! its first-order-hold discretisation ([`crate::traj::discretize`]).

use crate::traj::discretize::{segment, Segment};
use crate::traj::model::{Control, Model, State};

/// States, controls and dilations at the nodes (the reference x̄, ū, s̄ of a
/// subproblem, or its solution).
#[derive(Debug, Clone)]
pub(super) struct Iterate {
    pub x: Vec<State>,
    pub u: Vec<Control>,
    pub s: Vec<f64>,
}

impl Iterate {
    /// The discrete linear model of every segment about this iterate, with
    /// `substeps` RK4 steps per segment of normalised length `dtau`.
    pub fn discretise(&self, model: &Model, dtau: f64, substeps: usize) -> Vec<Segment> {
        (0..self.x.len() - 1)
            .map(|k| {
                segment(
                    model,
                    &self.x[k],
                    &self.u[k],
                    &self.u[k + 1],
                    self.s[k],
                    dtau,
                    substeps,
                )
            })
            .collect()
    }
}
