//! S3DIS preparation: raw rooms to training blocks.
//!
//! - [`room`]: reading `Area_N/<room>/Annotations/*.txt` (parallel, with the
//!   repair rule for the known faults of real copies);
//! - [`blocks`]: PointNet's `room2blocks` as one pass of bucketing;
//! - [`random_blocks`]: blocks at random places, for training;
//! - `block_features`: sampling a block and writing its 9 channels (both);
//! - [`store`]: the binary files of prepared rooms and block shards;
//! - [`prepare`]: bulk preparation of a whole tree, resumable;
//! - [`inputs`]: what a prepared file was made from, to notice changed input;
//! - [`output_lock`]: one run at a time in an output folder;
//! - [`run_arguments`]: the checks both command lines make before any work.

mod block_features;
pub mod blocks;
#[cfg(test)]
mod fuzz;
pub mod inputs;
pub mod output_lock;
pub(crate) mod parse;
pub mod prepare;
pub mod run_arguments;
pub mod random_blocks;
pub mod room;
pub mod store;
#[cfg(feature = "parquet")]
pub mod manifest;

pub use blocks::{room_blocks, BlockOptions, BlockPlan, Blocks, Features, Sampling};
pub use random_blocks::{random_blocks, RandomBlockOptions, RandomBlockSampler};
pub use room::{load_room, Action, BadLinePolicy, ReportEntry, Room, SourceFile};

/// The 13 classes; a label is the index into this list.
pub const CLASSES: [&str; 13] = [
    "ceiling", "floor", "wall", "beam", "column", "window", "door", "table", "chair", "sofa",
    "bookcase", "board", "clutter",
];

/// Label of clutter, which also takes the class names of
/// [`room::CLUTTER_ALIASES`] (S3DIS has `stairs`).
pub const CLUTTER: u8 = 12;

pub use room::class_label;
