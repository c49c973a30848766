//! The `wholearm` command-line tool. Exit codes: 0 success, 1 an error in the inputs or the run (printed as one
//! line on stderr), 2 a usage error (unknown flag, missing argument; printed by clap).

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
