//! `contextnet3d-blocks`: prepare S3DIS in bulk. A thin binary over
//! `contextnet3d_core::s3dis`; each subcommand lives in its own file.

use std::process::ExitCode;

use clap::Parser;

mod commands;
mod exit;
mod progress;

fn main() -> ExitCode {
    let cli = commands::Cli::parse();
    match commands::run(cli) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {error}");
            exit::code_for(&error)
        }
    }
}
