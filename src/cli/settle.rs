//! `railtrack settle`: track settlement over many passes, closed loop.

use std::path::PathBuf;

use indicatif::{ProgressBar, ProgressStyle};
use railtrack::settle::engine::{run_settle, SettleOptions};
use railtrack::settle::file::Settle;

/// Settle a track under years of traffic: every cycle runs each train on the settled track,
/// the sleepers' ballast forces settle the ballast by the law, and the next cycle runs on it.
#[derive(Debug, clap::Args)]
pub struct SettleArgs {
    /// Settle file (TOML): `scenario`, `[set]`, `[[traffic]]`, `[settlement]`.
    pub settle: PathBuf,
    /// Output directory (default: `out/<settle file name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: the number of cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Override a key of the settle file, e.g. `settlement.feedback=false` or
    /// `settlement.cycle_days=20` (repeatable; the value is TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Continue a settlement that stopped, from its `state.json`.
    #[arg(long)]
    pub resume: bool,
    /// Do not write PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Do not draw the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl SettleArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        let workers = super::workers(self.workers)?;
        let settle = Settle::load_with(&self.settle, &self.sets).map_err(|e| e.to_string())?;
        let out = self.out.unwrap_or_else(|| {
            let stem = self
                .settle
                .file_stem()
                .map_or_else(|| "settle".into(), |s| s.to_string_lossy().into_owned());
            PathBuf::from("out").join(stem)
        });
        let s = &settle.settings;
        out!(
            "{}: {} train(s), {} days in cycles of up to {} days (≥ {} cycles), law {}, {} \
             sleepers settle ({} … {} m), {}, on {workers} worker(s) → {}",
            settle.source,
            settle.traffic.len(),
            s.days,
            s.cycle_days,
            settle.n_cycles(),
            s.law_name,
            settle.sleepers.len(),
            s.zone_m.0,
            s.zone_m.1,
            if s.feedback {
                "closed loop"
            } else {
                "open loop"
            },
            out.display()
        );
        let bar = if self.quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(s.days.ceil() as u64)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:40}] day {pos}/{len}, {elapsed} elapsed, {eta} left",
            )
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
        );
        bar.set_prefix("settle");
        let outcome = run_settle(
            &settle,
            &out,
            SettleOptions {
                workers,
                resume: self.resume,
            },
            &mut |done, _| bar.set_position(done as u64),
        )
        .map_err(|e| e.to_string())?;
        bar.finish_and_clear();
        let st = &outcome.state;
        if let (Some(first), Some(last)) = (st.cycles.first(), st.cycles.last()) {
            out!(
                "{} cycle(s) in {:.1} s (runs {:.1} s, laws and statics {:.1} s); after {} days \
                 ({:.3e} axles): largest settlement {:.2} mm at x = {} m, largest void {:.2} mm; \
                 ballast force {:.1} → {:.1} kN, contact force {:.1} → {:.1} kN",
                outcome.ran,
                outcome.wall_time_s,
                st.run_time_s,
                st.update_time_s,
                last.day,
                last.cumulative_axles,
                1e3 * last.max_settlement_m,
                last.max_settlement_x_m,
                1e3 * last.max_gap_m,
                1e-3 * first.max_ballast_force_n,
                1e-3 * last.max_ballast_force_n,
                1e-3 * first.max_contact_force_n,
                1e-3 * last.max_contact_force_n,
            );
        }
        if !self.no_plots {
            railtrack::settle::plot::write_settle_plots(&settle, &out, st)?;
        }
        out!(
            "wrote {}, {}{}",
            out.join("settlement.csv").display(),
            out.join("settle_summary.json").display(),
            if self.no_plots { "" } else { " and the plots" }
        );
        Ok(())
    }
}
