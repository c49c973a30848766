//! Command-line front end: argument definitions and dispatch. Each subcommand lives in its own module and turns
//! library results into JSON or text; all errors carry their context up to `main`.

mod bench;
mod kinematics;
mod parse;
mod review;
mod run;
mod soak;
mod sweep;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

#[derive(Parser)]
#[command(name = "wholearm", version, about = "Whole-arm planning and control for multisection continuum robots")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Forward kinematics: actuator values or section shapes → shapes, tip pose and backbone (JSON).
    Fk(FkArgs),
    /// Inverse actuation: section shapes → actuator values (JSON).
    Ik(IkArgs),
    /// Controller tick latency on the benchmark workloads (JSON percentiles in µs).
    Bench(bench::BenchArgs),
    /// Run one scenario, checked in the physics scene (exit code 3 if its verdict is unexpected).
    Run(run::RunArgs),
    /// Run every scenario of a directory on all cores (exit code 3 on an unexpected verdict).
    Sweep(sweep::SweepArgs),
    /// Merge shard reports of a sweep into one (exit code 3 on an unexpected verdict).
    Merge(sweep::MergeArgs),
    /// Summarise a run's log (log.mcap); export CSV, render plots.
    Review(review::ReviewArgs),
    /// Tick the controller millions of times on random robots, starts, obstacles, commands and faults, checking
    /// every output (exit code 3 if a guarantee broke).
    Soak(soak::SoakArgs),
}

/// Arguments of `wholearm fk`.
#[derive(Args)]
pub struct FkArgs {
    /// Robot file (TOML), e.g. scenarios/robots/air-octor.toml.
    #[arg(long)]
    pub robot: PathBuf,
    #[command(flatten)]
    pub input: FkInput,
    /// Backbone points per section in the output, 1 to 10 000.
    #[arg(long, default_value_t = 10, value_parser = parse::samples)]
    pub samples: usize,
}

/// The state to evaluate: exactly one of the three.
#[derive(Args)]
#[group(required = true, multiple = false)]
pub struct FkInput {
    /// Motor-side cable lengths, m, section-major: "l1,l2,l3,l4,l5,l6".
    #[arg(long, allow_hyphen_values = true)]
    pub lengths: Option<String>,
    /// Actuator pressures, Pa, section-major: "p1,p2,p3,...".
    #[arg(long, allow_hyphen_values = true)]
    pub pressures: Option<String>,
    /// Section shapes "s,kappa,phi;s,kappa,phi;..." (m, 1/m, rad), base first.
    #[arg(long, allow_hyphen_values = true)]
    pub shape: Option<String>,
}

/// Arguments of `wholearm ik`.
#[derive(Args)]
pub struct IkArgs {
    /// Robot file (TOML).
    #[arg(long)]
    pub robot: PathBuf,
    /// Section shapes "s,kappa,phi;s,kappa,phi;..." (m, 1/m, rad), base first.
    #[arg(long, allow_hyphen_values = true)]
    pub shape: String,
}

/// Writes `text` and a newline to stdout. A closed pipe (`wholearm ... | head`) ends the output quietly; any other
/// write error is returned.
pub fn emit(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    match writeln!(std::io::stdout(), "{text}") {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}

/// How a successful command ended.
pub enum Outcome {
    /// Everything as expected.
    Ok,
    /// A run or sweep had an unexpected verdict (exit code 3).
    Unexpected,
    /// Interrupted by Ctrl-C (exit code 130).
    Interrupted,
}

/// Parses the command line and runs the subcommand.
pub fn run() -> anyhow::Result<Outcome> {
    let ok = |r: anyhow::Result<()>| r.map(|_| Outcome::Ok);
    // Ctrl-C ends runs at their next tick; their logs and summaries are still written.
    let cancel = wholearm::run::Cancel::new();
    let _ = ctrlc::set_handler({
        let cancel = cancel.clone();
        move || cancel.cancel()
    });
    let verdict = |fine: bool| {
        if cancel.is_cancelled() {
            Outcome::Interrupted
        } else if fine {
            Outcome::Ok
        } else {
            Outcome::Unexpected
        }
    };
    match Cli::parse().command {
        Command::Fk(args) => ok(kinematics::fk(&args)),
        Command::Ik(args) => ok(kinematics::ik(&args)),
        Command::Bench(args) => ok(bench::bench(&args)),
        Command::Run(args) => run::run_command(&args, &cancel).map(verdict),
        Command::Sweep(args) => sweep::sweep(&args, &cancel).map(verdict),
        Command::Merge(args) => sweep::merge(&args).map(verdict),
        Command::Review(args) => ok(review::review(&args)),
        Command::Soak(args) => soak::soak_command(&args).map(verdict),
    }
}
