//! `railtrack bench`: the solver step, the transport round trip with the alternatives a user
//! would otherwise pick, and the whole seed run, all measured in one run on the same payloads.
//! Latencies go into HDR histograms (no sample vectors); every measurement warms up first.

pub mod anchor;
mod bare;
mod messages;
pub mod paced;
pub mod peer;
pub mod report;
pub mod soak;
pub mod waits;

use std::process::Child;
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use serde::Serialize;

use crate::contact::{ContactLaw, ContactSolver};
use crate::cosim::transport::{ClientLink, WaitMode};
use crate::cosim::vehicle_client::run_vehicle;
use crate::scenario::Scenario;
use crate::sim::run_speed;
use crate::sim::VehicleCoupling;
use crate::track::{TrackState, TrackStepper, TrackSystem};

pub use peer::{run_peer, PeerClient, Transport};

pub use crate::stats::{histogram, latency, Latency};

/// One solver case.
#[derive(Debug, Clone, Serialize)]
pub struct SolverCase {
    /// Track length, m.
    pub length_m: f64,
    /// Elements per bay.
    pub elements_per_bay: usize,
    /// Wheels on the track.
    pub wheels: usize,
    /// Degrees of freedom.
    pub dofs: usize,
    /// Median step time, µs.
    pub step_us_p50: f64,
    /// 99th percentile, µs.
    pub step_us_p99: f64,
    /// Cost per DOF at the median, ns.
    pub ns_per_dof: f64,
    /// Steps timed.
    pub steps: usize,
}

/// Times `steps` steps (after a warm-up) of the paper's track of `length_m` at
/// `elements_per_bay` with `wheels` wheels 2.5 m apart around mid-track: the contact-ready step
/// (`begin`), the implicit Hertz/linear contact in `wheels` unknowns, and `finish`.
///
/// # Panics
/// If the configuration is invalid (fixed by the caller).
#[must_use]
pub fn solver_case(
    length_m: f64,
    elements_per_bay: usize,
    wheels: usize,
    steps: usize,
) -> SolverCase {
    let s = Scenario::paper2016_with(|s| {
        s.track.length_m = length_m;
        s.track.elements_per_bay = elements_per_bay;
        s.run.start_x_m = length_m / 2.0;
        s.run.probe_x_m = length_m / 2.0;
    })
    .expect("bench scenario");
    let sys = TrackSystem::new(&s.track);
    let integ = s.solver.integrator();
    let mut stepper =
        TrackStepper::new(&sys, integ.as_ref(), s.solver.dt_s, wheels).expect("factor");
    let p = s.vehicle.static_wheel_load_n();
    let x0: Vec<f64> = (0..wheels)
        .map(|j| length_m / 2.0 - 2.5 * (j as f64 - (wheels as f64 - 1.0) / 2.0))
        .collect();
    let loads: Vec<(f64, f64)> = x0.iter().map(|&x| (x, p)).collect();
    let mut state = sys.static_state(&loads).expect("static");
    let mut next = TrackState::zeros(sys.n_dof());
    let law = ContactLaw::from_params(&s.contact);
    let laws = vec![law; wheels];
    let z: Vec<f64> = x0
        .iter()
        .map(|&x| {
            sys.locate(x)
                .map(|pt| pt.interpolate(&state.u))
                .unwrap_or(0.0)
                + law.penetration(p)
        })
        .collect();
    let mut contact = ContactSolver::new(wheels);
    let (mut x, mut d, mut q) = (x0.clone(), vec![0.0; wheels], vec![p; wheels]);
    let warm = (steps / 10).max(50);
    // Creep so that no wheel leaves the track whatever the number of steps; the cost of a
    // step does not depend on the speed.
    let v = 5.0 / ((steps + warm) as f64 * s.solver.dt_s);
    let mut h = histogram();
    for k in 0..steps + warm {
        let t = Instant::now();
        for j in 0..wheels {
            x[j] = x0[j] + v * k as f64 * s.solver.dt_s;
        }
        if k == 0 {
            stepper.begin(&sys, &state, &x).expect("on track");
        } else {
            // As the in-process run and the server do: continue from the last finish.
            stepper.begin_continuing(&sys, &x).expect("on track");
        }
        for j in 0..wheels {
            d[j] = z[j] - stepper.w_free()[j];
        }
        contact
            .solve(&laws, &d, stepper.compliance(), &mut q)
            .expect("contact");
        stepper.finish(&state, &q, &mut next);
        std::mem::swap(&mut state, &mut next);
        let ns = t.elapsed().as_nanos() as u64;
        if k >= warm {
            let _ = h.record(ns.max(1));
        }
    }
    let l = latency(&h);
    SolverCase {
        length_m,
        elements_per_bay,
        wheels,
        dofs: sys.n_dof(),
        step_us_p50: l.p50_us,
        step_us_p99: l.p99_us,
        ns_per_dof: l.p50_us * 1e3 / sys.n_dof() as f64,
        steps,
    }
}

/// Times `steps` whole coupled steps (after a warm-up) of the in-process run of `s` (vehicle,
/// contact, irregularity and track together: [`crate::sim::Coupled::advance`]), at
/// `speed_kmh`.
///
/// # Errors
/// A run that fails or leaves the track.
pub fn coupled_case(s: &Scenario, speed_kmh: f64, steps: usize) -> Result<SolverCase, String> {
    let s = s.clone();
    let mut sim = crate::sim::InProcess::from_scenario(&s, speed_kmh).map_err(|e| e.to_string())?;
    let warm = (steps / 10).max(50);
    let mut h = histogram();
    for k in 0..steps + warm {
        if sim.next_step_off_track().is_some() {
            return Err(format!("the bench run left the track after {k} steps"));
        }
        let t = Instant::now();
        sim.advance().map_err(|e| e.to_string())?;
        let ns = t.elapsed().as_nanos() as u64;
        if k >= warm {
            let _ = h.record(ns.max(1));
        }
    }
    let l = latency(&h);
    let dofs = sim.track.session().track().n_dof();
    Ok(SolverCase {
        length_m: s.track.modelled_length_m(),
        elements_per_bay: s.track.elements_per_bay,
        wheels: sim.n_wheels(),
        dofs,
        step_us_p50: l.p50_us,
        step_us_p99: l.p99_us,
        ns_per_dof: l.p50_us * 1e3 / dofs as f64,
        steps,
    })
}

/// A child process killed on drop.
pub struct Guard(pub Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Round trips of one step message with `wheels` wheels between this process and a
/// peer process started by `launcher`, `samples` recorded after a warm-up, over `transport`.
/// The result histogram is returned for plotting.
///
/// # Errors
/// The peer could not be started or reached.
pub fn transport_case(
    launcher: &dyn report::Launcher,
    transport: Transport,
    wheels: usize,
    samples: usize,
) -> Result<Histogram<u64>, String> {
    Ok(transport_case_cpu(launcher, transport, wheels, samples)?.0)
}

/// As [`transport_case`], with the CPU time per round trip of this process and of the peer, µs
/// (the peer's from `/proc` in 10 ms ticks).
///
/// # Errors
/// As [`transport_case`].
pub fn transport_case_cpu(
    launcher: &dyn report::Launcher,
    transport: Transport,
    wheels: usize,
    samples: usize,
) -> Result<(Histogram<u64>, f64, f64), String> {
    transport_case_delayed(launcher, transport, wheels, samples, 0)
}

/// As [`transport_case_cpu`] with a peer that takes `delay_us` µs (sleeping) before each
/// answer, as a vehicle model busy with its own step: what each wait mode costs in CPU when the
/// peer is slow (iceoryx2 transports only).
///
/// # Errors
/// As [`transport_case`].
pub fn transport_case_delayed(
    launcher: &dyn report::Launcher,
    transport: Transport,
    wheels: usize,
    samples: usize,
    delay_us: u64,
) -> Result<(Histogram<u64>, f64, f64), String> {
    let udp = if transport == Transport::UdpBlocking {
        Some(peer::udp_client_socket()?)
    } else {
        None
    };
    let endpoint = match &udp {
        Some((_, addr)) => addr.clone(),
        None if delay_us > 0 => {
            format!(
                "{}-slow+delay_us={delay_us}",
                peer::endpoint(transport, wheels)
            )
        }
        None => peer::endpoint(transport, wheels),
    };
    let child = launcher
        .bench_peer(transport, &endpoint)
        .map_err(|e| format!("cannot start the bench peer: {e}"))?;
    let peer_pid = child.id();
    let _guard = Guard(child);
    let mut client = match udp {
        Some((sock, _)) => peer::udp_finish(sock, wheels)?,
        None => peer::PeerClient::connect(transport, &endpoint, wheels)?,
    };
    let warm = (samples / 10).max(1000);
    let mut h = histogram();
    let (mut cpu0, mut peer0) = (0.0, 0.0);
    for k in 0..warm + samples {
        if k == warm {
            cpu0 = crate::stats::process_cpu_s();
            peer0 = crate::stats::other_process_cpu_s(peer_pid);
        }
        let t = Instant::now();
        client.round_trip(k as u64)?;
        let ns = t.elapsed().as_nanos() as u64;
        if k >= warm {
            let _ = h.record(ns.max(1));
        }
    }
    let per = |t1: f64, t0: f64| (t1 - t0) / samples as f64 * 1e6;
    let cpu = per(crate::stats::process_cpu_s(), cpu0);
    let peer_cpu = per(crate::stats::other_process_cpu_s(peer_pid), peer0);
    client.stop();
    Ok((h, cpu, peer_cpu))
}

/// Wall time of the seed scenario at its highest speed in-process and co-simulated over
/// iceoryx2 (busy waits, exact coupling), s.
///
/// # Errors
/// The server could not be started or reached, or the runs failed.
pub fn end_to_end(launcher: &dyn report::Launcher) -> Result<(f64, f64, usize), String> {
    let s = Scenario::paper2016();
    let speed = s.run.speeds_kmh.iter().copied().fold(f64::MIN, f64::max);
    let t = Instant::now();
    let r = run_speed(&s, speed, &mut |_, _| {}).map_err(|e| e.to_string())?;
    let in_process = t.elapsed().as_secs_f64();
    let instance = format!("bench-e2e-{}", std::process::id());
    let child = launcher
        .server(&instance, &[], WaitMode::Spin)
        .map_err(|e| format!("cannot start the server: {e}"))?;
    let _guard = Guard(child);
    let mut link = ClientLink::open(&instance, WaitMode::Busy, Duration::from_secs(10))
        .map_err(|e| e.to_string())?;
    link.wait_for_server(Duration::from_secs(20))
        .map_err(|e| e.to_string())?;
    let t = Instant::now();
    let run =
        run_vehicle(&mut link, &s, speed, VehicleCoupling::Exact).map_err(|e| e.to_string())?;
    let cosim = t.elapsed().as_secs_f64();
    let mut bye = crate::cosim::protocol::Request::default();
    bye.header.kind = crate::cosim::protocol::kind::SHUTDOWN;
    let _ = link.round_trip(&bye);
    if run.history.len() != r.history.len() {
        return Err("co-simulated and in-process runs differ in length".into());
    }
    Ok((in_process, cosim, r.summary.steps))
}
