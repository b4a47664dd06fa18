//! The wait matrix of `railtrack bench`: a server (`railtrack serve --wait S`) and a client
//! (`ClientBuilder` wait `C`) of every combination, co-simulating the seed scenario exactly, the
//! client working a fixed time between its steps as a vehicle model would.

use std::time::{Duration, Instant};

use hdrhistogram::Histogram;

use super::{report::Launcher, Guard};
use crate::cosim::protocol::{kind, Request, Response};
use crate::cosim::transport::ClientLink;
use crate::cosim::vehicle_client::{run_vehicle, Exchange};
use crate::cosim::WaitMode;
use crate::scenario::Scenario;
use crate::sim::VehicleCoupling;
use crate::stats::{histogram, latency, other_process_cpu_s, process_cpu_s};

/// The wait modes, in table order.
pub const MODES: [WaitMode; 3] = [WaitMode::Busy, WaitMode::Spin, WaitMode::Block];

/// A link that works `work` (busy, as a vehicle model's own step) before every exchange and
/// records each exchange's time.
struct Working<'a> {
    link: &'a mut ClientLink,
    work: Duration,
    exchanges: Histogram<u64>,
}

impl Exchange for Working<'_> {
    type Error = <ClientLink as Exchange>::Error;

    fn exchange(&mut self, request: &Request) -> Result<&Response, Self::Error> {
        let t = Instant::now();
        while t.elapsed() < self.work {
            std::hint::spin_loop();
        }
        let t = Instant::now();
        let r = self.link.exchange(request);
        let _ = self
            .exchanges
            .record((t.elapsed().as_nanos() as u64).max(1));
        r
    }
}

/// One cell of the matrix.
#[derive(Debug, Clone, Copy)]
pub struct WaitCell {
    /// Server's wait.
    pub server: WaitMode,
    /// Client's wait.
    pub client: WaitMode,
    /// Wall time per step, work included, µs.
    pub step_us: f64,
    /// Exchange time (request sent → answer read, the server's step included), p50 and p99, µs.
    pub exchange_us_p50: f64,
    /// As `exchange_us_p50`, 99th percentile.
    pub exchange_us_p99: f64,
    /// CPU of the client per step beyond its work, µs.
    pub client_cpu_us: f64,
    /// CPU of the server per step, µs (10 ms ticks of `/proc`).
    pub server_cpu_us: f64,
}

/// Runs every server × client combination for `steps` steps of the seed scenario at 300 km/h
/// with `work_us` µs of client work per step.
///
/// # Errors
/// A server that cannot be started or a co-simulation that fails.
pub fn wait_matrix(
    launcher: &dyn Launcher,
    steps: usize,
    work_us: u64,
) -> Result<Vec<WaitCell>, String> {
    let mut s = Scenario::paper2016();
    s.solver.duration_s = steps as f64 * s.solver.dt_s;
    let speed = s.run.speeds_kmh.iter().copied().fold(f64::MIN, f64::max);
    let mut cells = Vec::new();
    for (i, &server) in MODES.iter().enumerate() {
        let instance = format!("bench-waits-{}-{i}", std::process::id());
        let child = launcher
            .server(&instance, &[], server)
            .map_err(|e| format!("cannot start the server: {e}"))?;
        let pid = child.id();
        let _guard = Guard(child);
        for (j, &client) in MODES.iter().enumerate() {
            let mut link = ClientLink::open(&instance, client, Duration::from_secs(10))
                .map_err(|e| e.to_string())?;
            link.wait_for_server(Duration::from_secs(20))
                .map_err(|e| e.to_string())?;
            let mut w = Working {
                link: &mut link,
                work: Duration::from_micros(work_us),
                exchanges: histogram(),
            };
            let (cpu0, peer0) = (process_cpu_s(), other_process_cpu_s(pid));
            let t = Instant::now();
            let run = run_vehicle(&mut w, &s, speed, VehicleCoupling::Exact)
                .map_err(|e| e.to_string())?;
            let wall = t.elapsed().as_secs_f64();
            let (cpu1, peer1) = (process_cpu_s(), other_process_cpu_s(pid));
            let n = run.exchanges.max(1) as f64;
            let l = latency(&w.exchanges);
            cells.push(WaitCell {
                server,
                client,
                step_us: wall / n * 1e6,
                exchange_us_p50: l.p50_us,
                exchange_us_p99: l.p99_us,
                client_cpu_us: ((cpu1 - cpu0) / n * 1e6 - work_us as f64).max(0.0),
                server_cpu_us: (peer1 - peer0) / n * 1e6,
            });
            // The next client takes the session at once; after the last the server stops.
            let mut bye = Request::default();
            bye.header.kind = if j + 1 < MODES.len() {
                kind::RELEASE
            } else {
                kind::SHUTDOWN
            };
            let _ = link.round_trip(&bye);
        }
    }
    Ok(cells)
}
