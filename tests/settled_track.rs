//! A settled ballast (`track.settlement_m`): the ballast surface under a sleeper lowered by `s`,
//! the track pulled into the dip by its own weight.
//!
//! - A long, uniformly settled stretch: far from its ends the whole track has moved down by
//!   exactly `s` and no support carries more than its preload (closed form), for a settlement
//!   below the preload's compression (bilateral ballast) and far above it (unilateral).
//! - One sleeper settled by millimetres hangs from the rail: the track is then the unsettled
//!   one without that sleeper's ballast, under the sleeper's preload `W` (an independent
//!   banded solve of `(K − k_b e eᵀ) u = W e`), and its ballast carries nothing (`−W` over
//!   the preload).
//! - The settled track at rest stays at rest under every integrator (the constant loads in the
//!   step's right-hand side, with HHT-α's `1 − κ`).

mod common;

use common::typed;
use railtrack::integrate::{GeneralizedAlpha, Hht, Integrator, Newmark, WilsonTheta};
use railtrack::linalg::banded::BandCholesky;
use railtrack::scenario::Scenario;
use railtrack::sim::run_speed;
use railtrack::track::supports::SleeperSupports;
use railtrack::track::system::SupportKind;
use railtrack::track::{TrackStepper, TrackSystem};

/// The seed track cut to 60 m, the run inside it.
fn short(s: &mut Scenario) {
    s.track.length_m = 60.0;
    s.run.start_x_m = 10.0;
    s.run.probe_x_m = 30.0;
}

/// A 60 m seed track with sleepers from `from_m` to `to_m` settled by `s_m`.
fn settled(from_m: f64, to_m: f64, s_m: f64) -> Scenario {
    typed(|s| {
        short(s);
        let sp = s.track.sleeper_spacing_m;
        let n = s.track.bays() + 1;
        s.track.settlement_m = (0..n)
            .map(|i| {
                let x = i as f64 * sp;
                if (from_m..=to_m).contains(&x) {
                    s_m
                } else {
                    0.0
                }
            })
            .collect();
    })
}

#[test]
fn a_long_settled_stretch_moves_down_by_the_settlement() {
    let probe = typed(short);
    let sup = probe.track.support(0);
    let preload_m = sup.preload_n / sup.ballast_stiffness_n_m;
    // Below the preload's compression (bilateral) and far above it (unilateral).
    for s_m in [0.4 * preload_m, 3e-3] {
        let sc = settled(10.0, 50.0, s_m);
        sc.validate().unwrap();
        let sys = TrackSystem::new(&sc.track);
        // Every settled sleeper has its lift-off support (40 m of sleepers at 0.6 m).
        assert_eq!(sys.hanging.len(), 67, "s = {s_m:e} m");
        assert!(sys.hanging.iter().all(|h| h.kind != SupportKind::Gap));
        let state = sys.static_state(&[]).unwrap();
        let d = sys.dofs();
        let sp = sc.track.sleeper_spacing_m;
        let mut checked = 0;
        for i in 0..d.sleeper.len() {
            let x = i as f64 * sp;
            let (w, z) = (
                state.u[d.rail_w[i * d.elements_per_bay]],
                state.u[d.sleeper[i]],
            );
            if (27.0..=33.0).contains(&x) {
                // Beam-on-foundation decay over ≥ 17 m from the stretch's ends: e^{−βL} ≈ 1e-10.
                assert!(
                    (z - s_m).abs() <= 1e-8 * s_m,
                    "x = {x} m: z = {z:e} vs s = {s_m:e}"
                );
                assert!(
                    (w - s_m).abs() <= 1e-8 * s_m,
                    "x = {x} m: w = {w:e} vs s = {s_m:e}"
                );
                let (pad, ballast) = SleeperSupports::at(&sys, i).forces(&state);
                assert!(pad.abs() <= 1e-7 * sup.preload_n, "x = {x} m: pad {pad} N");
                assert!(
                    ballast.abs() <= 1e-7 * sup.preload_n,
                    "x = {x} m: ballast {ballast} N"
                );
                checked += 1;
            }
            if !(3.0..=57.0).contains(&x) {
                assert!(z.abs() <= 1e-3 * s_m, "x = {x} m outside: z = {z:e}");
            }
        }
        assert_eq!(checked, 11);
    }
}

#[test]
fn one_sleeper_settled_by_millimetres_hangs_under_its_preload() {
    let i = 50; // x = 30 m
    let s_m = 5e-3;
    let sc = settled(30.0 - 1e-9, 30.0 + 1e-9, s_m);
    let sys = TrackSystem::new(&sc.track);
    assert_eq!(sys.hanging.len(), 1);
    let (u, forces) = sys.static_solution(&[]).unwrap();
    let sup = sc.track.support(i);
    // Hanging at rest: the sleeper takes the form whose support is open at rest.
    assert_eq!(sys.hanging[0].kind, SupportKind::Rest);
    assert_eq!(forces, vec![0.0]);
    let d = sys.dofs();
    let dof = d.sleeper[i];
    // Independent: the unsettled track without this sleeper's ballast, the preload on it.
    let plain = TrackSystem::new(&typed(short).track);
    let mut k = plain.matrices.stiffness.clone();
    k.add(dof, dof, -sup.ballast_stiffness_n_m);
    let mut reference = vec![0.0; plain.n_dof()];
    reference[dof] = sup.preload_n;
    BandCholesky::factor(&k).unwrap().solve(&mut reference);
    let peak = reference.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    for (a, b) in u.iter().zip(&reference) {
        assert!((a - b).abs() <= 1e-10 * peak, "{a:e} vs {b:e}");
    }
    // The void that is left between the hanging sleeper and the lowered surface.
    let void = sup.lift_off_gap_m().unwrap() - u[dof];
    assert!(void > 0.0 && void < s_m, "void {void:e} m");
    let state = sys.static_state(&[]).unwrap();
    let (_, ballast) = SleeperSupports::at(&sys, i).forces(&state);
    assert!((ballast + sup.preload_n).abs() <= 1e-9 * sup.preload_n);
}

#[test]
fn the_settled_track_at_rest_stays_at_rest_under_every_integrator() {
    let sc = settled(20.0, 26.0, 2e-3);
    let sys = TrackSystem::new(&sc.track);
    assert!(!sys.hanging.is_empty() && !sys.settlement_loads.is_empty());
    let rest = sys.static_state(&[]).unwrap();
    let peak = rest.u.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    assert!(peak > 1e-3);
    let schemes: Vec<Box<dyn Integrator>> = vec![
        Box::new(Newmark::average_acceleration()),
        Box::new(WilsonTheta { theta: 1.4 }),
        Box::new(Hht { alpha: -0.3 }),
        Box::new(GeneralizedAlpha::chung_hulbert(0.6)),
        Box::new(GeneralizedAlpha::arnold_bruls(0.6)),
    ];
    for scheme in schemes {
        let mut st = TrackStepper::new(&sys, scheme.as_ref(), 1e-4, 1).unwrap();
        let mut state = rest.clone();
        let mut next = rest.clone();
        for _ in 0..20 {
            st.begin(&sys, &state, &[]).unwrap();
            st.finish(&state, &rest.support_n, &mut next);
            std::mem::swap(&mut state, &mut next);
        }
        let drift = state
            .u
            .iter()
            .zip(&rest.u)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            drift <= 1e-12 * peak,
            "{}: drift {drift:e} m",
            scheme.name()
        );
    }
}

#[test]
fn a_uniformly_settled_track_runs_as_the_unsettled_one_moved_down() {
    // Every sleeper settled by s: K (s 1) = k_b s on every sleeper, so the settled track's
    // motion is the unsettled one plus s on every rail and sleeper DOF as long as no sleeper
    // lifts off (the lift-off supports stay open), and the contact forces are the same.
    let s_m = 3e-3;
    let plain = typed(|s| {
        s.irregularity.wheel_flat.length_m = 0.0;
        s.run.speeds_kmh = vec![250.0];
    });
    let mut settled = plain.clone();
    settled.track.settlement_m = vec![s_m; plain.track.bays() + 1];
    settled.validate().unwrap();
    let a = run_speed(&plain, 250.0, &mut |_, _| {}).unwrap();
    let b = run_speed(&settled, 250.0, &mut |_, _| {}).unwrap();
    assert_eq!(a.history.len(), b.history.len());
    let peak = a.summary.max_contact_force_n;
    for (ra, rb) in a.history.iter().zip(&b.history) {
        assert!(
            (ra.contact_force_n - rb.contact_force_n).abs() <= 1e-9 * peak,
            "t = {} s: {} vs {} N",
            ra.t_s,
            ra.contact_force_n,
            rb.contact_force_n
        );
        let shifted = rb.rail_disp_probe_m - s_m;
        assert!(
            (ra.rail_disp_probe_m - shifted).abs() <= 1e-9 * s_m,
            "t = {} s: probe {} vs {} m",
            ra.t_s,
            ra.rail_disp_probe_m,
            shifted
        );
        // The ballast's force over its preload, k_b (z − s), is the unsettled one.
        assert!(
            (ra.ballast_force_probe_n - rb.ballast_force_probe_n).abs() <= 1e-9 * peak,
            "t = {} s: ballast {} vs {} N",
            ra.t_s,
            ra.ballast_force_probe_n,
            rb.ballast_force_probe_n
        );
    }
}
