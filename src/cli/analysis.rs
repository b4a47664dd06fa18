//! `railtrack run`, `static`, `receptance` and `irregularity`: the in-process analyses.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use railtrack::output::{self, plot};
use railtrack::scenario::Scenario;
use railtrack::sim::{run_speed, SpeedRun};

/// Run a scenario in-process (the scenario's vehicle on its track) for each of its speeds.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML); without it the embedded default `paper2016`.
    pub scenario: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Override a scenario key, e.g. `--set solver.dt_s=2e-5` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Do not write PNG plots.
    #[arg(long)]
    pub no_plots: bool,
}

impl RunArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        cmd_run(
            self.scenario.as_deref(),
            &self.out,
            &self.sets,
            !self.no_plots,
        )
    }
}

/// Static deflection of the track under point loads on the rail.
#[derive(Debug, clap::Args)]
pub struct StaticArgs {
    /// Scenario file (TOML); without it the embedded default `paper2016`.
    pub scenario: Option<PathBuf>,
    /// A point load `X_M:P_N[:RAIL[:Y_N[:E_M]]]` on rail 0 or 1 (repeatable; default: the
    /// built-in vehicle's static wheel loads with its leading wheel at `run.probe_x_m`). On the
    /// 3-D track (`track.model = "3d"`) `Y_N` is a lateral force on the running surface and
    /// `E_M` the contact point's offset from the rail's centre line, both towards rail 1.
    #[arg(long = "load", value_name = "X_M:P_N[:RAIL[:Y_N[:E_M]]]")]
    pub loads: Vec<String>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

impl StaticArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        cmd_static(self.scenario.as_deref(), &self.loads, &self.out, &self.sets)
    }
}

/// Point receptance of the track near mid-track, in the frequency domain.
#[derive(Debug, clap::Args)]
pub struct ReceptanceArgs {
    /// Scenario file (TOML); without it the embedded default `paper2016`.
    pub scenario: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Override a scenario key (repeatable), e.g. `--set receptance.max_hz=3000`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Do not write the PNG plot.
    #[arg(long)]
    pub no_plots: bool,
    /// Which receptance: `vertical` (default: a vertical force), or on the 3-D track
    /// (`track.model = "3d"`) `lateral` (a lateral force on the running surface) or `roll` (a
    /// moment about the rail's axis).
    #[arg(long, default_value = "vertical", value_parser = ["vertical", "lateral", "roll"])]
    pub direction: String,
}

impl ReceptanceArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        let direction = railtrack::analysis::receptance::Direction::from_name(&self.direction)
            .ok_or_else(|| {
                format!(
                    "--direction {}: must be one of vertical, lateral, roll",
                    self.direction
                )
            })?;
        cmd_receptance(
            self.scenario.as_deref(),
            &self.out,
            &self.sets,
            !self.no_plots,
            direction,
        )
    }
}

/// Write the rail's vertical profile (random, measured, joints, corrugation) as CSV.
#[derive(Debug, clap::Args)]
pub struct IrregularityArgs {
    /// Scenario file (TOML); without it the embedded default `paper2016`.
    pub scenario: Option<PathBuf>,
    /// CSV to write.
    #[arg(long, default_value = "out/irregularity.csv")]
    pub out: PathBuf,
    /// Spacing of the written points, m.
    #[arg(long = "dx-m", default_value_t = 0.05, allow_negative_numbers = true)]
    pub dx_m: f64,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

impl IrregularityArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        cmd_irregularity(self.scenario.as_deref(), &self.out, self.dx_m, &self.sets)
    }
}

/// For the lateral wheelset: the creep coefficients in use, and Kalker's with the Hertz
/// ellipse they come from.
fn print_wheelset_creep(scenario: &Scenario) -> Result<(), String> {
    if scenario.vehicle.kind != railtrack::scenario::model::VehicleKind::WheelsetLateral {
        return Ok(());
    }
    let w = &scenario.vehicle.wheelset;
    let [f11, f22] = railtrack::sim::wheelset_creep(scenario).map_err(|e| e.to_string())?;
    let origin = |given: Option<f64>| if given.is_some() { "given" } else { "Kalker" };
    match railtrack::sim::wheelset_kalker(scenario) {
        Ok(k) => out!(
            "lateral wheelset: f11 = {:.4} MN ({}), f22 = {:.4} MN ({}); Hertz ellipse a = {:.2} mm \
             (rolling), b = {:.2} mm at {:.1} kN, Kalker's C11 = {:.3}, C22 = {:.3}",
            f11 / 1e6,
            origin(w.creep_f11_n),
            f22 / 1e6,
            origin(w.creep_f22_n),
            k.ellipse.a_m * 1e3,
            k.ellipse.b_m * 1e3,
            scenario.vehicle.static_wheel_load_n() / 1e3,
            k.c[0],
            k.c[1]
        ),
        Err(_) => out!(
            "lateral wheelset: f11 = {:.4} MN, f22 = {:.4} MN (given)",
            f11 / 1e6,
            f22 / 1e6
        ),
    }
    Ok(())
}

fn cmd_run(path: Option<&Path>, out: &Path, sets: &[String], plots: bool) -> Result<(), String> {
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    print_wheelset_creep(&scenario)?;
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
        output::write_run_history(&csv, &run)
            .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
        if let Some(e) = &run.supports {
            let csv = dir.join("sleeper_forces.csv");
            output::write_support_envelope(&csv, e)
                .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
        }
        let s = &run.summary;
        let (spells, longest) = railtrack::sim::lift_offs(&run.history, scenario.solver.dt_s);
        let spells = match spells {
            0 => String::new(),
            1 => " (one lift-off)".to_string(),
            n => format!(
                " in all, over {n} lift-offs (the longest {:.2} ms)",
                longest * 1e3
            ),
        };
        out!(
            "{:>7} km/h: {} steps in {:.3} s | probe: max |w| {:.3} mm, |v| {:.4} m/s, |a| {:.1} m/s² | contact force {:.1}..{:.1} kN, no contact {:.2} ms{spells}",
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
        print_structure_lines(s);
        runs.push(run);
    }
    let summaries: Vec<_> = runs.iter().map(|r| r.summary.clone()).collect();
    let sj = out.join("summary.json");
    output::write_summary_json(&sj, &summaries)
        .map_err(|e| format!("cannot write {}: {e}", sj.display()))?;
    if plots {
        plot::write_run_plots(&scenario, &runs, out)?;
    }
    out!("wrote {}", out.display());
    Ok(())
}

/// The lines under a speed's run line: each rail's peaks (two rails or the 3-D track), the deck
/// and the supports (a bridge or a slab).
fn print_structure_lines(s: &railtrack::sim::RunSummary) {
    if s.rails.len() > 1
        || s.rails
            .iter()
            .any(|r| r.max_abs_rail_roll_contact_rad.is_some())
    {
        for r in &s.rails {
            let lateral = match (
                r.max_abs_rail_lat_disp_contact_m,
                r.max_abs_rail_roll_contact_rad,
            ) {
                (Some(v), Some(p)) => {
                    format!(", |v + hφ| {:.3} mm, |roll| {:.3} mrad", v * 1e3, p * 1e3)
                }
                _ => String::new(),
            };
            out!(
                "{:>7}      rail {}: under its wheels max contact force {:.1} kN, max w {:.3} mm{lateral}",
                "",
                r.rail,
                r.max_contact_force_n / 1e3,
                r.max_rail_disp_contact_m * 1e3
            );
        }
    }
    if let (Some(w), Some(a)) = (s.max_bridge_disp_m, s.max_abs_bridge_acc_m_s2) {
        out!(
            "{:>7}        deck: max w {:.3} mm, |a| {:.2} m/s² at the bridge probe; |a| {:.2} m/s² at most, at x = {:.2} m{}",
            "",
            w * 1e3,
            a,
            s.max_abs_bridge_acc_all_m_s2.unwrap_or(f64::NAN),
            s.max_abs_bridge_acc_all_x_m.unwrap_or(f64::NAN),
            s.max_abs_body_acc_m_s2
                .map_or(String::new(), |b| format!(" | body |a| {b:.3} m/s²"))
        );
    }
    if let (Some(f), Some(x)) = (s.max_ballast_force_all_n, s.max_ballast_force_all_x_m) {
        out!(
            "{:>7}    supports: largest ballast force {:.1} kN at x = {:.2} m (every sleeper in sleeper_forces.csv)",
            "",
            f / 1e3,
            x
        );
    }
}

/// The deck's line of `railtrack static`: its largest deflection, where, and the sum of the
/// ballast forces.
fn bridge_line(r: &railtrack::analysis::StaticResult) -> String {
    let (ymax, xmax) = r.rail.iter().filter(|n| n.bridge_disp_m.is_finite()).fold(
        (0.0_f64, f64::NAN),
        |(m, x), n| {
            if n.bridge_disp_m.abs() > m.abs() {
                (n.bridge_disp_m, n.x_m)
            } else {
                (m, x)
            }
        },
    );
    let ballast: f64 = r.sleepers.iter().map(|s| s.ballast_force_n).sum();
    format!(
        "  bridge: max deck deflection {:.3} mm at x = {xmax:.2} m (Σ ballast forces {:.1} kN)",
        ymax * 1e3,
        ballast / 1e3
    )
}

fn cmd_static(
    path: Option<&Path>,
    loads: &[String],
    out: &Path,
    sets: &[String],
) -> Result<(), String> {
    use railtrack::analysis::{
        check_static_loads, default_loads, parse_static_load, static_analysis_loads, StaticLoad,
    };
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    let loads: Vec<StaticLoad> = if loads.is_empty() {
        default_loads(&scenario)?
            .into_iter()
            .map(StaticLoad::from)
            .collect()
    } else {
        let v = loads
            .iter()
            .map(|a| parse_static_load(a))
            .collect::<Result<Vec<_>, _>>()?;
        check_static_loads(&scenario, &v, |i| format!("--load {}", loads[i]))?;
        v
    };
    let r = static_analysis_loads(&scenario, &loads).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    output::write_static_csv(out, &r)
        .map_err(|e| format!("cannot write into {}: {e}", out.display()))?;
    // Every rail, and the rail under the loads (exact between the nodes) beside the nodes.
    let two = r.rails == 2;
    let wmax = r
        .rail
        .iter()
        .flat_map(|n| [n.rail_0_disp_m, if two { n.rail_1_disp_m } else { 0.0 }])
        .chain(r.load_points.iter().map(|p| p.rail_disp_m))
        .fold(0.0_f64, f64::max);
    let mmax = r
        .rail
        .iter()
        .flat_map(|n| {
            [
                n.rail_0_moment_n_m,
                if two { n.rail_1_moment_n_m } else { 0.0 },
            ]
        })
        .fold(0.0_f64, f64::max);
    let seats = |s: &railtrack::analysis::SleeperNode| {
        [s.pad_force_n, if two { s.pad_force_rail_1_n } else { 0.0 }]
    };
    let pmax = r.sleepers.iter().flat_map(seats).fold(0.0_f64, f64::max);
    let total: f64 = loads.iter().map(|l| l.vertical_n).sum();
    let pads: f64 = r.sleepers.iter().flat_map(seats).sum();
    out!(
        "static: {} load(s), {:.1} kN in all | max rail deflection {:.3} mm, max moment {:.2} kN·m, max pad force {:.1} kN (Σ pad forces {:.1} kN)",
        loads.len(),
        total / 1e3,
        wmax * 1e3,
        mmax / 1e3,
        pmax / 1e3,
        pads / 1e3
    );
    if r.bridges {
        out!("{}", bridge_line(&r));
    }
    if r.three_d {
        // The nodes and the load points (exact between the nodes).
        let vmax = r
            .rail
            .iter()
            .flat_map(|n| [n.rail_0_lat_disp_m, n.rail_1_lat_disp_m])
            .chain(r.load_points.iter().map(|p| p.rail_lat_disp_m))
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        let pmax = r
            .rail
            .iter()
            .flat_map(|n| [n.rail_0_roll_rad, n.rail_1_roll_rad])
            .chain(r.load_points.iter().map(|p| p.rail_roll_rad))
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        let ytotal: f64 = loads.iter().map(|l| l.lateral_n).sum();
        out!(
            "3-D: {:.1} kN lateral in all | max |lateral deflection| {:.3} mm (shear centre), max |roll| {:.3} mrad",
            ytotal / 1e3,
            vmax * 1e3,
            pmax * 1e3
        );
    }
    out!(
        "wrote {}, {} and {}",
        out.join("static_rail.csv").display(),
        out.join("static_sleepers.csv").display(),
        out.join("static_loads.csv").display()
    );
    Ok(())
}

fn cmd_receptance(
    path: Option<&Path>,
    out: &Path,
    sets: &[String],
    plots: bool,
    direction: railtrack::analysis::receptance::Direction,
) -> Result<(), String> {
    use railtrack::analysis::receptance::{excitation_points, log_grid, receptance_in};
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    let rc = &scenario.receptance;
    let grid = log_grid(rc.min_hz, rc.max_hz, rc.points);
    let rows = receptance_in(&scenario.track, direction, &grid)
        .map_err(|e| format!("--direction {}: {e}", direction.name()))?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let csv = out.join("receptance.csv");
    output::write_receptance_csv(&csv, &rows)
        .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    let (xs, xm) = excitation_points(&scenario.track);
    let peak = |f: fn(&railtrack::analysis::receptance::ReceptanceRow) -> f64| {
        rows.iter().fold((0.0_f64, 0.0_f64), |b, r| {
            if f(r) > b.1 {
                (r.frequency_hz, f(r))
            } else {
                b
            }
        })
    };
    let (fm, hm) = peak(|r| r.rail_mid_span_m_n);
    let unit = direction.unit();
    out!(
        "receptance ({}): {} frequencies {}–{} Hz, {} on the rail at mid-span x = {xm} m and over the sleeper at x = {xs} m; {:.3e} {unit} over the sleeper at {} Hz; largest mid-span {:.3e} {unit} at {:.0} Hz",
        direction.name(),
        rows.len(),
        rc.min_hz,
        rc.max_hz,
        if direction == railtrack::analysis::receptance::Direction::Roll {
            "moment"
        } else {
            "force"
        },
        rows.first().map_or(f64::NAN, |r| r.rail_over_sleeper_m_n),
        rc.min_hz,
        hm,
        fm
    );
    if plots {
        let png = out.join("receptance.png");
        plot::write_receptance_plot(&png, &rows, direction)
            .map_err(|e| format!("cannot write {}: {e}", png.display()))?;
    }
    out!("wrote {}", csv.display());
    Ok(())
}

fn cmd_irregularity(
    path: Option<&Path>,
    out: &Path,
    dx_m: f64,
    sets: &[String],
) -> Result<(), String> {
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    let len = scenario.track.modelled_length_m();
    if !(dx_m.is_finite() && dx_m > 0.0 && dx_m <= len) {
        return Err(format!(
            "--dx-m {dx_m}: must be in (0, {len}] m (the track length)"
        ));
    }
    if len / dx_m > 5.0e7 {
        return Err(format!(
            "--dx-m {dx_m}: {:.0} points over {len} m; at most 5e7 allowed",
            len / dx_m
        ));
    }
    let profile = scenario.rail_profile(0)?;
    let profile_1 = if scenario.track.rails == 2 {
        Some(scenario.rail_profile(1)?)
    } else {
        None
    };
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    let n = (len / dx_m).floor() as usize;
    let points: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let x = i as f64 * dx_m;
            (x, profile.as_ref().map_or(0.0, |p| p.at(x)))
        })
        .collect();
    match &profile_1 {
        Some(p1) => {
            let rows: Vec<(f64, f64, f64)> = points
                .iter()
                .map(|&(x, z)| (x, z, p1.as_ref().map_or(0.0, |p| p.at(x))))
                .collect();
            output::write_profile_csv_rails(out, &rows)
        }
        None => output::write_profile_csv(out, &points),
    }
    .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    let mean = points.iter().map(|p| p.1).sum::<f64>() / points.len() as f64;
    let rms =
        (points.iter().map(|p| (p.1 - mean).powi(2)).sum::<f64>() / points.len() as f64).sqrt();
    out!(
        "irregularity: {} points over {len} m every {dx_m} m; rms {:.3} mm, max dip {:.3} mm",
        points.len(),
        rms * 1e3,
        points.iter().fold(0.0_f64, |m, p| m.max(p.1)) * 1e3
    );
    out!("wrote {}", out.display());
    Ok(())
}
