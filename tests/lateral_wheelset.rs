//! The lateral wheelset (`vehicle.kind = "wheelset-lateral"`) on the 3-D track, against closed
//! forms on a track made very stiff (the rail's lateral bending and torsion stiffness and its
//! lateral and roll supports 1000 times the defaults, so the rails' lateral motion under the
//! creep forces is below 1e-3 of the wheelset's; stiffening the supports alone is not enough:
//! the rail bending and twisting between sleepers then still changes the hunting mode's growth
//! rate by 7 %):
//!
//! - a free wheelset's kinematic oscillation has Klingel's wavelength `2π √(r₀ b / λ)`;
//! - the restrained wheelset's hunting mode decays and grows with the eigenvalue of Wickens'
//!   rigid-track equations, computed here from the 4 × 4 state matrix (nalgebra's eigenvalues,
//!   independent of the time stepping), and its linear critical speed follows from them.
//!
//! Tolerances: 1 % (the issue's) for the wavelength and the critical speed, against effects of
//! order (ω Δt)² ≈ 1e-5 of the time stepping, ≤ 1e-3 of the stiff track and the wheelset's
//! inertia at Klingel's low speed (observed: wavelength 6e-5, critical speed 8e-4, growth rate
//! and frequency of the hunting mode 4e-4 and 1e-5 of the eigenvalue's).
#![allow(clippy::needless_range_loop)] // index loops mirror the equations

mod common;

use common::typed;
use nalgebra::{DMatrix, Matrix4};
use railtrack::scenario::model::{TrackModel, VehicleKind};
use railtrack::scenario::Scenario;
use railtrack::sim::{run_speed, wheelset_creep, SpeedRun};

/// The wheelset on a very stiff 3-D line of `length_m` under a 40 m window, no flat.
fn stiff(configure: impl Fn(&mut Scenario), length_m: f64) -> Scenario {
    typed(|s| {
        s.track.model = TrackModel::ThreeD;
        s.track.rails = 2;
        s.track.length_m = length_m;
        s.track.window_m = 40.0;
        s.run.start_x_m = 20.0;
        s.run.probe_x_m = 20.0;
        s.irregularity.wheel_flat.length_m = 0.0;
        s.vehicle.kind = VehicleKind::WheelsetLateral;
        for k in [
            &mut s.track.rail.lateral_second_moment_m4,
            &mut s.track.rail.torsion_constant_m4,
            &mut s.track.pad.lateral_stiffness_n_m,
            &mut s.track.pad.roll_stiffness_n_m_rad,
            &mut s.track.ballast.lateral_stiffness_n_m,
        ] {
            *k *= 1000.0;
        }
        configure(s);
    })
}

fn lateral(run: &SpeedRun) -> Vec<f64> {
    run.wheelset.iter().map(|w| w[0]).collect()
}

/// Times (s) where `y` crosses zero upwards, linearly interpolated.
fn up_crossings(y: &[f64], dt: f64) -> Vec<f64> {
    (1..y.len())
        .filter(|&k| y[k - 1] < 0.0 && y[k] >= 0.0)
        .map(|k| ((k - 1) as f64 + y[k - 1] / (y[k - 1] - y[k])) * dt)
        .collect()
}

#[test]
fn a_free_wheelset_runs_at_klingels_wavelength() {
    let v = 10.0; // m/s
    let s = stiff(
        |s| {
            s.vehicle.wheelset.primary_lateral_stiffness_n_m = 0.0;
            s.vehicle.wheelset.primary_yaw_stiffness_n_m_rad = 0.0;
            s.vehicle.wheelset.conicity = 0.2;
            s.solver.duration_s = 3.5;
        },
        80.0,
    );
    let run = run_speed(&s, v * 3.6, &mut |_, _| {}).unwrap();
    assert!(run.warning.is_none(), "{:?}", run.warning);
    let (r0, b, lambda) = (
        s.vehicle.wheel_radius_m,
        0.5 * s.track.rail_spacing_m,
        s.vehicle.wheelset.conicity,
    );
    let klingel = 2.0 * std::f64::consts::PI * (r0 * b / lambda).sqrt();
    let t = up_crossings(&lateral(&run), s.solver.dt_s);
    assert!(t.len() >= 4, "{} crossings", t.len());
    // Whole periods between the first and the last crossing.
    let period = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    let wavelength = v * period;
    eprintln!(
        "Klingel {klingel:.4} m, run {wavelength:.4} m ({} periods)",
        t.len() - 1
    );
    assert!(
        (wavelength - klingel).abs() <= 0.01 * klingel,
        "{wavelength} m vs Klingel {klingel} m"
    );
    // The rails moved laterally, a little (the creep forces load them).
    let rail = run
        .lateral
        .iter()
        .map(|l| l.rail_lat_disp_contact_m.abs())
        .fold(0.0, f64::max);
    let ys = lateral(&run).iter().map(|y| y.abs()).fold(0.0, f64::max);
    assert!(
        rail > 0.0 && rail < 1e-3 * ys,
        "rail {rail:e}, wheelset {ys:e}"
    );
}

/// The rigid-track eigenvalue of the restrained wheelset's hunting mode at `v` (the complex
/// pair with the largest real part): `(σ, ω)`, 1/s and rad/s.
fn hunting_eigenvalue(s: &Scenario, v: f64) -> (f64, f64) {
    let w = &s.vehicle.wheelset;
    let (r0, b) = (s.vehicle.wheel_radius_m, 0.5 * s.track.rail_spacing_m);
    let (m, i) = (w.mass_kg, w.yaw_inertia_kg_m2);
    let [f11, f22] = wheelset_creep(s).unwrap();
    let lambda = w.conicity;
    let k = [
        [w.primary_lateral_stiffness_n_m, -2.0 * f22],
        [2.0 * f11 * b * lambda / r0, w.primary_yaw_stiffness_n_m_rad],
    ];
    let c = [[2.0 * f22 / v, 0.0], [0.0, 2.0 * f11 * b * b / v]];
    let mass = [m, i];
    let mut a = Matrix4::<f64>::zeros();
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    for r in 0..2 {
        for q in 0..2 {
            a[(2 + r, q)] = -k[r][q] / mass[r];
            a[(2 + r, 2 + q)] = -c[r][q] / mass[r];
        }
    }
    let e = DMatrix::from_iterator(4, 4, a.iter().copied()).complex_eigenvalues();
    let best = e
        .iter()
        .filter(|z| z.im > 0.0)
        .max_by(|x, y| x.re.total_cmp(&y.re))
        .expect("an oscillating mode");
    (best.re, best.im)
}

/// The rigid-track critical speed: where the hunting eigenvalue's real part crosses zero
/// (bisection), m/s.
fn critical_speed(s: &Scenario) -> f64 {
    let (mut lo, mut hi) = (5.0, 300.0);
    assert!(hunting_eigenvalue(s, lo).0 < 0.0 && hunting_eigenvalue(s, hi).0 > 0.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if hunting_eigenvalue(s, mid).0 < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Growth rate (1/s) and angular frequency (rad/s) of the simulated `y(t)` after the
/// transient: from the successive positive peaks and the up-crossings of the last `skip_s`.
fn measured_mode(y: &[f64], dt: f64, skip_s: f64) -> (f64, f64) {
    let k0 = (skip_s / dt) as usize;
    let y = &y[k0..];
    let peaks: Vec<(f64, f64)> = (1..y.len() - 1)
        .filter(|&k| y[k] > 0.0 && y[k] >= y[k - 1] && y[k] > y[k + 1])
        .map(|k| (k as f64 * dt, y[k]))
        .collect();
    assert!(peaks.len() >= 4, "{} peaks", peaks.len());
    let (first, last) = (peaks[0], peaks[peaks.len() - 1]);
    let sigma = (last.1 / first.1).ln() / (last.0 - first.0);
    let t = up_crossings(y, dt);
    let omega = 2.0 * std::f64::consts::PI * (t.len() - 1) as f64 / (t[t.len() - 1] - t[0]);
    (sigma, omega)
}

#[test]
fn the_restrained_wheelset_hunts_at_the_rigid_track_eigenvalues_and_critical_speed() {
    // The default restrained wheelset: critical speed ≈ 67.6 m/s on rigid rails.
    let base = stiff(|_| {}, 200.0);
    let vc = critical_speed(&base);
    eprintln!(
        "rigid-track critical speed {vc:.3} m/s ({:.1} km/h)",
        vc * 3.6
    );
    let mut sigmas = Vec::new();
    for f in [0.97, 1.03] {
        let v = f * vc;
        let s = stiff(|s| s.solver.duration_s = 2.0, 200.0);
        let run = run_speed(&s, v * 3.6, &mut |_, _| {}).unwrap();
        assert!(run.warning.is_none(), "{:?}", run.warning);
        let (sigma, omega) = measured_mode(&lateral(&run), s.solver.dt_s, 0.3);
        let (sigma_e, omega_e) = hunting_eigenvalue(&s, v);
        eprintln!(
            "{v:.2} m/s: σ {sigma:.4} vs {sigma_e:.4} 1/s, ω {omega:.3} vs {omega_e:.3} rad/s"
        );
        assert!(
            sigma.signum() == sigma_e.signum(),
            "{v}: {sigma} vs {sigma_e}"
        );
        // Observed: σ within 2e-4 1/s, ω within 1e-4 of the eigenvalue.
        assert!(
            (sigma - sigma_e).abs() <= 0.01 * sigma_e.abs(),
            "{v}: σ {sigma} vs {sigma_e}"
        );
        assert!(
            (omega - omega_e).abs() <= 0.001 * omega_e,
            "{v}: ω {omega} vs {omega_e}"
        );
        sigmas.push((v, sigma));
    }
    // The simulated critical speed: where the measured growth rate crosses zero (linear in v
    // between the two runs ±3 % either side: its curvature costs < 0.1 %).
    let ((v1, s1), (v2, s2)) = (sigmas[0], sigmas[1]);
    let v_sim = v1 - s1 * (v2 - v1) / (s2 - s1);
    eprintln!("simulated critical speed {v_sim:.3} m/s");
    assert!((v_sim - vc).abs() <= 0.01 * vc, "{v_sim} vs {vc}");
}

#[test]
fn bad_wheelset_keys_are_refused_with_the_key_and_range() {
    for (sets, key) in [
        (vec!["vehicle.kind=\"wheelset-lateral\""], "track.model"),
        (
            vec!["vehicle.kind=\"wheelset-lateral\"", "track.model=\"3d\""],
            "track.rails",
        ),
        (
            vec![
                "vehicle.kind=\"wheelset-lateral\"",
                "track.model=\"3d\"",
                "track.rails=2",
                "vehicle.wheelset.conicity=0",
            ],
            "vehicle.wheelset.conicity",
        ),
        (
            vec![
                "vehicle.kind=\"wheelset-lateral\"",
                "track.model=\"3d\"",
                "track.rails=2",
                "vehicle.wheelset.initial_lateral_m=0.02",
            ],
            "vehicle.wheelset.initial_lateral_m",
        ),
        (
            vec![
                "vehicle.kind=\"wheelset-lateral\"",
                "track.model=\"3d\"",
                "track.rails=2",
                "vehicle.wheelset.creep_f22_n=-1",
            ],
            "vehicle.wheelset.creep_f22_n",
        ),
        (
            vec![
                "vehicle.kind=\"wheelset-lateral\"",
                "track.model=\"3d\"",
                "track.rails=2",
                "vehicle.wheelset.poisson_ratio=0.6",
            ],
            "vehicle.wheelset.poisson_ratio",
        ),
        (
            vec![
                "vehicle.kind=\"wheelset-lateral\"",
                "track.model=\"3d\"",
                "track.rails=2",
                "vehicle.wheelset.rail_crown_radius_m=0",
            ],
            "vehicle.wheelset.rail_crown_radius_m",
        ),
        (
            vec![
                "vehicle.kind=\"wheelset-lateral\"",
                "track.model=\"3d\"",
                "track.rails=2",
                "vehicle.wheelset.wheel_tread_radius_m=-0.5",
            ],
            "vehicle.wheelset.wheel_tread_radius_m",
        ),
    ] {
        let args: Vec<String> = sets.iter().map(|s| (*s).to_string()).collect();
        let err = Scenario::load(None, &args).unwrap_err().to_string();
        assert!(err.contains(key), "{sets:?}: {err}");
    }
}

fn wheelset_scenario(sets: &[&str]) -> Scenario {
    let mut args: Vec<String> = [
        "vehicle.kind=\"wheelset-lateral\"",
        "track.model=\"3d\"",
        "track.rails=2",
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect();
    args.extend(sets.iter().map(|s| (*s).to_string()));
    Scenario::load(None, &args).unwrap()
}

#[test]
fn kalker_creep_coefficients_follow_hertz_and_yield_to_given_values() {
    let base = wheelset_scenario(&[]);
    let [f11, f22] = wheelset_creep(&base).unwrap();
    eprintln!(
        "default wheel load {:.0} N: f11 {f11:.4e} N, f22 {f22:.4e} N",
        base.vehicle.static_wheel_load_n()
    );
    // Kalker's coefficients of a new wheel (r = 0.458 m) on a 60E1 crown at about 84 kN:
    // C₁₁ > C₂₂ for ν = 0.3 and an ellipse long in the rolling direction (Table E.3), and of
    // the order of 10 MN.
    assert!(f11 > f22 && f22 > 5e6 && f11 < 2e7, "{f11} {f22}");
    // Hertz: at fixed curvatures the ellipse keeps its shape and a b ∝ N^(2/3), so the
    // coefficients scale with N^(2/3). Double the wheel load:
    let sprung = base.vehicle.sprung_mass_kg;
    let unsprung = base.vehicle.unsprung_mass_kg;
    let heavy = wheelset_scenario(&[&format!(
        "vehicle.sprung_mass_kg={}",
        2.0 * sprung + unsprung
    )]);
    let ratio = heavy.vehicle.static_wheel_load_n() / base.vehicle.static_wheel_load_n();
    assert!((ratio - 2.0).abs() < 1e-12);
    let [g11, g22] = wheelset_creep(&heavy).unwrap();
    let scale = ratio.powf(2.0 / 3.0);
    assert!((g11 / f11 - scale).abs() < 1e-9 * scale, "{}", g11 / f11);
    assert!((g22 / f22 - scale).abs() < 1e-9 * scale, "{}", g22 / f22);
    // A given coefficient wins over Kalker's, the other stays Kalker's.
    let given = wheelset_scenario(&["vehicle.wheelset.creep_f22_n=3e6"]);
    assert_eq!(wheelset_creep(&given).unwrap(), [f11, 3e6]);
    // An ellipse outside Kalker's table is refused when the run is built, naming the keys.
    let flat = wheelset_scenario(&["vehicle.wheelset.rail_crown_radius_m=500"]);
    let err = run_speed(&flat, 100.0, &mut |_, _| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("vehicle.wheelset.rail_crown_radius_m") && err.contains("a/b"),
        "{err}"
    );
}
