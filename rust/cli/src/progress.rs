//! The progress bar of a run over rooms (indicatif, on stderr; hidden with
//! `--quiet` or when stderr is not a terminal).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

pub fn rooms_bar(rooms: usize, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::new(rooms as u64);
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} rooms  {elapsed_precise} (eta {eta})  {msg}")
            .expect("valid template"),
    );
    bar
}
