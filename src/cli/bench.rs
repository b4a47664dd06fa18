//! `railtrack bench` (and its hidden peer): the benchmarks.

use std::path::{Path, PathBuf};

use railtrack::output::plot;

/// Measure the solver step, the transport round trip (iceoryx2 and socket baselines) and
/// the whole seed run, in one run.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Fewer samples (a quick look; the defaults are for reporting).
    #[arg(long)]
    pub quick: bool,
    /// Round trips per transport (default 1 000 000, with --quick 10 000).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Write the results as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the latency distributions (CDF) as PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Instead: a long co-simulation (`--steps`, default 1 000 000) reporting latency and
    /// resident memory of both processes per 100 000 steps.
    #[arg(long)]
    pub soak: bool,
}

impl BenchArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        if self.soak {
            cmd_soak(self.steps, self.json.as_deref())
        } else {
            cmd_bench(
                self.quick,
                self.steps,
                self.json.as_deref(),
                self.plot.as_deref(),
            )
        }
    }
}

/// Echo peer of `railtrack bench` (started by it).
#[derive(Debug, clap::Args)]
pub struct BenchPeerArgs {
    /// Transport name.
    pub transport: String,
    /// Endpoint.
    pub endpoint: String,
}

impl BenchPeerArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        railtrack::bench::Transport::from_name(&self.transport)
            .ok_or_else(|| format!("unknown transport {}", self.transport))
            .and_then(|t| railtrack::bench::run_peer(t, &self.endpoint))
    }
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
    let samples = steps.unwrap_or(if quick { 10_000 } else { 1_000_000 });
    if !(1_000..=100_000_000).contains(&samples) {
        return Err(format!("--steps {samples}: must be in 1000..=100000000"));
    }
    let launcher = SelfLauncher(std::env::current_exe().map_err(|e| e.to_string())?);
    // The host's load beside the figures: on a shared machine they move with it.
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let before = load_average();
    out!(
        "host: {cores} core(s), load average {} before the run (the figures move with the host's load)",
        before.map_or_else(|| "unknown".to_string(), |l| format!("{:.2} {:.2} {:.2}", l[0], l[1], l[2]))
    );
    let mut report =
        railtrack::bench::report::run(quick, samples, &launcher, &mut |l| out!("{l}"))?;
    let after = load_average();
    if let Some(l) = after {
        out!(
            "host: load average {:.2} {:.2} {:.2} after the run",
            l[0],
            l[1],
            l[2]
        );
    }
    if let serde_json::Value::Object(m) = &mut report.json {
        m.insert(
            "host".into(),
            serde_json::json!({
                "cores": cores,
                "load_average_before": before,
                "load_average_after": after,
            }),
        );
    }
    if let Some(p) = json {
        std::fs::write(
            p,
            serde_json::to_string_pretty(&report.json).unwrap_or_default() + "\n",
        )
        .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        out!("wrote {}", p.display());
    }
    if let Some(p) = plot_path {
        plot::line_plot_axes(
            p,
            "Round trip of one step message (1 wheel): how often it takes longer",
            "round trip (µs, logarithmic)",
            "fraction of round trips longer (logarithmic)",
            &report.curves,
            plot::Axes {
                x_log: true,
                y_log: true,
            },
        )
        .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        out!("wrote {}", p.display());
    }
    Ok(())
}

/// The 1, 5 and 15 minute load averages (`/proc/loadavg`; `None` where there is none).
fn load_average() -> Option<[f64; 3]> {
    let text = std::fs::read_to_string("/proc/loadavg").ok()?;
    let mut v = text.split_whitespace().map(|t| t.parse::<f64>().ok());
    Some([v.next()??, v.next()??, v.next()??])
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

    fn server(
        &self,
        instance: &str,
        sets: &[String],
        wait: railtrack::cosim::WaitMode,
    ) -> std::io::Result<std::process::Child> {
        let mut c = std::process::Command::new(&self.0);
        c.args([
            "serve",
            "--quiet",
            "--instance",
            instance,
            "--wait",
            wait.name(),
        ]);
        for s in sets {
            c.args(["--set", s]);
        }
        c.spawn()
    }
}
