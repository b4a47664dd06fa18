//! `railtrack bench --soak`: a long co-simulation between this process (the vehicle) and a
//! server process, reporting per window of [`WINDOW`] steps the step latency percentiles and the
//! resident memory of both processes — the check that nothing grows or degrades over a run.

use std::time::{Duration, Instant};

use serde_json::{json, Value};

use super::report::Launcher;
use crate::cosim::transport::{ClientLink, WaitMode};
use crate::cosim::vehicle_client::RemoteTrack;
use crate::scenario::Scenario;
use crate::sim::{scenario_vehicle, Coupled, VehicleCoupling};
use crate::stats::{histogram, latency};

/// Steps per reported window.
pub const WINDOW: usize = 100_000;

/// Resident set size of process `pid` (`/proc/<pid>/status`, `VmRSS`), kB; 0 where unknown.
#[must_use]
pub fn rss_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1).map(str::to_string))
        })
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Co-simulates `steps` steps of the embedded scenario's vehicle at 300 km/h along a line long
/// enough for them, modelled by a 60 m moving window (exact coupling, busy waits), against a
/// server that `launcher` starts with the same line. `print` gets one line per window.
///
/// # Errors
/// The server cannot be started or reached, or a step fails.
pub fn run(
    steps: usize,
    launcher: &dyn Launcher,
    print: &mut dyn FnMut(&str),
) -> Result<Value, String> {
    let speed_kmh = 300.0;
    let dt = Scenario::paper2016().solver.dt_s;
    // The run covers steps · Δt · v from 6 m on; 100 m to spare at the end.
    let length = 6.0 + steps as f64 * dt * speed_kmh / 3.6 + 100.0;
    let sets = vec![
        format!("track.length_m={length}"),
        "track.window_m=60".to_string(),
    ];
    let s = Scenario::load(None, &sets).map_err(|e| e.to_string())?;
    let instance = format!("soak-{}", std::process::id());
    let mut child = launcher
        .server(&instance, &sets, WaitMode::Spin)
        .map_err(|e| format!("cannot start the server: {e}"))?;
    let server_pid = child.id();
    let result = (|| {
        let mut link = ClientLink::open(&instance, WaitMode::Busy, Duration::from_secs(10))
            .map_err(|e| e.to_string())?;
        link.wait_for_server(Duration::from_secs(20))
            .map_err(|e| e.to_string())?;
        let (vehicle, wheels, coeffs) =
            scenario_vehicle(&s, speed_kmh).map_err(|e| e.to_string())?;
        let track = RemoteTrack::new(&mut link, VehicleCoupling::Exact, coeffs.collocation, dt);
        let mut sim = Coupled::new(track, vehicle, wheels, coeffs, VehicleCoupling::Exact)
            .map_err(|e| e.to_string())?;
        sim.plan_steps(steps);
        let me = std::process::id();
        let mut windows = Vec::new();
        let started = Instant::now();
        let mut done = 0;
        while done < steps {
            let n = WINDOW.min(steps - done);
            let mut h = histogram();
            for _ in 0..n {
                let t = Instant::now();
                sim.advance().map_err(|e| e.to_string())?;
                let _ = h.record((t.elapsed().as_nanos() as u64).max(1));
            }
            done += n;
            let l = latency(&h);
            let (rc, rs) = (rss_kb(me), rss_kb(server_pid));
            print(&format!(
                "steps {:>9}: p50 {:>7.2} µs, p99 {:>7.2} µs, p99.9 {:>8.2} µs, max {:>9.1} µs | RSS vehicle {rc} kB, server {rs} kB",
                done, l.p50_us, l.p99_us, l.p999_us, l.max_us
            ));
            windows.push(json!({
                "steps": done,
                "step_us": l,
                "rss_kb": {"vehicle": rc, "server": rs},
            }));
        }
        let wall = started.elapsed().as_secs_f64();
        let mut bye = crate::cosim::protocol::Request::default();
        bye.header.kind = crate::cosim::protocol::kind::SHUTDOWN;
        let _ = sim.track.exchange_raw(&bye);
        Ok(json!({
            "steps": steps,
            "speed_kmh": speed_kmh,
            "line_m": length,
            "window_m": 60.0,
            "wall_time_s": wall,
            "window_steps": WINDOW,
            "windows": windows,
        }))
    })();
    if result.is_err() {
        let _ = child.kill();
    }
    let _ = child.wait();
    result
}
