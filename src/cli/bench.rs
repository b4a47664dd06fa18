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
    /// Instead: a paced loop at HZ periods per second, a step sent at each period boundary,
    /// without and with `--realtime` on both sides (needs --seconds).
    #[arg(long, value_name = "HZ")]
    pub paced: Option<f64>,
    /// With --paced: the loop's length, s.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// With --paced: an answer later than this after its request is a miss, µs (default: a
    /// tenth of the period).
    #[arg(long, value_name = "US")]
    pub deadline_us: Option<f64>,
}

impl BenchArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        if let Some(hz) = self.paced {
            return cmd_paced(
                hz,
                self.seconds,
                self.deadline_us,
                self.json.as_deref(),
                self.plot.as_deref(),
            );
        }
        if self.seconds.is_some() || self.deadline_us.is_some() {
            return Err("--seconds and --deadline-us need --paced HZ".into());
        }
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

/// `railtrack bench --paced HZ --seconds S`: the paced loop without and with `--realtime`.
fn cmd_paced(
    hz: f64,
    seconds: Option<f64>,
    deadline_us: Option<f64>,
    json: Option<&Path>,
    plot_path: Option<&Path>,
) -> Result<(), String> {
    use railtrack::bench::paced::PacedOptions;
    if !(hz.is_finite() && (1.0..=100_000.0).contains(&hz)) {
        return Err(format!("--paced {hz}: must be in [1, 100000] Hz"));
    }
    let Some(seconds) = seconds else {
        return Err("--paced needs --seconds S (the loop's length)".into());
    };
    if !(seconds.is_finite() && seconds > 0.0 && seconds * hz <= 1e8) {
        return Err(format!(
            "--seconds {seconds}: must be > 0 and give at most 10⁸ periods at {hz} Hz"
        ));
    }
    let period_us = 1e6 / hz;
    let deadline = deadline_us.unwrap_or(0.1 * period_us);
    if !(deadline.is_finite() && deadline > 0.0 && deadline <= period_us) {
        return Err(format!(
            "--deadline-us {deadline}: must be in (0, {period_us}] µs (the period)"
        ));
    }
    let opts = PacedOptions {
        hz,
        seconds,
        deadline_us: deadline,
    };
    out!("paced loop: {hz} Hz for {seconds} s, one step of the seed track a period, a miss is an answer later than {deadline} µs after its request");
    let results = paced_runs(&opts)?;
    out!("(round trip and lateness in µs; lateness: how late a request left after its period boundary)");
    let jitter = railtrack::bench::paced::clock_jitter(1.0);
    out!(
        "the host's own jitter: a loop that only reads the clock for 1 s saw gaps of p99.99 {:.2} µs, max {:.1} µs",
        jitter.p9999_us, jitter.max_us
    );
    if let Some(rt) = rt_throttle() {
        out!("{rt}");
    }
    let v = serde_json::json!({
        "paced": {
            "hz": hz,
            "seconds": seconds,
            "deadline_us": deadline,
            "without_realtime": results[0],
            "with_realtime": results[1],
            "clock_jitter": jitter,
        }
    });
    if let Some(p) = json {
        std::fs::write(
            p,
            serde_json::to_string_pretty(&v).unwrap_or_default() + "\n",
        )
        .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        out!("wrote {}", p.display());
    }
    if let Some(p) = plot_path {
        paced_plot(p, &results, deadline, hz)?;
        out!("wrote {}", p.display());
    }
    Ok(())
}

/// The paced loop without and with `--realtime` on both sides, each row printed as it ends.
fn paced_runs(
    opts: &railtrack::bench::paced::PacedOptions,
) -> Result<Vec<railtrack::bench::paced::PacedResult>, String> {
    use railtrack::bench::report::Launcher as _;
    let launcher = SelfLauncher(std::env::current_exe().map_err(|e| e.to_string())?);
    out!(
        "{:<14} {:>9} {:>8} {:>10} {:>9} {:>9} {:>10} {:>10} {:>9} {:>11} {:>11}",
        "mode",
        "periods",
        "misses",
        "miss ratio",
        "rt p50",
        "rt p99",
        "rt p99.9",
        "rt p99.99",
        "rt max",
        "late p99.9",
        "late max"
    );
    let mut results = Vec::new();
    for realtime in [false, true] {
        let instance = format!("bench-paced-{}-{realtime}", std::process::id());
        // Busy: the fastest answer (under SCHED_FIFO it meets the kernel's real-time
        // throttling, which the output states).
        let wait = railtrack::cosim::WaitMode::Busy;
        let child = if realtime {
            launcher.realtime_server(&instance, wait)
        } else {
            launcher.server(&instance, &[], wait)
        }
        .map_err(|e| format!("cannot start the server: {e}"))?;
        let _guard = railtrack::bench::Guard(child);
        // The client's real-time mode is that of a thread of its own.
        let r = std::thread::scope(|s| {
            s.spawn(|| railtrack::bench::paced::run(&instance, opts, realtime))
                .join()
        })
        .map_err(|_| "the paced client panicked".to_string())??;
        let (a, l) = (&r.round_trip, &r.lateness);
        out!(
            "{:<14} {:>9} {:>8} {:>10.2e} {:>9.2} {:>9.2} {:>10.2} {:>10.2} {:>9.1} {:>11.2} {:>11.1}",
            if realtime { "--realtime" } else { "plain" },
            r.periods, r.misses, r.miss_ratio, a.p50_us, a.p99_us, a.p999_us, a.p9999_us,
            a.max_us, l.p999_us, l.max_us
        );
        if !r.client_mode.is_empty() {
            out!("  client {}", r.client_mode);
        }
        results.push(r);
    }
    Ok(results)
}

/// The kernel's throttling of real-time threads, when it is on: a busy-waiting `SCHED_FIFO`
/// side is stopped for the rest of each period once it has run its share.
fn rt_throttle() -> Option<String> {
    let read = |f: &str| {
        std::fs::read_to_string(format!("/proc/sys/kernel/{f}"))
            .ok()?
            .trim()
            .parse::<i64>()
            .ok()
    };
    let (runtime, period) = (read("sched_rt_runtime_us")?, read("sched_rt_period_us")?);
    (runtime >= 0 && runtime < period).then(|| {
        format!(
            "kernel.sched_rt_runtime_us = {runtime} of sched_rt_period_us = {period}: a \
             SCHED_FIFO thread that busy-waits is stopped for {} ms of every {} ms once it has \
             run its share (a rig sets it to -1, or blocks instead of busy-waiting)",
            (period - runtime) / 1000,
            period / 1000
        )
    })
}

/// The paced loops' round-trip histograms, counts on a logarithmic axis, with the deadline.
fn paced_plot(
    p: &Path,
    results: &[railtrack::bench::paced::PacedResult],
    deadline_us: f64,
    hz: f64,
) -> Result<(), String> {
    let mut series: Vec<plot::Series> = results
        .iter()
        .map(|r| plot::Series {
            label: if r.realtime {
                format!("--realtime: {} misses of {}", r.misses, r.periods)
            } else {
                format!("plain: {} misses of {}", r.misses, r.periods)
            },
            // An empty bin at 0.5, below the axis's 1, so that the line shows it.
            points: r
                .histogram
                .iter()
                .map(|&(x, n)| (x, if n == 0 { 0.5 } else { n as f64 }))
                .collect(),
        })
        .collect();
    let top = results
        .iter()
        .flat_map(|r| r.histogram.iter().map(|h| h.1))
        .max()
        .unwrap_or(1) as f64;
    series.push(plot::Series {
        label: format!("deadline {deadline_us} µs"),
        points: vec![(deadline_us, 0.5), (deadline_us, top)],
    });
    plot::line_plot_axes(
        p,
        &format!("Paced loop at {hz} Hz: round trips per quarter decade"),
        "round trip (µs, logarithmic; a bin's upper edge)",
        "round trips in the bin (logarithmic; 0.5: none)",
        &series,
        plot::Axes {
            x_log: true,
            y_log: true,
        },
    )
    .map_err(|e| format!("cannot write {}: {e}", p.display()))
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

    fn realtime_server(
        &self,
        instance: &str,
        wait: railtrack::cosim::WaitMode,
    ) -> std::io::Result<std::process::Child> {
        std::process::Command::new(&self.0)
            .args([
                "serve",
                "--quiet",
                "--realtime",
                "--instance",
                instance,
                "--wait",
                wait.name(),
            ])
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
