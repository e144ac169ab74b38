//! The progress bar of a run over rooms (indicatif, on stderr). It is drawn
//! only on a terminal: with `--quiet`, or when stderr is a CI log, a file or
//! a pipe, it stays hidden and the run's one summary line (printed by
//! `commands::finish`) says what was done, so logs hold no redraws.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

pub fn rooms_bar(rooms: usize, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::new(rooms as u64);
    if quiet || !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} rooms  {elapsed_precise} (eta {eta})  {msg}")
            .expect("valid template"),
    );
    bar
}
