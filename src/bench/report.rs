//! The whole `railtrack bench` run: solver cases, whole coupled steps, the end-to-end run and
//! the transport round trips, printed as it goes and returned as JSON with the latency curves.

use std::path::Path;
use std::process::Child;

use super::{coupled_case, end_to_end, latency, solver_case, transport_case_cpu, Transport};
use crate::output::plot::Series;
use crate::scenario::model::{RailElement, VehicleKind, Zone};
use crate::scenario::Scenario;

/// How the benchmark starts its second process: the binary runs itself with its own
/// subcommands; the library only says what the process must do.
pub trait Launcher {
    /// A process that runs [`super::run_peer`] for `transport` at `endpoint`.
    ///
    /// # Errors
    /// The process could not be started.
    fn bench_peer(&self, transport: Transport, endpoint: &str) -> std::io::Result<Child>;
    /// A process that serves the embedded scenario with the `KEY=VALUE` overrides `sets` over
    /// iceoryx2 on `instance`, waiting for requests with `wait`
    /// ([`crate::cosim::server::serve`]).
    ///
    /// # Errors
    /// The process could not be started.
    fn server(
        &self,
        instance: &str,
        sets: &[String],
        wait: crate::cosim::WaitMode,
    ) -> std::io::Result<Child>;
    /// As [`Self::server`], in the real-time mode (`railtrack serve --realtime`; a launcher
    /// that cannot start one refuses).
    ///
    /// # Errors
    /// The process could not be started.
    fn realtime_server(
        &self,
        instance: &str,
        wait: crate::cosim::WaitMode,
    ) -> std::io::Result<Child> {
        let _ = (instance, wait);
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "this launcher starts no real-time server",
        ))
    }
}

/// Prints one solver case as a table row and adds it to the JSON map.
fn record(
    name: &str,
    c: &super::SolverCase,
    solver: &mut serde_json::Map<String, serde_json::Value>,
    print: &mut dyn FnMut(&str),
) -> Result<(), String> {
    print(&format!(
        "{name:<40} {:>8} {:>7} {:>11.2} {:>11.2} {:>10.2}",
        c.dofs, c.wheels, c.step_us_p50, c.step_us_p99, c.ns_per_dof
    ));
    solver.insert(
        name.to_string(),
        serde_json::to_value(c).map_err(|e| e.to_string())?,
    );
    Ok(())
}

/// What `railtrack bench` measured.
#[derive(Debug, Clone)]
pub struct BenchReport {
    /// `bench.json`.
    pub json: serde_json::Value,
    /// Cumulative distributions of the 1-wheel round trips (µs, fraction), per transport.
    pub curves: Vec<Series>,
}

/// The whole-coupled-step cases of the bench: name, scenario, speed (km/h) and the number of
/// timed steps for a solver sample count of `solver_steps` (each run, warm-up included, stays
/// on its track).
///
/// # Errors
/// A case whose scenario does not validate.
pub fn coupled_cases(
    solver_steps: usize,
) -> Result<Vec<(&'static str, Scenario, f64, usize)>, String> {
    let mut out = Vec::new();
    // Whole coupled steps (vehicle + contact + track) of the in-process run on the 100 m track,
    // 40 → 50 m at 18 km/h: the wheels stay in the neighbourhood of the zones.
    let zone = |from_m: f64, to_m: f64| Zone {
        from_m,
        to_m,
        pad_stiffness_n_m: None,
        pad_damping_ns_m: None,
        sleeper_mass_kg: None,
        ballast_stiffness_n_m: None,
        ballast_damping_ns_m: None,
        ballast_gap_m: None,
    };
    type Configure = fn(&mut Scenario);
    let coupled: [(&str, Configure); 8] = [
        ("coupled_seed_1epb_2dof", |_| {}),
        ("coupled_seed_1epb_timoshenko", |s| {
            s.track.rail.element = RailElement::Timoshenko;
        }),
        ("coupled_seed_1epb_halfcar", |s| {
            s.vehicle.kind = VehicleKind::HalfCar;
        }),
        ("coupled_seed_1epb_zone", |s| {
            s.track.zones[0].ballast_stiffness_n_m = Some(2e7);
        }),
        ("coupled_seed_2epb_2dof", |s| {
            s.track.elements_per_bay = 2;
        }),
        ("coupled_seed_1epb_two_rails", |s| {
            s.track.rails = 2;
        }),
        ("coupled_seed_2epb_two_rails", |s| {
            s.track.rails = 2;
            s.track.elements_per_bay = 2;
        }),
        ("coupled_seed_1epb_hanging", |s| {
            s.track.zones[0].ballast_gap_m = Some(3e-4);
            s.track.zones[0].from_m = 40.5;
            s.track.zones[0].to_m = 42.0;
        }),
    ];
    for (name, configure) in coupled {
        let s = Scenario::paper2016_with(|s| {
            s.track.length_m = 100.0;
            s.track.elements_per_bay = 1;
            s.run.probe_x_m = 50.0;
            s.run.start_x_m = 40.0;
            s.track.zones = vec![zone(39.0, 45.0)];
            configure(s);
        })
        .map_err(|e| e.to_string())?;
        out.push((name, s, 18.0, solver_steps.min(19_000)));
    }
    // A 4-car train of full cars on two rails (32 wheels) against one wheelset (the 2-DOF
    // vehicle on both rails) on the same 300 m two-rail track.
    for (name, full) in [
        ("coupled_300m_two_rails_wheelset", false),
        ("coupled_300m_two_rails_train4_32wheels", true),
    ] {
        let s = Scenario::paper2016_with(|s| {
            s.track.rails = 2;
            s.track.length_m = 300.0;
            s.track.elements_per_bay = 1;
            if full {
                s.vehicle.kind = VehicleKind::FullCar;
                s.vehicle.cars = 4;
                s.vehicle.coupler_stiffness_n_m = 1e6;
            }
            s.run.start_x_m = 120.0;
            s.run.probe_x_m = 130.0;
        })
        .map_err(|e| e.to_string())?;
        out.push((name, s, 18.0, solver_steps.min(19_000)));
    }
    // The moving window at 300 km/h (a shift every 7 steps): a 180 m line and a 100 km one
    // cost the same per step.
    for (name, length_m, start_x_m) in [
        ("coupled_window60m_line180m", 180.0, 6.0),
        ("coupled_window60m_line100km", 100_000.0, 50_000.0),
    ] {
        let s = Scenario::paper2016_with(|s| {
            s.track.length_m = length_m;
            s.track.window_m = 60.0;
            s.run.start_x_m = start_x_m;
            s.run.probe_x_m = start_x_m + 84.0;
        })
        .map_err(|e| e.to_string())?;
        // At most 15 000 steps and their warm-up (1.65 s, 138 m at 300 km/h): the 180 m line
        // holds them with the window's margin ahead of the wheel.
        out.push((name, s, 300.0, solver_steps.min(15_000)));
    }
    Ok(out)
}

/// Runs every case: `quick` takes fewer samples, `samples` round trips per transport.
/// `print` receives the table lines as they are measured.
///
/// # Errors
/// A case that cannot run (a peer that cannot be started or reached, a failing run).
pub fn run(
    quick: bool,
    samples: usize,
    launcher: &dyn Launcher,
    print: &mut dyn FnMut(&str),
) -> Result<BenchReport, String> {
    macro_rules! say {
        ($($t:tt)*) => {
            print(&format!($($t)*))
        };
    }
    let solver = solver_section(quick, print)?;
    say!("\nend to end: the seed run at its highest speed (2 s, Δt = 1e-4 s)");
    let (inp, cos, steps_run) = end_to_end(launcher)?;
    let simulated = steps_run as f64 * 1e-4;
    say!("in-process {inp:.3} s ({:.1}× real time); co-simulated over iceoryx2 {cos:.3} s ({:.1}× real time)", simulated / inp, simulated / cos);
    let native_step_us = inp / steps_run.max(1) as f64 * 1e6;
    let python = python_step_cost(quick, launcher, native_step_us);
    match &python {
        Ok(v) => say!(
            "Python handles, µs per step (force coupling, next step prepared): embedded step {:.1}, step_fast {:.1}; client of railtrack serve step {:.1}, step_fast {:.1}; native in-process coupled step {native_step_us:.1} (embedded step_fast {:.2}× it)",
            v["embedded_step_us"].as_f64().unwrap_or(f64::NAN),
            v["embedded_step_fast_us"].as_f64().unwrap_or(f64::NAN),
            v["client_step_us"].as_f64().unwrap_or(f64::NAN),
            v["client_step_fast_us"].as_f64().unwrap_or(f64::NAN),
            v["embedded_step_fast_us"].as_f64().unwrap_or(f64::NAN) / native_step_us
        ),
        Err(e) => say!("Python handles: skipped ({e})"),
    }
    let bridge = bridge_section(quick, print)?;
    let studies = study_section(quick, print)?;
    let (transport, transport16, curves) = transport_section(samples, launcher, print)?;
    let anchor = anchor_section(samples, &transport, print)?;
    let slow = slow_peer_section(quick, launcher, print)?;
    let waits = waits_section(quick, launcher, print)?;
    let json = serde_json::json!({
        "samples": samples,
        "wait_slow_peer_1ms": slow,
        "wait_matrix_client_work_50us": waits,
        "solver": solver,
        "transport": transport,
        "transport_16_wheels": transport16,
        "iceoryx2_anchor": anchor,
        "study": studies,
        "bridge": bridge,
        "end_to_end": {
            "in_process_s": inp,
            "cosim_s": cos,
            "simulated_s": simulated,
            "in_process_real_time_factor": simulated / inp,
            "cosim_real_time_factor": simulated / cos,
            "native_step_us": native_step_us,
        },
        "python_handles": python.unwrap_or(serde_json::Value::Null),
    });
    Ok(BenchReport { json, curves })
}

/// iceoryx2's own publish–subscribe latency method ([`super::anchor`]) with as many
/// iterations as the transport rows' samples, beside the one-way halves of the bare and the
/// protocol's busy round trips (1 wheel) of the same run.
fn anchor_section(
    samples: usize,
    transport: &serde_json::Map<String, serde_json::Value>,
    print: &mut dyn FnMut(&str),
) -> Result<serde_json::Value, String> {
    let a = super::anchor::run(samples as u64, 1)?;
    let half = |name: &str| {
        transport
            .get(name)
            .and_then(|v| v["p50_us"].as_f64())
            .map_or(f64::NAN, |us| 0.5 * us * 1e3)
    };
    let (bare, busy) = (half("iceoryx2_bare"), half("iceoryx2_busy"));
    print(&format!(
        "
iceoryx2's publish–subscribe method (two threads{} busy-waiting, two services, a 1-byte \
         sample, {} ping-pongs): one way {:.0} ns; this run's iceoryx2_bare round trip / 2 = {bare:.0} \
         ns (p50), iceoryx2_busy / 2 = {busy:.0} ns (p50); iceoryx2 publishes 92–326 ns one way on \
         desktop CPUs",
        if a.pinned { " on cores 0 and 1," } else { " (not pinned)," },
        a.iterations,
        a.one_way_ns
    ));
    let mut v = serde_json::to_value(a).map_err(|e| e.to_string())?;
    v["iceoryx2_bare_half_round_trip_ns"] = serde_json::json!(bare);
    v["iceoryx2_busy_half_round_trip_ns"] = serde_json::json!(busy);
    Ok(v)
}

/// The JSON of the transports with 1 and 16 wheels, and the 1-wheel latency distributions.
type TransportResults = (
    serde_json::Map<String, serde_json::Value>,
    serde_json::Map<String, serde_json::Value>,
    Vec<Series>,
);

/// Round trips of every transport with 1 and 16 wheels, `samples` each.
fn transport_section(
    samples: usize,
    launcher: &dyn Launcher,
    print: &mut dyn FnMut(&str),
) -> Result<TransportResults, String> {
    macro_rules! say {
        ($($t:tt)*) => {
            print(&format!($($t)*))
        };
    }
    let mut transport = serde_json::Map::new();
    let mut transport16 = serde_json::Map::new();
    let mut curves = Vec::new();
    for wheels in [1usize, 16] {
        say!("\ntransport: round trip of one step message, {wheels} wheel(s), {samples} samples after warm-up, solver excluded");
        say!(
            "{:<16} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10} {:>9}",
            "transport",
            "p50 µs",
            "p90 µs",
            "p99 µs",
            "p99.9 µs",
            "p99.99 µs",
            "max µs",
            "cpu µs/rt",
            "peer cpu"
        );
        let mut p50 = std::collections::HashMap::new();
        for &t in Transport::ALL {
            let (h, cpu, peer_cpu) = transport_case_cpu(launcher, t, wheels, samples)?;
            let l = latency(&h);
            p50.insert(t, l.p50_us);
            say!(
                "{:<16} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>10.2} {:>10.1} {:>10.2} {:>9.2}",
                t.name(),
                l.p50_us,
                l.p90_us,
                l.p99_us,
                l.p999_us,
                l.p9999_us,
                l.max_us,
                cpu,
                peer_cpu
            );
            let mut v = serde_json::to_value(l).map_err(|e| e.to_string())?;
            v["cpu_us_per_round_trip"] = serde_json::json!({"client": cpu, "peer": peer_cpu});
            if wheels == 1 {
                transport.insert(t.name().to_string(), v);
                // The exceedance curve: the fraction of round trips longer than each
                // latency, down to one round trip in the sample (40 points a decade).
                let decades = (h.len().max(10) as f64).log10();
                let pts: Vec<(f64, f64)> = (0..=(40.0 * decades) as usize)
                    .map(|i| {
                        let p = 10f64.powf(-(i as f64) / 40.0);
                        (h.value_at_quantile(1.0 - p) as f64 / 1e3, p)
                    })
                    .collect();
                curves.push(Series {
                    label: t.name().to_string(),
                    points: pts,
                });
            } else {
                transport16.insert(t.name().to_string(), v);
            }
        }
        if let (Some(busy), Some(bare), Some(spin)) = (
            p50.get(&Transport::Iceoryx2Busy),
            p50.get(&Transport::Iceoryx2Bare),
            p50.get(&Transport::UdsSpin),
        ) {
            say!(
                "p50: the protocol adds {:.2} µs to the bare shared-memory exchange ({bare:.2} µs); iceoryx2_busy is {:.1}× faster than uds_spin",
                busy - bare,
                spin / busy
            );
        }
    }
    Ok((transport, transport16, curves))
}

/// The study of [`study_section`]: the seed scenario over a German low-disturbance rail at
/// 300 km/h, one case per seed (`DURATION` s of travel each, `CASES` seeds).
const BENCH_STUDY: &str = r#"
[set]
"solver.duration_s" = DURATION
"irregularity.wheel_flat.length_m" = 0.0
"irregularity.track.psd" = "german-low"
"run.speeds_kmh" = [300]
[[axis]]
key = "irregularity.track.seed"
range = { from = 1, to = CASES }
"#;

/// Study throughput of [`run`]: the same study on one worker and on every core, cases per
/// second and the speed-up.
/// The seed scenario with a 25 m span under mid-track (78 → 103 m of the 180 m track).
///
/// # Errors
/// A scenario that does not validate.
pub fn seed_with_bridge() -> Result<Scenario, String> {
    Scenario::paper2016_with(|s| {
        s.track.bridges = vec![crate::scenario::bridge::Bridge {
            start_m: 78.0,
            spans_m: vec![25.0],
            continuous: false,
            youngs_modulus_pa: 3.5e10,
            second_moment_m4: 2.0,
            mass_per_length_kg_m: 25_000.0,
            damping_ratio: Some(0.01),
            rayleigh_alpha: None,
            rayleigh_beta: None,
            bearing_stiffness_n_m: None,
        }];
    })
    .map_err(|e| e.to_string())
}

/// The seed scenario's track under moving loads: one load of the seed wheel's static load, or
/// the HSLM-A1 train (50 axles), from the track's start.
///
/// # Errors
/// A scenario that does not validate.
pub fn seed_moving_loads(hslm: bool) -> Result<Scenario, String> {
    let mut sets = vec![
        "vehicle.kind=\"moving-loads\"".to_string(),
        "run.start_x_m=0.0".to_string(),
    ];
    if hslm {
        sets.push("vehicle.preset=\"hslm-a1\"".to_string());
    } else {
        let p = Scenario::paper2016().vehicle.static_wheel_load_n();
        sets.push("vehicle.axle_offsets_m=[0.0]".to_string());
        sets.push(format!("vehicle.axle_loads_n=[{p:?}]"));
    }
    Scenario::from_toml_layers(None, "bench", &sets).map_err(|e| e.to_string())
}

/// The whole seed run at 300 km/h with and without a 25 m span under mid-track, interleaved
/// three times (medians), and the step of moving loads on the seed track against the seed's
/// coupled step.
fn bridge_section(quick: bool, print: &mut dyn FnMut(&str)) -> Result<serde_json::Value, String> {
    let seed = Scenario::paper2016();
    let bridged = seed_with_bridge()?;
    let one = seed_moving_loads(false)?;
    let hslm = seed_moving_loads(true)?;
    let reps = if quick { 1 } else { 3 };
    let wall = |s: &Scenario| -> Result<(f64, usize), String> {
        let r = crate::sim::run_speed(s, 300.0, &mut |_, _| {}).map_err(|e| e.to_string())?;
        Ok((r.summary.wall_time_s, r.summary.steps))
    };
    let mut times: [Vec<f64>; 4] = Default::default();
    let mut steps = [0usize; 4];
    for _ in 0..reps {
        for (k, s) in [&seed, &bridged, &one, &hslm].into_iter().enumerate() {
            let (t, n) = wall(s)?;
            times[k].push(t);
            steps[k] = n;
        }
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let m: Vec<f64> = times.iter_mut().map(med).collect();
    let per_step = |k: usize| m[k] / steps[k].max(1) as f64 * 1e6;
    print(&format!(
        "\nbridge: the seed run at 300 km/h ({} steps), median of {reps} interleaved runs",
        steps[0]
    ));
    print(&format!(
        "seed {:.3} s; with a 25 m span under mid-track {:.3} s ({:.2}× the seed run)",
        m[0],
        m[1],
        m[1] / m[0]
    ));
    print(&format!(
        "moving loads on the seed track, µs per step: one load {:.2}, HSLM-A1 (50 loads) {:.2}; the seed's coupled step {:.2}",
        per_step(2),
        per_step(3),
        per_step(0)
    ));
    Ok(serde_json::json!({
        "seed_run_s": m[0],
        "seed_with_25m_span_s": m[1],
        "bridge_ratio": m[1] / m[0],
        "moving_load_step_us": per_step(2),
        "hslm_a1_step_us": per_step(3),
        "seed_step_us": per_step(0),
    }))
}

fn study_section(quick: bool, print: &mut dyn FnMut(&str)) -> Result<serde_json::Value, String> {
    use crate::study::{run_study, RunOptions, Study};
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let (duration, cases) = if quick {
        (0.3, 4 * cores)
    } else {
        (1.2, 8 * cores)
    };
    let text = BENCH_STUDY
        .replace("DURATION", &format!("{duration:?}"))
        .replace("CASES", &cases.to_string());
    let study = Study::from_toml(&text, "bench study", Path::new("."), &[]).map_err(|e| e.0)?;
    print(&format!(
        "\nstudy: {cases} cases of {duration} s (seed scenario, German low rail, 300 km/h), railtrack sweep's runner"
    ));
    let mut rates = Vec::new();
    for workers in [1, cores] {
        let dir = std::env::temp_dir().join(format!(
            "railtrack-bench-study-{}-{workers}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let r = run_study(
            &study,
            &dir,
            &RunOptions {
                workers,
                resume: false,
            },
            &mut |_, _| {},
        );
        let _ = std::fs::remove_dir_all(&dir);
        let r = r.map_err(|e| e.0)?;
        let rate = r.ran as f64 / r.wall_time_s;
        print(&format!(
            "{workers} worker(s): {:.2} s, {rate:.2} cases/s",
            r.wall_time_s
        ));
        rates.push(rate);
    }
    let speedup = rates[1] / rates[0];
    print(&format!("speed-up on {cores} cores: {speedup:.2}×"));
    let dask = dask_overhead(quick, cores);
    match &dask {
        Ok(v) => print(&format!(
            "Dask on loopback ({cores} single-thread workers): {:.1} ms per case over local threads, {:.1} % of a {:.0} ms case",
            v["overhead_ms_per_case"].as_f64().unwrap_or(f64::NAN),
            v["overhead_percent"].as_f64().unwrap_or(f64::NAN),
            v["case_ms"].as_f64().unwrap_or(f64::NAN)
        )),
        Err(e) => print(&format!("Dask: skipped ({e})")),
    }
    Ok(serde_json::json!({
        "cases": cases,
        "duration_s": duration,
        "cores": cores,
        "cases_per_s_1_worker": rates[0],
        "cases_per_s_all_cores": rates[1],
        "speedup": speedup,
        "dask": dask.unwrap_or(serde_json::Value::Null),
    }))
}

/// `examples/python/step_cost.py`, run by the bench when python3 has the `railtrack` package.
const PYTHON_STEP_SCRIPT: &str = include_str!("../../examples/python/step_cost.py");

/// The Python handles' cost per step, embedded and as a client of a server, or why not.
fn python_step_cost(
    quick: bool,
    launcher: &dyn Launcher,
    native_step_us: f64,
) -> Result<serde_json::Value, String> {
    let instance = format!("bench-python-{}", std::process::id());
    let child = launcher
        .server(&instance, &[], crate::cosim::WaitMode::Spin)
        .map_err(|e| format!("cannot start the server: {e}"))?;
    let _guard = super::Guard(child);
    let steps = if quick { 2_000 } else { 5_000 };
    let args = [
        "--json",
        "--instance",
        &instance,
        "--steps",
        &steps.to_string(),
    ]
    .map(String::from);
    let mut v = python_json(
        "railtrack, numpy",
        PYTHON_STEP_SCRIPT,
        &args,
        "Python measurement",
    )?;
    if let Some(f) = v["embedded_step_fast_us"].as_f64() {
        v["embedded_step_fast_over_native"] = serde_json::json!(f / native_step_us);
    }
    Ok(v)
}

/// `examples/studies/dask_overhead.py`, run by the bench when python3 has the `railtrack`
/// package and `dask.distributed`.
const DASK_SCRIPT: &str = include_str!("../../examples/studies/dask_overhead.py");

/// The Dask overhead per case (a scheduler and `cores` workers on loopback), or why not.
fn dask_overhead(quick: bool, cores: usize) -> Result<serde_json::Value, String> {
    let cases = if quick { 8 * cores } else { 24 * cores };
    let args = [
        "--json".to_string(),
        "--cases".to_string(),
        cases.to_string(),
        "--workers".to_string(),
        cores.to_string(),
    ];
    python_json(
        "railtrack, dask.distributed",
        DASK_SCRIPT,
        &args,
        "Dask measurement",
    )
}

/// Runs `script` with `python3 -c` and `args` when python3 can import `imports`; its last
/// line of output as JSON, or why not (`what` names it in messages).
fn python_json(
    imports: &str,
    script: &str,
    args: &[String],
    what: &str,
) -> Result<serde_json::Value, String> {
    use std::process::Command;
    let ok = Command::new("python3")
        .args(["-c", &format!("import {imports}")])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        return Err(format!("python3 cannot import {imports}"));
    }
    let out = Command::new("python3")
        .args(["-c", script])
        .args(args)
        .output()
        .map_err(|e| e.to_string())?;
    if !out.status.success() {
        return Err(format!(
            "the {what} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or_default();
    serde_json::from_str(line).map_err(|e| format!("unreadable {what} result {line:?}: {e}"))
}

/// The solver table of [`run`]: the step cases and the coupled cases.
fn solver_section(
    quick: bool,
    print: &mut dyn FnMut(&str),
) -> Result<serde_json::Map<String, serde_json::Value>, String> {
    macro_rules! say {
        ($($t:tt)*) => {
            print(&format!($($t)*))
        };
    }
    let solver_steps = if quick { 2_000 } else { 20_000 };
    say!("solver: one time step (track + implicit contact), warm-up excluded");
    say!(
        "{:<40} {:>8} {:>7} {:>11} {:>11} {:>10}",
        "case",
        "DOF",
        "wheels",
        "p50 (µs)",
        "p99 (µs)",
        "ns/DOF"
    );
    let cases: [(&str, f64, usize, usize); 7] = [
        ("seed_1epb", 100.0, 1, 1),
        ("seed_2epb", 100.0, 2, 1),
        ("seed_4epb", 100.0, 4, 1),
        ("1km_1epb", 1000.0, 1, 1),
        ("10km_1epb", 10000.0, 1, 1),
        ("seed_1epb_4wheels", 100.0, 1, 4),
        ("seed_1epb_16wheels", 100.0, 1, 16),
    ];
    let mut solver = serde_json::Map::new();
    for (name, len, epb, wheels) in cases {
        // Scale the step count so that every case takes about the same time.
        let n =
            (solver_steps * 1500 / ((len / 0.6) as usize * (2 * epb + 1))).clamp(200, solver_steps);
        let c = solver_case(len, epb, wheels, n);
        record(name, &c, &mut solver, print)?;
    }
    for (name, s, speed_kmh, steps) in coupled_cases(solver_steps)? {
        let c = coupled_case(&s, speed_kmh, steps)?;
        record(name, &c, &mut solver, print)?;
    }
    Ok(solver)
}

/// The slow-peer table of [`run`]: each iceoryx2 wait mode against a peer that answers after
/// 1 ms.
fn slow_peer_section(
    quick: bool,
    launcher: &dyn Launcher,
    print: &mut dyn FnMut(&str),
) -> Result<serde_json::Map<String, serde_json::Value>, String> {
    macro_rules! say {
        ($($t:tt)*) => {
            print(&format!($($t)*))
        };
    }
    // The hybrid wait against a slow peer: it answers after 1 ms (sleeping), as a vehicle
    // model busy with its own step would.
    let slow_samples = if quick { 1_000 } else { 5_000 };
    say!("\nwaiting for a slow peer: the peer answers after 1 ms, 1 wheel, {slow_samples} samples; CPU of the waiting side");
    say!(
        "{:<16} {:>9} {:>9} {:>10}",
        "transport",
        "p50 µs",
        "p99 µs",
        "cpu µs/rt"
    );
    let mut slow = serde_json::Map::new();
    for t in [
        Transport::Iceoryx2Busy,
        Transport::Iceoryx2Spin,
        Transport::Iceoryx2Block,
    ] {
        let (h, cpu, _) = super::transport_case_delayed(launcher, t, 1, slow_samples, 1_000)?;
        let l = latency(&h);
        say!(
            "{:<16} {:>9.1} {:>9.1} {:>10.2}",
            t.name(),
            l.p50_us,
            l.p99_us,
            cpu
        );
        let mut v = serde_json::to_value(l).map_err(|e| e.to_string())?;
        v["cpu_us_per_round_trip"] = serde_json::json!({ "client": cpu });
        slow.insert(t.name().to_string(), v);
    }
    Ok(slow)
}

/// The wait matrix of [`run`]: every server × client wait, the client working 50 µs per step.
fn waits_section(
    quick: bool,
    launcher: &dyn Launcher,
    print: &mut dyn FnMut(&str),
) -> Result<serde_json::Value, String> {
    use super::waits::{wait_matrix, MODES};
    let (steps, work_us) = (if quick { 2_000 } else { 10_000 }, 50);
    print(&format!(
        "\nwait modes: server × client, the seed scenario exactly coupled at 300 km/h, the client working {work_us} µs before each step, {steps} steps"
    ));
    print(&format!(
        "{:<8} {:<8} {:>10} {:>12} {:>12} {:>12} {:>12}",
        "server", "client", "µs/step", "exch p50 µs", "exch p99 µs", "client cpu", "server cpu"
    ));
    let cells = wait_matrix(launcher, steps, work_us)?;
    for c in &cells {
        print(&format!(
            "{:<8} {:<8} {:>10.1} {:>12.1} {:>12.1} {:>12.1} {:>12.1}",
            c.server.name(),
            c.client.name(),
            c.step_us,
            c.exchange_us_p50,
            c.exchange_us_p99,
            c.client_cpu_us,
            c.server_cpu_us
        ));
    }
    let best = cells
        .iter()
        .min_by(|a, b| a.step_us.total_cmp(&b.step_us))
        .ok_or("no wait case ran")?;
    let default = cells
        .iter()
        .find(|c| c.server == MODES[1] && c.client == MODES[1])
        .ok_or("the default wait case did not run")?;
    let ratio = default.step_us / best.step_us;
    print(&format!(
        "default (server spin × client spin): {:.1} µs per step, {ratio:.2}× the best ({} × {}, {:.1} µs)",
        default.step_us,
        best.server.name(),
        best.client.name(),
        best.step_us
    ));
    let rows: Vec<serde_json::Value> = cells
        .iter()
        .map(|c| {
            serde_json::json!({
                "server": c.server.name(),
                "client": c.client.name(),
                "step_us": c.step_us,
                "exchange_us_p50": c.exchange_us_p50,
                "exchange_us_p99": c.exchange_us_p99,
                "client_cpu_us_per_step": c.client_cpu_us,
                "server_cpu_us_per_step": c.server_cpu_us,
            })
        })
        .collect();
    Ok(serde_json::json!({
        "work_us": work_us,
        "steps": steps,
        "cells": rows,
        "default_over_best": ratio,
    }))
}
