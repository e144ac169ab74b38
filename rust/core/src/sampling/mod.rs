//! Choosing points: resampling a cloud to a fixed size, sampling mesh
//! surfaces, and farthest point sampling.

pub mod farthest_point;
pub mod resample;
pub mod surface;

pub use farthest_point::{farthest_point_sample, farthest_point_sample_batch};
pub use resample::{resample, resample_into, ResampleMode};
pub use surface::{sample_surface, SurfaceSamples};
