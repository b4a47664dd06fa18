//! The 3-D track over the co-simulation protocol (lateral sessions, `flags::LATERAL`): the
//! lateral wheelset and a vertical vehicle driven through a server give the in-process run,
//! the wire's lateral answers are the typed step's, and bad lateral requests are refused by
//! name with the state unchanged.
//!
//! References: the in-process run (`railtrack run`, verified against closed forms in
//! `tests/lateral_wheelset.rs` and `tests/lateral_session.rs`). Both sides do the same
//! arithmetic in the same order, so the tolerance of the issue, 1e-9 of the peak, is far above
//! what is seen (0: bit for bit).

mod common;

use std::process::Command;
use std::time::Duration;

use common::scenario;
use railtrack::cosim::protocol::{flags, kind, status, Request, Response};
use railtrack::cosim::transport::ClientLink;
use railtrack::cosim::vehicle_client::{run_vehicle, DirectLink, VehicleRun};
use railtrack::cosim::wire::{handshake_request, read_answer, step_request};
use railtrack::cosim::{Session, WaitMode};
use railtrack::sim::{run_speed, SpeedRun, VehicleCoupling};
use railtrack::track::{
    Coupling, SessionSetup, StepInput, StepOutput, TrackSession, WheelSetup, WheelStep,
};

/// The restrained lateral wheelset on the flexible 3-D track (default data), 0.15 s from a
/// 3 mm offset through the wheel flat, in a 40 m window.
const WHEELSET: &[&str] = &[
    "track.model=3d",
    "track.rails=2",
    "track.length_m=120",
    "track.window_m=40",
    "run.start_x_m=40",
    "run.probe_x_m=45",
    "vehicle.kind=wheelset-lateral",
    "vehicle.wheelset.initial_lateral_m=0.003",
    "solver.duration_s=0.15",
];

/// The 2-DOF vehicle on one rail of the 3-D track (a vertical vehicle: Y = 0, e = 0).
const VERTICAL_ON_3D: &[&str] = &[
    "track.model=3d",
    "track.length_m=60",
    "run.start_x_m=20",
    "run.probe_x_m=25",
    "solver.duration_s=0.05",
];

/// Largest difference of two series, relative to the largest magnitude of the first.
fn worst(reference: &[f64], other: &[f64]) -> f64 {
    assert_eq!(reference.len(), other.len());
    let peak = reference.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let d = reference
        .iter()
        .zip(other)
        .fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
    if peak > 0.0 {
        d / peak
    } else {
        d
    }
}

/// The columns of a run that the lateral co-simulation must reproduce.
fn columns(
    history: &[railtrack::sim::HistoryRow],
    forces: &[f64],
    lateral: &[railtrack::sim::LateralRow],
    lateral_forces: &[f64],
    wheelset: &[[f64; 2]],
) -> Vec<(&'static str, Vec<f64>)> {
    vec![
        ("contact forces", forces.to_vec()),
        (
            "rail_disp_contact_m",
            history.iter().map(|r| r.rail_disp_contact_m).collect(),
        ),
        (
            "rail_acc_probe_m_s2",
            history.iter().map(|r| r.rail_acc_probe_m_s2).collect(),
        ),
        ("lateral forces", lateral_forces.to_vec()),
        (
            "rail_lat_disp_contact_m",
            lateral.iter().map(|r| r.rail_lat_disp_contact_m).collect(),
        ),
        (
            "rail_roll_contact_rad",
            lateral.iter().map(|r| r.rail_roll_contact_rad).collect(),
        ),
        (
            "rail_lat_disp_probe_m",
            lateral.iter().map(|r| r.rail_lat_disp_probe_m).collect(),
        ),
        (
            "rail_lat_acc_probe_m_s2",
            lateral.iter().map(|r| r.rail_lat_acc_probe_m_s2).collect(),
        ),
        (
            "wheelset_lat_disp_m",
            wheelset.iter().map(|w| w[0]).collect(),
        ),
        ("wheelset_yaw_rad", wheelset.iter().map(|w| w[1]).collect()),
    ]
}

fn assert_same(reference: &SpeedRun, run: &VehicleRun, what: &str) {
    assert_eq!(run.history.len(), reference.history.len(), "{what}");
    assert!(!run.lateral.is_empty(), "{what}: no lateral columns");
    let a = columns(
        &reference.history,
        &reference.wheel_forces_n,
        &reference.lateral,
        &reference.lateral_forces_n,
        &reference.wheelset,
    );
    let b = columns(
        &run.history,
        &run.wheel_forces_n,
        &run.lateral,
        &run.lateral_forces_n,
        &run.wheelset,
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        let e = worst(x, y);
        assert!(e <= 1e-9, "{what}: {name} differs by {e:e} of its peak");
    }
}

#[test]
fn the_lateral_wheelset_co_simulated_equals_in_process() {
    let s = scenario(WHEELSET);
    let reference = run_speed(&s, 200.0, &mut |_, _| {}).unwrap();
    // The wheelset moves and loads the rails laterally.
    let y_peak = reference
        .lateral_forces_n
        .iter()
        .fold(0.0_f64, |a, v| a.max(v.abs()));
    assert!(y_peak > 100.0, "lateral force peak {y_peak} N");
    for mode in [VehicleCoupling::Exact, VehicleCoupling::Iterations] {
        let mut link = DirectLink::new(Session::new(&s, 0).unwrap());
        let run = run_vehicle(&mut link, &s, 200.0, mode).unwrap();
        assert_same(&reference, &run, &format!("{mode:?}"));
    }
}

#[test]
fn a_vertical_vehicle_on_the_3d_track_co_simulated_equals_in_process() {
    let s = scenario(VERTICAL_ON_3D);
    let reference = run_speed(&s, 250.0, &mut |_, _| {}).unwrap();
    let mut link = DirectLink::new(Session::new(&s, 0).unwrap());
    let run = run_vehicle(&mut link, &s, 250.0, VehicleCoupling::Exact).unwrap();
    assert_same(&reference, &run, "2-DOF on the 3-D track");
}

fn instance(name: &str) -> String {
    format!("test-{}-{name}", std::process::id())
}

#[test]
fn the_lateral_wheelset_against_a_server_process_equals_in_process() {
    let name = instance("lateral");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_railtrack"));
    cmd.args(["serve", "--instance", &name]);
    for set in WHEELSET {
        cmd.args(["--set", set]);
    }
    let mut server = common::LoggedChild::spawn(cmd);
    let s = scenario(WHEELSET);
    let reference = run_speed(&s, 200.0, &mut |_, _| {}).unwrap();
    let mut link =
        ClientLink::open(&name, WaitMode::Busy, Duration::from_secs(10)).expect("client ports");
    link.wait_for_server(Duration::from_secs(20))
        .expect("server up");
    let run = run_vehicle(&mut link, &s, 200.0, VehicleCoupling::Exact).unwrap();
    assert_same(&reference, &run, "over iceoryx2");
    let mut req = Request::default();
    req.header.kind = kind::SHUTDOWN;
    assert_eq!(link.round_trip(&req).unwrap().header.status, status::OK);
    assert!(server
        .expect_log("shutdown requested", Duration::from_secs(10))
        .is_some());
    server.kill9();
}

/// Two wheels on two rails with lateral forces and offsets.
fn wheels_3d() -> [WheelSetup; 2] {
    [
        WheelSetup {
            x_m: 30.0,
            static_load_n: 8e4,
            radius_m: 0.46,
            rail: 0,
            lateral_force_n: 1.5e4,
            contact_offset_m: 0.01,
        },
        WheelSetup {
            x_m: 30.0,
            static_load_n: 7e4,
            radius_m: 0.46,
            rail: 1,
            lateral_force_n: -4e3,
            contact_offset_m: -0.02,
        },
    ]
}

fn steps_3d(k: usize) -> [WheelStep; 2] {
    let x = 30.0 + 0.005 * k as f64;
    let wave = (k as f64 * 0.3).sin();
    [
        WheelStep {
            x_m: x,
            x_end_m: x + 0.001,
            force_n: 8e4 + 2e3 * wave,
            next_x_m: x + 0.005,
            lateral_force_n: 1.5e4 + 3e3 * wave,
            contact_offset_m: 0.01,
            ..WheelStep::default()
        },
        WheelStep {
            x_m: x,
            x_end_m: x + 0.001,
            force_n: 7e4 - 1e3 * wave,
            next_x_m: x + 0.005,
            lateral_force_n: -4e3 + 1e3 * wave,
            contact_offset_m: -0.02,
            ..WheelStep::default()
        },
    ]
}

/// The typed answer and its trip through the wire agree in every field (the wire carries
/// every lateral answer, and the law's penetration in force coupling too).
fn assert_wire_equals_typed(typed: &StepOutput, wire: &StepOutput, what: &str, _step: bool) {
    assert_eq!(typed.wheels, wire.wheels, "{what}: wheels");
    assert_eq!(typed.compliance, wire.compliance, "{what}: compliance");
    assert_eq!(typed.compliance_qy, wire.compliance_qy, "{what}: H_QY");
    assert_eq!(typed.compliance_yy, wire.compliance_yy, "{what}: H_YY");
    assert_eq!(typed.prepared, wire.prepared, "{what}: prepared");
    if typed.prepared {
        assert_eq!(typed.next_compliance, wire.next_compliance, "{what}");
        assert_eq!(typed.next_compliance_qy, wire.next_compliance_qy, "{what}");
        assert_eq!(typed.next_compliance_yy, wire.next_compliance_yy, "{what}");
    }
    assert_eq!(typed.probes, wire.probes, "{what}: probes");
    assert_eq!(
        typed.lateral_probes, wire.lateral_probes,
        "{what}: lateral probes"
    );
}

/// One request through a session, its answer read back as a typed output.
fn exchange(session: &mut Session, req: &Request, out: &mut Response) -> StepOutput {
    session.handle(req, out);
    assert_eq!(out.header.status, status::OK, "{}", out.message_str());
    let mut buf = vec![0u8; railtrack::cosim::message::response_len(out)];
    railtrack::cosim::message::encode_response(out, &mut buf);
    let mut back = Response::default();
    railtrack::cosim::message::decode_response(&buf, &mut back).unwrap();
    let mut typed = StepOutput::default();
    read_answer(&back, &mut typed);
    typed
}

#[test]
fn the_wire_carries_every_lateral_answer_of_the_typed_step() {
    let s = scenario(&[
        "track.model=3d",
        "track.rails=2",
        "track.length_m=80",
        "run.probe_x_m=35",
    ]);
    let wheels = wheels_3d();
    let next = [30.0, 30.0];
    let setup = SessionSetup {
        wheels: &wheels,
        coupling: Coupling::Force,
        law: None,
        next_x_m: Some(&next),
    };
    let mut typed = TrackSession::new(&s, 2).unwrap();
    let mut session = Session::new(&s, 0).unwrap();
    let (mut req, mut out) = (Request::default(), Response::default());
    handshake_request(&mut req, s.solver.dt_s, 0, &setup, true).unwrap();
    let wire = exchange(&mut session, &req, &mut out);
    assert_wire_equals_typed(typed.start(&setup).unwrap(), &wire, "handshake", false);
    assert!(wire.wheels[0].rail_lat_disp_m > 0.0, "{:?}", wire.wheels[0]);
    for k in 0..20 {
        let steps = steps_3d(k);
        let input = StepInput {
            wheels: &steps,
            tentative: k % 3 == 1,
            prepare_next: k % 3 != 1,
        };
        let step_index = typed.step_index();
        step_request(&mut req, step_index, s.solver.dt_s, &input, true).unwrap();
        let wire = exchange(&mut session, &req, &mut out);
        assert_wire_equals_typed(
            typed.step(&input).unwrap(),
            &wire,
            &format!("step {k}"),
            true,
        );
    }
    // The blocks are the 3-D track's: an offset couples Q and Y, and H_YY is positive.
    let o = typed.output();
    assert!(
        o.compliance_qy[0] != 0.0 && o.compliance_yy[0] > 0.0,
        "{o:?}"
    );
}

#[test]
fn bad_lateral_requests_are_refused_by_name_and_change_nothing() {
    let dt = scenario(&[]).solver.dt_s;
    let wheels = wheels_3d();
    let setup = SessionSetup {
        wheels: &wheels,
        coupling: Coupling::Force,
        law: None,
        next_x_m: None,
    };
    let (mut req, mut out) = (Request::default(), Response::default());
    // LATERAL on a vertical track.
    let vertical = scenario(&["track.rails=2", "track.length_m=80", "run.probe_x_m=35"]);
    let mut session = Session::new(&vertical, 0).unwrap();
    handshake_request(&mut req, dt, 0, &setup, true).unwrap();
    session.handle(&req, &mut out);
    assert_eq!(out.header.status, status::INVALID_VALUE);
    assert!(
        out.message_str().contains("LATERAL") && out.message_str().contains("track.model"),
        "{}",
        out.message_str()
    );
    assert!(!session.is_connected());

    let s = scenario(&[
        "track.model=3d",
        "track.rails=2",
        "track.length_m=80",
        "run.probe_x_m=35",
    ]);
    let mut session = Session::new(&s, 0).unwrap();
    // An offset beyond the running surface, named.
    let mut far = wheels;
    far[1].contact_offset_m = 0.08;
    let bad = SessionSetup {
        wheels: &far,
        ..setup
    };
    handshake_request(&mut req, dt, 0, &bad, true).unwrap();
    session.handle(&req, &mut out);
    assert_eq!(out.header.status, status::INVALID_VALUE);
    assert!(
        out.message_str().contains("wheels[1].contact_offset_m"),
        "{}",
        out.message_str()
    );
    assert!(!session.is_connected());
    handshake_request(&mut req, dt, 0, &setup, true).unwrap();
    session.handle(&req, &mut out);
    assert_eq!(out.header.status, status::OK, "{}", out.message_str());
    assert!(out.lateral(), "the answer of a lateral session is marked");
    let before = session.snapshot();
    // A step without the flag, a NaN lateral force, an offset beyond the range: refused by
    // name, nothing changes.
    let steps = steps_3d(0);
    let input = StepInput {
        wheels: &steps,
        tentative: false,
        prepare_next: false,
    };
    step_request(&mut req, 0, dt, &input, false).unwrap();
    session.handle(&req, &mut out);
    assert_eq!(out.header.status, status::INVALID_VALUE);
    assert!(
        out.message_str().contains("LATERAL"),
        "{}",
        out.message_str()
    );
    for (field, value) in [("lateral_force_n", f64::NAN), ("contact_offset_m", -0.06)] {
        let mut bad = steps;
        match field {
            "lateral_force_n" => bad[0].lateral_force_n = value,
            _ => bad[0].contact_offset_m = value,
        }
        let input = StepInput {
            wheels: &bad,
            ..input
        };
        step_request(&mut req, 0, dt, &input, true).unwrap();
        session.handle(&req, &mut out);
        assert_eq!(out.header.status, status::INVALID_VALUE, "{field}");
        assert!(
            out.message_str().contains(&format!("wheels[0].{field}")),
            "{}",
            out.message_str()
        );
    }
    assert_eq!(
        session.snapshot(),
        before,
        "a refused request changed the session"
    );
    // The good step goes on.
    step_request(&mut req, 0, dt, &input, true).unwrap();
    session.handle(&req, &mut out);
    assert_eq!(out.header.status, status::OK, "{}", out.message_str());
    assert_eq!(out.header.flags & flags::LATERAL, flags::LATERAL);
    assert_eq!(session.step_index(), 1);
}

#[test]
fn cosim_demo_on_the_3d_track_reports_the_lateral_force_against_in_process() {
    let out = std::env::temp_dir().join(format!("railtrack-demo-3d-{}", std::process::id()));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_railtrack"));
    cmd.args(["cosim-demo", "--out"]).arg(&out);
    for set in WHEELSET {
        cmd.args(["--set", set]);
    }
    let mut child = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(120);
    while child.try_wait().unwrap().is_none() {
        assert!(
            std::time::Instant::now() < deadline,
            "cosim-demo did not finish in 120 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("cosim.json")).unwrap()).unwrap();
    let y = json["max_abs_lateral_force_n"].as_f64().unwrap();
    let dy = json["max_abs_lateral_force_diff_n"].as_f64().unwrap();
    assert!(y > 100.0 && dy <= 1e-9 * y, "{json}");
    let history = std::fs::read_to_string(out.join("cosim_history.csv")).unwrap();
    let header = history.lines().next().unwrap();
    for column in [
        "lateral_force_n",
        "rail_roll_contact_rad",
        "wheelset_yaw_rad",
    ] {
        assert!(header.split(',').any(|c| c == column), "{header}");
    }
    // The demo's plot of the co-simulated force against the in-process one.
    let png = std::fs::read(out.join("cosim_contact_force.png")).unwrap();
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 10_000,
        "{} bytes",
        png.len()
    );
    // And the distribution of its round trips.
    let cdf = std::fs::read(out.join("cosim_round_trip.png")).unwrap();
    assert!(cdf.starts_with(b"\x89PNG"), "{} bytes", cdf.len());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_checkpoint_of_a_lateral_session_restores_the_3d_track_bit_for_bit() {
    for sets in [
        &[
            "track.model=3d",
            "track.rails=2",
            "track.length_m=80",
            "run.probe_x_m=35",
        ][..],
        // A moving window, Newmark.
        &[
            "track.model=3d",
            "track.rails=2",
            "track.length_m=200",
            "track.window_m=30",
            "run.probe_x_m=35",
            "solver.integrator=newmark",
        ][..],
    ] {
        let s = scenario(sets);
        let dt = s.solver.dt_s;
        let wheels = wheels_3d();
        let setup = SessionSetup {
            wheels: &wheels,
            coupling: Coupling::Force,
            law: None,
            next_x_m: None,
        };
        let mut session = Session::new(&s, 0).unwrap();
        let (mut req, mut out) = (Request::default(), Response::default());
        handshake_request(&mut req, dt, 0, &setup, true).unwrap();
        exchange(&mut session, &req, &mut out);
        let run = |session: &mut Session, req: &mut Request, out: &mut Response, k0: usize| {
            (k0..k0 + 15)
                .map(|k| {
                    let mut steps = steps_3d(k);
                    for w in &mut steps {
                        // 1 m per step: the window moves.
                        w.x_m += 0.995 * k as f64;
                        w.x_end_m = w.x_m + 0.001;
                    }
                    let input = StepInput {
                        wheels: &steps,
                        tentative: false,
                        prepare_next: false,
                    };
                    step_request(req, k as i64, dt, &input, true).unwrap();
                    exchange(session, req, out)
                })
                .collect::<Vec<_>>()
        };
        run(&mut session, &mut req, &mut out, 0);
        let path = std::env::temp_dir().join(format!(
            "railtrack-lateral-cp-{}-{}.bin",
            std::process::id(),
            sets.len()
        ));
        req.header.kind = kind::CHECKPOINT;
        req.n_wheels = 0;
        req.header.flags = 0;
        req.set_path(path.to_str().unwrap()).unwrap();
        session.handle(&req, &mut out);
        assert_eq!(out.header.status, status::OK, "{}", out.message_str());
        let first = run(&mut session, &mut req, &mut out, 15);
        req.header.kind = kind::RESTORE;
        req.n_wheels = 0;
        req.header.flags = 0;
        req.set_path(path.to_str().unwrap()).unwrap();
        session.handle(&req, &mut out);
        assert_eq!(out.header.status, status::OK, "{}", out.message_str());
        assert_eq!(session.step_index(), 15);
        let again = run(&mut session, &mut req, &mut out, 15);
        assert!(first.last().unwrap().wheels[0].rail_roll_rad != 0.0);
        // Debug text: every value's shortest round-trip form, so equal text is equal bits (and a
        // NaN, of a probe outside the window, equals itself).
        assert_eq!(format!("{first:?}"), format!("{again:?}"), "{sets:?}");
        let _ = std::fs::remove_file(&path);
    }
}
