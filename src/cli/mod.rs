//! Command-line front end: argument definitions and dispatch. Each subcommand lives in its own module and turns
//! library results into JSON or text; all errors carry their context up to `main`.

mod bench;
mod kinematics;
mod parse;
mod review;
mod run;
mod soak;
mod sweep;

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};

/// The exit codes, as every command's help ends (README.md says the same).
macro_rules! exit_codes {
    () => {
        "Exit codes:
  0    success: every verdict as expected (an expected failure included); soak: no tick broke the guarantee
  1    bad input or a failed computation (one line on stderr naming the file, field or flag, and the value)
  2    usage error (unknown flag, missing argument)
  3    run, sweep or merge with an unexpected verdict; soak in which a tick broke the guarantee; compare --same
       of reports that differ
  130  run or sweep stopped by a signal: SIGINT (Ctrl-C), SIGTERM (Slurm's time limit, scancel), SIGHUP, SIGUSR1
       or SIGUSR2 (a scheduler's warning, sbatch --signal) or SIGXCPU (a CPU-time limit). Runs stop at their next
       tick, their logs are finished and their summaries written with the verdict
       \"interrupted\"; a sweep writes its report, listing the runs interrupted and the jobs that did not run.
       Other commands end at once on a signal (the shell then reports 128 + its number: 130, 143, 129)."
    };
}

const TOP_HELP: &str = exit_codes!();
const RUN_HELP: &str = concat!(
    "A family file ([family]) runs one instance at a time: `wholearm run FAMILY.toml --instance K` (the output says \
     which instance and the values it drew); `wholearm sweep FAMILY.toml` runs them all.\n\n",
    exit_codes!()
);
const SWEEP_HELP: &str = concat!(
    "Writes the report (PATH.md, PATH.json) and its index PATH.csv (one row per run: directory, verdict, failed \
     criteria, drawn values), and beside it runs/<scenario>/ or, for instance k of a family, \
     runs/<family>/<bucket of 100>/<k>/ (summary.json; log.mcap and overview.png as --logs says), and plots/ \
     (per family: success against each drawn field and each pair). Two scenario files with the same name (the same \
     run directory) are refused before anything runs.\n\n",
    exit_codes!()
);
const MERGE_HELP: &str = concat!(
    "Refuses (exit 1) reports that are not exactly the N shards of one sweep: a shard missing or given twice, \
     shards of different splits, of different scenario files or file contents, or an interrupted shard.\n\n",
    exit_codes!()
);
const COMPARE_HELP: &str = concat!(
    "Per family: each report's success rate with its Wilson 95 % interval, the change, and whether the intervals \
     are disjoint; per run (matched by scenario name): the runs that changed verdict and those whose measurements \
     changed (timings aside). With --same, exit 3 unless none did.\n\n",
    exit_codes!()
);
const ROBOTS_HELP: &str = concat!(
    "Robot files: --robots DIR, else ./scenarios/robots if the working directory has one, else the repository's \
     shipped robots where this binary was built (",
    env!("CARGO_MANIFEST_DIR"),
    "/scenarios/robots).\n\n",
    exit_codes!()
);

#[derive(Parser)]
#[command(
    name = "wholearm",
    version,
    about = "Whole-arm planning and control for multisection continuum robots",
    after_help = TOP_HELP
)]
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
    /// Run scenario files and directories of them (families expanded) on all cores (exit code 3 on an unexpected
    /// verdict).
    Sweep(sweep::SweepArgs),
    /// Merge shard reports of a sweep into one (exit code 3 on an unexpected verdict).
    Merge(sweep::MergeArgs),
    /// Compare two sweep reports per family and per run (with --same, exit code 3 unless they agree).
    Compare(sweep::CompareArgs),
    /// Summarise a run's log (log.mcap); export CSV, render plots.
    Review(review::ReviewArgs),
    /// Tick the controller millions of times on random robots, starts, obstacles, commands and faults, checking
    /// every output (exit code 3 if a guarantee broke).
    Soak(soak::SoakArgs),
}

/// Arguments of `wholearm fk`.
#[derive(Args)]
#[command(after_help = TOP_HELP)]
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
#[command(after_help = TOP_HELP)]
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
    /// Stopped by SIGINT, SIGTERM or SIGHUP (exit code 130).
    Interrupted,
}

/// The robot directory of `bench` and `soak`: `arg` if given; else `scenarios/robots` of the working directory if
/// it exists; else the repository's shipped robots at the path this binary was built from; else an error that says
/// where it looked.
pub fn robots_dir(arg: Option<&Path>) -> anyhow::Result<PathBuf> {
    if let Some(dir) = arg {
        return Ok(dir.to_path_buf());
    }
    let here = Path::new("scenarios/robots");
    let built = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/robots"));
    [here, built].into_iter().find(|d| d.is_dir()).map(Path::to_path_buf).ok_or_else(|| {
        anyhow::anyhow!(
            "no robot directory: neither {} (in the working directory) nor {} (the repository this binary was built \
             from) exists; pass --robots DIR",
            here.display(),
            built.display()
        )
    })
}

/// The signals that stop `run` and `sweep` gracefully: Ctrl-C, what Slurm sends at a time limit or on `scancel`
/// (SIGTERM), a closed terminal (SIGHUP), the warnings a scheduler sends ahead of a limit when asked
/// (`sbatch --signal=USR1@60`: SIGUSR1, SIGUSR2), and a CPU-time limit (SIGXCPU).
pub const STOP_SIGNALS: &[(i32, &str)] = &[
    (signal_hook::consts::SIGINT, "SIGINT"),
    (signal_hook::consts::SIGTERM, "SIGTERM"),
    (signal_hook::consts::SIGHUP, "SIGHUP"),
    (signal_hook::consts::SIGUSR1, "SIGUSR1"),
    (signal_hook::consts::SIGUSR2, "SIGUSR2"),
    (signal_hook::consts::SIGXCPU, "SIGXCPU"),
];

/// A stop token for `run` and `sweep`: each of [`STOP_SIGNALS`] sets it (the handler only stores to the token's
/// atomic flag), and the runs end at their next tick with their logs and summaries written. Other commands keep
/// the signals' default action (they end at once), so a signal never goes unheard.
fn stop_on_signals() -> wholearm::run::Cancel {
    let cancel = wholearm::run::Cancel::new();
    for (signal, name) in STOP_SIGNALS {
        if let Err(e) = signal_hook::flag::register(*signal, cancel.flag()) {
            eprintln!("warning: no handler for {name} ({e}): it will end the process without finishing its logs");
        }
    }
    cancel
}

/// Parses the command line and runs the subcommand.
pub fn run() -> anyhow::Result<Outcome> {
    let ok = |r: anyhow::Result<()>| r.map(|_| Outcome::Ok);
    let verdict = |cancelled: bool, fine: bool| {
        if cancelled {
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
        Command::Run(args) => {
            let cancel = stop_on_signals();
            run::run_command(&args, &cancel).map(|fine| verdict(cancel.is_cancelled(), fine))
        }
        Command::Sweep(args) => {
            let cancel = stop_on_signals();
            sweep::sweep(&args, &cancel).map(|fine| verdict(cancel.is_cancelled(), fine))
        }
        Command::Merge(args) => sweep::merge(&args).map(|fine| verdict(false, fine)),
        Command::Compare(args) => sweep::compare(&args).map(|fine| verdict(false, fine)),
        Command::Review(args) => ok(review::review(&args)),
        Command::Soak(args) => soak::soak_command(&args).map(|fine| verdict(false, fine)),
    }
}
