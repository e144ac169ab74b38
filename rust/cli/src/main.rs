//! `contextnet3d-blocks`: prepare S3DIS in bulk. A thin binary over
//! `contextnet3d_core::s3dis`; each subcommand lives in its own file.

use std::process::ExitCode;

use clap::Parser;

mod commands;
mod exit;
mod progress;

fn main() -> ExitCode {
    // Ctrl-C: every file under a final name is whole (they are written
    // atomically) and the output lock goes with the process, so a rerun
    // resumes; say so, and exit as shells expect of SIGINT (128 + 2).
    let _ = ctrlc::set_handler(|| {
        eprintln!("\ninterrupted; rerun the same command to resume");
        std::process::exit(i32::from(exit::INTERRUPTED));
    });
    let cli = commands::Cli::parse();
    match commands::run(cli) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {error}");
            exit::code_for(&error)
        }
    }
}
