//! The `railtrack` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use railtrack::output::{self, plot};
use railtrack::scenario::Scenario;
use railtrack::simulation::{run_speed, SpeedRun};

/// Railway track dynamics: rail on discrete sleepers, wheel–rail contact, wheel flats.
#[derive(Debug, Parser)]
#[command(name = "railtrack", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario in-process (built-in 2-DOF vehicle) for each of its speeds.
    Run {
        /// Scenario file (TOML); without it the embedded default `paper2016`.
        scenario: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Override a scenario key, e.g. `--set solver.dt_s=2e-5` (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Do not write PNG plots.
        #[arg(long)]
        no_plots: bool,
    },
    /// Scenario utilities.
    Scenario {
        #[command(subcommand)]
        action: ScenarioCmd,
    },
}

#[derive(Debug, Subcommand)]
enum ScenarioCmd {
    /// Print the fully resolved scenario as TOML.
    Show {
        /// Scenario file (TOML); without it the embedded default.
        scenario: Option<PathBuf>,
        /// Override a scenario key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Print the embedded default scenario with its comments.
    Default,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            scenario,
            out,
            sets,
            no_plots,
        } => cmd_run(scenario.as_deref(), &out, &sets, !no_plots),
        Command::Scenario { action } => match action {
            ScenarioCmd::Show { scenario, sets } => Scenario::load(scenario.as_deref(), &sets)
                .map(|s| print!("{}", s.to_toml()))
                .map_err(|e| e.to_string()),
            ScenarioCmd::Default => {
                print!("{}", railtrack::scenario::PAPER2016_TOML);
                Ok(())
            }
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn cmd_run(path: Option<&Path>, out: &Path, sets: &[String], plots: bool) -> Result<(), String> {
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut runs: Vec<SpeedRun> = Vec::new();
    for &speed in &scenario.run.speeds_kmh {
        let bar = ProgressBar::new(1);
        bar.set_style(
            ProgressStyle::with_template("{prefix:>10} [{bar:40}] {pos}/{len} steps {elapsed}")
                .map_err(|e| e.to_string())?
                .progress_chars("=> "),
        );
        bar.set_prefix(format!("{speed} km/h"));
        let run = run_speed(&scenario, speed, &mut |k, total| {
            bar.set_length(total as u64);
            bar.set_position(k as u64);
        })
        .map_err(|e| format!("{speed} km/h: {e}"))?;
        bar.finish_and_clear();
        if let Some(w) = &run.warning {
            eprintln!("warning: {w}");
        }
        let dir = out.join(output::speed_dir_name(speed));
        std::fs::create_dir_all(&dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let csv = dir.join("history.csv");
        output::write_history_csv(&csv, &run.history)
            .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
        let s = &run.summary;
        println!(
            "{:>7} km/h: {} steps in {:.3} s | probe: max |w| {:.3} mm, |v| {:.4} m/s, |a| {:.1} m/s² | contact force {:.1}..{:.1} kN, no contact {:.2} ms",
            speed,
            s.steps,
            s.wall_time_s,
            s.max_rail_displacement_m * 1e3,
            s.max_rail_velocity_m_s,
            s.max_rail_acceleration_m_s2,
            s.min_contact_force_n / 1e3,
            s.max_contact_force_n / 1e3,
            s.loss_of_contact_s * 1e3
        );
        runs.push(run);
    }
    let summaries: Vec<_> = runs.iter().map(|r| r.summary.clone()).collect();
    let sj = out.join("summary.json");
    output::write_summary_json(&sj, &summaries)
        .map_err(|e| format!("cannot write {}: {e}", sj.display()))?;
    if plots {
        write_plots(&scenario, &runs, out)?;
    }
    println!("wrote {}", out.display());
    Ok(())
}

/// Probe responses and contact force around the flat impact, one curve per speed.
fn write_plots(scenario: &Scenario, runs: &[SpeedRun], out: &Path) -> Result<(), String> {
    type Pick = fn(&railtrack::simulation::HistoryRow) -> f64;
    let impact = scenario.flat_impact_x_m();
    // (file, title, y label, column, scale, half window in s)
    let plots: [(&str, &str, &str, Pick, f64, f64); 4] = [
        (
            "rail_acceleration.png",
            "Rail acceleration at the probe",
            "acceleration (m/s²)",
            |r| r.rail_acc_probe_m_s2,
            1.0,
            0.006,
        ),
        (
            "rail_velocity.png",
            "Rail velocity at the probe",
            "velocity (m/s)",
            |r| r.rail_vel_probe_m_s,
            1.0,
            0.006,
        ),
        (
            "rail_displacement.png",
            "Rail displacement at the probe",
            "displacement (mm)",
            |r| r.rail_disp_probe_m,
            1e3,
            0.03,
        ),
        (
            "contact_force.png",
            "Wheel–rail contact force",
            "contact force (kN)",
            |r| r.contact_force_n,
            1e-3,
            0.006,
        ),
    ];
    for (file, title, ylabel, pick, scale, half) in plots {
        let window = |run: &SpeedRun| {
            let t_imp = (impact - scenario.run.start_x_m) / (run.summary.speed_kmh / 3.6);
            let pts: Vec<(f64, f64)> = run
                .history
                .iter()
                .filter(|r| (r.t_s - t_imp).abs() <= half)
                .map(|r| ((r.t_s - t_imp) * 1e3, pick(r) * scale))
                .collect();
            (pts.len() >= 2).then_some(pts)
        };
        // Around the flat impact when every run reaches it, else the whole runs.
        let windows: Option<Vec<_>> = runs.iter().map(window).collect();
        let (points, x_label, what): (Vec<Vec<(f64, f64)>>, &str, String) = match windows {
            Some(w) => (
                w,
                "time from impact (ms)",
                format!("{title} — time from the flat impact at x = {impact} m"),
            ),
            None => (
                runs.iter()
                    .map(|run| {
                        run.history
                            .iter()
                            .map(|r| (r.t_s, pick(r) * scale))
                            .collect()
                    })
                    .collect(),
                "time (s)",
                title.to_string(),
            ),
        };
        let series: Vec<plot::Series> = runs
            .iter()
            .zip(points)
            .map(|(run, points)| plot::Series {
                label: format!("{} km/h", run.summary.speed_kmh),
                points,
            })
            .collect();
        let path = out.join(file);
        plot::line_plot(&path, &what, x_label, ylabel, &series)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(())
}
