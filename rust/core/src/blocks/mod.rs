//! Cutting a scene (any point cloud shifted to its minimum corner) into
//! fixed-size blocks of `num_point` points with PointNet's 9 channels.
//!
//! - [`grid`]: PointNet's `room2blocks` as one pass of bucketing, on a grid
//!   keyed by the cells that hold points (a kilometre-wide scan costs its
//!   points, not its bounding box);
//! - [`random`]: blocks at random places, for training;
//! - [`cover`]: every point of a scene in the blocks of the stride grid and
//!   every block cut into passes without replacement, for inference;
//! - [`passes`]: the network input of inference passes (their 9 channels,
//!   the network's channel set, k-d order);
//! - `features`: sampling a block and writing its 9 channels (both).
//!
//! The kernels take plain arrays (xyz float32 shifted to the origin, rgb,
//! labels); S3DIS rooms and other scenes reach them the same way.

pub mod cover;
mod features;
pub mod grid;
pub mod passes;
pub mod random;

pub use features::{Features, Sampling, CHANNELS};
pub use cover::{cover_scene, Cover, CoverOptions};
pub use passes::{accumulate, pass_inputs, PassInputs, PassLayout};
pub use grid::{grid_blocks, BlockOptions, BlockPlan, Blocks};
pub use random::{random_blocks, RandomBlockOptions, RandomBlockSampler};
