//! Scene stage: read a cloud, remove the ground, cluster, pick the target and
//! build keep-out zones (thesis ch. 2 and §5.3.1).
pub mod cloud;
pub mod cluster;
pub mod export;
pub mod filter;
pub mod ground;
pub mod io;
pub mod keepout;
pub mod normals;
pub mod pipeline;
pub(crate) mod raster;
pub mod settings;
pub mod smrf;
pub mod synthetic;
pub mod topview;

pub use cloud::{PointCloud, Rgb8};
