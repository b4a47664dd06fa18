//! An external 2-DOF vehicle process coupled to `railtrack serve` over iceoryx2 (or zenoh).
//!
//! ```sh
//! cargo run --release -- serve --instance demo &
//! cargo run --release --example vehicle_2dof -- --instance demo --out vehicle.csv --shutdown
//! ```
//!
//! With a server on another host (both built with `--features zenoh`), add
//! `--transport zenoh --zenoh-config client.json5` here and `--transport zenoh --zenoh-config
//! server.json5` to `serve`.
//!
//! By default it runs the embedded scenario's vehicle at its highest speed with the exact
//! (compliance) coupling: each answer carries the rail compliance of the next step, the vehicle
//! solves the contact itself and sends the force. The history CSV has the columns and time stamps
//! of `railtrack run`, so the two can be compared row by row.

use std::path::PathBuf;
use std::time::Duration;

use clap::Parser;
use railtrack::cosim::protocol::{kind, Request};
use railtrack::cosim::transport::{TransportConfig, TransportKind, WaitMode};
use railtrack::cosim::vehicle_client::{run_vehicle, TimedLink};
use railtrack::cosim::Link;
use railtrack::scenario::Scenario;
use railtrack::sim::VehicleCoupling;

/// External 2-DOF vehicle for `railtrack serve`.
#[derive(Parser)]
struct Args {
    /// Server instance.
    #[arg(long)]
    instance: String,
    /// History CSV to write.
    #[arg(long)]
    out: PathBuf,
    /// Scenario file (use the server's); default the embedded one.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Speed, km/h (default: the scenario's highest).
    #[arg(long)]
    speed: Option<f64>,
    /// exact, iterations or explicit.
    #[arg(long, default_value = "exact")]
    coupling: String,
    /// Ask the server to exit at the end.
    #[arg(long)]
    shutdown: bool,
    /// iceoryx2 (this host) or zenoh (a build with `--features zenoh`).
    #[arg(long, default_value = "iceoryx2")]
    transport: String,
    /// zenoh configuration file (JSON5).
    #[arg(long = "zenoh-config")]
    zenoh_config: Option<PathBuf>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    railtrack::cosim::quiet_middleware_logs();
    let args = Args::parse();
    let scenario = Scenario::load(args.scenario.as_deref(), &[])?;
    let mode = VehicleCoupling::from_name(&args.coupling).ok_or_else(|| {
        format!(
            "--coupling {}: expected exact, iterations or explicit",
            args.coupling
        )
    })?;
    let speed = args.speed.unwrap_or_else(|| {
        scenario
            .run
            .speeds_kmh
            .iter()
            .copied()
            .fold(f64::MIN, f64::max)
    });
    let kind = TransportKind::from_name(&args.transport)
        .ok_or_else(|| format!("--transport {}: expected iceoryx2 or zenoh", args.transport))?;
    let transport = TransportConfig {
        kind,
        zenoh_config: args.zenoh_config.clone(),
    };
    let link = Link::open(
        &transport,
        &args.instance,
        WaitMode::Busy,
        Duration::from_secs(5),
    )?;
    link.wait_for_server(Duration::from_secs(10))?;
    let mut timed = TimedLink::new(link);
    let run = run_vehicle(&mut timed, &scenario, speed, mode)?;
    if args.shutdown {
        let mut req = Request::default();
        req.header.kind = kind::SHUTDOWN;
        timed.inner.round_trip(&req)?;
    }
    railtrack::output::write_history_csv(&args.out, &run.history)?;
    let (p50, p99, max) = timed.percentiles_us();
    let qmax = run
        .history
        .iter()
        .map(|r| r.contact_force_n)
        .fold(0.0, f64::max);
    println!(
        "{} steps at {speed} km/h ({} coupling): max contact force {:.1} kN; round trip p50 {p50:.2} µs, p99 {p99:.2} µs, max {max:.1} µs; wrote {}",
        run.history.len() - 1,
        mode.name(),
        qmax / 1e3,
        args.out.display()
    );
    Ok(())
}
