//! A paced loop (`railtrack bench --paced HZ --seconds S`): a client that sends one step of a
//! rolling wheel to `railtrack serve` at every period boundary, as a rig at HZ does (an
//! absolute-time sleep to just before the boundary, then a short spin), and counts every answer
//! later than the deadline after its request. Run without and with the real-time mode of both
//! sides in the same bench run.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::cosim::client::Client;
use crate::cosim::WaitMode;
use crate::stats::{histogram, latency, Latency};
use crate::track::{Coupling, SessionSetup, StepInput, WheelSetup, WheelStep};

/// What a paced loop is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PacedOptions {
    /// Periods per second, Hz.
    pub hz: f64,
    /// Length of the loop, s.
    pub seconds: f64,
    /// An answer later than this after its request is a miss, µs.
    pub deadline_us: f64,
}

/// What one paced loop measured.
#[derive(Debug, Clone, Serialize)]
pub struct PacedResult {
    /// Whether both sides ran in the real-time mode.
    pub realtime: bool,
    /// What the real-time mode of the client got (empty without it).
    pub client_mode: String,
    /// Periods run.
    pub periods: u64,
    /// Answers later than the deadline after their request.
    pub misses: u64,
    /// `misses / periods`.
    pub miss_ratio: f64,
    /// Round trips (request sent to answer read), µs.
    pub round_trip: Latency,
    /// How late each request left after its period boundary, µs.
    pub lateness: Latency,
    /// Round trips in logarithmic bins: `(upper edge µs, count)`.
    pub histogram: Vec<(f64, u64)>,
}

/// How long before the boundary the sleep ends and the spin begins (at most a fifth of the
/// period, so that the client sleeps for most of it).
const SPIN: Duration = Duration::from_micros(100);

/// Sleeps until `t` on the monotonic clock (`clock_nanosleep` with an absolute time).
fn sleep_until(base: Instant, base_ts: libc::timespec, t: Instant) {
    let d = t.saturating_duration_since(base);
    let mut ts = base_ts;
    ts.tv_sec += d.as_secs() as libc::time_t;
    ts.tv_nsec += libc::c_long::from(d.subsec_nanos());
    if ts.tv_nsec >= 1_000_000_000 {
        ts.tv_sec += 1;
        ts.tv_nsec -= 1_000_000_000;
    }
    // SAFETY: the timespec is valid; a null remainder is allowed with TIMER_ABSTIME.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        );
    }
}

/// The monotonic clock now, with the `Instant` it stands for.
fn clock_base() -> (Instant, libc::timespec) {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    let now = Instant::now();
    // SAFETY: the timespec is valid for writing.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (now, ts)
}

/// Where the wheel starts, m, and its load, N.
const X0_M: f64 = 15.0;
const LOAD_N: f64 = 84.2e3;

/// A session of one wheel at `x0` in force coupling on the server at `instance`: the client,
/// the server's Δt and the scheme's collocation fraction.
fn start(instance: &str, x0: f64) -> Result<(Client, f64, f64), String> {
    let mut c = Client::builder()
        .instance(instance)
        .wait(WaitMode::Busy)
        .connect_timeout(Duration::from_secs(20))
        .connect()
        .map_err(|e| e.to_string())?;
    let s = crate::scenario::Scenario::paper2016();
    let dt = s.solver.dt_s;
    let theta = s.solver.integrator().coefficients(dt).collocation;
    let wheels = [WheelSetup {
        x_m: x0,
        static_load_n: LOAD_N,
        radius_m: 0.46,
        ..WheelSetup::default()
    }];
    c.start(
        dt,
        &SessionSetup {
            wheels: &wheels,
            coupling: Coupling::Force,
            law: None,
            next_x_m: None,
        },
    )
    .map_err(|e| e.to_string())?;
    Ok((c, dt, theta))
}

/// Every bin from the first to the last one that holds a round trip: `(upper edge µs, count)`.
fn bin_rows(bins: &[u64]) -> Vec<(f64, u64)> {
    let first = bins.iter().position(|&n| n > 0).unwrap_or(0);
    let last = bins.iter().rposition(|&n| n > 0).unwrap_or(0);
    (first..=last)
        .map(|i| (0.1 * 10f64.powf((i + 1) as f64 / 4.0), bins[i]))
        .collect()
}

/// Runs the loop against a server at `instance` (already started; the client waits for it).
///
/// # Errors
/// A server that cannot be reached, or a refused step.
pub fn run(instance: &str, opts: &PacedOptions, realtime: bool) -> Result<PacedResult, String> {
    let client_mode = if realtime {
        let r = crate::cosim::realtime::enter(&crate::cosim::realtime::RealtimeOptions {
            cpu: None,
            server: false,
            priority: crate::cosim::realtime::DEFAULT_PRIORITY,
        });
        r.summary()
    } else {
        String::new()
    };
    let (mut c, dt, theta) = start(instance, X0_M)?;
    let periods = (opts.hz * opts.seconds).round().max(1.0) as u64;
    // The wheel rolls over 150 m of the track at most, 8.3 mm a step (300 km/h) at the most.
    let dx = (150.0 / periods as f64).min(300.0 / 3.6 * dt);
    let (x0, load) = (X0_M, LOAD_N);
    let (mut rt, mut late) = (histogram(), histogram());
    let mut bins = vec![0_u64; 64];
    let mut misses = 0;
    let period = Duration::from_secs_f64(1.0 / opts.hz);
    let spin = SPIN.min(period / 5);
    let (base, base_ts) = clock_base();
    let t0 = base + Duration::from_millis(10);
    let mut step = [WheelStep::default()];
    for k in 0..periods {
        let boundary = t0 + period.mul_f64(k as f64);
        sleep_until(
            base,
            base_ts,
            boundary.checked_sub(spin).unwrap_or(boundary),
        );
        while Instant::now() < boundary {
            std::hint::spin_loop();
        }
        let (xa, xb) = (x0 + dx * k as f64, x0 + dx * (k + 1) as f64);
        step[0] = WheelStep {
            x_m: xa + theta * (xb - xa),
            x_end_m: xb,
            force_n: load,
            ..WheelStep::default()
        };
        let sent = Instant::now();
        c.step(&StepInput {
            wheels: &step,
            tentative: false,
            prepare_next: false,
        })
        .map_err(|e| format!("period {k}: {e}"))?;
        let done = Instant::now();
        let trip = (done - sent).as_nanos() as u64;
        let _ = rt.record(trip.max(1));
        let _ = late.record(((sent - boundary).as_nanos() as u64).max(1));
        if trip as f64 > opts.deadline_us * 1e3 {
            misses += 1;
        }
        // Bins of a quarter decade from 0.1 µs.
        let b = ((trip as f64 / 100.0).max(1.0).log10() * 4.0) as usize;
        bins[b.min(63)] += 1;
    }
    let _ = c.shutdown();
    if realtime {
        // SAFETY: munlockall has no preconditions.
        unsafe { libc::munlockall() };
    }
    Ok(PacedResult {
        realtime,
        client_mode,
        periods,
        misses,
        miss_ratio: misses as f64 / periods as f64,
        round_trip: latency(&rt),
        lateness: latency(&late),
        histogram: bin_rows(&bins),
    })
}

/// The host's own scheduling jitter: a loop that does nothing but read the clock for `seconds`,
/// the gaps between consecutive reads (µs). What it sees, a paced loop on this host cannot beat.
#[must_use]
pub fn clock_jitter(seconds: f64) -> Latency {
    let mut h = histogram();
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut last = Instant::now();
    loop {
        let now = Instant::now();
        let _ = h.record(((now - last).as_nanos() as u64).max(1));
        last = now;
        if now >= end {
            break;
        }
    }
    latency(&h)
}
