//! contextnet3d-core: the heavy preprocessing of contextnet3d in plain Rust.
//!
//! Nothing here knows about Python; `rust/py` wraps these functions for
//! `contextnet3d._native` and `rust/cli` for the `contextnet3d-blocks` binary.
//! Every parallel kernel runs on the pool of [`parallel`], so one setting
//! (`set_num_threads` or `CONTEXTNET3D_NUM_THREADS`) governs them all.

pub mod blocks;
pub mod error;
pub mod kd_order;
pub mod memory;
pub mod parallel;
pub mod prepare;
pub mod random;
pub mod s3dis;
pub mod sampling;
pub mod scenes;

pub use error::{Error, Result};
