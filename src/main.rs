//! The `railtrack` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// `println!` that ignores a closed standard output (e.g. piped into `head`).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}
use indicatif::{ProgressBar, ProgressStyle};

use railtrack::cosim::server::{serve, ServeOptions};
use railtrack::cosim::transport::{TransportConfig, TransportKind, WaitMode};
use railtrack::cosim::vehicle_client::{run_vehicle, TimedLink, VehicleCoupling};
use railtrack::cosim::Link;
use railtrack::output::{self, plot};
use railtrack::scenario::Scenario;
use railtrack::sim::{run_speed, SpeedRun};

/// Railway track dynamics: rail on discrete sleepers, wheel–rail contact, wheel flats.
#[derive(Debug, Parser)]
#[command(name = "railtrack", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario in-process (the scenario's vehicle on its track) for each of its speeds.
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
    /// Point receptance of the track near mid-track, in the frequency domain.
    Receptance {
        /// Scenario file (TOML); without it the embedded default `paper2016`.
        scenario: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Override a scenario key (repeatable), e.g. `--set receptance.max_hz=3000`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Do not write the PNG plot.
        #[arg(long)]
        no_plots: bool,
    },
    /// Write the rail's vertical profile (random, measured, joints, corrugation) as CSV.
    Irregularity {
        /// Scenario file (TOML); without it the embedded default `paper2016`.
        scenario: Option<PathBuf>,
        /// CSV to write.
        #[arg(long, default_value = "out/irregularity.csv")]
        out: PathBuf,
        /// Spacing of the written points, m.
        #[arg(long = "dx-m", default_value_t = 0.05)]
        dx_m: f64,
        /// Override a scenario key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Write an FMI Co-Simulation FMU (3.0, or 2.0) that embeds the scenario's track.
    Fmu {
        /// Scenario file (TOML); without it the embedded default `paper2016`.
        scenario: Option<PathBuf>,
        /// The FMU to write.
        #[arg(long)]
        out: PathBuf,
        /// Number of wheels N (1..=16; default: the scenario vehicle's wheels on its track).
        /// Default positions: the vehicle's wheels behind `run.start_x_m`, or axles 2.5 m
        /// apart; all moved forward when the last would be behind the track's start.
        #[arg(long)]
        wheels: Option<usize>,
        /// `displacement` (the FMU solves the contact law from wheel displacements) or
        /// `force` (the master sends contact forces).
        #[arg(long, default_value = "displacement")]
        coupling: String,
        /// FMI version: 3 or 2.
        #[arg(long = "fmi-version", default_value_t = 3)]
        fmi_version: u32,
        /// The shared library to pack (default: librailtrack.so beside this executable).
        #[arg(long)]
        library: Option<PathBuf>,
        /// Override a scenario key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Static deflection of the track under point loads on the rail.
    Static {
        /// Scenario file (TOML); without it the embedded default `paper2016`.
        scenario: Option<PathBuf>,
        /// A point load `X_M:P_N[:RAIL]` on rail 0 or 1 (repeatable; default: the built-in
        /// vehicle's static wheel loads with its leading wheel at `run.probe_x_m`).
        #[arg(long = "load", value_name = "X_M:P_N[:RAIL]")]
        loads: Vec<String>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Override a scenario key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Scenario utilities.
    Scenario {
        #[command(subcommand)]
        action: ScenarioCmd,
    },
    /// Serve the scenario's track as a co-simulation server over iceoryx2 shared memory.
    Serve {
        /// Scenario file (TOML); without it the embedded default. The vehicle lives in the client.
        scenario: Option<PathBuf>,
        /// Instance name: services `railtrack/<instance>/…`.
        #[arg(long, default_value = "railtrack")]
        instance: String,
        /// How the server waits for requests: busy (poll), spin (hybrid: poll up to 50 µs,
        /// adapting to the client, then block) or block.
        #[arg(long, default_value = "busy")]
        wait: String,
        #[command(flatten)]
        transport: TransportArgs,
        /// Override a scenario key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// No session log on stderr.
        #[arg(long)]
        quiet: bool,
    },
    /// Run the scenario's vehicle as an external co-simulation client of `railtrack serve`.
    Vehicle(VehicleArgs),
    /// Measure the solver step, the transport round trip (iceoryx2 and socket baselines) and
    /// the whole seed run, in one run.
    Bench {
        /// Fewer samples (a quick look; the defaults are for reporting).
        #[arg(long)]
        quick: bool,
        /// Round trips per transport (default 100 000, with --quick 10 000).
        #[arg(long)]
        steps: Option<usize>,
        /// Write the results as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Write the latency distributions (CDF) as PNG.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Instead: a long co-simulation (`--steps`, default 1 000 000) reporting latency and
        /// resident memory of both processes per 100 000 steps.
        #[arg(long)]
        soak: bool,
    },
    /// Echo peer of `railtrack bench` (started by it).
    #[command(hide = true)]
    BenchPeer {
        /// Transport name.
        transport: String,
        /// Endpoint.
        endpoint: String,
    },
    /// Start a server and an external vehicle as two processes, co-simulate the scenario at its
    /// highest speed, and compare with the in-process run.
    CosimDemo {
        /// Scenario file (TOML); without it the embedded default.
        scenario: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Coupling: exact, iterations or explicit.
        #[arg(long, default_value = "exact")]
        coupling: String,
        /// Waiting strategy of both processes: busy (poll), spin (hybrid: poll, then block) or
        /// block.
        #[arg(long, default_value = "busy")]
        wait: String,
        #[command(flatten)]
        transport: TransportArgs,
        /// Override a scenario key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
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
    railtrack::cosim::quiet_middleware_logs();
    let result = match cli.command {
        Command::Run {
            scenario,
            out,
            sets,
            no_plots,
        } => cmd_run(scenario.as_deref(), &out, &sets, !no_plots),
        Command::Static {
            scenario,
            loads,
            out,
            sets,
        } => cmd_static(scenario.as_deref(), &loads, &out, &sets),
        Command::Fmu {
            scenario,
            out,
            wheels,
            coupling,
            fmi_version,
            library,
            sets,
        } => cmd_fmu(
            scenario.as_deref(),
            &out,
            wheels,
            &coupling,
            fmi_version,
            library.as_deref(),
            &sets,
        ),
        Command::Irregularity {
            scenario,
            out,
            dx_m,
            sets,
        } => cmd_irregularity(scenario.as_deref(), &out, dx_m, &sets),
        Command::Receptance {
            scenario,
            out,
            sets,
            no_plots,
        } => cmd_receptance(scenario.as_deref(), &out, &sets, !no_plots),
        Command::Serve {
            scenario,
            instance,
            wait,
            transport,
            sets,
            quiet,
        } => cmd_serve(
            scenario.as_deref(),
            &instance,
            &wait,
            &transport,
            &sets,
            quiet,
        ),
        Command::Vehicle(args) => cmd_vehicle(&args),
        Command::Bench {
            quick,
            steps,
            json,
            plot,
            soak,
        } => {
            if soak {
                cmd_soak(steps, json.as_deref())
            } else {
                cmd_bench(quick, steps, json.as_deref(), plot.as_deref())
            }
        }
        Command::BenchPeer {
            transport,
            endpoint,
        } => railtrack::bench::Transport::from_name(&transport)
            .ok_or_else(|| format!("unknown transport {transport}"))
            .and_then(|t| railtrack::bench::run_peer(t, &endpoint)),
        Command::CosimDemo {
            scenario,
            out,
            coupling,
            wait,
            transport,
            sets,
        } => cmd_cosim_demo(
            scenario.as_deref(),
            &out,
            &coupling,
            &wait,
            &transport,
            &sets,
        ),
        Command::Scenario { action } => match action {
            ScenarioCmd::Show { scenario, sets } => Scenario::load(scenario.as_deref(), &sets)
                .map(|s| {
                    use std::io::Write as _;
                    let _ = write!(std::io::stdout(), "{}", s.to_toml());
                })
                .map_err(|e| e.to_string()),
            ScenarioCmd::Default => {
                use std::io::Write as _;
                let _ = write!(std::io::stdout(), "{}", railtrack::scenario::PAPER2016_TOML);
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

fn cmd_fmu(
    path: Option<&Path>,
    out: &Path,
    wheels: Option<usize>,
    coupling: &str,
    fmi_version: u32,
    library: Option<&Path>,
    sets: &[String],
) -> Result<(), String> {
    use railtrack::ffi::fmi::{package, Coupling};
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    let coupling = match coupling {
        "displacement" => Coupling::Displacement,
        "force" => Coupling::Force,
        c => return Err(format!("--coupling {c}: expected displacement or force")),
    };
    let n_wheels = match wheels {
        Some(n) => n,
        None => railtrack::ffi::fmi::default_wheel_count(&scenario),
    };
    let library = match library {
        Some(p) => p.to_path_buf(),
        None => find_library()?,
    };
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    let o = package::Options {
        n_wheels,
        coupling,
        fmi_version,
    };
    let w = package::write_fmu(&scenario, &o, &library, out)?;
    out!(
        "fmu: FMI {fmi_version} Co-Simulation, {n_wheels} wheel(s), {} coupling, {} variables, {} ({} bytes); token {}",
        match coupling {
            Coupling::Displacement => "displacement",
            Coupling::Force => "force",
        },
        w.variables,
        out.display(),
        w.bytes,
        w.token
    );
    Ok(())
}

/// `librailtrack.so` beside this executable (cargo builds both into the same directory; `cargo
/// test` leaves it in `deps/`).
fn find_library() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this executable: {e}"))?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    let name = format!(
        "{}railtrack{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    for cand in [dir.join(&name), dir.join("deps").join(&name)] {
        if cand.is_file() {
            return Ok(cand);
        }
    }
    Err(format!(
        "{name} not found beside {} (build it with `cargo build --release`, or pass --library PATH)",
        exe.display()
    ))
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

fn cmd_receptance(
    path: Option<&Path>,
    out: &Path,
    sets: &[String],
    plots: bool,
) -> Result<(), String> {
    use railtrack::analysis::receptance::{excitation_points, log_grid, receptance};
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    let rc = &scenario.receptance;
    let grid = log_grid(rc.min_hz, rc.max_hz, rc.points);
    let rows = receptance(&scenario.track, &grid).map_err(|e| e.to_string())?;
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
    out!(
        "receptance: {} frequencies {}–{} Hz, force on the rail at mid-span x = {xm} m and over the sleeper at x = {xs} m; static {:.3e} m/N over the sleeper; largest mid-span {:.3e} m/N at {:.0} Hz",
        rows.len(),
        rc.min_hz,
        rc.max_hz,
        rows.first().map_or(f64::NAN, |r| r.rail_over_sleeper_m_n),
        hm,
        fm
    );
    if plots {
        let png = out.join("receptance.png");
        plot::write_receptance_plot(&png, &rows)
            .map_err(|e| format!("cannot write {}: {e}", png.display()))?;
    }
    out!("wrote {}", csv.display());
    Ok(())
}

fn cmd_static(
    path: Option<&Path>,
    loads: &[String],
    out: &Path,
    sets: &[String],
) -> Result<(), String> {
    use railtrack::analysis::{default_loads, parse_load_rail, static_analysis_rails};
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    let loads = if loads.is_empty() {
        default_loads(&scenario)?
    } else {
        let len = scenario.track.modelled_length_m();
        let mut v = Vec::new();
        for a in loads {
            let (x, p, rail) = parse_load_rail(a)?;
            if !(0.0..=len).contains(&x) {
                return Err(format!(
                    "--load {a}: x = {x} m is off the track [0, {len}] m"
                ));
            }
            if rail >= scenario.track.rails {
                return Err(format!(
                    "--load {a}: rail {rail}: the track has {} rail(s) (track.rails)",
                    scenario.track.rails
                ));
            }
            v.push((x, p, rail));
        }
        v
    };
    let r = static_analysis_rails(&scenario, &loads).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    output::write_static_csv(out, &r)
        .map_err(|e| format!("cannot write into {}: {e}", out.display()))?;
    let wmax = r.rail.iter().fold(0.0_f64, |m, n| m.max(n.rail_0_disp_m));
    let mmax = r
        .rail
        .iter()
        .fold(0.0_f64, |m, n| m.max(n.rail_0_moment_n_m));
    let pmax = r.sleepers.iter().fold(0.0_f64, |m, s| m.max(s.pad_force_n));
    let total: f64 = loads.iter().map(|l| l.1).sum();
    let pads: f64 = r.sleepers.iter().map(|s| s.pad_force_n).sum();
    out!(
        "static: {} load(s), {:.1} kN in all | max rail deflection {:.3} mm, max moment {:.2} kN·m, max pad force {:.1} kN (Σ pad forces {:.1} kN)",
        loads.len(),
        total / 1e3,
        wmax * 1e3,
        mmax / 1e3,
        pmax / 1e3,
        pads / 1e3
    );
    out!(
        "wrote {} and {}",
        out.join("static_rail.csv").display(),
        out.join("static_sleepers.csv").display()
    );
    Ok(())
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
        output::write_history_csv_wheels(&csv, &run.history, run.n_wheels, &run.wheel_forces_n)
            .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
        let s = &run.summary;
        out!(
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
        plot::write_run_plots(&scenario, &runs, out)?;
    }
    out!("wrote {}", out.display());
    Ok(())
}

/// The transport flags of `serve`, `vehicle` and `cosim-demo`.
#[derive(Debug, Clone, clap::Args)]
struct TransportArgs {
    /// Transport: iceoryx2 (shared memory, this host) or zenoh (TCP/UDP, across hosts; needs
    /// a build with `--features zenoh`).
    #[arg(long, default_value = "iceoryx2")]
    transport: String,
    /// zenoh configuration file (JSON5: mode, listen/connect endpoints, scouting); without it
    /// zenoh's defaults (peer mode, multicast scouting).
    #[arg(long = "zenoh-config", value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
}

impl TransportArgs {
    fn config(&self) -> Result<TransportConfig, String> {
        let kind = TransportKind::from_name(&self.transport)
            .ok_or_else(|| format!("--transport {}: expected iceoryx2 or zenoh", self.transport))?;
        let c = TransportConfig {
            kind,
            zenoh_config: self.zenoh_config.clone(),
        };
        // Its messages start with the flag's name: "transport zenoh: …", "zenoh-config …: …".
        c.check().map_err(|e| format!("--{e}"))?;
        Ok(c)
    }
}

fn parse_wait(s: &str) -> Result<WaitMode, String> {
    WaitMode::from_name(s).ok_or_else(|| format!("--wait {s}: expected busy, spin or block"))
}

fn parse_coupling(s: &str) -> Result<VehicleCoupling, String> {
    VehicleCoupling::from_name(s)
        .ok_or_else(|| format!("--coupling {s}: expected exact, iterations or explicit"))
}

fn cmd_serve(
    path: Option<&Path>,
    instance: &str,
    wait: &str,
    transport: &TransportArgs,
    sets: &[String],
    quiet: bool,
) -> Result<(), String> {
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    let mut opts = ServeOptions::new(instance);
    opts.wait = parse_wait(wait)?;
    opts.transport = transport.config()?;
    if !quiet {
        eprintln!(
            "railtrack serve: instance {instance:?} over {}, {} m of track, Δt = {} s, {} wait",
            opts.transport.kind.name(),
            scenario.track.modelled_length_m(),
            scenario.solver.dt_s,
            opts.wait.name()
        );
    }
    let mut log = |line: &str| {
        if !quiet {
            eprintln!("railtrack serve: {line}");
        }
    };
    let stats = serve(&scenario, &opts, &mut log).map_err(|e| e.to_string())?;
    if !quiet {
        eprintln!(
            "railtrack serve: {} requests, {} sessions, {} clients lost",
            stats.requests, stats.sessions, stats.clients_lost
        );
    }
    Ok(())
}

/// Arguments of `railtrack vehicle`.
#[derive(Debug, clap::Args)]
struct VehicleArgs {
    /// Scenario file (TOML); without it the embedded default (use the server's).
    scenario: Option<PathBuf>,
    /// Instance of the server.
    #[arg(long, default_value = "railtrack")]
    instance: String,
    /// History CSV to write (the columns of `railtrack run`).
    #[arg(long)]
    out: PathBuf,
    /// Speed, km/h (default: the scenario's highest).
    #[arg(long)]
    speed: Option<f64>,
    /// Coupling: exact (compliance, one exchange per step), iterations (tentative + commit)
    /// or explicit (displacement-driven with the previous force).
    #[arg(long, default_value = "exact")]
    coupling: String,
    /// How the client waits for answers: busy (poll), spin (hybrid: poll up to 50 µs,
    /// adapting to the server, then block) or block.
    #[arg(long, default_value = "busy")]
    wait: String,
    #[command(flatten)]
    transport: TransportArgs,
    /// Seconds to wait for the server and for each answer.
    #[arg(long, default_value_t = 5.0)]
    timeout: f64,
    /// Write round-trip statistics (JSON) here.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Ask the server to shut down at the end.
    #[arg(long)]
    shutdown: bool,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

fn cmd_vehicle(a: &VehicleArgs) -> Result<(), String> {
    let scenario = Scenario::load(a.scenario.as_deref(), &a.sets).map_err(|e| e.to_string())?;
    let mode = parse_coupling(&a.coupling)?;
    let wait = parse_wait(&a.wait)?;
    if !(a.timeout.is_finite() && a.timeout > 0.0 && a.timeout <= 3600.0) {
        return Err(format!("--timeout {}: must be in (0, 3600] s", a.timeout));
    }
    let speed = match a.speed {
        Some(v) if v.is_finite() && v > 0.0 && v <= railtrack::scenario::MAX_SPEED_KMH => v,
        Some(v) => {
            return Err(format!(
                "--speed {v}: must be in (0, {}] km/h",
                railtrack::scenario::MAX_SPEED_KMH
            ))
        }
        None => scenario
            .run
            .speeds_kmh
            .iter()
            .copied()
            .fold(f64::MIN, f64::max),
    };
    let timeout = std::time::Duration::from_secs_f64(a.timeout);
    let link = Link::open(&a.transport.config()?, &a.instance, wait, timeout)
        .map_err(|e| e.to_string())?;
    link.wait_for_server(timeout).map_err(|e| e.to_string())?;
    let mut timed = TimedLink::new(link);
    let started = std::time::Instant::now();
    let run = run_vehicle(&mut timed, &scenario, speed, mode).map_err(|e| e.to_string())?;
    let wall = started.elapsed().as_secs_f64();
    if a.shutdown {
        let mut req = railtrack::cosim::protocol::Request::default();
        req.header.kind = railtrack::cosim::protocol::kind::SHUTDOWN;
        timed.inner.round_trip(&req).map_err(|e| e.to_string())?;
    }
    output::write_history_csv_wheels(&a.out, &run.history, run.n_wheels, &run.wheel_forces_n)
        .map_err(|e| format!("cannot write {}: {e}", a.out.display()))?;
    let (p50, p99, max) = timed.percentiles_us();
    eprintln!(
        "railtrack vehicle: {} steps at {speed} km/h, {} exchanges in {wall:.3} s; round trip p50 {p50:.2} µs, p99 {p99:.2} µs, max {max:.1} µs",
        run.history.len() - 1,
        run.exchanges
    );
    if let Some(p) = &a.stats {
        let v = serde_json::json!({
            "steps": run.history.len() - 1,
            "exchanges": run.exchanges,
            "speed_kmh": speed,
            "coupling": mode.name(),
            "wall_time_s": wall,
            "round_trip_us": {"p50": p50, "p99": p99, "max": max},
        });
        std::fs::write(
            p,
            serde_json::to_string_pretty(&v).unwrap_or_default() + "\n",
        )
        .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
    }
    Ok(())
}

fn cmd_cosim_demo(
    path: Option<&Path>,
    out: &Path,
    coupling: &str,
    wait: &str,
    transport: &TransportArgs,
    sets: &[String],
) -> Result<(), String> {
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    let mode = parse_coupling(coupling)?;
    parse_wait(wait)?;
    let transport_config = transport.config()?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let instance = format!("demo-{}", std::process::id());
    let mut common: Vec<String> = Vec::new();
    if let Some(p) = path {
        common.push(p.display().to_string());
    }
    for s in sets {
        common.push("--set".into());
        common.push(s.clone());
    }
    common.push("--transport".into());
    common.push(transport_config.kind.name().into());
    if let Some(p) = &transport_config.zenoh_config {
        common.push("--zenoh-config".into());
        common.push(p.display().to_string());
    }
    let speed = scenario
        .run
        .speeds_kmh
        .iter()
        .copied()
        .fold(f64::MIN, f64::max);
    out!(
        "cosim-demo: server and vehicle as two processes on instance {instance:?} over {}, {speed} km/h, {} coupling, {wait} wait",
        transport_config.kind.name(),
        mode.name()
    );
    let mut server = std::process::Command::new(&exe)
        .arg("serve")
        .args(&common)
        .args(["--instance", &instance, "--wait", wait, "--quiet"])
        .spawn()
        .map_err(|e| format!("cannot start the server: {e}"))?;
    let history = out.join("cosim_history.csv");
    let stats = out.join("vehicle_stats.json");
    let vehicle = std::process::Command::new(&exe)
        .arg("vehicle")
        .args(&common)
        .args([
            "--instance",
            &instance,
            "--wait",
            wait,
            "--coupling",
            mode.name(),
            "--shutdown",
        ])
        .arg("--out")
        .arg(&history)
        .arg("--stats")
        .arg(&stats)
        .arg("--speed")
        .arg(speed.to_string())
        .status();
    let vehicle_ok = matches!(&vehicle, Ok(s) if s.success());
    if !vehicle_ok {
        let _ = server.kill();
    }
    let _ = server.wait();
    if !vehicle_ok {
        return Err(format!("the vehicle process failed: {vehicle:?}"));
    }
    let text = std::fs::read_to_string(&history).map_err(|e| e.to_string())?;
    let c = railtrack::cosim::demo::compare_with_in_process(&scenario, speed, &text)?;
    let vs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).map_err(|e| e.to_string())?)
            .map_err(|e| e.to_string())?;
    let summary = railtrack::cosim::demo::summary_json(&c, mode.name(), wait, speed, &vs);
    let path = out.join("cosim.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&summary).unwrap_or_default() + "\n",
    )
    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    out!(
        "cosim-demo: {} steps co-simulated in {:.3} s; max contact force {:.1} kN; max |ΔQ| vs in-process {:e} N; round trip p50 {} µs, p99 {} µs",
        c.steps,
        vs["wall_time_s"].as_f64().unwrap_or(0.0),
        c.max_contact_force_n / 1e3,
        c.max_abs_contact_force_diff_n,
        vs["round_trip_us"]["p50"],
        vs["round_trip_us"]["p99"]
    );
    out!("wrote {}", path.display());
    Ok(())
}

fn cmd_soak(steps: Option<usize>, json: Option<&Path>) -> Result<(), String> {
    let steps = steps.unwrap_or(1_000_000);
    if !(1_000..=100_000_000).contains(&steps) {
        return Err(format!("--steps {steps}: must be in 1000..=100000000"));
    }
    let launcher = SelfLauncher(std::env::current_exe().map_err(|e| e.to_string())?);
    out!("soak: {steps} co-simulated steps at 300 km/h along a line modelled by a 60 m moving window (server and vehicle in two processes)");
    let v = railtrack::bench::soak::run(steps, &launcher, &mut |l| out!("{l}"))?;
    if let Some(p) = json {
        std::fs::write(
            p,
            serde_json::to_string_pretty(&v).unwrap_or_default() + "\n",
        )
        .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        out!("wrote {}", p.display());
    }
    Ok(())
}

fn cmd_bench(
    quick: bool,
    steps: Option<usize>,
    json: Option<&Path>,
    plot_path: Option<&Path>,
) -> Result<(), String> {
    let samples = steps.unwrap_or(if quick { 10_000 } else { 100_000 });
    if !(1_000..=100_000_000).contains(&samples) {
        return Err(format!("--steps {samples}: must be in 1000..=100000000"));
    }
    let launcher = SelfLauncher(std::env::current_exe().map_err(|e| e.to_string())?);
    let report = railtrack::bench::report::run(quick, samples, &launcher, &mut |l| out!("{l}"))?;
    if let Some(p) = json {
        std::fs::write(
            p,
            serde_json::to_string_pretty(&report.json).unwrap_or_default() + "\n",
        )
        .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        out!("wrote {}", p.display());
    }
    if let Some(p) = plot_path {
        plot::line_plot(
            p,
            "Round trip of one step message (1 wheel), cumulative distribution",
            "log10 round trip (µs)",
            "fraction of round trips",
            &report.curves,
        )
        .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        out!("wrote {}", p.display());
    }
    Ok(())
}

/// Starts the bench's peer processes as this executable's own subcommands.
struct SelfLauncher(PathBuf);

impl railtrack::bench::report::Launcher for SelfLauncher {
    fn bench_peer(
        &self,
        transport: railtrack::bench::Transport,
        endpoint: &str,
    ) -> std::io::Result<std::process::Child> {
        std::process::Command::new(&self.0)
            .args(["bench-peer", transport.name(), endpoint])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::inherit())
            .spawn()
    }

    fn server(&self, instance: &str, sets: &[String]) -> std::io::Result<std::process::Child> {
        let mut c = std::process::Command::new(&self.0);
        c.args(["serve", "--quiet", "--instance", instance]);
        for s in sets {
            c.args(["--set", s]);
        }
        c.spawn()
    }
}
