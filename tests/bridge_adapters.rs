//! A probe over a bridge deck reports the deck's motion in every adapter exactly as the
//! in-process session does: the server over iceoryx2 (the protocol's structure records), the C
//! library (`railtrack_get_structure`, embedded and client handles), the FMU
//! (`probe_structure_disp_m`, `probe_structure_vel_m_s`) and the Python package (its tests).
//! One wheel of 100 kN in force coupling rolls at 50 m/s from the embankment onto the 20 m span of
//! `scenarios/bridge_20m.toml`, with a probe on the span (at the sleeper at 40.2 m) and one on the embankment.
//!
//! The deck under the midspan probe is checked against the deck of the static analysis at the
//! start (the track on the deck solved by `railtrack::analysis`), the probe on the embankment
//! reads the ground (zero). In force coupling every backend answers the contact law's penetration
//! for the force sent. Unique service names; every wait bounded; the server killed on drop.

mod common;

use std::ffi::CString;
use std::process::Command;

use railtrack::cosim::transport::{TransportConfig, WaitMode};
use railtrack::ffi::capi;
use railtrack::ffi::TrackHandle;
use railtrack::scenario::Scenario;
use railtrack::track::{Coupling, StructureKind, StructureValues};

const SETS: [&str; 9] = [
    "vehicle.kind=\"half-car\"",
    "vehicle.preset=\"zhai-passenger-coach\"",
    "vehicle.axle_offsets_m=[]",
    "vehicle.axle_loads_n=[]",
    "irregularity.wheel_flat.length_m=0.0",
    "run.end=\"duration\"",
    "run.start_x_m=50.0",
    "solver.duration_s=0.1",
    "cosim.probes_x_m=[40.2, 10.0]",
];
const LOAD_N: f64 = 1.0e5;
const X0_M: f64 = 31.0;
const SPEED_M_S: f64 = 50.0;
const STEPS: usize = 120;

fn scenario_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/bridge_20m.toml")
}

fn scenario() -> Scenario {
    let text = std::fs::read_to_string(scenario_path()).unwrap();
    let sets: Vec<String> = SETS.iter().map(|s| (*s).to_string()).collect();
    Scenario::from_toml_layers(Some(&text), "bridge_20m.toml", &sets).unwrap()
}

/// The wheel's position at the end of step `k` (step 0 ends at `X0_M + v Δt`).
fn x_end(k: usize, dt: f64) -> f64 {
    X0_M + SPEED_M_S * dt * (k + 1) as f64
}

/// Every step's structure under both probes, from a handle; every answer's penetration is the
/// contact law's for the force sent, whichever the backend (force coupling has one rule).
fn drive(h: &mut TrackHandle, dt: f64, theta: f64) -> Vec<[StructureValues; 2]> {
    let law = railtrack::contact::ContactLaw::from_params(&scenario().contact);
    let pen = law.penetration(LOAD_N);
    assert!(pen > 0.0);
    let o = h
        .start(Coupling::Force, dt, &[X0_M], &[LOAD_N], 0.46, None)
        .unwrap();
    assert_eq!(o.wheels[0].penetration_m.to_bits(), pen.to_bits());
    let mut out = vec![[o.structure_probes[0], o.structure_probes[1]]];
    for k in 0..STEPS {
        let (x0, x1) = (x_end(k, dt) - SPEED_M_S * dt, x_end(k, dt));
        let xc = x0 + theta * (x1 - x0);
        let o = h
            .step_arrays(&[xc], &[x1], &[LOAD_N], None, None, false)
            .unwrap();
        assert_eq!(o.structure_probes.len(), 2);
        assert_eq!(
            o.wheels[0].penetration_m.to_bits(),
            pen.to_bits(),
            "step {k}: penetration {} m, the law's {pen} m",
            o.wheels[0].penetration_m
        );
        out.push([o.structure_probes[0], o.structure_probes[1]]);
    }
    out
}

fn theta(s: &Scenario) -> f64 {
    s.solver
        .integrator()
        .coefficients(s.solver.dt_s)
        .collocation
}

#[test]
fn the_deck_under_a_probe_is_the_same_in_process_over_iceoryx2_and_through_the_c_library() {
    let s = scenario();
    let (dt, th) = (s.solver.dt_s, theta(&s));
    let mut embedded = TrackHandle::embedded(&s).unwrap();
    let reference = drive(&mut embedded, dt, th);

    // The deck at the start is the static deck under the wheel.
    let st = railtrack::analysis::static_analysis(&s, &[(X0_M, LOAD_N)]).unwrap();
    let node = st
        .rail
        .iter()
        .find(|n| (n.x_m - 40.2).abs() < 1e-9)
        .unwrap();
    let deck_40 = node.bridge_disp_m;
    let [mid, bank] = reference[0];
    assert_eq!(mid.kind, StructureKind::Deck);
    assert_eq!(bank.kind, StructureKind::Ground);
    assert_eq!((bank.disp_m, bank.vel_m_s, bank.acc_m_s2), (0.0, 0.0, 0.0));
    println!(
        "static deck at midspan {:.6e} m (analysis {deck_40:.6e} m)",
        mid.disp_m
    );
    assert!(
        (mid.disp_m - deck_40).abs() <= 1e-9 * deck_40.abs(),
        "{} vs {deck_40}",
        mid.disp_m
    );
    // The wheel reaches midspan: the deck there deflects more, and moves.
    let peak = reference.iter().map(|r| r[0].disp_m).fold(0.0, f64::max);
    assert!(peak > 1.5 * mid.disp_m, "{peak:e} vs {:e}", mid.disp_m);
    assert!(reference.iter().any(|r| r[0].vel_m_s.abs() > 1e-6));

    // The same through a `railtrack serve` child, as a client handle.
    let name = format!("test-{}-bridge-adapters", std::process::id());
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_railtrack"));
    cmd.args(["serve", "--instance", &name]);
    cmd.arg(scenario_path());
    for a in SETS {
        cmd.args(["--set", a]);
    }
    let mut server = common::LoggedChild::spawn(cmd);
    let mut client =
        TrackHandle::client(&name, &TransportConfig::iceoryx2(), WaitMode::Busy, 20.0).unwrap();
    let served = drive(&mut client, dt, th);
    assert_eq!(
        served, reference,
        "the served deck is the in-process deck, bit for bit"
    );

    // The C library's embedded handle on the same scenario text.
    let text = std::fs::read_to_string(scenario_path()).unwrap();
    let toml = Scenario::from_toml_layers(
        Some(&text),
        "bridge_20m.toml",
        &SETS.iter().map(|s| (*s).to_string()).collect::<Vec<_>>(),
    )
    .unwrap()
    .to_toml();
    let c_rows = c_library_rows(&toml, dt, th);
    let last = reference.last().unwrap();
    let expect: Vec<f64> = last.iter().flat_map(StructureValues::row).collect();
    assert_eq!(c_rows, expect);
    let _ = client.shutdown();
    server.kill9();
}

/// The structure rows of the last step through the C functions of an embedded handle.
fn c_library_rows(toml: &str, dt: f64, theta: f64) -> Vec<f64> {
    let text = CString::new(toml).unwrap();
    let mut h: *mut capi::Handle = std::ptr::null_mut();
    unsafe {
        assert_eq!(capi::railtrack_open_embedded(text.as_ptr(), &mut h), 0);
        let (x, p) = ([X0_M], [LOAD_N]);
        let rc = capi::railtrack_start(
            h,
            1,
            2,
            dt,
            x.as_ptr(),
            p.as_ptr(),
            0.46,
            std::ptr::null(),
            std::ptr::null(),
        );
        assert_eq!(rc, 0);
        for k in 0..STEPS {
            let (x0, x1) = (x_end(k, dt) - SPEED_M_S * dt, x_end(k, dt));
            let xc = [x0 + theta * (x1 - x0)];
            let xe = [x1];
            let rc = capi::railtrack_step(
                h,
                0,
                xc.as_ptr(),
                xe.as_ptr(),
                p.as_ptr(),
                std::ptr::null(),
                std::ptr::null(),
                std::ptr::null(),
            );
            assert_eq!(rc, 0);
        }
        let mut rows = vec![0.0; 2 * capi::STRUCTURE_PROBE_COLUMNS];
        let mut n = 0_u32;
        let rc = capi::railtrack_get_structure(h, rows.as_mut_ptr(), 2, &mut n);
        assert_eq!((rc, n), (0, 2));
        // Too few rows: the count is still the probes', the rows that fit are written.
        let mut one = vec![0.0; capi::STRUCTURE_PROBE_COLUMNS];
        let rc = capi::railtrack_get_structure(h, one.as_mut_ptr(), 1, &mut n);
        assert_eq!((rc, n), (0, 2));
        assert_eq!(one[..], rows[..capi::STRUCTURE_PROBE_COLUMNS]);
        capi::railtrack_close(h);
        rows
    }
}

#[test]
fn a_track_without_a_structure_has_no_structure_answers() {
    let s = Scenario::paper2016();
    let mut h = TrackHandle::embedded(&s).unwrap();
    let x = s.run.start_x_m + 1.0;
    let o = h
        .start(Coupling::Force, s.solver.dt_s, &[x], &[LOAD_N], 0.46, None)
        .unwrap();
    assert!(o.structure_probes.is_empty());
    let mut n = 7_u32;
    let text = CString::new("").unwrap();
    let mut c: *mut capi::Handle = std::ptr::null_mut();
    unsafe {
        assert_eq!(capi::railtrack_open_embedded(text.as_ptr(), &mut c), 0);
        let (xs, p) = ([x], [LOAD_N]);
        let rc = capi::railtrack_start(
            c,
            1,
            2,
            s.solver.dt_s,
            xs.as_ptr(),
            p.as_ptr(),
            0.46,
            std::ptr::null(),
            std::ptr::null(),
        );
        assert_eq!(rc, 0);
        let rc = capi::railtrack_get_structure(c, std::ptr::null_mut(), 0, &mut n);
        assert_eq!(rc, capi::RAILTRACK_ERR_UNSUPPORTED);
        assert_eq!(n, 7, "nothing written on a refusal");
        let mut buf = [0_i8; 512];
        let len = capi::railtrack_last_error(buf.as_mut_ptr(), buf.len());
        let msg = std::ffi::CStr::from_ptr(buf.as_ptr()).to_string_lossy();
        assert!(len > 0 && msg.contains("track.bridge"), "{msg}");
        capi::railtrack_close(c);
    }
}
