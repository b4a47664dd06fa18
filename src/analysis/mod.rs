//! Analyses of the track without time stepping: static deflection under point loads
//! (`railtrack static`) and the point receptance in the frequency domain
//! (`railtrack receptance`, [`receptance`]).

pub mod receptance;

use serde::Serialize;

use crate::scenario::Scenario;
use crate::sim::scenario_vehicle;
use crate::solver::{TrackError, TrackSystem};

/// Static results at one rail node (a row of `static_rail.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RailNode {
    /// Position, m.
    pub x_m: f64,
    /// Rail displacement, m (downward positive, from the equilibrium under own weight).
    pub rail_0_disp_m: f64,
    /// Rail bending moment `−EI w''`, N·m (sagging positive; the mean of both elements at a
    /// node).
    pub rail_0_moment_n_m: f64,
}

/// Static results at one sleeper (a row of `static_sleepers.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SleeperNode {
    /// Position, m.
    pub x_m: f64,
    /// Sleeper displacement, m.
    pub sleeper_disp_m: f64,
    /// Pad force `k_p (w − z)`, N (compressive positive).
    pub pad_force_n: f64,
    /// Ballast force `k_b z`, N (compressive positive).
    pub ballast_force_n: f64,
}

/// The static deflection of a track.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticResult {
    /// The point loads `(x_m, P_n)`.
    pub loads: Vec<(f64, f64)>,
    /// Every rail node.
    pub rail: Vec<RailNode>,
    /// Every sleeper.
    pub sleepers: Vec<SleeperNode>,
}

/// The built-in vehicle's static wheel loads with its leading wheel at `run.probe_x_m`.
///
/// # Errors
/// A vehicle model that cannot be used, or a wheel off the track.
pub fn default_loads(scenario: &Scenario) -> Result<Vec<(f64, f64)>, String> {
    let (vehicle, _, _) = scenario_vehicle(scenario, 1.0).map_err(|e| e.to_string())?;
    let loads = vehicle.static_wheel_loads_n().map_err(|e| e.to_string())?;
    let x0 = scenario.run.probe_x_m;
    let len = scenario.track.modelled_length_m();
    let mut out = Vec::new();
    for (j, (&o, &p)) in vehicle.wheel_offsets_m.iter().zip(&loads).enumerate() {
        let x = x0 + o;
        if !(0.0..=len).contains(&x) {
            return Err(format!(
                "wheel {j} of the vehicle with its leading wheel at run.probe_x_m = {x0} m \
                 would be at {x} m, off the track [0, {len}] m: move run.probe_x_m or give \
                 --load"
            ));
        }
        out.push((x, p));
    }
    Ok(out)
}

/// Solves `K u = Σ N(x_j) P_j` and evaluates the rail and sleeper results.
///
/// # Errors
/// A load off the track or a singular stiffness.
pub fn static_analysis(
    scenario: &Scenario,
    loads: &[(f64, f64)],
) -> Result<StaticResult, TrackError> {
    let sys = TrackSystem::new(&scenario.track);
    let u = sys.static_displacement(loads)?;
    let d = sys.dofs();
    let ei = scenario.track.rail.bending_stiffness_nm2();
    let le = d.element_length_m;
    let mut rail = Vec::with_capacity(d.rail_w.len());
    for (k, &w) in d.rail_w.iter().enumerate() {
        let x = if k + 1 == d.rail_w.len() {
            d.length_m()
        } else {
            k as f64 * le
        };
        let m = d.bending_moment_at(x, ei).map_or(f64::NAN, |f| f.apply(&u));
        rail.push(RailNode {
            x_m: x,
            rail_0_disp_m: u[w],
            rail_0_moment_n_m: m,
        });
    }
    let mut sleepers = Vec::with_capacity(d.sleeper.len());
    for (i, &s) in d.sleeper.iter().enumerate() {
        let sup = scenario.track.support(i);
        let (w, z) = (u[d.rail_w[i * d.elements_per_bay]], u[s]);
        sleepers.push(SleeperNode {
            x_m: i as f64 * d.sleeper_spacing_m,
            sleeper_disp_m: z,
            pad_force_n: sup.pad_stiffness_n_m * (w - z),
            ballast_force_n: if sup.ballast_gap_m > 0.0 {
                sup.ballast_stiffness_n_m * (z - sup.ballast_gap_m).max(0.0)
            } else {
                sup.ballast_stiffness_n_m * z
            },
        });
    }
    Ok(StaticResult {
        loads: loads.to_vec(),
        rail,
        sleepers,
    })
}

/// Parses `--load X_M:P_N` (e.g. `90.0:84000`).
///
/// # Errors
/// A text naming the argument and what is wrong.
pub fn parse_load(arg: &str) -> Result<(f64, f64), String> {
    let (x, p) = arg
        .split_once(':')
        .ok_or_else(|| format!("--load {arg}: expected X_M:P_N, e.g. --load 90.0:84000"))?;
    let x: f64 = x
        .trim()
        .parse()
        .map_err(|_| format!("--load {arg}: position {x:?} is not a number (m)"))?;
    let p: f64 = p
        .trim()
        .parse()
        .map_err(|_| format!("--load {arg}: load {p:?} is not a number (N)"))?;
    if !x.is_finite() || !p.is_finite() {
        return Err(format!("--load {arg}: position and load must be finite"));
    }
    Ok((x, p))
}
