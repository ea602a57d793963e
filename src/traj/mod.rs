//! Trajectory stage: the tour through the chosen views and the SCvx-optimised
//! 6-DoF trajectory (thesis ch. 4, §5.3.3).
pub mod sampled;

pub use sampled::{SampledTrajectory, TrajectorySample, ViewEvent};
