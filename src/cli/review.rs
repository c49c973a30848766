//! `wholearm review`: a run's summary from its log alone, with CSV export and plots.

use std::path::PathBuf;

use wholearm::review;

/// Arguments of `wholearm review`.
#[derive(clap::Args)]
#[command(after_help = super::TOP_HELP)]
pub struct ReviewArgs {
    /// The run's log (log.mcap).
    pub log: PathBuf,
    /// Write the per-tick channels as CSV into this directory.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Render PNG plots into this directory.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

pub fn review(args: &ReviewArgs) -> anyhow::Result<()> {
    let (r, log) = review::review_file(&args.log)?;
    super::emit(review::text(&r).trim_end())?;
    if let Some(dir) = &args.csv {
        for f in review::write_csv(&log, dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))? {
            super::emit(&format!("  wrote {}", f.display()))?;
        }
    }
    if let Some(dir) = &args.plot {
        for f in review::plot(&log, dir)? {
            super::emit(&format!("  wrote {}", f.display()))?;
        }
    }
    Ok(())
}
