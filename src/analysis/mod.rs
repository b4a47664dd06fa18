//! Analyses of the track without time stepping: static deflection under point loads
//! (`railtrack static`) and the point receptance in the frequency domain
//! (`railtrack receptance`, [`receptance`]).

pub mod receptance;

use serde::Serialize;

use crate::scenario::model::{Track, TrackModel};
use crate::scenario::Scenario;
use crate::sim::scenario_vehicle;
use crate::track::fem::DofMap;
use crate::track::lateral::{LateralLoad, LateralSystem, SleeperLateral};
use crate::track::{TrackError, TrackSystem};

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
    /// Displacement of rail 1, m (two rails; 0 otherwise).
    pub rail_1_disp_m: f64,
    /// Bending moment of rail 1, N·m (two rails; 0 otherwise).
    pub rail_1_moment_n_m: f64,
    /// 3-D track: lateral displacement of rail 0's shear centre, m (towards rail 1; 0 on the
    /// vertical track).
    pub rail_0_lat_disp_m: f64,
    /// 3-D track: roll of rail 0, rad (positive moves the head towards rail 1).
    pub rail_0_roll_rad: f64,
    /// 3-D track, two rails: lateral displacement of rail 1's shear centre, m.
    pub rail_1_lat_disp_m: f64,
    /// 3-D track, two rails: roll of rail 1, rad.
    pub rail_1_roll_rad: f64,
    /// The deck under the rail node, m (downward positive; NaN off the decks, blank in the
    /// file; only on a track with a bridge).
    pub bridge_disp_m: f64,
    /// Slab track: the slab under the rail node, m (downward positive; NaN on ballasted track).
    pub slab_disp_m: f64,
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
    /// Sleeper roll, rad (two rails: positive when the seat of rail 0 goes down; 0 otherwise).
    pub sleeper_roll_rad: f64,
    /// Pad force at the seat of rail 1, N (two rails; `pad_force_n` is then rail 0's seat).
    pub pad_force_rail_1_n: f64,
    /// Ballast force under the seat of rail 1, N (two rails; `ballast_force_n` is then rail
    /// 0's seat).
    pub ballast_force_rail_1_n: f64,
    /// 3-D track: lateral displacement of the sleeper, m (towards rail 1).
    pub sleeper_lat_disp_m: f64,
}

/// The static deflection of a track.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticResult {
    /// Rails of the track (1 or 2).
    pub rails: usize,
    /// Whether the lateral and roll values were solved (`track.model = "3d"`).
    pub three_d: bool,
    /// Whether the track has a bridge (then `bridge_disp_m` is a column).
    pub bridges: bool,
    /// Whether the track is slab track (then `slab_disp_m` is a column).
    pub slab: bool,
    /// The point loads.
    pub loads: Vec<StaticLoad>,
    /// Every rail node.
    pub rail: Vec<RailNode>,
    /// Every sleeper.
    pub sleepers: Vec<SleeperNode>,
    /// The rail at every load point (`static_loads.csv`), in the order of `loads`.
    pub load_points: Vec<LoadPoint>,
}

/// The rail under one load (a row of `static_loads.csv`): the nodal solution plus the response
/// of the load's element to the loads it carries ([`crate::track::fem::clamped_deflection`]),
/// exact for any mesh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadPoint {
    /// Position, m.
    pub x_m: f64,
    /// The load's rail (0 or 1).
    pub rail: u8,
    /// Rail displacement at the load point, m (downward positive).
    pub rail_disp_m: f64,
    /// 3-D track: lateral displacement of the shear centre there, m (towards rail 1; NaN on
    /// the vertical track).
    pub rail_lat_disp_m: f64,
    /// 3-D track: lateral displacement of the running surface `v + h φ`, m.
    pub rail_lat_disp_head_m: f64,
    /// 3-D track: roll, rad (positive moves the head towards rail 1).
    pub rail_roll_rad: f64,
}

/// A named column of a static result.
pub type Column = (&'static str, Vec<f64>);

impl StaticResult {
    /// The columns of `static_rail.csv`, in order: `x_m`, `rail_0_disp_m`,
    /// `rail_0_moment_n_m`; with two rails `rail_1_disp_m`, `rail_1_moment_n_m`; on the 3-D
    /// track `rail_<r>_lat_disp_m` and `rail_<r>_roll_rad` of each rail.
    #[must_use]
    pub fn rail_columns(&self) -> Vec<Column> {
        let col = |f: fn(&RailNode) -> f64| self.rail.iter().map(f).collect::<Vec<f64>>();
        let mut c: Vec<Column> = vec![
            ("x_m", col(|n| n.x_m)),
            ("rail_0_disp_m", col(|n| n.rail_0_disp_m)),
            ("rail_0_moment_n_m", col(|n| n.rail_0_moment_n_m)),
        ];
        if self.rails == 2 {
            c.push(("rail_1_disp_m", col(|n| n.rail_1_disp_m)));
            c.push(("rail_1_moment_n_m", col(|n| n.rail_1_moment_n_m)));
        }
        if self.three_d {
            c.push(("rail_0_lat_disp_m", col(|n| n.rail_0_lat_disp_m)));
            c.push(("rail_0_roll_rad", col(|n| n.rail_0_roll_rad)));
            if self.rails == 2 {
                c.push(("rail_1_lat_disp_m", col(|n| n.rail_1_lat_disp_m)));
                c.push(("rail_1_roll_rad", col(|n| n.rail_1_roll_rad)));
            }
        }
        if self.bridges {
            c.push(("bridge_disp_m", col(|n| n.bridge_disp_m)));
        }
        if self.slab {
            c.push(("slab_disp_m", col(|n| n.slab_disp_m)));
        }
        c
    }

    /// The columns of `static_sleepers.csv`, in order: `x_m`, `sleeper_disp_m`,
    /// `pad_force_n`, `ballast_force_n`; with two rails `sleeper_roll_rad`,
    /// `pad_force_rail_1_n`, `ballast_force_rail_1_n`; on the 3-D track `sleeper_lat_disp_m`.
    #[must_use]
    pub fn sleeper_columns(&self) -> Vec<Column> {
        let col = |f: fn(&SleeperNode) -> f64| self.sleepers.iter().map(f).collect::<Vec<f64>>();
        let mut c: Vec<Column> = vec![
            ("x_m", col(|n| n.x_m)),
            ("sleeper_disp_m", col(|n| n.sleeper_disp_m)),
            ("pad_force_n", col(|n| n.pad_force_n)),
            ("ballast_force_n", col(|n| n.ballast_force_n)),
        ];
        if self.rails == 2 {
            c.push(("sleeper_roll_rad", col(|n| n.sleeper_roll_rad)));
            c.push(("pad_force_rail_1_n", col(|n| n.pad_force_rail_1_n)));
            c.push(("ballast_force_rail_1_n", col(|n| n.ballast_force_rail_1_n)));
        }
        if self.three_d {
            c.push(("sleeper_lat_disp_m", col(|n| n.sleeper_lat_disp_m)));
        }
        c
    }
}

pub use crate::track::lateral::MAX_CONTACT_OFFSET_M;

/// A static point load: its vertical force on a rail and, on the 3-D track, its lateral force
/// on the running surface and the contact point's offset from the rail's centre line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticLoad {
    /// Position, m.
    pub x_m: f64,
    /// Vertical force `P`, N (downward positive).
    pub vertical_n: f64,
    /// Rail (0 or 1).
    pub rail: u8,
    /// Lateral force `Y`, N (towards rail 1; 3-D track).
    pub lateral_n: f64,
    /// Contact offset `e` from the rail's centre line, m (towards rail 1; 3-D track).
    pub offset_m: f64,
}

impl From<(f64, f64, u8)> for StaticLoad {
    fn from((x_m, vertical_n, rail): (f64, f64, u8)) -> Self {
        Self {
            x_m,
            vertical_n,
            rail,
            lateral_n: 0.0,
            offset_m: 0.0,
        }
    }
}

/// The built-in vehicle's static wheel loads with its leading wheel at `run.probe_x_m`.
///
/// # Errors
/// A vehicle model that cannot be used, or a wheel off the track.
pub fn default_loads(scenario: &Scenario) -> Result<Vec<(f64, f64, u8)>, String> {
    if scenario.vehicle.kind == crate::scenario::model::VehicleKind::MovingLoads {
        return Ok(moving_loads_at_probe(scenario));
    }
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
        out.push((x, p, vehicle.wheel_rails.get(j).copied().unwrap_or(0)));
    }
    Ok(out)
}

/// A moving-load train with its first axle at `run.probe_x_m`: each load on every rail, the
/// loads off the track left out.
fn moving_loads_at_probe(scenario: &Scenario) -> Vec<(f64, f64, u8)> {
    let v = &scenario.vehicle;
    let len = scenario.track.modelled_length_m();
    let x0 = scenario.run.probe_x_m;
    let mut out = Vec::new();
    for (&o, &p) in v.axle_offsets_m.iter().zip(&v.axle_loads_n) {
        let x = x0 - o;
        if (0.0..=len).contains(&x) {
            for r in 0..scenario.track.rails.max(1) {
                out.push((x, p, r));
            }
        }
    }
    out
}

/// Solves `K u = Σ N(x_j) P_j` for loads on rail 0 and evaluates the rail and sleeper results.
///
/// # Errors
/// A load off the track or a singular stiffness.
pub fn static_analysis(
    scenario: &Scenario,
    loads: &[(f64, f64)],
) -> Result<StaticResult, TrackError> {
    let l: Vec<(f64, f64, u8)> = loads.iter().map(|&(x, p)| (x, p, 0)).collect();
    static_analysis_rails(scenario, &l)
}

/// As [`static_analysis`] with the rail of each load `(x_m, P_n, rail)`. A two-rail track is
/// solved as its symmetric and antisymmetric parts ([`crate::track::LocalTrack`]).
///
/// # Errors
/// A load off the track, a rail the track does not have, or a singular stiffness.
pub fn static_analysis_rails(
    scenario: &Scenario,
    loads: &[(f64, f64, u8)],
) -> Result<StaticResult, TrackError> {
    let l: Vec<StaticLoad> = loads.iter().map(|&l| l.into()).collect();
    static_analysis_loads(scenario, &l)
}

/// The static deflection under `loads`: the vertical track always; on the 3-D track
/// (`track.model = "3d"`) also the lateral–torsional one ([`crate::track::lateral`]) under the
/// loads' lateral forces and the moments `h Y + e P` of their offsets. A two-rail track is
/// solved as its symmetric and antisymmetric parts.
///
/// # Errors
/// A load off the track, a rail the track does not have, a lateral force or offset on the
/// vertical track, or a singular stiffness.
pub fn static_analysis_loads(
    scenario: &Scenario,
    loads: &[StaticLoad],
) -> Result<StaticResult, TrackError> {
    let t = &scenario.track;
    let rails = usize::from(t.rails.max(1));
    if let Some((j, l)) = loads
        .iter()
        .enumerate()
        .find(|(_, l)| usize::from(l.rail) >= rails)
    {
        return Err(TrackError::Rail {
            wheel: j,
            rail: l.rail,
            rails,
        });
    }
    let three_d = t.model == TrackModel::ThreeD;
    if !three_d {
        if let Some((j, _)) = loads
            .iter()
            .enumerate()
            .find(|(_, l)| l.lateral_n != 0.0 || l.offset_m != 0.0)
        {
            return Err(TrackError::NeedsThreeD {
                what: format!("load {j} has a lateral force or a contact offset"),
            });
        }
    }
    let parts: Vec<Track> = if rails == 2 {
        let (s, a) = crate::track::two_rail_parts(t);
        vec![s, a]
    } else {
        vec![t.clone()]
    };
    // Part k of a load on rail r: the whole load with one rail; with two, half of it on the
    // symmetric part and σ_r times half on the antisymmetric one.
    let share = |k: usize, r: u8| match (rails, k) {
        (1, _) => 1.0,
        (_, 0) => 0.5,
        _ => 0.5 * sign(r),
    };
    let mut us = Vec::new();
    let mut systems = Vec::new();
    for (k, p) in parts.iter().enumerate() {
        let sys = TrackSystem::new(p);
        let l: Vec<(f64, f64)> = loads
            .iter()
            .map(|l| (l.x_m, share(k, l.rail) * l.vertical_n))
            .collect();
        us.push(sys.static_displacement(&l)?);
        systems.push(sys);
    }
    let lateral = if three_d {
        let mut out = Vec::new();
        let h = t.rail.head_height_m;
        for (k, p) in parts.iter().enumerate() {
            let held = if k == 0 {
                SleeperLateral::Free
            } else {
                SleeperLateral::Held
            };
            let sys = LateralSystem::new(p, held)?;
            let l: Vec<LateralLoad> = loads
                .iter()
                .map(|l| {
                    let f = share(k, l.rail);
                    LateralLoad::of_wheel(l.x_m, f * l.vertical_n, f * l.lateral_n, l.offset_m, h)
                })
                .collect();
            let u = sys.static_displacement(&l)?;
            out.push((sys, u));
        }
        Some(out)
    } else {
        None
    };
    let mut result = vertical_result(t, rails, &systems, &us);
    result.load_points = vertical_load_points(t, loads, &systems, &us);
    if let Some(parts) = &lateral {
        add_lateral_result(&mut result, rails, parts);
        add_lateral_load_points(t, &mut result, loads, parts);
    }
    result.three_d = three_d;
    result.loads = loads.to_vec();
    Ok(result)
}

/// `+1` on rail 0, `−1` on rail 1: the sign of the antisymmetric part on each rail.
fn sign(r: u8) -> f64 {
    if r == 0 {
        1.0
    } else {
        -1.0
    }
}

/// The rail and sleeper rows of the vertical track from its parts' displacements.
fn vertical_result(
    t: &Track,
    rails: usize,
    systems: &[TrackSystem],
    us: &[Vec<f64>],
) -> StaticResult {
    let d = systems[0].dofs();
    let ei = t.rail.bending_stiffness_nm2();
    let le = d.element_length_m;
    let on = |r: u8, f: &dyn Fn(&DofMap, &[f64]) -> f64| on_rail(systems, us, r, f);
    let mut rail = Vec::with_capacity(d.rail_w.len());
    for k in 0..d.rail_w.len() {
        let x = if k + 1 == d.rail_w.len() {
            d.length_m()
        } else {
            k as f64 * le
        };
        let m = |r: u8| {
            on(r, &|d, u| {
                d.bending_moment_at(x, ei).map_or(f64::NAN, |f| f.apply(u))
            })
        };
        let w = |r: u8| on(r, &|d, u| u[d.rail_w[k]]);
        rail.push(RailNode {
            x_m: x,
            rail_0_disp_m: w(0),
            rail_0_moment_n_m: m(0),
            rail_1_disp_m: if rails == 2 { w(1) } else { 0.0 },
            rail_1_moment_n_m: if rails == 2 { m(1) } else { 0.0 },
            rail_0_lat_disp_m: 0.0,
            rail_0_roll_rad: 0.0,
            rail_1_lat_disp_m: 0.0,
            rail_1_roll_rad: 0.0,
            bridge_disp_m: d.locate_deck(x).map_or(f64::NAN, |p| p.interpolate(&us[0])),
            slab_disp_m: d.locate_slab(x).map_or(f64::NAN, |p| p.interpolate(&us[0])),
        });
    }
    let sleepers = sleeper_rows(t, rails, systems, us);
    StaticResult {
        rails,
        three_d: false,
        bridges: !t.bridges.is_empty(),
        slab: t.is_slab(),
        loads: Vec::new(),
        rail,
        sleepers,
        load_points: Vec::new(),
    }
}

/// The rail's vertical displacement under each load: the parts' nodal solution interpolated
/// at the load, plus the bubble of every load on the same rail in the same rail element (the
/// element clamped at its nodes, Euler–Bernoulli or Timoshenko as the rail's elements).
fn vertical_load_points(
    t: &Track,
    loads: &[StaticLoad],
    systems: &[TrackSystem],
    us: &[Vec<f64>],
) -> Vec<LoadPoint> {
    let bubble = crate::track::fem::RailBubble::vertical(t, systems[0].dofs());
    loads
        .iter()
        .map(|l| {
            let nodal = on_rail(systems, us, l.rail, &|d, u| {
                d.locate(l.x_m).map_or(f64::NAN, |p| p.interpolate(u))
            });
            let bubble: f64 = loads
                .iter()
                .filter(|o| o.rail == l.rail)
                .map(|o| o.vertical_n * bubble.deflection(l.x_m, o.x_m))
                .sum();
            LoadPoint {
                x_m: l.x_m,
                rail: l.rail,
                rail_disp_m: nodal + bubble,
                rail_lat_disp_m: f64::NAN,
                rail_lat_disp_head_m: f64::NAN,
                rail_roll_rad: f64::NAN,
            }
        })
        .collect()
}

/// A quantity `f` of the track on rail `r` from its parts' displacements: one rail, the part
/// itself; two rails `s + σ_r a`, each part with its own numbering (a deck is in the symmetric
/// part only).
fn on_rail(
    systems: &[TrackSystem],
    us: &[Vec<f64>],
    r: u8,
    f: &dyn Fn(&DofMap, &[f64]) -> f64,
) -> f64 {
    let part = |k: usize| f(systems[k].dofs(), &us[k]);
    if systems.len() == 1 {
        part(0)
    } else {
        part(0) + sign(r) * part(1)
    }
}

/// The sleeper rows of the vertical track from its parts' displacements (each part with its
/// own numbering: a deck is in the symmetric part only).
fn sleeper_rows(
    t: &Track,
    rails: usize,
    systems: &[TrackSystem],
    us: &[Vec<f64>],
) -> Vec<SleeperNode> {
    let d = systems[0].dofs();
    let on = |r: u8, f: &dyn Fn(&DofMap, &[f64]) -> f64| on_rail(systems, us, r, f);
    let half = 0.5 * t.rail_spacing_m;
    let mut sleepers = Vec::with_capacity(d.sleeper.len());
    for i in 0..d.sleeper.len() {
        let sup = t.support(i);
        let seat = |r: u8| -> (f64, f64) {
            let w = on(r, &|d, u| u[d.rail_w[i * d.elements_per_bay]]);
            let z = on(r, &|d, u| u[d.sleeper[i]]);
            // On a deck the ballast acts between the sleeper and the deck under it.
            let y = d.sleeper_deck_dof(i).map_or(0.0, |y| us[0][y]);
            let ballast = if sup.is_unilateral() || sup.settlement_m > 0.0 {
                sup.ballast_force_n(z, 0.0)
            } else {
                sup.ballast_stiffness_n_m * (z - y)
            };
            (sup.pad_stiffness_n_m * (w - z), ballast)
        };
        let (p0, b0) = seat(0);
        let (p1, b1) = if rails == 2 { seat(1) } else { (0.0, 0.0) };
        let roll = if rails == 2 {
            us[1][systems[1].dofs().sleeper[i]] / half
        } else {
            0.0
        };
        sleepers.push(SleeperNode {
            x_m: i as f64 * d.sleeper_spacing_m,
            sleeper_disp_m: us[0][d.sleeper[i]],
            pad_force_n: p0,
            ballast_force_n: b0,
            sleeper_roll_rad: roll,
            pad_force_rail_1_n: p1,
            ballast_force_rail_1_n: b1,
            sleeper_lat_disp_m: 0.0,
        });
    }
    sleepers
}

/// Fills the lateral and roll values of `result` from the lateral–torsional parts.
/// The lateral displacement and roll under each load on the 3-D track: the parts' nodal
/// solution interpolated at the load, plus the bubbles of the loads on the same rail in the same
/// element (lateral bending clamped at the nodes under `Y`, torsion clamped under `h Y + e P`).
fn add_lateral_load_points(
    t: &Track,
    result: &mut StaticResult,
    loads: &[StaticLoad],
    parts: &[(LateralSystem, Vec<f64>)],
) {
    let h = t.rail.head_height_m;
    let d = parts[0].0.dofs();
    let n_el = d.rail_v.len() - 1;
    let le = d.element_length_m;
    let bubble = crate::track::fem::RailBubble::lateral(t, le, le * n_el as f64, n_el);
    let nodal = |rail: u8, x: f64| -> (f64, f64) {
        let at = |k: usize| {
            let (sys, u) = &parts[k];
            sys.locate(x)
                .map_or((f64::NAN, f64::NAN), |p| (p.lateral(u), p.roll(u)))
        };
        let (v, p) = at(0);
        if parts.len() == 1 {
            (v, p)
        } else {
            let (va, pa) = at(1);
            (v + sign(rail) * va, p + sign(rail) * pa)
        }
    };
    for (lp, l) in result.load_points.iter_mut().zip(loads) {
        let (mut v, mut phi) = nodal(l.rail, l.x_m);
        for o in loads.iter().filter(|o| o.rail == l.rail) {
            v += o.lateral_n * bubble.deflection(l.x_m, o.x_m);
            phi += (h * o.lateral_n + o.offset_m * o.vertical_n) * bubble.twist(l.x_m, o.x_m);
        }
        lp.rail_lat_disp_m = v;
        lp.rail_roll_rad = phi;
        lp.rail_lat_disp_head_m = v + h * phi;
    }
}

fn add_lateral_result(
    result: &mut StaticResult,
    rails: usize,
    parts: &[(LateralSystem, Vec<f64>)],
) {
    // The value of rail r at rail node `node`, DOF `offset` (0: v, 2: φ) of the node: each
    // part has its own numbering (the held sleepers have no DOF).
    let on = |r: u8, node: usize, offset: usize| {
        let at = |k: usize| {
            let (sys, u) = &parts[k];
            u[sys.dofs().rail_v[node] + offset]
        };
        if rails == 1 {
            at(0)
        } else {
            at(0) + sign(r) * at(1)
        }
    };
    for (node, n) in result.rail.iter_mut().enumerate() {
        n.rail_0_lat_disp_m = on(0, node, 0);
        n.rail_0_roll_rad = on(0, node, 2);
        if rails == 2 {
            n.rail_1_lat_disp_m = on(1, node, 0);
            n.rail_1_roll_rad = on(1, node, 2);
        }
    }
    let (sys, u) = &parts[0];
    for (n, s) in result.sleepers.iter_mut().zip(&sys.dofs().sleeper) {
        // Only the symmetric part moves the sleepers.
        n.sleeper_lat_disp_m = s.map_or(0.0, |s| u[s]);
    }
}

/// Checks point loads `(x_m, P_n, rail)` against the scenario's track: every position on the
/// modelled track, every load finite, every rail one the track has. `name(i)` names load `i` in
/// the message (`--load 90:8e4` on the command line, `loads[0]` in Python).
///
/// # Errors
/// The first bad load: its name, the value and the allowed range.
pub fn check_loads(
    scenario: &Scenario,
    loads: &[(f64, f64, u8)],
    name: impl Fn(usize) -> String,
) -> Result<(), String> {
    let len = scenario.track.modelled_length_m();
    let rails = scenario.track.rails;
    for (i, &(x, p, rail)) in loads.iter().enumerate() {
        if !(x.is_finite() && (0.0..=len).contains(&x)) {
            return Err(format!(
                "{}: x = {x} m is off the track [0, {len}] m",
                name(i)
            ));
        }
        if !p.is_finite() {
            return Err(format!("{}: P = {p} N: must be finite", name(i)));
        }
        if rail >= rails {
            return Err(format!(
                "{}: rail {rail}: the track has {rails} rail(s) (track.rails)",
                name(i)
            ));
        }
    }
    Ok(())
}

/// Parses `--load X_M:P_N` (e.g. `90.0:84000`).
///
/// # Errors
/// A text naming the argument and what is wrong.
pub fn parse_load(arg: &str) -> Result<(f64, f64), String> {
    let (x, p, _) = parse_load_rail(arg)?;
    Ok((x, p))
}

/// Parses `--load X_M:P_N[:RAIL[:Y_N[:E_M]]]`: position, vertical load, rail (default 0), and
/// on the 3-D track the lateral force (N, towards rail 1) and the contact offset from the
/// rail's centre line (m, towards rail 1), both default 0 (e.g. `90.0:84000:1:20000:0.01`).
///
/// # Errors
/// A text naming the argument and what is wrong.
pub fn parse_static_load(arg: &str) -> Result<StaticLoad, String> {
    let fields: Vec<&str> = arg.split(':').collect();
    if !(2..=5).contains(&fields.len()) {
        return Err(format!(
            "--load {arg}: expected X_M:P_N[:RAIL[:Y_N[:E_M]]], e.g. --load 90.0:84000, \
             90.0:84000:1 or (track.model = \"3d\") 90.0:84000:0:20000:0.01"
        ));
    }
    let (x, p, rail) = parse_load_rail(&fields[..fields.len().min(3)].join(":"))?;
    let number = |k: usize, what: &str, unit: &str| -> Result<f64, String> {
        match fields.get(k) {
            None => Ok(0.0),
            Some(f) => match f.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(format!(
                    "--load {arg}: {what} {f:?} is not a finite number ({unit})"
                )),
            },
        }
    };
    let lateral_n = number(3, "lateral force", "N")?;
    let offset_m = number(4, "contact offset", "m")?;
    Ok(StaticLoad {
        x_m: x,
        vertical_n: p,
        rail,
        lateral_n,
        offset_m,
    })
}

/// Checks [`StaticLoad`]s as [`check_loads`], and their lateral part: a lateral force or an
/// offset only on the 3-D track, the offset within ±[`MAX_CONTACT_OFFSET_M`].
///
/// # Errors
/// The first bad load: its name, the value and the allowed range.
pub fn check_static_loads(
    scenario: &Scenario,
    loads: &[StaticLoad],
    name: impl Fn(usize) -> String,
) -> Result<(), String> {
    let vertical: Vec<(f64, f64, u8)> = loads
        .iter()
        .map(|l| (l.x_m, l.vertical_n, l.rail))
        .collect();
    check_loads(scenario, &vertical, &name)?;
    for (i, l) in loads.iter().enumerate() {
        if scenario.track.model != TrackModel::ThreeD && (l.lateral_n != 0.0 || l.offset_m != 0.0) {
            return Err(format!(
                "{}: a lateral force (Y = {} N) or contact offset (e = {} m) needs \
                 track.model = \"3d\" (the track is {})",
                name(i),
                l.lateral_n,
                l.offset_m,
                scenario.track.model
            ));
        }
        if !l.lateral_n.is_finite() {
            return Err(format!(
                "{}: Y = {} N: must be finite",
                name(i),
                l.lateral_n
            ));
        }
        if !l.offset_m.is_finite() || l.offset_m.abs() > MAX_CONTACT_OFFSET_M {
            return Err(format!(
                "{}: contact offset e = {} m must be in [-{MAX_CONTACT_OFFSET_M}, \
                 {MAX_CONTACT_OFFSET_M}] m (on the rail head)",
                name(i),
                l.offset_m
            ));
        }
    }
    Ok(())
}

/// Parses `--load X_M:P_N[:RAIL]` (e.g. `90.0:84000:1`; the rail defaults to 0).
///
/// # Errors
/// A text naming the argument and what is wrong.
pub fn parse_load_rail(arg: &str) -> Result<(f64, f64, u8), String> {
    let mut parts = arg.splitn(3, ':');
    let (x, p, rail) = match (parts.next(), parts.next(), parts.next()) {
        (Some(x), Some(p), r) => (x, p, r),
        _ => {
            return Err(format!(
                "--load {arg}: expected X_M:P_N[:RAIL], e.g. --load 90.0:84000 or 90.0:84000:1"
            ))
        }
    };
    let rail = match rail.map(str::trim) {
        None => 0,
        Some("0") => 0,
        Some("1") => 1,
        Some(r) => return Err(format!("--load {arg}: rail {r:?} must be 0 or 1")),
    };
    let (x, p) = (x, p);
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
    Ok((x, p, rail))
}
