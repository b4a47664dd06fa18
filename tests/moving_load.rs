//! A very slow moving wheel reproduces the static deflection, sleeper ripple included.
//!
//! Reference: the static solution `K u = N(x) P` for the load standing at the wheel's position
//! (verified against the transfer-matrix solution in `static_deflection.rs`), with the rail
//! element's own response under the load (`RailBubble`: exact between nodes, `load_point.rs`). At speed `v` the
//! viscous pad and ballast dampers lag the deflection by a force ∝ `v`, so the difference from
//! the static solution must shrink linearly with `v`.

mod common;

use common::typed;
use railtrack::sim::run_speed;
use railtrack::track::fem::RailBubble;
use railtrack::track::TrackSystem;

/// Max relative deviation of the rail under the wheel from the static deflection, and the
/// ripple (max − min over the last bay) of the dynamic and static deflections.
fn slow_pass(speed_m_s: f64) -> (f64, f64, f64) {
    let s = typed(|s| {
        s.irregularity.wheel_flat.length_m = 0.0;
        s.track.length_m = 30.0;
        s.run.start_x_m = 14.4;
        s.run.probe_x_m = 15.0;
        s.solver.dt_s = 1e-3;
        s.solver.duration_s = 1.2 / speed_m_s;
    });
    let p = s.vehicle.static_wheel_load_n();
    let run = run_speed(&s, speed_m_s * 3.6, &mut |_, _| {}).unwrap();
    let sys = TrackSystem::new(&s.track);
    let bubble = RailBubble::vertical(&s.track, sys.dofs());
    let (mut worst, mut dyn_lo, mut dyn_hi, mut st_lo, mut st_hi) =
        (0.0_f64, f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for r in run.history.iter().step_by(50) {
        let u = sys.static_displacement(&[(r.wheel_x_m, p)]).unwrap();
        let w_static = sys.locate(r.wheel_x_m).unwrap().interpolate(&u)
            + p * bubble.deflection(r.wheel_x_m, r.wheel_x_m);
        worst = worst.max((r.rail_disp_contact_m - w_static).abs() / w_static);
        if r.wheel_x_m >= 15.0 - 1e-9 {
            dyn_lo = dyn_lo.min(r.rail_disp_contact_m);
            dyn_hi = dyn_hi.max(r.rail_disp_contact_m);
            st_lo = st_lo.min(w_static);
            st_hi = st_hi.max(w_static);
        }
    }
    (worst, dyn_hi - dyn_lo, st_hi - st_lo)
}

#[test]
fn slow_wheel_follows_the_static_deflection_with_its_sleeper_ripple() {
    let (e1, ripple_dyn, ripple_static) = slow_pass(0.2);
    let (e2, _, _) = slow_pass(0.1);
    // Quasi-static: within 1e-5 of the static deflection at 0.2 m/s (observed 5.1e-6) …
    assert!(e1 < 1e-5, "deviation {e1:e}");
    // … and it falls with v: halving the speed divides it by 2.4 (the nodes' lag falls as v²;
    // the element's own response is read at the end of a Wilson-θ step from the loads at its
    // collocation position, θ − 1 steps ahead, which costs a term ∝ v).
    assert!((2.0..5.0).contains(&(e1 / e2)), "{e1:e} / {e2:e}");
    // The ripple over one bay (soft mid-bay, stiff over the sleeper) matches the static one.
    assert!(ripple_static > 0.0);
    assert!(
        (ripple_dyn - ripple_static).abs() < 0.02 * ripple_static,
        "ripple {ripple_dyn:e} vs static {ripple_static:e}"
    );
}

#[test]
fn each_rails_summary_follows_the_static_deflection_under_its_wheel() {
    // A slow wheelset on two rails, one wheel on each (the flat off): the summary's peak of
    // the rail under each rail's wheel is the largest static deflection at a load point
    // (`static_loads.csv`, exact between nodes) over the positions the wheel passed, as the
    // single wheel above follows it (observed deviation 5e-6 at 0.2 m/s).
    use railtrack::analysis::{static_analysis_loads, StaticLoad};
    let s = typed(|s| {
        s.irregularity.wheel_flat.length_m = 0.0;
        s.track.length_m = 30.0;
        s.track.rails = 2;
        s.track.sleeper.mass_kg *= 2.0;
        s.run.start_x_m = 14.4;
        s.run.probe_x_m = 15.0;
        s.solver.dt_s = 1e-3;
        s.solver.duration_s = 6.0;
    });
    let run = run_speed(&s, 0.2 * 3.6, &mut |_, _| {}).unwrap();
    assert_eq!(run.summary.rails.len(), 2);
    let p = s.vehicle.static_wheel_load_n();
    let load = |x_m: f64, rail: u8| StaticLoad {
        x_m,
        vertical_n: p,
        rail,
        lateral_n: 0.0,
        offset_m: 0.0,
    };
    let mut peak = [f64::MIN; 2];
    for r in run.history.iter().step_by(25) {
        let x = r.wheel_x_m;
        let st = static_analysis_loads(&s, &[load(x, 0), load(x, 1)]).unwrap();
        for (k, lp) in st.load_points.iter().enumerate() {
            peak[k] = peak[k].max(lp.rail_disp_m);
        }
    }
    for (r, want) in run.summary.rails.iter().zip(peak) {
        let got = r.max_rail_disp_contact_m;
        eprintln!("rail {}: {got:e} vs static {want:e}", r.rail);
        assert!(
            (got - want).abs() < 1e-4 * want,
            "rail {}: {got:e} vs {want:e}",
            r.rail
        );
        assert!(r.max_contact_force_n > 0.99 * p && r.max_contact_force_n < 1.01 * p);
    }
}
