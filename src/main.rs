//! The `railtrack` command line: the subcommands' arguments and bodies are in `cli/`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// `println!` that ignores a closed standard output (e.g. piped into `head`).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

mod cli;

use railtrack::scenario::Scenario;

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
    Run(cli::analysis::RunArgs),
    /// Run a study: a scenario over axes of scenario keys (speeds, seeds, parameters) on all
    /// local cores, with per-case results, statistics over the seeds and plots.
    Sweep(cli::sweep::SweepArgs),
    /// Settle a track under years of traffic, closed loop: the trains' ballast forces settle the
    /// ballast by a settlement law, and the next trains run on the settled track.
    Settle(cli::settle::SettleArgs),
    /// Point receptance of the track near mid-track, in the frequency domain.
    Receptance(cli::analysis::ReceptanceArgs),
    /// Write the rail's vertical profile (random, measured, joints, corrugation) as CSV.
    Irregularity(cli::analysis::IrregularityArgs),
    /// Write an FMI Co-Simulation FMU (3.0, or 2.0) that embeds the scenario's track.
    Fmu(cli::fmu::FmuArgs),
    /// Static deflection of the track under point loads on the rail.
    Static(cli::analysis::StaticArgs),
    /// Scenario utilities.
    Scenario {
        #[command(subcommand)]
        action: ScenarioCmd,
    },
    /// Serve the scenario's track as a co-simulation server over iceoryx2 shared memory.
    Serve(cli::cosim::ServeArgs),
    /// Run the scenario's vehicle as an external co-simulation client of `railtrack serve`.
    Vehicle(cli::cosim::VehicleArgs),
    /// Measure the solver step, the transport round trip (iceoryx2 and socket baselines) and
    /// the whole seed run, in one run.
    Bench(cli::bench::BenchArgs),
    /// Echo peer of `railtrack bench` (started by it).
    #[command(hide = true)]
    BenchPeer(cli::bench::BenchPeerArgs),
    /// Start a server and an external vehicle as two processes, co-simulate the scenario at its
    /// highest speed, and compare with the in-process run.
    CosimDemo(cli::cosim::CosimDemoArgs),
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
    /// Every key of the resolved scenario with its value, unit, the rule it is checked by and
    /// the source of its default.
    Keys {
        /// Scenario file (TOML); without it the embedded default.
        scenario: Option<PathBuf>,
        /// Override a scenario key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    railtrack::cosim::quiet_middleware_logs();
    // Only the binary handles SIGINT and SIGTERM (a library user's host keeps its own).
    railtrack::cosim::signals::handle_termination_signals();
    let result = match cli.command {
        Command::Run(a) => a.run(),
        Command::Sweep(a) => a.run(),
        Command::Settle(a) => a.run(),
        Command::Static(a) => a.run(),
        Command::Fmu(a) => a.run(),
        Command::Irregularity(a) => a.run(),
        Command::Receptance(a) => a.run(),
        Command::Serve(a) => a.run(),
        Command::Vehicle(a) => a.run(),
        Command::Bench(a) => a.run(),
        Command::BenchPeer(a) => a.run(),
        Command::CosimDemo(a) => a.run(),
        Command::Scenario { action } => scenario(action),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

/// `railtrack scenario show`, `default` and `keys`.
fn scenario(action: ScenarioCmd) -> Result<(), String> {
    use std::io::Write as _;
    match action {
        ScenarioCmd::Show { scenario, sets } => {
            let s = Scenario::load(scenario.as_deref(), &sets).map_err(|e| e.to_string())?;
            let _ = write!(std::io::stdout(), "{}", s.to_toml());
        }
        ScenarioCmd::Default => {
            let _ = write!(std::io::stdout(), "{}", railtrack::scenario::PAPER2016_TOML);
        }
        ScenarioCmd::Keys { scenario, sets } => {
            let s = Scenario::load(scenario.as_deref(), &sets).map_err(|e| e.to_string())?;
            for k in s.keys() {
                let unit = if k.unit.is_empty() {
                    String::new()
                } else {
                    format!(" [{}]", k.unit)
                };
                let allowed = if k.allowed.is_empty() {
                    String::new()
                } else {
                    format!("  allowed: {}", k.allowed)
                };
                out!("{} = {}{unit}{allowed}", k.key, k.value);
                out!("    source: {}", k.source);
            }
        }
    }
    Ok(())
}
