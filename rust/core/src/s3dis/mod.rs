//! S3DIS preparation: raw rooms to training blocks.
//!
//! - [`room`]: reading `Area_N/<room>/Annotations/*.txt` (parallel, with the
//!   repair rule for the known faults of real copies; the blocks themselves
//!   are cut by [`crate::blocks`], for any scene);
//! - [`store`]: the binary files of prepared rooms and block shards;
//! - [`prepare`]: each room's preparation, resumable (the loop over rooms is
//!   [`crate::prepare`]'s);
//! - [`inputs`]: what a prepared file was made from, to notice changed input;
//! - [`output_lock`]: one run at a time in an output folder;
//! - [`run_arguments`]: the checks both command lines make before any work.

#[cfg(test)]
mod fuzz;
pub mod inputs;
pub mod output_lock;
pub(crate) mod parse;
pub mod prepare;
pub mod run_arguments;
pub mod room;
pub mod store;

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
