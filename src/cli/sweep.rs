//! `railtrack sweep`: a study of many runs on all local cores.

use std::path::PathBuf;

use indicatif::{ProgressBar, ProgressStyle};
use railtrack::study::{run_study, RunOptions, Study};

/// Run a study: one scenario over axes of scenario keys (speeds, seeds, parameters), every
/// case as `railtrack run` would run it, on all local cores.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Study file (TOML): `scenario`, `mode`, `[set]`, `[[axis]]`, `keep_histories`.
    pub study: PathBuf,
    /// Output directory (default: `out/<study file name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: the number of cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Override a scenario key for every case, after the study's `[set]` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Keep the finished cases in the output directory and run only the missing ones.
    #[arg(long)]
    pub resume: bool,
    /// Do not write PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Do not draw the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl SweepArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        let workers = super::workers(self.workers)?;
        let study = Study::load(&self.study, &self.sets).map_err(|e| e.to_string())?;
        let out = self.out.unwrap_or_else(|| {
            let stem = self
                .study
                .file_stem()
                .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
            PathBuf::from("out").join(stem)
        });
        let n = study.n_cases();
        out!(
            "{}: {n} case(s), axes {}, on {workers} worker(s) → {}",
            study.source,
            study
                .axes
                .iter()
                .map(|a| format!("{} ({})", a.key, a.values.len()))
                .collect::<Vec<_>>()
                .join(" × "),
            out.display()
        );
        let bar = if self.quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(n as u64)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:40}] {pos}/{len} cases, {per_sec}, {elapsed} elapsed, {eta} left",
            )
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
        );
        bar.set_prefix("sweep");
        let mut first = true;
        let outcome = run_study(
            &study,
            &out,
            &RunOptions {
                workers,
                resume: self.resume,
            },
            &mut |done, _| {
                if first {
                    // Cases found finished do not count in the rate.
                    bar.set_position(done as u64);
                    bar.reset_eta();
                    first = false;
                } else {
                    bar.set_position(done as u64);
                }
            },
        )
        .map_err(|e| e.to_string())?;
        bar.finish_and_clear();
        for (id, e) in &outcome.failures {
            eprintln!("case {id} failed: {e}");
        }
        let rate = outcome.ran as f64 / outcome.wall_time_s.max(1e-9);
        out!(
            "{} case(s) run in {:.2} s ({rate:.2} cases/s){}; {} of {n} finished",
            outcome.ran,
            outcome.wall_time_s,
            if outcome.resumed > 0 {
                format!(", {} resumed from {}", outcome.resumed, out.display())
            } else {
                String::new()
            },
            outcome.records.len()
        );
        if !self.no_plots && !outcome.records.is_empty() {
            railtrack::study::plot::write_study_plots(&study, &outcome.records, &out)?;
        }
        out!(
            "wrote {}, {}{}",
            out.join("cases.csv").display(),
            out.join("statistics.json").display(),
            if self.no_plots { "" } else { " and the plots" }
        );
        if outcome.failures.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "{} case(s) failed (listed above); `--resume` runs them again",
                outcome.failures.len()
            ))
        }
    }
}
