//! The `procgen3d` binary: parses the command line and reports errors.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = procgen3d::cli::Cli::parse();
    match procgen3d::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
