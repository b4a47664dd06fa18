//! The moving window (`track.window_m`): a window that follows the wheels reproduces the run
//! on the whole line (peaks within 1e-3; observed ≤ 1e-9 at the recommended 60 m), keeps zones
//! and probes fixed on the line, runs lines of any length at the cost of the window, and is
//! served to a co-simulated vehicle like any track.

mod common;

use common::typed;
use railtrack::cosim::vehicle_client::{run_vehicle, DirectLink};
use railtrack::cosim::Session;
use railtrack::scenario::model::{Psd, VehicleKind, Zone};
use railtrack::scenario::Scenario;
use railtrack::sim::VehicleCoupling;
use railtrack::sim::{run_speed, SpeedRun};

fn peak(r: &SpeedRun, f: impl Fn(&railtrack::sim::HistoryRow) -> f64) -> f64 {
    r.history.iter().map(|h| f(h).abs()).fold(0.0, f64::max)
}

/// Relative differences of the peak contact force and of the peak rail displacement under
/// the wheel, windowed vs whole line.
/// The seed's track with its rail damping removed and light pads (bending waves carry far).
fn lightly_damped(s: &mut Scenario) {
    s.track.rail.rayleigh_alpha = 0.0;
    s.track.rail.rayleigh_beta = 0.0;
    s.track.pad.damping_ns_m = 7000.0;
}

fn peak_errors(
    configure: impl Fn(&mut Scenario),
    window_m: f64,
    speed: f64,
) -> (f64, f64, SpeedRun, SpeedRun) {
    let full = typed(&configure);
    let win = typed(|s| {
        configure(s);
        s.track.window_m = window_m;
    });
    let a = run_speed(&full, speed, &mut |_, _| {}).unwrap();
    let b = run_speed(&win, speed, &mut |_, _| {}).unwrap();
    assert_eq!(a.history.len(), b.history.len());
    let q = |r: &SpeedRun| peak(r, |h| h.contact_force_n);
    let w = |r: &SpeedRun| peak(r, |h| h.rail_disp_contact_m);
    let eq = (q(&b) - q(&a)).abs() / q(&a);
    let ew = (w(&b) - w(&a)).abs() / w(&a);
    (eq, ew, a, b)
}

#[test]
fn a_60_m_window_reproduces_the_whole_line_within_1e_3() {
    // The seed run at 300 km/h: 20 000 steps, the wheel over 166 m of the 180 m line, the
    // window shifted 277 times. And a lightly damped rail (no Rayleigh damping, pads at a tenth
    // of the seed's damping), whose bending waves carry furthest.
    // Bound on every step's force (of the peak): the seed's rail damping kills the waves
    // before they reach the window's ends (observed 1e-11); on the lightly damped rail the
    // reflections reach the wheel between flat impacts (observed 2.3e-3; the peaks still agree).
    let seed: fn(&mut Scenario) = |_| {};
    for (sets, configure, step_bound) in [
        ("the seed's track", seed, 1e-8),
        ("a lightly damped rail", lightly_damped, 1e-2),
    ] {
        let (eq, ew, a, b) = peak_errors(configure, 60.0, 300.0);
        eprintln!("{sets}: peak force {eq:.2e}, peak rail displacement {ew:.2e}");
        assert!(eq <= 1e-3 && ew <= 1e-3, "{sets}: {eq} {ew}");
        // The flat hit the rail (the force left the static level) in both.
        assert!(peak(&a, |h| h.contact_force_n) > 2.0 * a.history[0].contact_force_n);
        let worst = a
            .history
            .iter()
            .zip(&b.history)
            .map(|(x, y)| (x.contact_force_n - y.contact_force_n).abs())
            .fold(0.0, f64::max)
            / peak(&a, |h| h.contact_force_n);
        eprintln!("  every step: max |ΔQ| {worst:.2e} of the peak");
        assert!(worst <= step_bound, "{worst}");
    }
}

#[test]
fn a_short_window_on_a_lightly_damped_rail_shows_its_reflections() {
    // The error the window causes is real and falls with the window: the check that the
    // comparison above can fail.
    let sets = |s: &mut Scenario| {
        lightly_damped(s);
        s.solver.duration_s = 0.4;
    };
    let (e30, _, _, _) = peak_errors(sets, 30.0, 300.0);
    let (e60, _, _, _) = peak_errors(sets, 60.0, 300.0);
    eprintln!("30 m: {e30:.2e}, 60 m: {e60:.2e}");
    assert!(e30 > 1e-6, "{e30}");
    // Observed 4.1e-4 and 1.7e-5.
    assert!(e60 < e30 / 10.0, "{e60} vs {e30}");
}

#[test]
fn zones_stay_on_the_line_under_the_window() {
    // A soft zone the wheel crosses (the window is re-assembled as it passes the zone ends),
    // and the half car (four wheels, 17.5 m span) over it.
    let zone = |s: &mut Scenario| {
        s.track.zones = vec![Zone {
            from_m: 60.0,
            to_m: 100.0,
            ballast_stiffness_n_m: Some(3e7),
            pad_stiffness_n_m: Some(8e7),
            ..Zone::default()
        }];
        s.solver.duration_s = 1.2;
    };
    let (eq, ew, a, _) = peak_errors(zone, 60.0, 250.0);
    eprintln!("2-DOF over a zone: {eq:.2e} {ew:.2e}");
    assert!(eq <= 1e-3 && ew <= 1e-3);
    // The zone matters: the rail under the wheel deflects more in it than on the seed track.
    let plain = run_speed(&typed(|s| s.solver.duration_s = 1.2), 250.0, &mut |_, _| {}).unwrap();
    let mid = |r: &SpeedRun| {
        r.history
            .iter()
            .filter(|h| (70.0..75.0).contains(&h.wheel_x_m))
            .map(|h| h.rail_disp_contact_m)
            .fold(0.0, f64::max)
    };
    assert!(
        mid(&a) > 1.5 * mid(&plain),
        "{} vs {}",
        mid(&a),
        mid(&plain)
    );
    let half = |s: &mut Scenario| {
        zone(s);
        s.vehicle.kind = VehicleKind::HalfCar;
        s.run.start_x_m = 25.0;
    };
    let (eq, ew, _, _) = peak_errors(half, 80.0, 250.0);
    eprintln!("half car over a zone: {eq:.2e} {ew:.2e}");
    assert!(eq <= 1e-3 && ew <= 1e-3);
}

#[test]
fn probes_are_fixed_on_the_line_and_nan_outside_the_window() {
    let (_, _, a, b) = peak_errors(|_| {}, 60.0, 300.0);
    let mut inside = 0;
    for (x, y) in a.history.iter().zip(&b.history) {
        // The probe (90 m) is inside the window while the wheel is within ~30 m of it.
        if (x.wheel_x_m - 90.0).abs() < 25.0 {
            inside += 1;
            let tol = 1e-9 * 1e-3 + 1e-9 * x.rail_disp_probe_m.abs();
            assert!(
                (x.rail_disp_probe_m - y.rail_disp_probe_m).abs() <= tol,
                "at {} m: {} vs {}",
                x.wheel_x_m,
                x.rail_disp_probe_m,
                y.rail_disp_probe_m
            );
        }
        if (x.wheel_x_m - 90.0).abs() > 35.0 {
            assert!(y.rail_disp_probe_m.is_nan(), "at {} m", x.wheel_x_m);
            assert!(y.pad_force_probe_n.is_nan());
        }
    }
    assert!(inside > 5000, "{inside}");
    // The summary's maxima ignore the NaN stretches.
    assert!(
        (b.summary.max_rail_displacement_m - a.summary.max_rail_displacement_m).abs()
            <= 1e-9 * a.summary.max_rail_displacement_m
    );
}

#[test]
fn a_100_km_line_runs_at_the_cost_of_its_window() {
    // The wheel starts 60 km down a 100 km line; the model is still 60 m.
    let s = typed(|s| {
        s.track.length_m = 100000.0;
        s.track.window_m = 60.0;
        s.run.start_x_m = 60000.0;
        s.run.probe_x_m = 60010.0;
        s.solver.duration_s = 0.3;
    });
    let r = run_speed(&s, 300.0, &mut |_, _| {}).unwrap();
    let reference = run_speed(
        &typed(|s| {
            s.run.start_x_m = 60.0;
            s.run.probe_x_m = 70.0;
            s.solver.duration_s = 0.3;
            s.track.window_m = 60.0;
        }),
        300.0,
        &mut |_, _| {},
    )
    .unwrap();
    // The same stretch of uniform track seen from 60 km on as from 60 m on: the same run (the
    // flat hits at the same distance from the start; positions differ by 59 940 m, which
    // rounds x differently).
    let q = |r: &SpeedRun| peak(r, |h| h.contact_force_n);
    assert!(
        (q(&r) - q(&reference)).abs() <= 1e-6 * q(&reference),
        "{} vs {}",
        q(&r),
        q(&reference)
    );
    // The model is the 60 m window: as many DOFs as a 60 m track.
    let dofs = |s: &Scenario| Session::new(s, 0).unwrap().track_state().u.len();
    let short = typed(|s| {
        s.track.length_m = 60.0;
        s.run.probe_x_m = 30.0;
        s.run.start_x_m = 6.0;
    });
    assert_eq!(dofs(&s), dofs(&short));
}

#[test]
fn a_co_simulated_vehicle_runs_the_windowed_line() {
    let s = typed(|s| s.track.window_m = 60.0);
    let reference = run_speed(&s, 300.0, &mut |_, _| {}).unwrap();
    let mut link = DirectLink::new(Session::new(&s, 0).unwrap());
    let run = run_vehicle(&mut link, &s, 300.0, VehicleCoupling::Exact).unwrap();
    assert_eq!(run.history.len(), reference.history.len());
    // Both runs step the same TrackSession in force coupling: the same numbers to the bit,
    // also at the probe when the window moves (the probe is read before the next step is
    // prepared, as the server answers it).
    for (k, (a, b)) in run.history.iter().zip(&reference.history).enumerate() {
        for (what, x, y) in [
            ("contact_force_n", a.contact_force_n, b.contact_force_n),
            (
                "rail_disp_contact_m",
                a.rail_disp_contact_m,
                b.rail_disp_contact_m,
            ),
            (
                "rail_disp_probe_m",
                a.rail_disp_probe_m,
                b.rail_disp_probe_m,
            ),
            (
                "rail_vel_probe_m_s",
                a.rail_vel_probe_m_s,
                b.rail_vel_probe_m_s,
            ),
            (
                "rail_acc_probe_m_s2",
                a.rail_acc_probe_m_s2,
                b.rail_acc_probe_m_s2,
            ),
            (
                "sleeper_disp_probe_m",
                a.sleeper_disp_probe_m,
                b.sleeper_disp_probe_m,
            ),
        ] {
            assert_eq!(x.to_bits(), y.to_bits(), "step {k}, {what}: {x} vs {y}");
        }
    }
    // The wheel crossed the whole line (6 → 172 m) through a 60 m window.
    assert!(run.history.last().unwrap().wheel_x_m > 170.0);
}

#[test]
fn checkpoints_of_a_windowed_track_continue_bit_identically() {
    use railtrack::cosim::protocol::{coupling, kind, status, Request, Response};
    let s = typed(|s| {
        s.track.window_m = 40.0;
        s.track.length_m = 600.0;
    });
    let mut session = Session::new(&s, 0).unwrap();
    let mut req = Request::default();
    let mut out = Response::default();
    req.header.kind = kind::HANDSHAKE;
    req.dt_s = s.solver.dt_s;
    req.n_wheels = 1;
    req.coupling = coupling::FORCE;
    req.wheels[0].x_end_m = 10.0;
    req.wheels[0].static_load_n = 8e4;
    req.wheels[0].radius_m = 0.46;
    session.handle(&req, &mut out);
    assert_eq!(out.header.status, status::OK, "{}", out.message_str());
    let step = |session: &mut Session, k: i64, out: &mut Response| {
        let mut r = Request::default();
        r.header.kind = kind::STEP;
        r.header.step_index = k;
        r.header.time_s = k as f64 * s.solver.dt_s;
        r.n_wheels = 1;
        let x = 10.0 + 0.05 * k as f64; // 500 m/s: a shift every 12 steps
        r.wheels[0].x_m = x;
        r.wheels[0].x_end_m = x + 0.05;
        r.wheels[0].force_n = 8e4 * (1.0 + 0.3 * (k as f64 * 0.1).sin());
        session.handle(&r, out);
        assert_eq!(out.header.status, status::OK, "{}", out.message_str());
        out.wheels[0].rail_disp_m
    };
    for k in 0..100 {
        step(&mut session, k, &mut out);
    }
    let bytes = session.checkpoint_bytes().unwrap();
    let snap = session.snapshot();
    let a: Vec<f64> = (100..400)
        .map(|k| step(&mut session, k, &mut out))
        .collect();
    session.restore_bytes(&bytes).unwrap();
    let b: Vec<f64> = (100..400)
        .map(|k| step(&mut session, k, &mut out))
        .collect();
    session.restore_snapshot(&snap).unwrap();
    let c: Vec<f64> = (100..400)
        .map(|k| step(&mut session, k, &mut out))
        .collect();
    assert_eq!(a, b);
    assert_eq!(a, c);
    // The window moved 20 m down the line and back, and the values are not trivial.
    assert!(a.iter().all(|w| *w > 0.0));
}

#[test]
fn bad_windows_are_refused_with_the_key_and_range() {
    let err = |sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| (*s).to_string()).collect();
        Scenario::load(None, &sets).unwrap_err().to_string()
    };
    let e = err(&["track.window_m=-1"]);
    assert!(e.contains("track.window_m") && e.contains("-1"), "{e}");
    let e = err(&["track.window_m=20"]);
    assert!(
        e.contains("track.window_m = 20") && e.contains("≥ 30"),
        "{e}"
    );
    let e = err(&["track.window_m=30", "vehicle.kind=half-car"]);
    assert!(
        e.contains("wheel span (17 m)") && e.contains("≥ 47 m"),
        "{e}"
    );
    let e = err(&[
        "track.window_m=60",
        "track.zones=[{from_m = 50.0, to_m = 60.0, ballast_gap_m = 0.001}]",
    ]);
    assert!(e.contains("track.zones[0].ballast_gap_m"), "{e}");
    // A window at least as long as the line models the whole line.
    let s = typed(|s| s.track.window_m = 500.0);
    assert!(s.track.window_bays().is_none());
}

#[test]
fn the_rail_profile_stays_on_the_line_across_window_shifts() {
    // A rough rail under a window that shifts every 7 steps: the wheel meets the same profile
    // as on the whole line, continuously (no jump where the window moves).
    let sets = |s: &mut Scenario| {
        s.irregularity.track.psd = Psd::GermanLow;
        s.irregularity.wheel_flat.length_m = 0.0;
        s.solver.duration_s = 1.0;
    };
    let (eq, ew, a, b) = peak_errors(sets, 60.0, 300.0);
    eprintln!("rough rail, window 60 m: peak force {eq:.2e}, peak rail displacement {ew:.2e}");
    assert!(eq <= 1e-3 && ew <= 1e-3);
    let mut worst_jump = 0.0_f64;
    for (k, (x, y)) in a.history.iter().zip(&b.history).enumerate() {
        assert_eq!(x.irregularity_m, y.irregularity_m, "step {k}");
        if k > 0 {
            worst_jump = worst_jump.max((y.irregularity_m - b.history[k - 1].irregularity_m).abs());
        }
    }
    // 8.3 mm of travel per step over a profile of ~1.7 mm rms and λ ≥ 1 m: steps of well below
    // a tenth of a millimetre.
    assert!(worst_jump < 1e-4, "{worst_jump}");
}
