//! vcan-sim: a simulated rehabilitation robot that feeds the bus. Thin binary around
//! [`vcan_sim::cli::run`]; exit codes in `--help`.
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = vcan_sim::cli::Args::parse();
    match vcan_sim::cli::run(&args) {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            eprintln!("vcan-sim: error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}
