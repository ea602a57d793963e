//! Scene stage: read a cloud, remove the ground, cluster, pick the target and
//! build keep-out zones (thesis ch. 2 and §5.3.1).
pub mod cloud;
pub mod io;

pub use cloud::{PointCloud, Rgb8};
