//! `wholearm review`: a run's summary from its log alone, with CSV export and plots.

use std::path::PathBuf;

use wholearm::{render, review};

/// Arguments of `wholearm review`.
#[derive(clap::Args)]
#[command(after_help = super::TOP_HELP)]
pub struct ReviewArgs {
    /// The run's log (log.mcap).
    pub log: PathBuf,
    /// Write the per-tick channels as CSV into this directory.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Render PNG plots into this directory, with pictures of the scene at each phase change and at the end
    /// (scene-NN-<phase>.png) and the run as an animation (run.gif).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

pub fn review(args: &ReviewArgs) -> anyhow::Result<()> {
    // One streaming pass for the summary (and the plots' series and the pictures' scenes), one more for the CSV's
    // columns and one for its rows: memory stays bounded by what the review keeps, whatever the log's size.
    let mut reviewer = review::Reviewer::default();
    let mut figures = args.plot.as_ref().map(|_| (review::Figures::default(), render::Pictures::default()));
    let end = wholearm::log::read::stream(&args.log, |m| {
        reviewer.add(&m);
        if let Some((f, p)) = figures.as_mut() {
            f.add(&m);
            p.add(&m);
        }
    })?;
    super::emit(review::text(&reviewer.finish(&end)).trim_end())?;
    // What produced the run, if the log recorded it (logs of the real-time plug-in and older logs do not).
    if let Ok(p) = wholearm::log::provenance::read(&args.log) {
        let instance =
            p.instance.map_or(String::new(), |k| format!(", instance {k} of {}", p.family.as_deref().unwrap_or("?")));
        super::emit(&format!(
            "  recorded by              wholearm {} at commit {}: {}{instance} (rerun: wholearm run --from {})",
            p.version,
            p.commit,
            p.scenario_file,
            args.log.display()
        ))?;
    }
    if let Some(dir) = &args.csv {
        for f in review::write_csv(&args.log, dir)? {
            super::emit(&format!("  wrote {}", f.display()))?;
        }
    }
    if let (Some(dir), Some((f, pictures))) = (&args.plot, figures) {
        let mut files = review::plot(&f, dir)?;
        if let Some((n, topic, error)) = pictures.unreadable() {
            let first = format!("the first on {topic}: {error}");
            super::emit(&format!(
                "  {n} scene messages are not foxglove.SceneUpdate ({first}); the pictures leave them out"
            ))?;
        }
        if pictures.unpictured() > 0 {
            let (n, most) = (pictures.unpictured(), render::MAX_PHASE_PICTURES);
            super::emit(&format!("  {n} later phase changes not pictured (at most {most} phases are)"))?;
        }
        files.extend(pictures.write(dir)?);
        for f in files {
            super::emit(&format!("  wrote {}", f.display()))?;
        }
    }
    Ok(())
}
