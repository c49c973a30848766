//! The `wholearm` command-line tool. Exit codes: 0 success, 1 an error in the inputs or the run (printed as one
//! line on stderr), 2 a usage error (unknown flag, missing argument; printed by clap), 3 a run or sweep whose
//! verdict was unexpected (a failure of a scenario expected to pass, or the reverse), 130 a run or sweep stopped by
//! SIGINT (Ctrl-C), SIGTERM, SIGHUP, SIGUSR1, SIGUSR2 or SIGXCPU (`cli::STOP_SIGNALS`; runs stop at their next tick; logs, summaries and the sweep's report are
//! still written). The same list ends every command's `--help` (`cli::exit_codes!`).

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(cli::Outcome::Ok) => ExitCode::SUCCESS,
        Ok(cli::Outcome::Unexpected) => ExitCode::from(3),
        Ok(cli::Outcome::Interrupted) => ExitCode::from(130),
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            ExitCode::from(1)
        }
    }
}

/// The error and its causes on one line, each cause once: a cause whose text the message already carries (a file
/// error says its OS reason itself) is not repeated.
fn one_line(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}
