//! The rail under a moving wheel on the 3-D track against the mesh: the roll `φ` and the
//! running surface's lateral displacement `v + h φ` under a wheel with a vertical load, a
//! lateral force on the running surface and a contact offset, moving at constant speed along a
//! 30 m track, at 1, 2, 4, 8 and 16 elements per bay against 64.
//!
//! ```text
//! cargo run --release --example load_point_convergence
//! ```
//!
//! Prints for the rail without and with its stiffness-proportional damping, per mesh, the largest |φ| and |v + h φ| under the wheel over the passage and the
//! largest difference of each history from the 64-element one, relative to that one's peak
//! (the guide's table "The rail under a wheel between nodes").

use railtrack::scenario::model::TrackModel;
use railtrack::scenario::Scenario;
use railtrack::track::LocalTrack;

/// Vertical load, N; lateral force on the running surface, N; contact offset, m.
const Q_N: f64 = 1.0e5;
const Y_N: f64 = 3.0e4;
const E_M: f64 = 0.01;
/// Speed, m/s; start and end of the passage, m.
const V_M_S: f64 = 100.0 / 3.6;
const X0_M: f64 = 12.0;
const X1_M: f64 = 18.0;

/// The roll (rad) and `v + h φ` (m) under the wheel at the end of every step.
fn passage(
    elements_per_bay: usize,
    rail_damping: bool,
) -> Result<Vec<(f64, f64)>, Box<dyn std::error::Error>> {
    let s = Scenario::paper2016_with(|s| {
        s.track.model = TrackModel::ThreeD;
        s.track.length_m = 30.0;
        s.track.elements_per_bay = elements_per_bay;
        s.run.start_x_m = X0_M;
        s.run.probe_x_m = 15.0;
        if !rail_damping {
            s.track.rail.rayleigh_beta = 0.0;
        }
    })?;
    let dt = s.solver.dt_s;
    let mut track = LocalTrack::new(&s.track, s.solver.integrator().as_ref(), dt, 1, &[15.0])?;
    track.set_static_3d(&[(X0_M, Q_N)], &[Y_N], &[E_M])?;
    let steps = ((X1_M - X0_M) / (V_M_S * dt)).round() as usize;
    let mut out = Vec::with_capacity(steps);
    for k in 1..=steps {
        let x = X0_M + V_M_S * dt * k as f64;
        track.begin(&[x])?;
        track.finish_3d(&[Q_N], &[Y_N], &[E_M]);
        track.commit();
        let l = track.lateral_at_on(x, 0, false)?;
        out.push((l.roll_rad, l.lat_disp_m));
    }
    Ok(out)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("Without the rail's stiffness-proportional damping (track.rail.rayleigh_beta = 0):");
    table(false)?;
    println!(
        "\nWith it (the seed's rayleigh_beta: Kelvin-Voigt damping under a moving wheel, whose \
         dissipation has no mesh limit):"
    );
    table(true)
}

/// The table for one rail damping.
fn table(rail_damping: bool) -> Result<(), Box<dyn std::error::Error>> {
    let reference = passage(64, rail_damping)?;
    let peak = |r: &[(f64, f64)], f: fn(&(f64, f64)) -> f64| {
        r.iter().map(|p| f(p).abs()).fold(0.0_f64, f64::max)
    };
    let (roll_ref, head_ref) = (peak(&reference, |p| p.0), peak(&reference, |p| p.1));
    println!("elements per bay | max |roll| mrad | max diff % | max |v + h phi| mm | max diff %");
    for epb in [1, 2, 4, 8, 16, 64] {
        let r = if epb == 64 {
            reference.clone()
        } else {
            passage(epb, rail_damping)?
        };
        let diff = |f: fn(&(f64, f64)) -> f64| {
            r.iter()
                .zip(&reference)
                .map(|(a, b)| (f(a) - f(b)).abs())
                .fold(0.0_f64, f64::max)
        };
        println!(
            "{epb:>16} | {:>15.4} | {:>10.2} | {:>18.5} | {:>10.2}",
            peak(&r, |p| p.0) * 1e3,
            diff(|p| p.0) / roll_ref * 100.0,
            peak(&r, |p| p.1) * 1e3,
            diff(|p| p.1) / head_ref * 100.0,
        );
    }
    Ok(())
}
