//! HHT-α and generalized-α in the coupled run: a standing vehicle stays in static equilibrium
//! (the `−κ F₀` and `κ K u₀` history terms of track and vehicle balance exactly), α = 0 is
//! Newmark to the bit, the flat impact converges to the Newmark result, and the co-simulated run
//! equals the in-process one.

mod common;

use common::{rel, scenario};
use railtrack::cosim::vehicle_client::{run_vehicle, DirectLink};
use railtrack::cosim::Session;
use railtrack::sim::VehicleCoupling;
use railtrack::sim::{run_speed, InProcess};

/// HHT-α with α = −0.3, and generalized-α with ρ∞ = 0.5 (the `κ` terms and, for the
/// latter, the `α_m` inertia weighting).
const DAMPED: [[&str; 2]; 2] = [
    ["solver.integrator=hht", "solver.hht_alpha=-0.3"],
    [
        "solver.integrator=generalized-alpha",
        "solver.rho_infinity=0.5",
    ],
];

#[test]
fn a_standing_vehicle_stays_in_equilibrium() {
    for (kind, scheme) in ["2dof", "half-car"]
        .into_iter()
        .flat_map(|k| DAMPED.iter().map(move |s| (k, s)))
    {
        let s = scenario(&[
            scheme[0],
            scheme[1],
            "irregularity.wheel_flat.length_m=0",
            &format!("vehicle.kind={kind}"),
            "run.start_x_m=60",
        ]);
        let mut sim = InProcess::from_scenario(&s, 1e-9).unwrap();
        let m = sim.n_wheels();
        let q0: Vec<f64> = (0..m).map(|j| sim.reported_force_n(j)).collect();
        for _ in 0..500 {
            sim.advance().unwrap();
        }
        for (j, &q) in q0.iter().enumerate() {
            let q1 = sim.reported_force_n(j);
            assert!(
                rel(q1, q) < 1e-9,
                "{kind}, {scheme:?}, wheel {j}: {q1} vs {q}"
            );
        }
    }
}

#[test]
fn alpha_zero_is_newmark_to_the_bit() {
    let base = ["solver.duration_s=0.05", "run.start_x_m=88"];
    let nm = scenario(&[base[0], base[1], "solver.integrator=newmark"]);
    let hh = scenario(&[
        base[0],
        base[1],
        "solver.integrator=hht",
        "solver.hht_alpha=0",
    ]);
    let a = run_speed(&nm, 300.0, &mut |_, _| {}).unwrap();
    let b = run_speed(&hh, 300.0, &mut |_, _| {}).unwrap();
    assert_eq!(
        common::history_bits(&a.history),
        common::history_bits(&b.history)
    );
}

#[test]
fn the_flat_impact_converges_to_the_newmark_result() {
    // Peak contact force of the flat impact at 300 km/h, converged in Δt.
    let peak = |integ: &str, dt: &str| {
        let s = scenario(&[
            "solver.duration_s=0.03",
            "run.start_x_m=88",
            integ,
            "solver.hht_alpha=-0.1",
            dt,
        ]);
        run_speed(&s, 300.0, &mut |_, _| {})
            .unwrap()
            .summary
            .max_contact_force_n
    };
    let newmark = peak("solver.integrator=newmark", "solver.dt_s=2.5e-6");
    let coarse = peak("solver.integrator=hht", "solver.dt_s=2e-5");
    let fine = peak("solver.integrator=hht", "solver.dt_s=2.5e-6");
    assert!(rel(fine, newmark) < 5e-3, "HHT {fine} vs Newmark {newmark}");
    assert!(
        (fine - newmark).abs() < (coarse - newmark).abs(),
        "no convergence: {coarse} → {fine} vs {newmark}"
    );
}

#[test]
fn co_simulated_hht_and_generalized_alpha_equal_in_process() {
    for (mode, scheme) in [VehicleCoupling::Exact, VehicleCoupling::Iterations]
        .into_iter()
        .flat_map(|m| DAMPED.iter().map(move |s| (m, s)))
    {
        let s = scenario(&[
            scheme[0],
            scheme[1],
            "solver.duration_s=0.05",
            "run.start_x_m=88",
        ]);
        let reference = run_speed(&s, 300.0, &mut |_, _| {}).unwrap();
        let mut link = DirectLink::new(Session::new(&s, 0).unwrap());
        let run = run_vehicle(&mut link, &s, 300.0, mode).unwrap();
        let worst = run
            .history
            .iter()
            .zip(&reference.history)
            .fold(0.0_f64, |w, (a, b)| {
                w.max((a.contact_force_n - b.contact_force_n).abs())
            });
        assert!(
            worst <= 1e-9 * reference.summary.max_contact_force_n,
            "{mode:?}, {scheme:?}: {worst} N"
        );
    }
}

#[test]
fn generalized_alpha_without_damping_follows_newmark_and_its_impact_converges() {
    // ρ∞ = 1 (α_m = α_f = ½) satisfies the trapezoidal rule's equations in exact arithmetic
    // from an equilibrium start; the runs agree to round-off.
    let base = ["solver.duration_s=0.05", "run.start_x_m=88"];
    let nm = scenario(&[base[0], base[1], "solver.integrator=newmark"]);
    let ga = scenario(&[
        base[0],
        base[1],
        "solver.integrator=generalized-alpha",
        "solver.rho_infinity=1",
    ]);
    let a = run_speed(&nm, 300.0, &mut |_, _| {}).unwrap();
    let b = run_speed(&ga, 300.0, &mut |_, _| {}).unwrap();
    let worst = a.history.iter().zip(&b.history).fold(0.0_f64, |w, (x, y)| {
        w.max((x.contact_force_n - y.contact_force_n).abs())
    });
    assert!(
        worst <= 1e-7 * a.summary.max_contact_force_n,
        "{worst} N of {}",
        a.summary.max_contact_force_n
    );
    // With damping, the flat's peak converges to Newmark's as Δt falls.
    let peak = |integ: &[&str], dt: &str| {
        let mut sets = vec!["solver.duration_s=0.03", "run.start_x_m=88.5", dt];
        sets.extend_from_slice(integ);
        run_speed(&scenario(&sets), 300.0, &mut |_, _| {})
            .unwrap()
            .summary
            .max_contact_force_n
    };
    let reference = peak(&["solver.integrator=newmark"], "solver.dt_s=2.5e-6");
    let e: Vec<f64> = ["solver.dt_s=2e-5", "solver.dt_s=1e-5", "solver.dt_s=5e-6"]
        .iter()
        .map(|dt| {
            rel(
                peak(
                    &[
                        "solver.integrator=generalized-alpha",
                        "solver.rho_infinity=0.6",
                    ],
                    dt,
                ),
                reference,
            )
        })
        .collect();
    assert!(e[2] < 0.01, "peaks vs Newmark at 2.5 µs: {e:?}");
    assert!(e[2] < e[0], "converging: {e:?}");
}
