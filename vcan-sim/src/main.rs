//! vcan-sim: a simulated rehabilitation robot that feeds the bus. Thin binary around
//! [`vcan_sim::cli::run`]; exit codes in `--help`. A reader of the standard output that went
//! away (`vcan-sim --list | head`) is not an error: exit 0, nothing printed.
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = vcan_sim::cli::Args::parse();
    match vcan_sim::cli::run(&args) {
        Ok(code) => ExitCode::from(code),
        Err(f)
            if f.error.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::from(vcan_sim::cli::EXIT_OK)
        }
        Err(f) => {
            eprintln!("vcan-sim: error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}
