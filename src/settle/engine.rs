//! The settlement loop: every cycle runs each train once on the track as it has settled (in
//! parallel, through the sweep's scheduler), turns each zone sleeper's peak ballast force of
//! every axle passage into a settlement increment for the cycle's traffic by the law, and
//! settles the track's ballast by it for the next cycle.

use std::path::Path;
use std::time::Instant;

use super::file::{Frequency, Settle, SettleError};
use super::output;
use super::state::{CycleSummary, JobResult, SettleState};
use crate::track::TrackSystem;

/// Options of [`run_settle`].
#[derive(Debug, Clone, Copy)]
pub struct SettleOptions {
    /// Worker threads (≥ 1).
    pub workers: usize,
    /// Continue from the state in the output directory.
    pub resume: bool,
}

/// What [`run_settle`] did.
#[derive(Debug, Clone)]
pub struct SettleOutcome {
    /// The state after the last cycle.
    pub state: SettleState,
    /// Cycles run by this call.
    pub ran: usize,
    /// Wall time of this call, s.
    pub wall_time_s: f64,
}

/// Margin past the zone the axles must cover in a run (the ballast force under a sleeper has
/// decayed there), m.
pub const PASSAGE_MARGIN_M: f64 = 3.0;

/// One train's run on the track settled by `settlement_m` (one per zone sleeper).
///
/// # Errors
/// The run's error, or a run that ends before the train has passed the zone.
pub fn run_job(settle: &Settle, t: usize, settlement_m: &[f64]) -> Result<JobResult, SettleError> {
    let s = settle.scenario_with(t, settlement_m)?;
    let name = &settle.traffic[t].name;
    let speed = s.run.speeds_kmh[0];
    let run = crate::sim::run_speed(&s, speed, &mut |_, _| {})
        .map_err(|e| SettleError(format!("{}: {name}: {e}", settle.source)))?;
    let (z0, z1) = (settle.x_m(0), settle.x_m(settle.sleepers.len() - 1));
    let first = run.history.first().map_or(f64::NAN, |r| r.wheel_x_m);
    let last_offset = run.wheel_offsets_m.last().copied().unwrap_or(0.0);
    let end = run.history.last().map_or(f64::NAN, |r| r.wheel_x_m) + last_offset;
    if !(first <= z0 - PASSAGE_MARGIN_M && end >= z1 + PASSAGE_MARGIN_M) {
        return Err(SettleError(format!(
            "{}: {name}: the train runs from {first:.2} m (leading wheel) to {end:.2} m (last \
             wheel), but every axle must pass the settlement zone [{z0}, {z1}] m with \
             {PASSAGE_MARGIN_M} m either side: start earlier (run.start_x_m) or run longer \
             (solver.duration_s)",
            settle.source
        )));
    }
    let env = run.supports.ok_or_else(|| {
        SettleError(format!(
            "{}: {name}: the run recorded no support forces",
            settle.source
        ))
    })?;
    let w = env.wheels;
    let mut peaks = Vec::with_capacity(settle.sleepers.len() * w);
    for i in settle.sleepers.clone() {
        peaks.extend_from_slice(&env.axle_peak_ballast_n[i * w..(i + 1) * w]);
    }
    Ok(JobResult {
        axles: w,
        axle_peaks_n: peaks,
        max_contact_force_n: run.summary.max_contact_force_n,
    })
}

/// Runs (or, with `resume`, continues) the settlement into `out`: `settlement.csv`,
/// `state.json` after every cycle, and at the end `settle_summary.json`. `progress(done,
/// total)` is called after every cycle.
///
/// # Errors
/// A directory that holds another settlement (or one without `resume`), a failed run, or an
/// output that cannot be written.
pub fn run_settle(
    settle: &Settle,
    out: &Path,
    opts: SettleOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SettleOutcome, SettleError> {
    let workers = opts.workers;
    run_settle_with(settle, out, opts.resume, progress, &mut |s: &[f64]| {
        let runs =
            crate::study::parallel_map(settle.traffic.len(), workers, &|t| run_job(settle, t, s));
        runs.into_iter().collect()
    })
}

/// The runs of one cycle: every train's [`JobResult`], in traffic order, on the track settled
/// by the given zone settlement (m).
pub type JobRunner<'a> = dyn FnMut(&[f64]) -> Result<Vec<JobResult>, SettleError> + 'a;

/// As [`run_settle`], with the cycles' runs done by `runner` (a cluster: `python -m
/// railtrack.settle --scheduler`, whose workers call [`run_job`]).
///
/// # Errors
/// As [`run_settle`], and a runner that returns another number of results than trains.
pub fn run_settle_with(
    settle: &Settle,
    out: &Path,
    resume: bool,
    progress: &mut dyn FnMut(usize, usize),
    runner: &mut JobRunner<'_>,
) -> Result<SettleOutcome, SettleError> {
    let started = Instant::now();
    let mut state = output::open(settle, out, resume)?;
    let total = settle.settings.days;
    let first = state.cycle;
    // Progress in whole days.
    progress(state.day as usize, total.ceil() as usize);
    while state.day < total - 1e-9 {
        let c = state.cycle + 1;
        let t0 = Instant::now();
        let results = cycle_results(settle, &mut state, runner)?;
        let t1 = Instant::now();
        let days = cycle_length(settle, &state, &results);
        let (summary, gaps) = apply_cycle(settle, &mut state, &results, c, days)?;
        state.run_time_s += (t1 - t0).as_secs_f64();
        state.update_time_s += t1.elapsed().as_secs_f64();
        output::append_cycle(settle, out, &state, &results, &gaps, c)?;
        state.cycles.push(summary);
        state.cycle = c;
        output::save_state(out, &state)?;
        progress(state.day as usize, total.ceil() as usize);
    }
    output::write_summary(settle, out, &state)?;
    Ok(SettleOutcome {
        ran: state.cycle - first,
        state,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// The runs of the next cycle: every train on the settled track, in parallel (open loop: the
/// initial track's, run once).
fn cycle_results(
    settle: &Settle,
    state: &mut SettleState,
    runner: &mut JobRunner<'_>,
) -> Result<Vec<JobResult>, SettleError> {
    if !settle.settings.feedback {
        if let Some(r) = &state.initial {
            return Ok(r.clone());
        }
    }
    let results = runner(&state.settlement_m)?;
    let n = settle.sleepers.len();
    if results.len() != settle.traffic.len()
        || results
            .iter()
            .any(|r| r.axles == 0 || r.axle_peaks_n.len() != n * r.axles)
    {
        return Err(SettleError(format!(
            "{}: the runner returned {} result(s) for {} train(s), or a result of another \
             zone",
            settle.source,
            results.len(),
            settle.traffic.len()
        )));
    }
    if !settle.settings.feedback {
        state.initial = Some(results.clone());
    }
    Ok(results)
}

/// Passes of train `t` in `days`.
fn passes(settle: &Settle, t: usize, days: f64, axles: usize) -> f64 {
    match settle.traffic[t].frequency {
        Frequency::PassesPerDay(p) => p * days,
        Frequency::AxlesPerDay(a) => a / axles as f64 * days,
    }
}

/// `days` of the traffic of `results` into the load records `loads`.
fn add_traffic(
    settle: &Settle,
    loads: &mut [super::law::SleeperLoad],
    results: &[JobResult],
    days: f64,
) -> f64 {
    let law = &settle.settings.law;
    let mut axles = 0.0;
    for (t, r) in results.iter().enumerate() {
        let p = passes(settle, t, days, r.axles);
        axles += p * r.axles as f64;
        for (k, load) in loads.iter_mut().enumerate() {
            for a in 0..r.axles {
                law.add(load, r.axle_peaks_n[k * r.axles + a], p);
            }
        }
    }
    axles
}

/// The largest settlement increment of `days` of traffic, m.
fn largest_increment(
    settle: &Settle,
    state: &SettleState,
    results: &[JobResult],
    days: f64,
) -> f64 {
    let mut loads = state.loads.clone();
    add_traffic(settle, &mut loads, results, days);
    let law = &settle.settings.law;
    loads
        .iter()
        .zip(&state.settlement_m)
        .map(|(l, &s)| law.settlement_m(l) - s)
        .fold(0.0, f64::max)
}

/// The next cycle's days: `cycle_days` (or what is left), shortened by bisection until its
/// largest increment is at most `max_increment_m`.
fn cycle_length(settle: &Settle, state: &SettleState, results: &[JobResult]) -> f64 {
    let s = &settle.settings;
    let full = s.cycle_days.min(s.days - state.day);
    if largest_increment(settle, state, results, full) <= s.max_increment_m {
        return full;
    }
    let (mut lo, mut hi) = (0.0, full);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if largest_increment(settle, state, results, mid) <= s.max_increment_m {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // At least a millionth of a cycle, so that the loop moves on.
    lo.max(1e-6 * s.cycle_days)
}

/// `days` of traffic (cycle `c`) into every zone sleeper's load record and settlement; the
/// settled track's voids at rest.
fn apply_cycle(
    settle: &Settle,
    state: &mut SettleState,
    results: &[JobResult],
    c: usize,
    days: f64,
) -> Result<(CycleSummary, Vec<f64>), SettleError> {
    let law = &settle.settings.law;
    let n = settle.sleepers.len();
    let day_start = state.day;
    state.cumulative_axles += add_traffic(settle, &mut state.loads, results, days);
    state.day = if state.day + days >= settle.settings.days - 1e-9 {
        settle.settings.days
    } else {
        state.day + days
    };
    for k in 0..n {
        // Monotonic by the laws; kept so against round-off.
        let s = law.settlement_m(&state.loads[k]);
        state.settlement_m[k] = state.settlement_m[k].max(s);
    }
    let gaps = voids_at_rest(settle, &state.settlement_m)?;
    let (mut smax, mut kmax) = (0.0_f64, 0);
    for (k, &s) in state.settlement_m.iter().enumerate() {
        if s > smax {
            (smax, kmax) = (s, k);
        }
    }
    let fmax = results
        .iter()
        .flat_map(|r| (0..n).map(move |k| r.max_at(k)))
        .fold(0.0_f64, f64::max);
    let summary = CycleSummary {
        cycle: c,
        day_start,
        day: state.day,
        cumulative_axles: state.cumulative_axles,
        max_settlement_m: smax,
        max_settlement_x_m: settle.x_m(kmax),
        max_ballast_force_n: fmax,
        max_contact_force_n: results
            .iter()
            .map(|r| r.max_contact_force_n)
            .fold(0.0, f64::max),
        max_gap_m: gaps.iter().copied().fold(0.0, f64::max),
    };
    Ok((summary, gaps))
}

/// The void between each zone sleeper and its settled ballast with the track at rest, m.
///
/// # Errors
/// A settled track whose statics do not solve.
pub fn voids_at_rest(settle: &Settle, settlement_m: &[f64]) -> Result<Vec<f64>, SettleError> {
    let s = settle.scenario_with(0, settlement_m)?;
    let sys = TrackSystem::new(&s.track);
    let (u, _) = sys
        .static_solution(&[])
        .map_err(|e| SettleError(format!("{}: the settled track at rest: {e}", settle.source)))?;
    let d = sys.dofs();
    Ok(settle
        .sleepers
        .clone()
        .map(|i| {
            let g = s.track.support(i).lift_off_gap_m().unwrap_or(f64::MIN);
            (g - u[d.sleeper[i]]).max(0.0)
        })
        .collect())
}
