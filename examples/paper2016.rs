//! Reproduces the seed paper's peak responses through the library API, at the paper's time step
//! and at a converged one.
//!
//! `cargo run --release --example paper2016`

use railtrack::scenario::Scenario;
use railtrack::sim::run_speed;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let paper = Scenario::paper2016();
    println!(
        "{:>10} {:>9} {:>12} {:>10} {:>10} {:>11}",
        "dt (s)", "km/h", "acc (m/s²)", "vel (m/s)", "disp (mm)", "Q max (kN)"
    );
    for dt in [1e-4, 1e-5] {
        let mut s = paper.clone();
        s.solver.dt_s = dt;
        s.validate()?;
        for &v in &s.run.speeds_kmh {
            let r = run_speed(&s, v, &mut |_, _| {})?.summary;
            println!(
                "{dt:>10.0e} {v:>9} {:>12.0} {:>10.3} {:>10.3} {:>11.1}",
                r.max_rail_acceleration_m_s2,
                r.max_rail_velocity_m_s,
                r.max_rail_displacement_m * 1e3,
                r.max_contact_force_n / 1e3
            );
        }
    }
    Ok(())
}
