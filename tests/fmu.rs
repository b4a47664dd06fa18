//! The FMU: the FMI 3.0 and 2.0 entry points called directly (a Rust master with the crate's
//! vehicle reproduces the in-process run through get/set FMU state; refused calls name the
//! variable and change nothing; states round-trip bit for bit), every function of the
//! standards exported by `librailtrack.so`, and, with FMPy, `fmpy validate`, `fmpy simulate`
//! and the Python master of `examples/fmi/`.
//!
//! The FMPy part needs `python3` with `fmpy==0.3.32`; without it that test is skipped with a
//! message on stderr. `.ci/run` installs FMPy and sets `RAILTRACK_REQUIRE_FMPY=1`, which turns
//! the skip into a failure.

mod common;

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

use railtrack::contact::ContactLaw;
use railtrack::ffi::fmi::package::{fmu_files, Options};
use railtrack::ffi::fmi::{fmi2, fmi3, Coupling, Var};
use railtrack::scenario::vehicle::{VehicleState, VehicleStepper};
use railtrack::scenario::Scenario;
use railtrack::sim::run_speed;
use railtrack::sim::scenario_vehicle;

const OK: c_int = 0;
const ERROR: c_int = 3;

/// A directory of its own for each call (tests run in parallel, and several unpack FMUs of the
/// same kind).
fn work_dir(name: &str) -> PathBuf {
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("railtrack-fmu-{name}-{}-{k}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A short piece of the seed run over the flat at 300 km/h.
fn short(configure: impl FnOnce(&mut Scenario)) -> Scenario {
    Scenario::paper2016_with(|s| {
        s.run.speeds_kmh = vec![300.0];
        s.run.start_x_m = 88.0;
        s.solver.duration_s = 0.03;
        configure(s);
    })
    .unwrap()
}

/// The FMU's files unpacked into `dir` (without the binary: the test calls the functions of
/// this library itself). Returns the resource directory and the token.
fn unpack(s: &Scenario, o: &Options, dir: &Path) -> (PathBuf, String) {
    let (files, w) = fmu_files(s, o, Vec::new()).unwrap();
    for (name, data) in files {
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, data).unwrap();
    }
    (dir.join("resources"), w.token)
}

/// Messages logged by the FMU, per instance (the environment pointer).
type Log = Mutex<Vec<String>>;

unsafe extern "C" fn log3(
    env: *mut c_void,
    status: c_int,
    _cat: *const c_char,
    msg: *const c_char,
) {
    let log = unsafe { &*env.cast::<Log>() };
    let m = unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    log.lock().unwrap().push(format!("[{status}] {m}"));
}

struct Fmu3 {
    inst: *mut c_void,
    log: Box<Log>,
}

impl Fmu3 {
    fn new(res: &Path, token: &str) -> Self {
        let log: Box<Log> = Box::default();
        let name = CString::new("track").unwrap();
        let tok = CString::new(token).unwrap();
        let res = CString::new(format!("{}/", res.display())).unwrap();
        let env = std::ptr::from_ref::<Log>(&log).cast_mut().cast();
        let inst = unsafe {
            fmi3::fmi3InstantiateCoSimulation(
                name.as_ptr(),
                tok.as_ptr(),
                res.as_ptr(),
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                env,
                Some(log3),
                std::ptr::null(),
            )
        };
        assert!(
            !inst.is_null(),
            "instantiate failed: {:?}",
            log.lock().unwrap()
        );
        Self { inst, log }
    }
    fn get(&self, v: Var, n: usize) -> Vec<f64> {
        let mut out = vec![0.0; n];
        let vr = v.vr3();
        let st = unsafe { fmi3::fmi3GetFloat64(self.inst, &vr, 1, out.as_mut_ptr(), n) };
        assert_eq!(st, OK, "{:?}", self.log.lock().unwrap());
        out
    }
    fn set(&self, v: Var, x: &[f64]) -> c_int {
        let vr = v.vr3();
        unsafe { fmi3::fmi3SetFloat64(self.inst, &vr, 1, x.as_ptr(), x.len()) }
    }
    fn step(&self, t: f64, h: f64) -> c_int {
        let (mut a, mut b, mut c, mut last) = (true, true, true, 0.0);
        unsafe { fmi3::fmi3DoStep(self.inst, t, h, false, &mut a, &mut b, &mut c, &mut last) }
    }
    fn last_log(&self) -> String {
        self.log.lock().unwrap().last().cloned().unwrap_or_default()
    }
    fn init(&self) {
        assert_eq!(
            unsafe { fmi3::fmi3EnterInitializationMode(self.inst, false, 0.0, 0.0, false, 0.0) },
            OK
        );
        assert_eq!(
            unsafe { fmi3::fmi3ExitInitializationMode(self.inst) },
            OK,
            "{}",
            self.last_log()
        );
    }
    fn get_state(&self) -> *mut c_void {
        let mut s = std::ptr::null_mut();
        assert_eq!(unsafe { fmi3::fmi3GetFMUState(self.inst, &mut s) }, OK);
        s
    }
    fn set_state(&self, s: *mut c_void) {
        assert_eq!(unsafe { fmi3::fmi3SetFMUState(self.inst, s) }, OK);
    }
    fn free_state(&self, mut s: *mut c_void) {
        assert_eq!(unsafe { fmi3::fmi3FreeFMUState(self.inst, &mut s) }, OK);
        assert!(s.is_null());
    }
}

impl Drop for Fmu3 {
    fn drop(&mut self) {
        unsafe {
            fmi3::fmi3Terminate(self.inst);
            fmi3::fmi3FreeInstance(self.inst);
        }
    }
}

/// A Rust co-simulation master: the scenario's vehicle (the crate's own integrator) coupled to
/// the FMU (displacement coupling), each step repeated from the saved FMU state until the
/// contact forces stop changing. Returns the contact force at `t + Δt` of the leading wheel
/// (the law at the end of the step, as `history.csv`) and the mean doStep calls per step.
///
/// After every step it checks the FMU's `irregularity_m` of each wheel against the profile of
/// that wheel's rail (`railtrack irregularity`'s `rail_<r>_m`, `Scenario::rail_profile`) plus
/// the flat on the leading wheelset (wheel 0, and wheel 1 when it is on the other rail), at the
/// wheel's collocation position, to 1e-12 m (the positions differ by the rounding of
/// `x₀ + θ (x₁ − x₀)` against `x(t + θΔt)`).
fn cosimulate(s: &Scenario, speed_kmh: f64) -> (Vec<f64>, f64) {
    let dir = work_dir(&format!("master-{}", s.vehicle_kind_name()));
    let (vehicle, wheels, coeffs) = scenario_vehicle(s, speed_kmh).unwrap();
    let m = vehicle.n_wheels();
    let o = Options {
        n_wheels: m,
        coupling: Coupling::Displacement,
        fmi_version: 3,
    };
    let (res, token) = unpack(s, &o, &dir);
    let fmu = Fmu3::new(&res, &token);
    fmu.init();
    let x_at = |j: usize, t: f64| {
        wheels.kinematics.start_x_m
            + wheels.kinematics.offsets_m[j]
            + wheels.kinematics.speed_m_s * t
    };
    let rail0 = fmu.get(Var::RailDisp, m);
    let pen0 = fmu.get(Var::Penetration, m);
    let u_w: Vec<f64> = (0..m)
        .map(|j| rail0[j] + wheels.irregularities.at(j, x_at(j, 0.0)) + pen0[j])
        .collect();
    let mut state = vehicle.static_state(&u_w).unwrap();
    let mut next = VehicleState::zeros(vehicle.n_dof());
    let mut stepper = VehicleStepper::new(&vehicle, coeffs).unwrap();
    let law = ContactLaw::from_params(&s.contact);
    let dt = s.solver.dt_s;
    let steps = (s.solver.duration_s / dt).round() as usize;
    let mut q = fmu.get(Var::ContactForce, m);
    let end_force = |st: &VehicleState, rail: &[f64], t: f64| {
        let d = vehicle.wheel_dofs[0];
        law.force(st.u[d] - rail[0] - wheels.irregularities.at(0, x_at(0, t)))
    };
    let mut out = vec![end_force(&state, &rail0, 0.0)];
    let mut calls = 0usize;
    let rails: Vec<u8> = fmu.get(Var::Rail, m).iter().map(|&r| r as u8).collect();
    let profiles = [s.rail_profile(0).unwrap(), s.rail_profile(1).unwrap()];
    let flat = railtrack::scenario::irregularity::WheelFlatProfile::new(
        s.irregularity.wheel_flat.length_m,
        s.vehicle.wheel_radius_m,
        s.flat_impact_x_m(),
    );
    let theta = fmu.get(Var::Theta, 1)[0];
    let expected_irregularity = |j: usize, x: f64| {
        let on_leading_wheelset = j == 0 || (j == 1 && rails[1] != rails[0]);
        let f = if on_leading_wheelset {
            flat.depth_at(x)
        } else {
            0.0
        };
        f + profiles[usize::from(rails[j])]
            .as_ref()
            .map_or(0.0, |p| p.at(x))
    };
    for k in 0..steps {
        let t = k as f64 * dt;
        let x1: Vec<f64> = (0..m).map(|j| x_at(j, t + dt)).collect();
        stepper.begin(&state);
        let (zf, v) = (stepper.z_free().to_vec(), stepper.compliance().to_vec());
        assert_eq!(fmu.set(Var::WheelX, &x1), OK);
        let saved = fmu.get_state();
        let mut converged = false;
        for _ in 0..50 {
            let disp: Vec<f64> = (0..m)
                .map(|i| zf[i] - (0..m).map(|j| v[i * m + j] * q[j]).sum::<f64>())
                .collect();
            assert_eq!(fmu.set(Var::Input, &disp), OK);
            assert_eq!(fmu.step(t, dt), OK, "{}", fmu.last_log());
            calls += 1;
            let qn = fmu.get(Var::ContactForce, m);
            let change = qn
                .iter()
                .zip(&q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            q = qn;
            if change <= 1e-7 {
                converged = true;
                break;
            }
            fmu.set_state(saved);
        }
        assert!(converged, "step {k}: no convergence");
        for (j, &r) in fmu.get(Var::RailIrregularity, m).iter().enumerate() {
            let x = x_at(j, t + theta * dt);
            let e = profiles[usize::from(rails[j])]
                .as_ref()
                .map_or(0.0, |p| p.at(x));
            assert!(
                (r - e).abs() <= 1e-12,
                "step {k}, wheel {j}: rail_irregularity_m = {r} m, rail {}'s profile {e} m",
                rails[j]
            );
        }
        for (j, &r) in fmu.get(Var::Irregularity, m).iter().enumerate() {
            let e = expected_irregularity(j, x_at(j, t + theta * dt));
            assert!(
                (r - e).abs() <= 1e-12,
                "step {k}, wheel {j} on rail {}: irregularity_m = {r} m, its rail's profile and \
                 flat give {e} m",
                rails[j]
            );
        }
        fmu.free_state(saved);
        stepper.finish(&state, &q, &mut next);
        std::mem::swap(&mut state, &mut next);
        out.push(end_force(&state, &fmu.get(Var::RailDisp, m), t + dt));
    }
    (out, calls as f64 / steps as f64)
}

trait KindName {
    fn vehicle_kind_name(&self) -> String;
}
impl KindName for Scenario {
    fn vehicle_kind_name(&self) -> String {
        format!("{:?}", self.vehicle.kind).to_lowercase()
    }
}

/// The FMU master against the in-process run; `tolerance` is relative to the peak force.
fn check_master(s: &Scenario) {
    check_master_to(s, 1e-6);
}

fn check_master_to(s: &Scenario, tolerance: f64) {
    let speed = s.run.speeds_kmh[0];
    let reference = run_speed(s, speed, &mut |_, _| {}).unwrap();
    let (fmu, calls) = cosimulate(s, speed);
    assert_eq!(fmu.len(), reference.history.len());
    let peak = reference
        .history
        .iter()
        .map(|r| r.contact_force_n.abs())
        .fold(0.0, f64::max);
    let err = reference
        .history
        .iter()
        .zip(&fmu)
        .map(|(r, q)| (r.contact_force_n - q).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "{}: FMU master vs in-process: max |ΔQ| = {err:.3e} N = {:.2e} of the peak {:.1} kN, {calls:.2} doStep per step",
        s.vehicle_kind_name(),
        err / peak,
        peak / 1e3
    );
    // The iteration stops at 1e-7 N; the rest is round-off of the same arithmetic.
    assert!(err <= tolerance * peak, "error {err} N vs peak {peak} N");
    // The run must have gone over the flat (a force well above the static load).
    assert!(peak > 2.0 * reference.history[0].contact_force_n);
}

#[test]
fn rust_master_with_state_rollback_reproduces_the_in_process_run() {
    check_master(&short(|_| {}));
}

#[test]
fn a_half_car_on_four_wheels_reproduces_the_in_process_run() {
    check_master(&short(|s| {
        s.vehicle.kind = railtrack::scenario::model::VehicleKind::HalfCar
    }));
}

/// Two rails with independent random profiles: wheel 1 runs on rail 1, whose profile differs
/// from rail 0's by millimetres, and both wheels of the leading wheelset carry the flat. The
/// FMU must give each wheel its own rail's profile (it once gave every wheel rail 0's, and the
/// flat to wheel 0 only). The fixed-point iteration stops at a change of 1e-7 N, far below
/// 1e-9 of the ~200 kN peak (2e-4 N).
#[test]
fn a_two_rail_fmu_with_independent_rails_reproduces_the_in_process_run() {
    let s = short(|s| {
        s.track.rails = 2;
        s.irregularity.track.psd = railtrack::scenario::model::Psd::GermanLow;
        s.irregularity.track.rails = railtrack::scenario::model::RailsProfile::Independent;
    });
    let (p0, p1) = (s.rail_profile(0).unwrap(), s.rail_profile(1).unwrap());
    let (p0, p1) = (p0.unwrap(), p1.unwrap());
    let x = s.run.start_x_m;
    assert!(
        (p0.at(x) - p1.at(x)).abs() > 1e-4,
        "the rails' profiles must differ"
    );
    check_master_to(&s, 1e-9);
}

#[test]
fn refused_calls_name_the_variable_and_change_nothing() {
    let s = short(|_| {});
    let dir = work_dir("errors");
    let o = Options {
        n_wheels: 1,
        coupling: Coupling::Displacement,
        fmi_version: 3,
    };
    let (res, token) = unpack(&s, &o, &dir);
    // A wrong token is refused at instantiation.
    {
        let log: Box<Log> = Box::default();
        let (n, t, r) = (
            CString::new("x").unwrap(),
            CString::new("{other}").unwrap(),
            CString::new(res.display().to_string()).unwrap(),
        );
        let env = std::ptr::from_ref::<Log>(&log).cast_mut().cast();
        let inst = unsafe {
            fmi3::fmi3InstantiateCoSimulation(
                n.as_ptr(),
                t.as_ptr(),
                r.as_ptr(),
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                env,
                Some(log3),
                std::ptr::null(),
            )
        };
        assert!(inst.is_null());
        assert!(
            log.lock().unwrap()[0].contains("instantiation token"),
            "{:?}",
            log.lock().unwrap()
        );
    }
    let fmu = Fmu3::new(&res, &token);
    // Parameters: a negative load is refused with name, value and range.
    assert_eq!(fmu.set(Var::StaticLoad, &[-1.0]), ERROR);
    assert!(
        fmu.last_log().contains("wheel_static_load_n[1] = -1"),
        "{}",
        fmu.last_log()
    );
    fmu.init();
    let dt = s.solver.dt_s;
    let x0 = fmu.get(Var::WheelX, 1)[0];
    assert_eq!(fmu.set(Var::WheelX, &[x0 + 83.3 * dt]), OK);
    assert_eq!(fmu.step(0.0, dt), OK);
    let before: Vec<Vec<f64>> = [
        Var::ContactForce,
        Var::RailDisp,
        Var::WFree,
        Var::Compliance,
        Var::ProbeRailDisp,
    ]
    .iter()
    .map(|&v| fmu.get(v, 1))
    .collect();
    let saved = fmu.get_state();
    let mut bytes_before = 0usize;
    assert_eq!(
        unsafe { fmi3::fmi3SerializedFMUStateSize(fmu.inst, saved, &mut bytes_before) },
        OK
    );
    // Outputs and fixed parameters cannot be set in step mode.
    assert_eq!(fmu.set(Var::ContactForce, &[1.0]), ERROR);
    assert!(
        fmu.last_log()
            .contains("contact_force_n: an output cannot be set"),
        "{}",
        fmu.last_log()
    );
    assert_eq!(fmu.set(Var::StaticLoad, &[1.0]), ERROR);
    assert!(
        fmu.last_log().contains("wheel_static_load_n"),
        "{}",
        fmu.last_log()
    );
    // Bad inputs.
    assert_eq!(fmu.set(Var::Input, &[f64::NAN]), ERROR);
    assert!(
        fmu.last_log().contains("wheel_disp_m[1] = NaN"),
        "{}",
        fmu.last_log()
    );
    // A jump of 50 m in one step, and a move back, are refused at doStep.
    let t1 = dt;
    let x1 = fmu.get(Var::WheelX, 1)[0];
    for (x, want) in [(x1 + 50.0, "a move of 5e1 m"), (x1 - 0.01, "a move of -1")] {
        assert_eq!(fmu.set(Var::WheelX, &[x]), OK);
        assert_eq!(fmu.step(t1, dt), ERROR, "{x}");
        let log = fmu.last_log();
        assert!(
            log.contains("wheel_x_m[1] = ")
                && log.contains(want)
                && log.contains("must move forward by 0 to 2e-2 m"),
            "{log}"
        );
    }
    assert_eq!(fmu.set(Var::WheelX, &[x1]), OK);
    assert_eq!(fmu.set(Var::WheelX, &[1e6]), ERROR);
    assert!(
        fmu.last_log()
            .contains("wheel_x_m[1] = 1000000 m: must be in [0, 180]"),
        "{}",
        fmu.last_log()
    );
    // A wrong value count.
    let vr = Var::WheelX.vr3();
    let two = [1.0, 2.0];
    assert_eq!(
        unsafe { fmi3::fmi3SetFloat64(fmu.inst, &vr, 1, two.as_ptr(), 2) },
        ERROR
    );
    assert!(fmu.last_log().contains("nValues = 2"), "{}", fmu.last_log());
    // Bad step sizes and times.
    assert_eq!(fmu.step(dt, 1.5 * dt), ERROR);
    assert!(
        fmu.last_log().contains("communicationStepSize"),
        "{}",
        fmu.last_log()
    );
    assert_eq!(fmu.step(0.0, dt), ERROR);
    assert!(
        fmu.last_log().contains("currentCommunicationPoint = 0"),
        "{}",
        fmu.last_log()
    );
    assert_eq!(fmu.step(dt, -dt), ERROR);
    // Functions this FMU does not support say so.
    assert_eq!(unsafe { fmi3::fmi3EnterEventMode(fmu.inst) }, ERROR);
    assert!(
        fmu.last_log().contains("not supported"),
        "{}",
        fmu.last_log()
    );
    let ivr = 0u32;
    let mut iv = 0i32;
    assert_eq!(
        unsafe { fmi3::fmi3GetInt32(fmu.inst, &ivr, 1, &mut iv, 1) },
        ERROR
    );
    assert_eq!(
        unsafe { fmi3::fmi3GetInt32(fmu.inst, &ivr, 0, &mut iv, 0) },
        OK
    );
    // Nothing changed: same outputs, same state bytes.
    let after: Vec<Vec<f64>> = [
        Var::ContactForce,
        Var::RailDisp,
        Var::WFree,
        Var::Compliance,
        Var::ProbeRailDisp,
    ]
    .iter()
    .map(|&v| fmu.get(v, 1))
    .collect();
    assert_eq!(before, after);
    let now = fmu.get_state();
    let ser = |st: *mut c_void| {
        let mut n = 0usize;
        assert_eq!(
            unsafe { fmi3::fmi3SerializedFMUStateSize(fmu.inst, st, &mut n) },
            OK
        );
        let mut b = vec![0u8; n];
        assert_eq!(
            unsafe { fmi3::fmi3SerializeFMUState(fmu.inst, st, b.as_mut_ptr(), n) },
            OK
        );
        b
    };
    assert_eq!(ser(saved), ser(now));
    fmu.free_state(saved);
    fmu.free_state(now);
    // Null pointers do not crash.
    assert_eq!(
        unsafe { fmi3::fmi3GetFloat64(std::ptr::null_mut(), &vr, 1, std::ptr::null_mut(), 1) },
        ERROR
    );
    assert_eq!(
        unsafe { fmi3::fmi3GetFloat64(fmu.inst, &vr, 1, std::ptr::null_mut(), 1) },
        ERROR
    );
}

#[test]
fn fmu_states_round_trip_bit_for_bit_in_memory_and_serialized() {
    let s = short(|_| {});
    let dir = work_dir("states");
    let o = Options {
        n_wheels: 1,
        coupling: Coupling::Force,
        fmi_version: 3,
    };
    let (res, token) = unpack(&s, &o, &dir);
    let fmu = Fmu3::new(&res, &token);
    fmu.init();
    let dt = s.solver.dt_s;
    let x0 = fmu.get(Var::WheelX, 1)[0];
    let load = fmu.get(Var::Input, 1)[0];
    let run = |from: usize, n: usize| -> Vec<f64> {
        let mut out = Vec::new();
        for k in from..from + n {
            let t = k as f64 * dt;
            assert_eq!(fmu.set(Var::WheelX, &[x0 + 83.3 * (t + dt)]), OK);
            // A force that varies, so that the rail moves.
            assert_eq!(
                fmu.set(Var::Input, &[load * (1.0 + 0.5 * (k as f64 * 0.3).sin())]),
                OK
            );
            assert_eq!(fmu.step(t, dt), OK, "{}", fmu.last_log());
            out.extend(fmu.get(Var::RailDisp, 1));
            out.extend(fmu.get(Var::ProbeRailAcc, 1));
        }
        out
    };
    run(0, 10);
    let saved = fmu.get_state();
    let first = run(10, 20);
    fmu.set_state(saved);
    assert_eq!(
        common::bits(&run(10, 20)),
        common::bits(&first),
        "in-memory state"
    );
    // Serialized and deserialized.
    let mut n = 0usize;
    assert_eq!(
        unsafe { fmi3::fmi3SerializedFMUStateSize(fmu.inst, saved, &mut n) },
        OK
    );
    let mut bytes = vec![0u8; n];
    assert_eq!(
        unsafe { fmi3::fmi3SerializeFMUState(fmu.inst, saved, bytes.as_mut_ptr(), n) },
        OK
    );
    let mut restored = std::ptr::null_mut();
    assert_eq!(
        unsafe { fmi3::fmi3DeserializeFMUState(fmu.inst, bytes.as_ptr(), n, &mut restored) },
        OK
    );
    fmu.set_state(restored);
    assert_eq!(
        common::bits(&run(10, 20)),
        common::bits(&first),
        "serialized state"
    );
    // A corrupted state is refused.
    let mut bad = std::ptr::null_mut();
    assert_eq!(
        unsafe { fmi3::fmi3DeserializeFMUState(fmu.inst, bytes.as_ptr(), n / 2, &mut bad) },
        ERROR
    );
    assert!(bad.is_null());
    // A state with one flipped bit (in its content, past the 20-byte header) fails its
    // checksum; every refusal leaves no state behind.
    for i in [20, n / 3, n / 2, n - 1] {
        let mut b = bytes.clone();
        b[i] ^= 0x04;
        let mut bad = std::ptr::null_mut();
        assert_eq!(
            unsafe { fmi3::fmi3DeserializeFMUState(fmu.inst, b.as_ptr(), n, &mut bad) },
            ERROR,
            "flipped byte {i}"
        );
        assert!(bad.is_null());
    }
    fmu.free_state(saved);
    fmu.free_state(restored);
    // Communication steps of several internal steps: the same as single steps for inputs
    // that are linear in time (positions at constant speed, a constant force).
    let two = Fmu3::new(&res, &token);
    two.init();
    let one = Fmu3::new(&res, &token);
    one.init();
    for k in 0..10 {
        let t = k as f64 * dt;
        assert_eq!(one.set(Var::WheelX, &[x0 + 83.3 * (t + dt)]), OK);
        assert_eq!(one.step(t, dt), OK);
    }
    assert_eq!(two.set(Var::WheelX, &[x0 + 83.3 * 10.0 * dt]), OK);
    assert_eq!(two.step(0.0, 10.0 * dt), OK, "{}", two.last_log());
    let (a, b) = (one.get(Var::RailDisp, 1)[0], two.get(Var::RailDisp, 1)[0]);
    assert!((a - b).abs() <= 1e-12 * a.abs(), "{a} vs {b}");
}

/// An FMI 2.0 logger that reads the fixed arguments only (as FMPy's does): the FMU escapes
/// the percent signs of its messages, so the format is the text itself.
unsafe extern "C" fn log2(
    env: *mut c_void,
    _name: *const c_char,
    status: c_int,
    _cat: *const c_char,
    msg: *const c_char,
) {
    unsafe { log3(env, status, std::ptr::null(), msg) };
}

fn log2_variadic() -> fmi2::CallbackLogger {
    type Fixed =
        unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);
    // SAFETY: in the C calling convention of this platform a callee that declares only the
    // fixed parameters reads them from the same places as a variadic one (what importers
    // written with ctypes rely on); Rust cannot define a variadic function.
    unsafe { std::mem::transmute::<Fixed, fmi2::CallbackLogger>(log2) }
}

#[test]
fn fmi2_indexed_scalars_agree_with_fmi3_arrays() {
    let s = short(|s| s.vehicle.kind = railtrack::scenario::model::VehicleKind::HalfCar);
    let dt = s.solver.dt_s;
    let steps = 30;
    let outputs = |version: u32| -> Vec<f64> {
        let dir = work_dir(&format!("v{version}"));
        let o = Options {
            n_wheels: 2,
            coupling: Coupling::Force,
            fmi_version: version,
        };
        let (res, token) = unpack(&s, &o, &dir);
        let layout = railtrack::ffi::fmi::Layout::new(2, s.cosim_probes_x_m().len());
        if version == 3 {
            let f = Fmu3::new(&res, &token);
            f.init();
            let x0 = f.get(Var::WheelX, 2);
            for k in 0..steps {
                let t = k as f64 * dt;
                let x: Vec<f64> = x0.iter().map(|x| x + 50.0 * (t + dt)).collect();
                assert_eq!(f.set(Var::WheelX, &x), OK);
                assert_eq!(f.set(Var::Input, &[9e4, 1.1e5]), OK);
                assert_eq!(f.step(t, dt), OK);
            }
            let mut v = f.get(Var::RailDisp, 2);
            v.extend(f.get(Var::Compliance, 4));
            v
        } else {
            let log: Box<Log> = Box::default();
            let env = std::ptr::from_ref::<Log>(&log).cast_mut().cast();
            let cb = fmi2::CallbackFunctions {
                logger: Some(log2_variadic()),
                allocate_memory: std::ptr::null(),
                free_memory: std::ptr::null(),
                step_finished: std::ptr::null(),
                component_environment: env,
            };
            let (n, g) = (CString::new("t2").unwrap(), CString::new(token).unwrap());
            // A percent-encoded file URI, as importers pass it.
            let uri = CString::new(format!(
                "file://{}",
                res.display().to_string().replace('-', "%2D")
            ))
            .unwrap();
            let c = unsafe {
                fmi2::fmi2Instantiate(n.as_ptr(), 1, g.as_ptr(), uri.as_ptr(), &cb, 0, 0)
            };
            assert!(!c.is_null(), "{:?}", log.lock().unwrap());
            unsafe {
                assert_eq!(fmi2::fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
                assert_eq!(fmi2::fmi2EnterInitializationMode(c), OK);
                assert_eq!(fmi2::fmi2ExitInitializationMode(c), OK);
            }
            let vr = |v: Var, e: usize| layout.vr2(v, e);
            let get = |vrs: &[u32]| {
                let mut out = vec![0.0; vrs.len()];
                assert_eq!(
                    unsafe { fmi2::fmi2GetReal(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) },
                    OK
                );
                out
            };
            let x0 = get(&[vr(Var::WheelX, 0), vr(Var::WheelX, 1)]);
            for k in 0..steps {
                let t = k as f64 * dt;
                let vals = [x0[0] + 50.0 * (t + dt), x0[1] + 50.0 * (t + dt), 9e4, 1.1e5];
                let vrs = [
                    vr(Var::WheelX, 0),
                    vr(Var::WheelX, 1),
                    vr(Var::Input, 0),
                    vr(Var::Input, 1),
                ];
                assert_eq!(
                    unsafe { fmi2::fmi2SetReal(c, vrs.as_ptr(), 4, vals.as_ptr()) },
                    OK
                );
                assert_eq!(unsafe { fmi2::fmi2DoStep(c, t, dt, 1) }, OK);
            }
            // A bad value is refused with the scalar's name.
            let bad = [f64::INFINITY];
            let vrs = [vr(Var::Input, 1)];
            assert_eq!(
                unsafe { fmi2::fmi2SetReal(c, vrs.as_ptr(), 1, bad.as_ptr()) },
                ERROR
            );
            assert!(log
                .lock()
                .unwrap()
                .last()
                .unwrap()
                .contains("wheel_force_n[2] = inf"));
            let mut v = get(&[vr(Var::RailDisp, 0), vr(Var::RailDisp, 1)]);
            v.extend(get(&(0..4)
                .map(|e| vr(Var::Compliance, e))
                .collect::<Vec<_>>()));
            unsafe {
                fmi2::fmi2Terminate(c);
                fmi2::fmi2FreeInstance(c);
            }
            v
        }
    };
    let (a, b) = (outputs(3), outputs(2));
    assert_eq!(a, b);
    assert!(a[0] > 0.0 && a[2] > 0.0);
}

/// Every function of `fmi3FunctionTypes.h` and `fmi2FunctionTypes.h`.
const FMI3_FUNCTIONS: &[&str] = &[
    "fmi3ActivateModelPartition",
    "fmi3CompletedIntegratorStep",
    "fmi3DeserializeFMUState",
    "fmi3DoStep",
    "fmi3EnterConfigurationMode",
    "fmi3EnterContinuousTimeMode",
    "fmi3EnterEventMode",
    "fmi3EnterInitializationMode",
    "fmi3EnterStepMode",
    "fmi3EvaluateDiscreteStates",
    "fmi3ExitConfigurationMode",
    "fmi3ExitInitializationMode",
    "fmi3FreeFMUState",
    "fmi3FreeInstance",
    "fmi3GetAdjointDerivative",
    "fmi3GetBinary",
    "fmi3GetBoolean",
    "fmi3GetClock",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetContinuousStates",
    "fmi3GetDirectionalDerivative",
    "fmi3GetEventIndicators",
    "fmi3GetFMUState",
    "fmi3GetFloat32",
    "fmi3GetFloat64",
    "fmi3GetInt16",
    "fmi3GetInt32",
    "fmi3GetInt64",
    "fmi3GetInt8",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfVariableDependencies",
    "fmi3GetOutputDerivatives",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3GetString",
    "fmi3GetUInt16",
    "fmi3GetUInt32",
    "fmi3GetUInt64",
    "fmi3GetUInt8",
    "fmi3GetVariableDependencies",
    "fmi3GetVersion",
    "fmi3InstantiateCoSimulation",
    "fmi3InstantiateModelExchange",
    "fmi3InstantiateScheduledExecution",
    "fmi3Reset",
    "fmi3SerializeFMUState",
    "fmi3SerializedFMUStateSize",
    "fmi3SetBinary",
    "fmi3SetBoolean",
    "fmi3SetClock",
    "fmi3SetContinuousStates",
    "fmi3SetDebugLogging",
    "fmi3SetFMUState",
    "fmi3SetFloat32",
    "fmi3SetFloat64",
    "fmi3SetInt16",
    "fmi3SetInt32",
    "fmi3SetInt64",
    "fmi3SetInt8",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
    "fmi3SetString",
    "fmi3SetTime",
    "fmi3SetUInt16",
    "fmi3SetUInt32",
    "fmi3SetUInt64",
    "fmi3SetUInt8",
    "fmi3Terminate",
    "fmi3UpdateDiscreteStates",
];

const FMI2_FUNCTIONS: &[&str] = &[
    "fmi2CancelStep",
    "fmi2CompletedIntegratorStep",
    "fmi2DeSerializeFMUstate",
    "fmi2DoStep",
    "fmi2EnterContinuousTimeMode",
    "fmi2EnterEventMode",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2FreeFMUstate",
    "fmi2FreeInstance",
    "fmi2GetBooleanStatus",
    "fmi2GetBoolean",
    "fmi2GetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetDirectionalDerivative",
    "fmi2GetEventIndicators",
    "fmi2GetFMUstate",
    "fmi2GetIntegerStatus",
    "fmi2GetInteger",
    "fmi2GetNominalsOfContinuousStates",
    "fmi2GetRealOutputDerivatives",
    "fmi2GetRealStatus",
    "fmi2GetReal",
    "fmi2GetStatus",
    "fmi2GetStringStatus",
    "fmi2GetString",
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2Instantiate",
    "fmi2NewDiscreteStates",
    "fmi2Reset",
    "fmi2SerializeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SetBoolean",
    "fmi2SetContinuousStates",
    "fmi2SetDebugLogging",
    "fmi2SetFMUstate",
    "fmi2SetInteger",
    "fmi2SetRealInputDerivatives",
    "fmi2SetReal",
    "fmi2SetString",
    "fmi2SetTime",
    "fmi2SetupExperiment",
    "fmi2Terminate",
];

/// `librailtrack.so` of this build.
fn library() -> PathBuf {
    common::library_dir().join("librailtrack.so")
}

#[test]
fn the_shared_library_exports_every_function_of_both_standards() {
    let lib = CString::new(library().display().to_string()).unwrap();
    let h = unsafe { libc::dlopen(lib.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL) };
    assert!(!h.is_null(), "dlopen {}", library().display());
    let missing: Vec<&str> = FMI3_FUNCTIONS
        .iter()
        .chain(FMI2_FUNCTIONS)
        .copied()
        .filter(|f| {
            let name = CString::new(*f).unwrap();
            unsafe { libc::dlsym(h, name.as_ptr()) }.is_null()
        })
        .collect();
    assert!(missing.is_empty(), "not exported: {missing:?}");
    assert_eq!(FMI3_FUNCTIONS.len(), 75);
    assert_eq!(FMI2_FUNCTIONS.len(), 44);
    unsafe { libc::dlclose(h) };
}

fn fmpy_available() -> bool {
    Command::new("python3")
        .args(["-c", "import fmpy"])
        .stderr(std::process::Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

fn railtrack(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_railtrack"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "railtrack {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn python(args: &[&str]) -> String {
    let out = Command::new("python3").args(args).output().unwrap();
    assert!(
        out.status.success(),
        "python3 {args:?}:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn fmpy_validates_simulates_and_couples_the_fmu() {
    if !fmpy_available() {
        assert!(
            std::env::var_os("RAILTRACK_REQUIRE_FMPY").is_none(),
            "RAILTRACK_REQUIRE_FMPY is set, but python3 cannot import fmpy (pip install fmpy==0.3.32)"
        );
        eprintln!(
            "SKIPPED fmpy_validates_simulates_and_couples_the_fmu: python3 cannot import fmpy \
             (pip install fmpy==0.3.32 to run it)"
        );
        return;
    }
    let dir = work_dir("fmpy");
    let lib = library().display().to_string();
    let sets = [
        "--set",
        "run.speeds_kmh=[300]",
        "--set",
        "run.start_x_m=88",
        "--set",
        "solver.duration_s=0.03",
    ];
    let refdir = dir.join("ref");
    let mut args = vec!["run", "--no-plots", "--out", refdir.to_str().unwrap()];
    args.extend(sets);
    railtrack(&args);
    let reference = refdir.join("300kmh/history.csv");
    for (version, coupling) in [
        ("3", "displacement"),
        ("2", "displacement"),
        ("3", "force"),
        ("2", "force"),
    ] {
        let fmu = dir.join(format!("track{version}{coupling}.fmu"));
        let fmu_s = fmu.to_str().unwrap();
        let mut args = vec![
            "fmu",
            "--out",
            fmu_s,
            "--fmi-version",
            version,
            "--coupling",
            coupling,
            "--library",
            &lib,
        ];
        args.extend(sets);
        railtrack(&args);
        let problems = python(&[
            "-c",
            "import sys; from fmpy.validation import validate_fmu; p = validate_fmu(sys.argv[1]); \
             print(p); sys.exit(1 if p else 0)",
            fmu_s,
        ]);
        assert!(problems.trim() == "[]", "{problems}");
        // The command line of FMPy, where its script is on PATH.
        if let Ok(o) = Command::new("fmpy").args(["validate", fmu_s]).output() {
            let text = String::from_utf8_lossy(&o.stdout);
            assert!(
                o.status.success() && text.contains("No problems found"),
                "fmpy validate: {text}"
            );
        }
        let sim = python(&[
            "-c",
            "import sys, fmpy; r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.002); \
             print(len(r), r['contact_force_n' if 'contact_force_n' in r.dtype.names else 'contact_force_n[1]'][-1])",
            fmu_s,
        ]);
        let mut it = sim.split_whitespace();
        let rows: usize = it.next().unwrap().parse().unwrap();
        let force: f64 = it
            .next()
            .unwrap()
            .trim_matches(|c| c == '[' || c == ']')
            .parse()
            .unwrap();
        assert_eq!(rows, 21, "{sim}");
        // The wheel rolls on at wheel_speed_m_s: in force coupling it carries its static load
        // (84.2 kN); held at its equilibrium height it feels the rail's sleeper ripple only.
        let load = Scenario::paper2016().vehicle.static_wheel_load_n();
        let tol = if coupling == "force" { 1e-6 } else { 0.05 };
        assert!((force - load).abs() <= tol * load, "{sim}");
        if coupling == "displacement" {
            let master = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/fmi/master.py");
            let out = python(&[
                master,
                fmu_s,
                "--reference",
                reference.to_str().unwrap(),
                "--max-error",
                "1e-6",
            ]);
            eprintln!("FMI {version}:\n{out}");
            assert!(
                out.contains("explicit") && out.contains("iterated"),
                "{out}"
            );
        }
    }
    // A 3-D track's FMU, both standards: valid with its lateral variables, and it simulates.
    for version in ["3", "2"] {
        let fmu = dir.join(format!("track{version}_3d.fmu"));
        let fmu_s = fmu.to_str().unwrap();
        railtrack(&[
            "fmu",
            "--out",
            fmu_s,
            "--fmi-version",
            version,
            "--coupling",
            "force",
            "--library",
            &lib,
            "--set",
            "track.model=3d",
            "--set",
            "track.rails=2",
        ]);
        let out = python(&[
            "-c",
            "import sys, fmpy; from fmpy.validation import validate_fmu; \
             p = validate_fmu(sys.argv[1]); \
             md = fmpy.read_model_description(sys.argv[1]); \
             names = sorted({v.name.split('[')[0] for v in md.modelVariables}); \
             r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.002); \
             print(p, len(r), ' '.join(names))",
            fmu_s,
        ]);
        assert!(out.starts_with("[] 21 "), "FMI {version}, 3-D: {out}");
        for name in [
            "wheel_lateral_force_n",
            "contact_offset_m",
            "rail_lat_disp_m",
            "rail_roll_rad",
        ] {
            assert!(out.split_whitespace().any(|w| w == name), "{name}: {out}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn wheel_rails_are_a_parameter_of_a_two_rail_fmu() {
    let s = short(|s| s.track.rails = 2);
    let dir = work_dir("rails");
    let o = Options {
        n_wheels: 2,
        coupling: Coupling::Force,
        fmi_version: 3,
    };
    let (res, token) = unpack(&s, &o, &dir);
    let rail_disp = |rails: Option<[f64; 2]>| {
        let f = Fmu3::new(&res, &token);
        assert_eq!(
            f.get(Var::Rail, 2),
            vec![0.0, 1.0],
            "the default: a wheelset"
        );
        assert_eq!(f.set(Var::StartX, &[90.0, 90.0]), OK);
        assert_eq!(f.set(Var::StaticLoad, &[8e4, 8e4]), OK);
        if let Some(r) = rails {
            assert_eq!(f.set(Var::Rail, &r), OK, "{}", f.last_log());
        }
        assert_eq!(f.set(Var::Rail, &[0.0, 2.0]), ERROR);
        assert!(
            f.last_log()
                .contains("wheel_rail[2] = 2: must be 0 (left) or 1 (right)"),
            "{}",
            f.last_log()
        );
        f.init();
        f.get(Var::RailDisp, 2)
    };
    // A wheelset loads both rails alike; two wheels on rail 0 at the same place load it twice.
    let pair = rail_disp(None);
    let same = rail_disp(Some([0.0, 0.0]));
    assert!((pair[0] - pair[1]).abs() <= 1e-15 * pair[0].abs());
    assert!(same[0] > 1.9 * pair[0], "{same:?} vs {pair:?}");
    // A one-rail FMU has rail 0 only.
    let one = short(|_| {});
    let dir1 = work_dir("rails1");
    let (res1, token1) = unpack(&one, &Options { n_wheels: 1, ..o }, &dir1);
    let f = Fmu3::new(&res1, &token1);
    assert_eq!(f.set(Var::Rail, &[1.0]), ERROR);
    assert!(
        f.last_log().contains("this track has one rail"),
        "{}",
        f.last_log()
    );
}

/// The entries of a stored (uncompressed) zip: name and data (what `zip_stored` writes).
fn stored_entries(zip: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i + 30 <= zip.len() && zip[i..i + 4] == [0x50, 0x4b, 0x03, 0x04] {
        let u16_at = |k: usize| usize::from(u16::from_le_bytes([zip[k], zip[k + 1]]));
        let size = u32::from_le_bytes(zip[i + 18..i + 22].try_into().unwrap()) as usize;
        let (name_len, extra) = (u16_at(i + 26), u16_at(i + 28));
        let name = String::from_utf8_lossy(&zip[i + 30..i + 30 + name_len]).into_owned();
        let start = i + 30 + name_len + extra;
        out.push((name, zip[start..start + size].to_vec()));
        i = start + size;
    }
    out
}

/// The section names of an ELF64 little-endian file.
fn elf_section_names(elf: &[u8]) -> Vec<String> {
    let u16_at = |k: usize| usize::from(u16::from_le_bytes([elf[k], elf[k + 1]]));
    let u32_at = |k: usize| u32::from_le_bytes(elf[k..k + 4].try_into().unwrap()) as usize;
    let u64_at = |k: usize| u64::from_le_bytes(elf[k..k + 8].try_into().unwrap()) as usize;
    assert_eq!(&elf[..4], b"\x7fELF");
    let (shoff, shentsize, shnum, shstrndx) =
        (u64_at(0x28), u16_at(0x3a), u16_at(0x3c), u16_at(0x3e));
    let strtab = u64_at(shoff + shstrndx * shentsize + 0x18);
    (0..shnum)
        .map(|i| {
            let name = strtab + u32_at(shoff + i * shentsize);
            let end = elf[name..].iter().position(|&b| b == 0).unwrap();
            String::from_utf8_lossy(&elf[name..name + end]).into_owned()
        })
        .collect()
}

/// `railtrack fmu --wheels 4` on the default scenario (start 6 m: four axles 2.5 m apart would
/// reach −1.5 m) places every wheel on the track, and the FMU ships a library without debug
/// information, at most 10 MB (34 MB with it).
#[test]
fn the_fmu_places_its_wheels_on_the_track_and_ships_a_stripped_library() {
    let dir = work_dir("wheels4");
    let fmu = dir.join("four.fmu");
    railtrack(&["fmu", "--wheels", "4", "--out", fmu.to_str().unwrap()]);
    let zip = std::fs::read(&fmu).unwrap();
    let entries = stored_entries(&zip);
    let xml = entries
        .iter()
        .find(|(n, _)| n == "modelDescription.xml")
        .map(|(_, d)| String::from_utf8_lossy(d).into_owned())
        .expect("modelDescription.xml");
    let line = xml
        .lines()
        .find(|l| l.contains("name=\"wheel_start_x_m\""))
        .expect("wheel_start_x_m");
    let start = line.split("start=\"").nth(1).unwrap();
    let xs: Vec<f64> = start[..start.find('"').unwrap()]
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(xs, [7.5, 5.0, 2.5, 0.0], "{line}");
    let (name, lib) = entries
        .iter()
        .find(|(n, _)| n.starts_with("binaries/"))
        .expect("a binary");
    eprintln!("{name}: {} bytes; FMU {} bytes", lib.len(), zip.len());
    assert!(lib.len() <= 10_000_000, "{name}: {} bytes", lib.len());
    let debug: Vec<String> = elf_section_names(lib)
        .into_iter()
        .filter(|s| s.starts_with(".debug"))
        .collect();
    assert!(debug.is_empty(), "{name} carries debug sections {debug:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The 3-D track as an FMU: `wheel_lateral_force_n` and `contact_offset_m` in, `rail_lat_disp_m`
/// and `rail_roll_rad` out; each step equals the typed step of this process with the same
/// inputs bit for bit (the FMU is an adapter of it), and a vertical FMU has none of the four.
#[test]
fn a_3d_fmu_carries_the_lateral_forces_and_answers_the_rails_lateral_motion() {
    use railtrack::track::{Coupling as TC, SessionSetup, StepInput, TrackSession};
    use railtrack::track::{WheelSetup, WheelStep};
    let s = Scenario::paper2016_with(|s| {
        s.track.model = railtrack::scenario::model::TrackModel::ThreeD;
        s.track.rails = 2;
        s.track.length_m = 80.0;
        s.run.start_x_m = 30.0;
        s.run.probe_x_m = 35.0;
    })
    .unwrap();
    let o = Options {
        n_wheels: 2,
        coupling: Coupling::Force,
        fmi_version: 3,
    };
    let dir = work_dir("lateral");
    let (res, token) = unpack(&s, &o, &dir);
    let xml = std::fs::read_to_string(dir.join("modelDescription.xml")).unwrap();
    for name in [
        "wheel_lateral_force_n",
        "contact_offset_m",
        "rail_lat_disp_m",
        "rail_roll_rad",
    ] {
        assert!(xml.contains(&format!("name=\"{name}\"")), "{name}");
    }
    let vertical_dir = work_dir("vertical-names");
    unpack(&short(|_| {}), &o, &vertical_dir);
    let vertical = std::fs::read_to_string(vertical_dir.join("modelDescription.xml")).unwrap();
    assert!(!vertical.contains("rail_roll_rad") && !vertical.contains("wheel_lateral_force_n"));

    let f = Fmu3::new(&res, &token);
    let (y0, e) = ([1.5e4, -4e3], [0.01, -0.02]);
    assert_eq!(f.set(Var::LateralForce, &y0), OK);
    assert_eq!(f.set(Var::ContactOffset, &e), OK);
    // Off the running surface: refused by name.
    assert_eq!(f.set(Var::ContactOffset, &[0.01, 0.07]), ERROR);
    assert!(
        f.last_log().contains("contact_offset_m[2] = 0.07 m"),
        "{}",
        f.last_log()
    );
    f.init();
    let x0 = f.get(Var::WheelX, 2);
    let loads = f.get(Var::StaticLoad, 2);
    // The reference: the typed step with the FMU's inputs.
    let mut t = TrackSession::new(&s, 2).unwrap();
    let wheels: Vec<WheelSetup> = (0..2)
        .map(|j| WheelSetup {
            x_m: x0[j],
            static_load_n: loads[j],
            radius_m: s.vehicle.wheel_radius_m,
            rail: j as u8,
            lateral_force_n: y0[j],
            contact_offset_m: e[j],
        })
        .collect();
    let start = t
        .start(&SessionSetup {
            wheels: &wheels,
            coupling: TC::Force,
            law: Some(ContactLaw::from_params(&s.contact)),
            next_x_m: None,
        })
        .unwrap();
    let lateral = |o: &railtrack::track::StepOutput| -> Vec<f64> {
        o.wheels
            .iter()
            .flat_map(|w| [w.rail_disp_m, w.rail_lat_disp_m, w.rail_roll_rad])
            .collect()
    };
    // The typed step with the FMU's inputs, and the values the FMU answers.
    let typed_step = |t: &mut TrackSession, steps: &[WheelStep]| -> Vec<f64> {
        lateral(
            t.step(&StepInput {
                wheels: steps,
                tentative: false,
                prepare_next: false,
            })
            .unwrap(),
        )
    };
    let fmu = |f: &Fmu3| -> Vec<f64> {
        let (w, v, r) = (
            f.get(Var::RailDisp, 2),
            f.get(Var::RailLatDisp, 2),
            f.get(Var::RailRoll, 2),
        );
        (0..2).flat_map(|j| [w[j], v[j], r[j]]).collect()
    };
    assert_eq!(fmu(&f), lateral(start), "initialization");
    assert!(f.get(Var::RailRoll, 2)[0] > 0.0);
    let (dt, theta) = (
        s.solver.dt_s,
        s.solver.integrator().coefficients(s.solver.dt_s),
    );
    let mut x = x0.clone();
    let (mut q_prev, mut y_prev) = ([0.0; 2], y0);
    for k in 0..20 {
        let tk = k as f64 * dt;
        let w = (0.3 * k as f64).sin();
        let x1: Vec<f64> = x.iter().map(|x| x + 0.005).collect();
        let q = [loads[0] + 2e3 * w, loads[1] - 1e3 * w];
        let y = [y0[0] + 3e3 * w, y0[1] + 1e3 * w];
        (q_prev, y_prev) = (q, y);
        assert_eq!(f.set(Var::WheelX, &x1), OK);
        assert_eq!(f.set(Var::Input, &q), OK);
        assert_eq!(f.set(Var::LateralForce, &y), OK);
        assert_eq!(f.step(tk, dt), OK, "{}", f.last_log());
        let steps: Vec<WheelStep> = (0..2)
            .map(|j| WheelStep {
                x_m: x[j] + theta.collocation * (x1[j] - x[j]),
                x_end_m: x[j] + (x1[j] - x[j]),
                force_n: q[j],
                lateral_force_n: y[j],
                contact_offset_m: e[j],
                ..WheelStep::default()
            })
            .collect();
        assert_eq!(fmu(&f), typed_step(&mut t, &steps), "step {k}");
        x = x1;
    }
    // h = 2 Δt: the first internal step takes every input halfway from the previous
    // communication point's value, the second the values set (the lateral ones exactly).
    let x1: Vec<f64> = x.iter().map(|x| x + 0.01).collect();
    let (q, y, e1) = (
        [loads[0] + 5e3, loads[1] - 2e3],
        [y0[0] - 6e3, y0[1] + 4e3],
        [0.015, -0.01],
    );
    assert_eq!(f.set(Var::WheelX, &x1), OK);
    assert_eq!(f.set(Var::Input, &q), OK);
    assert_eq!(f.set(Var::LateralForce, &y), OK);
    assert_eq!(f.set(Var::ContactOffset, &e1), OK);
    assert_eq!(f.step(20.0 * dt, 2.0 * dt), OK, "{}", f.last_log());
    let mut last = Vec::new();
    for i in 0..2 {
        let (s_c, s_e) = ((i as f64 + theta.collocation) / 2.0, (i + 1) as f64 / 2.0);
        // The inputs halfway, then the values set.
        let input = |a: f64, b: f64| if i == 1 { b } else { a + 0.5 * (b - a) };
        let steps: Vec<WheelStep> = (0..2)
            .map(|j| WheelStep {
                x_m: x[j] + s_c * (x1[j] - x[j]),
                x_end_m: x[j] + s_e * (x1[j] - x[j]),
                force_n: input(q_prev[j], q[j]),
                lateral_force_n: input(y_prev[j], y[j]),
                contact_offset_m: input(e[j], e1[j]),
                ..WheelStep::default()
            })
            .collect();
        last = typed_step(&mut t, &steps);
    }
    assert_eq!(fmu(&f), last, "a communication step of two internal steps");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&vertical_dir);
}

/// A probe over a bridge deck: the FMU's `probe_structure_disp_m` and `probe_structure_vel_m_s`
/// are the deck's motion of the in-process session driven alike (one wheel of 100 kN in force
/// coupling rolling onto the span of `scenarios/bridge_20m.toml`), and a probe on the
/// embankment reads the ground (zero). A track without a deck has neither variable.
#[test]
fn a_probe_over_a_bridge_deck_reports_the_deck_as_outputs() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/bridge_20m.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let sets: Vec<String> = [
        "vehicle.kind=\"half-car\"",
        "vehicle.preset=\"zhai-passenger-coach\"",
        "vehicle.axle_offsets_m=[]",
        "vehicle.axle_loads_n=[]",
        "run.start_x_m=50.0",
        "cosim.probes_x_m=[40.2, 10.0]",
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect();
    let s = Scenario::from_toml_layers(Some(&text), "bridge_20m.toml", &sets).unwrap();
    let (dt, x0, p, v) = (s.solver.dt_s, 31.0, 1.0e5, 50.0);
    let o = Options {
        n_wheels: 1,
        coupling: Coupling::Force,
        fmi_version: 3,
    };
    let dir = work_dir("bridge");
    let (res, token) = unpack(&s, &o, &dir);
    let md = std::fs::read_to_string(dir.join("modelDescription.xml")).unwrap();
    for name in ["probe_structure_disp_m", "probe_structure_vel_m_s"] {
        assert!(
            md.contains(&format!("name=\"{name}\"")),
            "{name} in the model description"
        );
    }
    let f = Fmu3::new(&res, &token);
    assert_eq!(f.set(Var::StartX, &[x0]), OK);
    assert_eq!(f.set(Var::StaticLoad, &[p]), OK);
    f.init();
    let mut h = railtrack::ffi::TrackHandle::embedded(&s).unwrap();
    h.start(Coupling::Force, dt, &[x0], &[p], 0.46, None)
        .unwrap();
    let theta = f.get(Var::Theta, 1)[0];
    let mut worst = 0.0_f64;
    for k in 0..100 {
        let (xa, xb) = (x0 + v * dt * k as f64, x0 + v * dt * (k + 1) as f64);
        assert_eq!(f.set(Var::WheelX, &[xb]), OK);
        assert_eq!(f.set(Var::Input, &[p]), OK);
        assert_eq!(f.step(k as f64 * dt, dt), OK, "{}", f.last_log());
        let out = h
            .step_arrays(&[xa + theta * (xb - xa)], &[xb], &[p], None, None, false)
            .unwrap();
        let (d, vel) = (
            f.get(Var::ProbeStructureDisp, 2),
            f.get(Var::ProbeStructureVel, 2),
        );
        let deck = out.structure_probes[0];
        assert_eq!(
            [d[1], vel[1]],
            [0.0, 0.0],
            "the embankment probe reads the ground"
        );
        worst = worst
            .max((d[0] - deck.disp_m).abs() / deck.disp_m.abs())
            .max((vel[0] - deck.vel_m_s).abs() / deck.disp_m.abs() * dt);
        assert!(
            deck.disp_m > 5e-5,
            "the deck carries the wheel: {:e}",
            deck.disp_m
        );
    }
    assert!(worst <= 1e-12, "{worst:e}");
    // A ballasted track on the ground has no structure variables.
    let layout = railtrack::ffi::fmi::Layout::new(1, 2);
    assert!(!layout.has(Var::ProbeStructureDisp) && !layout.has(Var::ProbeStructureVel));
}

#[test]
fn without_wheel_x_m_the_wheels_roll_at_wheel_speed_m_s_until_the_importer_sets_it() {
    use railtrack::ffi::fmi::{Config, Model};
    let s = short(|_| {});
    let mut m = Model::new(
        &s,
        Config {
            n_wheels: 1,
            coupling: Coupling::Force,
            fmi_version: 3,
            token: "t".into(),
        },
    )
    .unwrap();
    // The default: the scenario's highest speed.
    assert_eq!(m.values(Var::WheelSpeed)[0], 300.0 / 3.6);
    m.set(Var::WheelSpeed, 0, &[50.0]).unwrap();
    assert!(m
        .set(Var::WheelSpeed, 0, &[-1.0])
        .unwrap_err()
        .contains("wheel_speed_m_s"));
    m.enter_initialization(0.0).unwrap();
    m.exit_initialization().unwrap();
    let (x0, dt) = (m.values(Var::WheelX)[0], m.dt_s());
    for k in 0..40 {
        // Communication steps of one and of three internal steps.
        let h = if k % 2 == 0 { dt } else { 3.0 * dt };
        m.do_step(m.time_s(), h).unwrap();
    }
    let t = m.time_s();
    let x = m.values(Var::WheelX)[0];
    assert!(
        (x - (x0 + 50.0 * t)).abs() < 1e-9,
        "{x} vs {}",
        x0 + 50.0 * t
    );
    // The importer drives the wheel from here on: it stays where it is set.
    m.set(Var::WheelX, 0, &[x]).unwrap();
    m.do_step(t, dt).unwrap();
    assert_eq!(m.values(Var::WheelX)[0], x);
}
