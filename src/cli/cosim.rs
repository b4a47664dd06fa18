//! `railtrack serve`, `vehicle` and `cosim-demo`: the co-simulation server and its client.

use std::path::{Path, PathBuf};

use railtrack::output;
use railtrack::scenario::Scenario;

use railtrack::cosim::server::{serve, ServeOptions};
use railtrack::cosim::transport::{TransportConfig, TransportKind, WaitMode};
use railtrack::cosim::vehicle_client::{run_vehicle, TimedLink};
use railtrack::cosim::Link;
use railtrack::sim::VehicleCoupling;

/// Serve the scenario's track as a co-simulation server over iceoryx2 shared memory.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Scenario file (TOML); without it the embedded default. The vehicle lives in the client.
    pub scenario: Option<PathBuf>,
    /// Instance name: services `railtrack/<instance>/…`.
    #[arg(long, default_value = "railtrack")]
    pub instance: String,
    /// How the server waits for requests: busy (poll), spin (hybrid: poll up to 50 µs,
    /// adapting to the client, then block) or block.
    #[arg(long, value_enum, default_value_t = WaitArg::Spin)]
    pub wait: WaitArg,
    #[command(flatten)]
    pub transport: TransportArgs,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// How many clients may have the instance open at once, 1–15 (default 15); the next one
    /// is answered BUSY, saying when to retry.
    #[arg(long, default_value_t = railtrack::cosim::server::DEFAULT_MAX_CLIENTS)]
    pub max_clients: usize,
    /// No session log on stderr.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub realtime: RealtimeArgs,
}

impl ServeArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        let max = railtrack::cosim::server::MAX_ADMITTED_CLIENTS;
        if !(1..=max).contains(&self.max_clients) {
            return Err(format!(
                "--max-clients {}: must be in [1, {max}] (the services have room for {} clients, \
                 one kept to refuse the next)",
                self.max_clients,
                max + 1
            ));
        }
        self.realtime.enter("railtrack serve", true, self.quiet)?;
        cmd_serve(
            self.scenario.as_deref(),
            &self.instance,
            self.wait,
            &self.transport,
            &self.sets,
            self.max_clients,
            self.quiet,
        )
    }
}

/// Start a server and an external vehicle as two processes, co-simulate the scenario at its
/// highest speed, and compare with the in-process run.
#[derive(Debug, clap::Args)]
pub struct CosimDemoArgs {
    /// Scenario file (TOML); without it the embedded default.
    pub scenario: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Coupling: exact, iterations or explicit.
    #[arg(long, value_enum, default_value_t = CouplingArg::Exact)]
    pub coupling: CouplingArg,
    /// Waiting strategy of both processes: busy (poll), spin (hybrid: poll, then block) or
    /// block.
    #[arg(long, value_enum, default_value_t = WaitArg::Spin)]
    pub wait: WaitArg,
    #[command(flatten)]
    pub transport: TransportArgs,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

impl CosimDemoArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        cmd_cosim_demo(
            self.scenario.as_deref(),
            &self.out,
            self.coupling,
            self.wait,
            &self.transport,
            &self.sets,
        )
    }
}

/// Arguments of `railtrack vehicle`.
#[derive(Debug, clap::Args)]
pub struct VehicleArgs {
    /// Scenario file (TOML); without it the embedded default (use the server's).
    pub scenario: Option<PathBuf>,
    /// Instance of the server.
    #[arg(long, default_value = "railtrack")]
    pub instance: String,
    /// History CSV to write (the columns of `railtrack run`).
    #[arg(long)]
    pub out: PathBuf,
    /// Speed, km/h (default: the scenario's highest).
    #[arg(long, allow_negative_numbers = true)]
    pub speed: Option<f64>,
    /// Coupling: exact (compliance, one exchange per step), iterations (tentative + commit)
    /// or explicit (displacement-driven with the previous force).
    #[arg(long, value_enum, default_value_t = CouplingArg::Exact)]
    pub coupling: CouplingArg,
    /// How the client waits for answers: busy (poll), spin (hybrid: poll up to 50 µs,
    /// adapting to the server, then block) or block.
    #[arg(long, value_enum, default_value_t = WaitArg::Spin)]
    pub wait: WaitArg,
    #[command(flatten)]
    pub transport: TransportArgs,
    /// Seconds to wait for the server and for each answer.
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub timeout: f64,
    /// Write round-trip statistics (JSON) here.
    #[arg(long)]
    pub stats: Option<PathBuf>,
    /// Ask the server to shut down at the end.
    #[arg(long)]
    pub shutdown: bool,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    #[command(flatten)]
    pub realtime: RealtimeArgs,
}

impl VehicleArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        self.realtime.enter("railtrack vehicle", false, false)?;
        cmd_vehicle(&self)
    }
}

/// The real-time mode of the serving or stepping thread.
#[derive(Debug, Clone, clap::Args)]
pub struct RealtimeArgs {
    /// Lock memory, prefault the stack, pin the thread to `--cpu` and run it under SCHED_FIFO
    /// at `--priority` where the process may (a one-line warning says what was refused and
    /// why). Results are bit-identical with and without it.
    #[arg(long)]
    pub realtime: bool,
    /// With --realtime: the core to pin to (default: the last core this process may use for
    /// `serve`, the first for `vehicle`, so that the two do not share one).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// With --realtime: the SCHED_FIFO priority, 1–99.
    #[arg(long, default_value_t = railtrack::cosim::realtime::DEFAULT_PRIORITY, allow_negative_numbers = true)]
    pub priority: i32,
}

impl RealtimeArgs {
    /// Checks the options and, with --realtime, enters the mode for the calling thread (the
    /// serving side's when `server`), printing what was refused and, unless `quiet`, what
    /// holds.
    ///
    /// # Errors
    /// --cpu or a --priority other than the default without --realtime, or out of range.
    pub fn enter(&self, who: &str, server: bool, quiet: bool) -> Result<(), String> {
        use railtrack::cosim::realtime::{check, enter, RealtimeOptions, DEFAULT_PRIORITY};
        if !self.realtime {
            if let Some(c) = self.cpu {
                return Err(format!("--cpu {c}: needs --realtime"));
            }
            if self.priority != DEFAULT_PRIORITY {
                return Err(format!("--priority {}: needs --realtime", self.priority));
            }
            return Ok(());
        }
        let opts = RealtimeOptions {
            cpu: self.cpu,
            server,
            priority: self.priority,
        };
        check(&opts, railtrack::cosim::realtime::Naming::Flags)?;
        let report = enter(&opts);
        for w in report.warnings() {
            eprintln!("{who}: warning: {w}");
        }
        if !quiet {
            eprintln!("{who}: {}", report.summary());
        }
        Ok(())
    }
}

/// The transport flags of `serve`, `vehicle` and `cosim-demo`.
#[derive(Debug, Clone, clap::Args)]
pub struct TransportArgs {
    /// Transport: iceoryx2 (shared memory, this host) or zenoh (TCP/UDP, across hosts; needs
    /// a build with `--features zenoh`).
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// zenoh configuration file (JSON5: mode, listen/connect endpoints, scouting); without it
    /// zenoh's defaults (peer mode, multicast scouting).
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

/// `--transport`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum TransportArg {
    /// iceoryx2 shared memory (this host).
    Iceoryx2,
    /// zenoh (TCP/UDP, across hosts).
    Zenoh,
}

/// `--wait`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum WaitArg {
    /// Busy-poll.
    Busy,
    /// Poll, then block.
    Spin,
    /// Block.
    Block,
}

impl WaitArg {
    fn mode(self) -> WaitMode {
        match self {
            Self::Busy => WaitMode::Busy,
            Self::Spin => WaitMode::Spin,
            Self::Block => WaitMode::Block,
        }
    }
}

/// `--coupling` of the vehicle.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum CouplingArg {
    /// The compliance: one exchange per step.
    Exact,
    /// Tentative steps and a commit.
    Iterations,
    /// Displacement-driven with the previous force.
    Explicit,
}

impl CouplingArg {
    fn mode(self) -> VehicleCoupling {
        match self {
            Self::Exact => VehicleCoupling::Exact,
            Self::Iterations => VehicleCoupling::Iterations,
            Self::Explicit => VehicleCoupling::Explicit,
        }
    }
}

impl TransportArgs {
    fn config(&self) -> Result<TransportConfig, String> {
        let kind = match self.transport {
            TransportArg::Iceoryx2 => TransportKind::Iceoryx2,
            TransportArg::Zenoh => TransportKind::Zenoh,
        };
        let c = TransportConfig {
            kind,
            zenoh_config: self.zenoh_config.clone(),
        };
        // Its messages start with the flag's name: "transport zenoh: …", "zenoh-config …: …".
        c.check().map_err(|e| format!("--{e}"))?;
        Ok(c)
    }
}

fn cmd_serve(
    path: Option<&Path>,
    instance: &str,
    wait: WaitArg,
    transport: &TransportArgs,
    sets: &[String],
    max_clients: usize,
    quiet: bool,
) -> Result<(), String> {
    let scenario = stepping_scenario(path, sets)?;
    let mut opts = ServeOptions::new(instance);
    opts.wait = wait.mode();
    opts.max_clients = max_clients;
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

fn cmd_vehicle(a: &VehicleArgs) -> Result<(), String> {
    let scenario = stepping_scenario(a.scenario.as_deref(), &a.sets)?;
    let mode = a.coupling.mode();
    let wait = a.wait.mode();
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
    output::write_history(
        &a.out,
        &run.history,
        run.n_wheels,
        &run.wheel_forces_n,
        &run.lateral,
        &run.lateral_forces_n,
        &run.wheelset,
        &[],
    )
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
            "round_trip_cdf_us": timed.cdf_us(),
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
    coupling: CouplingArg,
    wait: WaitArg,
    transport: &TransportArgs,
    sets: &[String],
) -> Result<(), String> {
    let scenario = stepping_scenario(path, sets)?;
    let mode = coupling.mode();
    let wait = wait.mode().name();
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
    report_demo(&scenario, speed, out, mode.name(), wait)
}

/// `cosim.json` and the summary lines of a finished `cosim-demo`: the co-simulated history in
/// `out` against the in-process run.
fn report_demo(
    scenario: &Scenario,
    speed: f64,
    out: &Path,
    mode: &str,
    wait: &str,
) -> Result<(), String> {
    let history = out.join("cosim_history.csv");
    let stats = out.join("vehicle_stats.json");
    let text = std::fs::read_to_string(&history).map_err(|e| e.to_string())?;
    let (c, forces) = railtrack::cosim::demo::compare_with_forces(scenario, speed, &text)?;
    let plot = demo_plot(
        scenario,
        speed,
        &forces,
        c.max_abs_contact_force_diff_n,
        out,
    )?;
    let vs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).map_err(|e| e.to_string())?)
            .map_err(|e| e.to_string())?;
    let summary = railtrack::cosim::demo::summary_json(&c, mode, wait, speed, &vs);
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
    if let (Some(y), Some(dy)) = (c.max_abs_lateral_force_n, c.max_abs_lateral_force_diff_n) {
        out!(
            "cosim-demo: the 3-D track: max |lateral force| {:.1} kN; max |ΔY| vs in-process {dy:e} N",
            y / 1e3
        );
    }
    let cdf = round_trip_plot(&vs, wait, out)?;
    out!(
        "wrote {}, {} and {}",
        path.display(),
        plot.display(),
        cdf.display()
    );
    Ok(())
}

/// `cosim_contact_force.png`: the co-simulated contact force of the leading wheel with the
/// in-process one, around the first flat impact (the whole run without a flat).
fn demo_plot(
    scenario: &Scenario,
    speed: f64,
    forces: &[[f64; 3]],
    diff: f64,
    out: &Path,
) -> Result<PathBuf, String> {
    let path = out.join("cosim_contact_force.png");
    let flat = scenario.irregularity.wheel_flat.length_m > 0.0;
    let t_imp = (scenario.flat_impact_x_m() - scenario.run.start_x_m) / (speed / 3.6);
    let near = |t: f64| !flat || (t - t_imp).abs() <= 0.006;
    let (x, t0) = if flat {
        ("time from the flat impact (ms)", t_imp)
    } else {
        ("time (ms)", 0.0)
    };
    let series = |label: &str, k: usize| railtrack::output::plot::Series {
        label: label.to_string(),
        points: forces
            .iter()
            .filter(|r| near(r[0]))
            .map(|r| ((r[0] - t0) * 1e3, r[k] * 1e-3))
            .collect(),
    };
    railtrack::output::plot::line_plot(
        &path,
        &if diff == 0.0 {
            format!("Contact force at {speed} km/h: co-simulated = in-process (the lines coincide)")
        } else {
            format!("Contact force at {speed} km/h: co-simulated and in-process (max |ΔQ| {diff:.1e} N)")
        },
        x,
        "contact force of the leading wheel (kN)",
        &[
            series("co-simulated (two processes, iceoryx2)", 1),
            series("in-process", 2),
        ],
    )
    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}

/// `cosim_round_trip.png`: the distribution of the demo's round trips (the vehicle's
/// `round_trip_cdf_us`), on a logarithmic time axis.
fn round_trip_plot(vs: &serde_json::Value, wait: &str, out: &Path) -> Result<PathBuf, String> {
    let path = out.join("cosim_round_trip.png");
    let points: Vec<(f64, f64)> = vs["round_trip_cdf_us"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
                .collect()
        })
        .unwrap_or_default();
    railtrack::output::plot::line_plot_axes(
        &path,
        "Round trip of one step (request to answer), cumulative distribution",
        "round trip (µs, logarithmic)",
        "fraction of the steps",
        &[railtrack::output::plot::Series {
            label: format!("{wait} wait"),
            points,
        }],
        railtrack::output::plot::Axes {
            x_log: true,
            y_log: false,
        },
    )
    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}

/// The scenario of a command that steps the track in time.
fn stepping_scenario(path: Option<&Path>, sets: &[String]) -> Result<Scenario, String> {
    Scenario::load(path, sets).map_err(|e| e.to_string())
}
