//! The one coupled step: a vehicle, its wheels' irregularities and contact laws, and a track —
//! solved together by the compliance method (`docs/ARCHITECTURE.md`). The track is anything
//! that implements [`TrackSide`]: the track of this process ([`SessionTrack`], a
//! [`TrackSession`] — the same typed track-side step that the server, the C ABI, the FMU and the
//! Python package call — in the in-process run) or a co-simulation server reached over a
//! transport (`cosim::vehicle_client::RemoteTrack`).
//!
//! # Time points
//! Each step solves the contact law at the integrator's collocation time `t + θΔt` (θ = 1 for
//! Newmark): the wheel positions, the irregularities, the rail compliance and the vehicle are
//! all taken there, so the contact forces that load the rail over the step are consistent with
//! both bodies. The reported quantities are at `t + Δt`; the reported contact force is the
//! contact law evaluated on the reported wheel and rail displacements, so the columns of a
//! history row are mutually consistent (for Newmark it equals the collocation force exactly).

use std::time::Instant;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::contact::{ContactLaw, ContactNotConverged, ContactSolver};
use crate::integrate::StepCoefficients;
use crate::scenario::irregularity::Irregularities;
use crate::scenario::vehicle::{
    builtin, LinearVehicle, VehicleError, VehicleState, VehicleStepper,
};
use crate::scenario::Scenario;
use crate::track::lateral_part::LateralValues;

mod moving;
mod rails;
mod wheelset;
use crate::track::{
    Coupling, ProbeValues, SessionSetup, StepError, StepInput, TrackSession, WheelSetup, WheelStep,
};
pub use moving::run_moving_loads;
pub use rails::RailPeaks;
pub use wheelset::{LateralWheelset, RailLateral};

/// The track as seen by the coupled step: the compliance form `w = w_free + H Q` of the next
/// step under the wheels, and the commit of a step with known contact forces.
pub trait TrackSide {
    /// Failure of the track side (a solver error, a transport failure or a refusal).
    type Error: std::error::Error + Send + Sync + 'static;

    /// Length of the modelled rail, m.
    fn length_m(&self) -> f64;

    /// Puts the track into static equilibrium under wheel loads `loads_n` (N) at `x_m` (m);
    /// `next_x_c` are the collocation positions of the first step (a remote track prepares the
    /// compliance for them). Afterwards [`Self::rail_disp`] holds the rail under each wheel.
    ///
    /// # Errors
    /// Positions off the track, too many wheels, or the transport.
    fn start(
        &mut self,
        x_m: &[f64],
        loads_n: &[f64],
        radius_m: f64,
        next_x_c: &[f64],
    ) -> Result<(), Self::Error>;

    /// First half of a step with the wheels at the collocation positions `x_c`.
    ///
    /// # Errors
    /// Positions off the track or the transport.
    fn begin(&mut self, x_c: &[f64]) -> Result<(), Self::Error>;

    /// Rail displacement under each wheel without contact forces, m (after `begin`).
    fn w_free(&self) -> &[f64];

    /// Rail compliance under the wheels, row-major `m × m`, m/N (after `begin`).
    fn compliance(&self) -> &[f64];

    /// Commits the step with contact forces `q_n` (N); `x_end` are the wheel positions at
    /// `t + Δt`, `next_x_c` the collocation positions of the next step if there is one.
    ///
    /// # Errors
    /// Positions off the track or the transport.
    fn finish(
        &mut self,
        q_n: &[f64],
        x_end: &[f64],
        next_x_c: Option<&[f64]>,
    ) -> Result<(), Self::Error>;

    /// A track side that solves the contact itself from prescribed wheel displacements
    /// (explicit coupling): commits the step with wheel displacements `z_m` and irregularities
    /// `r_m` at `x_c`, writing the contact forces into `q_n`. `None`: not supported.
    ///
    /// # Errors
    /// As [`Self::finish`].
    #[allow(unused_variables)]
    fn finish_displacement(
        &mut self,
        x_c: &[f64],
        z_m: &[f64],
        r_m: &[f64],
        x_end: &[f64],
        q_n: &mut [f64],
    ) -> Option<Result<(), Self::Error>> {
        None
    }

    /// Unilateral supports solved together with the wheels (the hanging sleepers of a local
    /// track): their contact laws for the step of the last `begin`. Their `w_free` and
    /// compliance follow the wheels' in [`Self::w_free`], [`Self::compliance`], and their forces
    /// follow the wheels' in [`Self::finish`]. Default: none.
    fn unilateral_laws(&self) -> &[ContactLaw] {
        &[]
    }

    /// The forces of the unilateral supports in the committed state, N.
    fn unilateral_forces(&self) -> &[f64] {
        &[]
    }

    /// Rail displacement under each wheel at its last reported position, m.
    fn rail_disp(&self) -> &[f64];

    /// The (first) probe in the committed state.
    fn probe(&self) -> ProbeValues;

    /// A 3-D track: the lateral displacement of the running surface (m) and the roll (rad) of
    /// the rail under wheel `j` at its last reported position. `None`: a vertical track (or a
    /// track side that does not report them).
    #[allow(unused_variables)]
    fn rail_lateral(&self, j: usize) -> Option<(f64, f64)> {
        None
    }

    /// A 3-D track: the (first) probe's lateral and roll motion in the committed state.
    fn lateral_probe(&self) -> Option<LateralValues> {
        None
    }

    /// A 3-D track under two wheels, after `begin`: the rails' lateral side of the step
    /// ([`RailLateral`]). `None`: a track side without it.
    fn lateral_points(&self) -> Option<RailLateral> {
        None
    }

    /// The wheels' lateral forces on the rails for the next `finish` (N, towards rail 1).
    #[allow(unused_variables)]
    fn set_lateral_forces(&mut self, y_n: &[f64]) {}
}

/// Errors of a coupled run.
#[derive(Debug, Error)]
pub enum SimError<E: std::error::Error + 'static> {
    /// The track side failed.
    #[error(transparent)]
    Track(E),
    /// The vehicle model cannot be used.
    #[error(transparent)]
    Vehicle(#[from] VehicleError),
    /// The contact did not converge at time `t_s`.
    #[error("at t = {t_s} s: {source}")]
    Contact {
        /// Time of the failing step, s.
        t_s: f64,
        /// Details.
        source: ContactNotConverged,
    },
    /// The track side does not offer what the coupling needs.
    #[error("{0}")]
    Unsupported(String),
}

/// How a vehicle couples to a track side: the one coupling type of the vehicle side (the
/// track side's is [`crate::track::Coupling`], what the track is sent: displacements or
/// forces).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VehicleCoupling {
    /// One exchange per step: the contact of each step solved with the track's compliance of
    /// that step (exact), prepared with the previous answer (force coupling, `PREPARE_NEXT`).
    Exact,
    /// Two exchanges per step: a tentative step returns this step's compliance, then the
    /// client commits with the solved force (exact, as `Exact`).
    Iterations,
    /// One exchange per step, displacement coupling: the wheel displacement predicted with the
    /// previous step's force, the contact solved by the track side (first order in Δt).
    Explicit,
}

impl VehicleCoupling {
    /// Name used on the command line and in `cosim.json`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::Iterations => "iterations",
            Self::Explicit => "explicit",
        }
    }

    /// Parses [`Self::name`].
    #[must_use]
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "exact" => Some(Self::Exact),
            "iterations" => Some(Self::Iterations),
            "explicit" => Some(Self::Explicit),
            _ => None,
        }
    }

    /// Whether the contact of a step is solved with that step's compliance.
    #[must_use]
    pub fn is_implicit(self) -> bool {
        self != Self::Explicit
    }
}

/// Steady motion of the wheels: the leading wheel at `start_x_m + speed t`, the others at fixed
/// offsets behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    /// Leading wheel at t = 0, m.
    pub start_x_m: f64,
    /// Speed, m/s.
    pub speed_m_s: f64,
    /// Offset of each wheel from the leading wheel, m (≤ 0).
    pub offsets_m: Vec<f64>,
}

impl Kinematics {
    /// Position of wheel `j` at `t_s`, m.
    #[inline]
    #[must_use]
    pub fn x(&self, j: usize, t_s: f64) -> f64 {
        self.start_x_m + self.offsets_m[j] + self.speed_m_s * t_s
    }

    fn fill(&self, t_s: f64, out: &mut [f64]) {
        for (j, x) in out.iter_mut().enumerate() {
            *x = self.x(j, t_s);
        }
    }
}

/// The wheels of a vehicle and what they meet: irregularities and contact laws.
#[derive(Debug, Clone)]
pub struct WheelSet {
    /// Motion.
    pub kinematics: Kinematics,
    /// Irregularities under each wheel.
    pub irregularities: Irregularities,
    /// Contact law of each wheel.
    pub laws: Vec<ContactLaw>,
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Newton iterations of the contact solve (0 with explicit coupling).
    pub contact_iterations: usize,
}

/// A vehicle coupled to a track, advanced step by step (no allocation per step).
#[derive(Debug)]
pub struct Coupled<T: TrackSide> {
    /// The track side.
    pub track: T,
    vehicle: LinearVehicle,
    stepper: VehicleStepper,
    state: VehicleState,
    next: VehicleState,
    wheels: WheelSet,
    contact: ContactSolver,
    coupling: VehicleCoupling,
    dt_s: f64,
    theta: f64,
    step: usize,
    planned_steps: Option<usize>,
    // per wheel, sized once
    x_c: Vec<f64>,
    x_end: Vec<f64>,
    x_next: Vec<f64>,
    z: Vec<f64>,
    // per point (wheels, then the track's unilateral supports), sized once
    r: Vec<f64>,
    z_free: Vec<f64>,
    v: Vec<f64>,
    laws: Vec<ContactLaw>,
    q: Vec<f64>,
    /// The lateral wheelset (`vehicle.kind = "wheelset-lateral"`).
    wheelset: Option<LateralWheelset>,
}

impl<T: TrackSide> Coupled<T> {
    /// Couples `vehicle` to `track` and starts from static equilibrium: the wheel loads of the
    /// vehicle on the track (exact also for vehicles whose loads depend on the rail, by a
    /// fixed-point iteration on the static compliance), the wheels on the deflected rail with
    /// the static penetration, the rest of the vehicle in equilibrium on its suspension.
    ///
    /// # Errors
    /// The vehicle model, the track side, or a static iteration that does not converge.
    pub fn new(
        mut track: T,
        vehicle: LinearVehicle,
        wheels: WheelSet,
        coeffs: StepCoefficients,
        coupling: VehicleCoupling,
    ) -> Result<Self, SimError<T::Error>> {
        let stepper = VehicleStepper::new(&vehicle, coeffs)?;
        let m = vehicle.n_wheels();
        if wheels.laws.len() != m || wheels.kinematics.offsets_m.len() != m {
            return Err(SimError::Unsupported(format!(
                "{} wheels, but {} contact laws and {} offsets",
                m,
                wheels.laws.len(),
                wheels.kinematics.offsets_m.len()
            )));
        }
        let (p0, s) = vehicle.static_condensation()?;
        let kin = &wheels.kinematics;
        let x0: Vec<f64> = (0..m).map(|j| kin.x(j, 0.0)).collect();
        let xc: Vec<f64> = (0..m)
            .map(|j| kin.x(j, coeffs.collocation * coeffs.dt_s))
            .collect();
        let r0: Vec<f64> = (0..m).map(|j| wheels.irregularities.at(j, x0[j])).collect();
        // Wheel loads Q = P₀ − S u_w with u_w = w_r(Q) + r + δ(Q); S = 0 (determinate vehicles)
        // needs one pass, coupled trains a few.
        let mut q = p0.clone();
        let mut u_w = vec![0.0; m];
        let coupled = s.iter().any(|&v| v != 0.0);
        for it in 0.. {
            track
                .start(&x0, &q, vehicle.wheel_radius_m, &xc)
                .map_err(SimError::Track)?;
            let w = track.rail_disp();
            for j in 0..m {
                u_w[j] = w[j] + r0[j] + wheels.laws[j].penetration(q[j]);
            }
            if !coupled {
                break;
            }
            let mut change = 0.0_f64;
            let scale = p0.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            for i in 0..m {
                let qi = p0[i] - (0..m).map(|k| s[i * m + k] * u_w[k]).sum::<f64>();
                change = change.max((qi - q[i]).abs());
                q[i] = qi;
            }
            if change <= 1e-12 * scale {
                break;
            }
            if it == 200 {
                return Err(SimError::Unsupported(format!(
                    "the static wheel loads of {} did not converge (last change {change:e} N)",
                    vehicle.name
                )));
            }
        }
        let state = vehicle.static_state(&u_w)?;
        let n = vehicle.n_dof();
        // The track's unilateral supports join the wheels in the contact solve: no vehicle
        // compliance, no irregularity, zero free displacement of their own.
        let h = track.unilateral_laws().len();
        let p = m + h;
        // The wheels' block (the supports have no vehicle compliance).
        let v = stepper.compliance()[..m * m].to_vec();
        let mut laws = wheels.laws.clone();
        laws.extend_from_slice(track.unilateral_laws());
        q.extend_from_slice(track.unilateral_forces());
        q.resize(p, 0.0);
        Ok(Self {
            track,
            stepper,
            state,
            next: VehicleState::zeros(n),
            contact: ContactSolver::new(p),
            coupling,
            dt_s: coeffs.dt_s,
            theta: coeffs.collocation,
            step: 0,
            planned_steps: None,
            x_c: xc,
            x_end: x0,
            x_next: vec![0.0; m],
            z: vec![0.0; m],
            r: vec![0.0; p],
            z_free: vec![0.0; p],
            v,
            laws,
            q,
            vehicle,
            wheels,
            wheelset: None,
        })
    }

    /// Adds the lateral wheelset `w` (its two wheels are the vehicle's, on rails 0 and 1): each
    /// step then solves its creep forces with the rails' lateral motion exactly and loads the
    /// rails with them.
    #[must_use]
    pub fn with_wheelset(mut self, w: LateralWheelset) -> Self {
        self.wheelset = Some(w);
        self
    }

    /// The lateral wheelset, if there is one.
    #[must_use]
    pub fn wheelset(&self) -> Option<&LateralWheelset> {
        self.wheelset.as_ref()
    }

    /// Tells the track side how many steps will be taken (a remote track then does not prepare
    /// a step after the last one).
    pub fn plan_steps(&mut self, steps: usize) {
        self.planned_steps = Some(steps);
    }

    /// Number of wheels.
    #[must_use]
    pub fn n_wheels(&self) -> usize {
        self.x_c.len()
    }

    /// Steps taken.
    #[must_use]
    pub fn step_index(&self) -> usize {
        self.step
    }

    /// Time of the current state, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.step as f64 * self.dt_s
    }

    /// The vehicle.
    #[must_use]
    pub fn vehicle(&self) -> &LinearVehicle {
        &self.vehicle
    }

    /// The wheels.
    #[must_use]
    pub fn wheels(&self) -> &WheelSet {
        &self.wheels
    }

    /// Current vehicle state.
    #[must_use]
    pub fn vehicle_state(&self) -> &VehicleState {
        &self.state
    }

    /// Replaces the vehicle state (e.g. to lift the wheel off the rail).
    ///
    /// # Errors
    /// A state of another size.
    pub fn set_vehicle_state(&mut self, state: VehicleState) -> Result<(), VehicleError> {
        let n = self.vehicle.n_dof();
        if state.u.len() != n || state.v.len() != n || state.a.len() != n {
            return Err(VehicleError::Shape {
                name: self.vehicle.name.clone(),
                what: format!("state of {} DOFs, expected {n}", state.u.len()),
            });
        }
        self.state = state;
        Ok(())
    }

    /// Contact forces at the last collocation time, N (the static loads before the first step).
    #[must_use]
    pub fn collocation_forces_n(&self) -> &[f64] {
        &self.q[..self.n_wheels()]
    }

    /// Forces of the track's unilateral supports (hanging sleepers) at the last collocation
    /// time, N.
    #[must_use]
    pub fn support_forces_n(&self) -> &[f64] {
        &self.q[self.n_wheels()..]
    }

    /// The wheel position off the track that the next step would need (at `t + Δt` or at the
    /// collocation time), or `None` if the step stays on the track.
    #[must_use]
    pub fn next_step_off_track(&self) -> Option<f64> {
        let t = self.time_s() + self.theta.max(1.0) * self.dt_s;
        let len = self.track.length_m();
        (0..self.n_wheels())
            .map(|j| self.wheels.kinematics.x(j, t))
            .find(|x| !(0.0..=len).contains(x))
    }

    /// Advances one time step.
    ///
    /// # Errors
    /// The track side, or a contact solve that did not converge (the vehicle state is then
    /// unchanged; a local track is unchanged too).
    pub fn advance(&mut self) -> Result<StepInfo, SimError<T::Error>> {
        let t = self.time_s();
        let (dt, th) = (self.dt_s, self.theta);
        let kin = &self.wheels.kinematics;
        kin.fill(t + th * dt, &mut self.x_c);
        // End of step as the in-process run has always counted time: (k + 1) Δt.
        let t1 = (self.step + 1) as f64 * dt;
        kin.fill(t1, &mut self.x_end);
        kin.fill(t1 + th * dt, &mut self.x_next);
        let m = self.x_c.len();
        for j in 0..m {
            self.r[j] = self.wheels.irregularities.at(j, self.x_c[j]);
        }
        self.stepper.begin_with(&self.state, &self.q[..m]);
        let mut iterations = 0;
        if self.wheelset.is_some() && self.coupling == VehicleCoupling::Explicit {
            return Err(SimError::Unsupported(
                "the lateral wheelset needs an implicit coupling (exact or iterations)".into(),
            ));
        }
        match self.coupling {
            VehicleCoupling::Exact | VehicleCoupling::Iterations => {
                self.track.begin(&self.x_c).map_err(SimError::Track)?;
                self.z_free[..m].copy_from_slice(self.stepper.z_free());
                for (l, s) in self.laws[m..].iter_mut().zip(self.track.unilateral_laws()) {
                    *l = *s;
                }
                iterations = self
                    .contact
                    .solve_compliance(
                        &self.laws,
                        &self.z_free,
                        self.track.w_free(),
                        &self.r,
                        self.track.compliance(),
                        Some(&self.v),
                        &mut self.q,
                    )
                    .map_err(|source| SimError::Contact { t_s: t, source })?;
                let len = self.track.length_m();
                let more = self.planned_steps.is_none_or(|n| self.step + 1 < n)
                    && self.x_next.iter().all(|x| (0.0..=len).contains(x));
                let next = more.then_some(&self.x_next[..]);
                if let Some(ws) = &mut self.wheelset {
                    let rail = self.track.lateral_points().ok_or_else(|| {
                        SimError::Unsupported(
                            "the lateral wheelset needs the 3-D track under its two wheels".into(),
                        )
                    })?;
                    ws.solve(&rail);
                    self.track.set_lateral_forces(&ws.rail_forces_n());
                }
                self.track
                    .finish(&self.q, &self.x_end, next)
                    .map_err(SimError::Track)?;
                if let Some(ws) = &mut self.wheelset {
                    ws.finish();
                }
            }
            VehicleCoupling::Explicit => {
                let v = self.stepper.compliance();
                let zf = self.stepper.z_free();
                for i in 0..m {
                    self.z[i] = zf[i] - (0..m).map(|k| v[i * m + k] * self.q[k]).sum::<f64>();
                }
                match self.track.finish_displacement(
                    &self.x_c,
                    &self.z,
                    &self.r,
                    &self.x_end,
                    &mut self.q,
                ) {
                    Some(r) => r.map_err(SimError::Track)?,
                    None => {
                        return Err(SimError::Unsupported(
                            "this track side does not solve the contact itself (explicit coupling)"
                                .into(),
                        ))
                    }
                }
            }
        }
        self.stepper
            .finish(&self.state, &self.q[..m], &mut self.next);
        std::mem::swap(&mut self.state, &mut self.next);
        self.step += 1;
        Ok(StepInfo {
            contact_iterations: iterations,
        })
    }

    /// Contact force of wheel `j` in the current state: the law applied to the reported wheel
    /// and rail displacements, N.
    #[must_use]
    pub fn reported_force_n(&self, j: usize) -> f64 {
        let x = self.x_end[j];
        let z = self.state.u[self.vehicle.wheel_dofs[j]];
        let w = self.track.rail_disp()[j];
        let r = self.wheels.irregularities.at(j, x);
        self.wheels.laws[j].force(z - w - r)
    }

    /// Lateral force of wheel `j` on its rail in the last step (at its collocation time), N
    /// (towards rail 1; 0 for the vertical vehicles and at the start).
    #[must_use]
    pub fn lateral_force_n(&self, j: usize) -> f64 {
        self.wheelset
            .as_ref()
            .and_then(|w| w.rail_forces_n().get(j).copied())
            .unwrap_or(0.0)
    }

    /// The 3-D track's columns of the history row of the current state (`None` on a vertical
    /// track).
    #[must_use]
    pub fn lateral_row(&self) -> Option<LateralRow> {
        let p = self.track.lateral_probe()?;
        let (v, phi) = self.track.rail_lateral(0)?;
        Some(LateralRow {
            lateral_force_n: self.lateral_force_n(0),
            rail_lat_disp_contact_m: v,
            rail_roll_contact_rad: phi,
            rail_lat_disp_probe_m: p.lat_disp_m,
            rail_lat_acc_probe_m_s2: p.lat_acc_m_s2,
        })
    }

    /// The history row of the current state.
    #[must_use]
    pub fn row(&self) -> HistoryRow {
        let x = self.x_end[0];
        let r = self.wheels.irregularities.at(0, x);
        let z = self.state.u[self.vehicle.wheel_dofs[0]];
        let w = self.track.rail_disp()[0];
        let p = self.track.probe();
        HistoryRow {
            t_s: self.time_s(),
            wheel_x_m: x,
            contact_force_n: self.wheels.laws[0].force(z - w - r),
            wheel_disp_m: z,
            rail_disp_contact_m: w,
            rail_disp_probe_m: p.rail_disp_m,
            rail_vel_probe_m_s: p.rail_vel_m_s,
            rail_acc_probe_m_s2: p.rail_acc_m_s2,
            sleeper_disp_probe_m: p.sleeper_disp_m,
            irregularity_m: r,
            pad_force_probe_n: p.pad_force_n,
            ballast_force_probe_n: p.ballast_force_n,
            rail_moment_probe_n_m: p.rail_moment_n_m,
        }
    }
}

/// The scenario's built-in vehicle with its wheels at `speed_kmh`: the vehicle, its wheel set
/// (the flat on the leading wheel) and the integrator constants.
///
/// # Errors
/// A vehicle model that cannot be used.
pub fn scenario_vehicle(
    scenario: &Scenario,
    speed_kmh: f64,
) -> Result<(LinearVehicle, WheelSet, StepCoefficients), VehicleError> {
    let mut vehicle = builtin::from_params(&scenario.vehicle);
    if scenario.track.rails == 2 && vehicle.wheel_rails.is_empty() {
        // Identical copies on both rails: one wheelset per wheel.
        vehicle = vehicle.on_two_rails();
    }
    vehicle.check()?;
    let coeffs = scenario
        .solver
        .integrator()
        .coefficients(scenario.solver.dt_s);
    let m = vehicle.n_wheels();
    let rails = if vehicle.wheel_rails.len() == m {
        vehicle.wheel_rails.clone()
    } else {
        vec![0; m]
    };
    let irregularities = scenario
        .irregularities(&rails)
        .map_err(|what| VehicleError::Shape {
            name: "rail profile".into(),
            what,
        })?;
    let wheels = WheelSet {
        kinematics: Kinematics {
            start_x_m: scenario.run.start_x_m,
            speed_m_s: speed_kmh / 3.6,
            offsets_m: vehicle.wheel_offsets_m.clone(),
        },
        irregularities,
        laws: vec![ContactLaw::from_params(&scenario.contact); m],
    };
    Ok((vehicle, wheels, coeffs))
}

/// The in-process run: the scenario's vehicle on the track of this process.
pub type InProcess = Coupled<SessionTrack>;

/// Errors of the in-process run.
pub type RunError = SimError<StepError>;

impl Coupled<SessionTrack> {
    /// The scenario's run at `speed_kmh` from static equilibrium at `run.start_x_m` (the
    /// leading wheel), probe at `run.probe_x_m`.
    ///
    /// # Errors
    /// A position off the track, the vehicle model, or a singular matrix.
    pub fn from_scenario(scenario: &Scenario, speed_kmh: f64) -> Result<Self, RunError> {
        let (vehicle, wheels, coeffs) = scenario_vehicle(scenario, speed_kmh)?;
        let track = SessionTrack::new(scenario, &vehicle.wheel_rails, vehicle.n_wheels())
            .map_err(SimError::Track)?;
        let radius = vehicle.wheel_radius_m;
        let sim = Self::new(track, vehicle, wheels, coeffs, VehicleCoupling::Exact)?;
        Ok(
            match scenario_wheelset(scenario, speed_kmh, radius, coeffs)? {
                Some(w) => sim.with_wheelset(w),
                None => sim,
            },
        )
    }
}

/// The lateral wheelset's creep coefficients `[f₁₁, f₂₂]` per wheel, N: each as
/// `vehicle.wheelset.creep_f11_n` / `creep_f22_n` gives it, else Kalker's
/// ([`wheelset_kalker`]).
///
/// # Errors
/// An ellipse outside Kalker's table (the message names the keys that set it).
pub fn wheelset_creep(scenario: &Scenario) -> Result<[f64; 2], VehicleError> {
    let w = &scenario.vehicle.wheelset;
    if let (Some(f11), Some(f22)) = (w.creep_f11_n, w.creep_f22_n) {
        return Ok([f11, f22]);
    }
    let c = wheelset_kalker(scenario)?;
    Ok([
        w.creep_f11_n.unwrap_or(c.f11_n),
        w.creep_f22_n.unwrap_or(c.f22_n),
    ])
}

/// Kalker's linear creep of the lateral wheelset's contacts
/// ([`crate::contact::creep::linear_creep`]): the Hertz ellipse of the static wheel load
/// ([`crate::scenario::model::Vehicle::static_wheel_load_n`]) on the rolling radius
/// `vehicle.wheel_radius_m`, the tread radius `vehicle.wheelset.wheel_tread_radius_m` and the
/// crown radius `vehicle.wheelset.rail_crown_radius_m`, for `vehicle.wheelset.shear_modulus_pa`
/// and `…poisson_ratio`, and its coefficients from Kalker's table (whether or not the scenario
/// gives its own).
///
/// # Errors
/// An ellipse outside Kalker's table (the message names the keys that set it).
pub fn wheelset_kalker(
    scenario: &Scenario,
) -> Result<crate::contact::creep::LinearCreep, VehicleError> {
    let v = &scenario.vehicle;
    let w = &v.wheelset;
    crate::contact::creep::linear_creep(
        v.wheel_radius_m,
        w.wheel_tread_radius_m,
        w.rail_crown_radius_m,
        v.static_wheel_load_n(),
        w.shear_modulus_pa,
        w.poisson_ratio,
    )
    .map_err(|e| VehicleError::Shape {
        name: "lateral wheelset".into(),
        what: format!(
            "Kalker's creep coefficients from vehicle.wheel_radius_m, \
             vehicle.wheelset.wheel_tread_radius_m and vehicle.wheelset.rail_crown_radius_m: {e}"
        ),
    })
}

/// The lateral wheelset of a `vehicle.kind = "wheelset-lateral"` scenario at `speed_kmh` on
/// wheels of `radius_m`, integrated with `coeffs` (`None` for the other vehicles).
///
/// # Errors
/// A speed that is not positive, or a singular step matrix.
pub fn scenario_wheelset(
    scenario: &Scenario,
    speed_kmh: f64,
    radius_m: f64,
    coeffs: StepCoefficients,
) -> Result<Option<LateralWheelset>, VehicleError> {
    if scenario.vehicle.kind != crate::scenario::model::VehicleKind::WheelsetLateral {
        return Ok(None);
    }
    LateralWheelset::new(
        &scenario.vehicle.wheelset,
        wheelset_creep(scenario)?,
        speed_kmh / 3.6,
        radius_m,
        0.5 * scenario.track.rail_spacing_m,
        coeffs,
    )
    .map(Some)
}

/// One row of `history.csv` (the columns, in order, are the field names).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HistoryRow {
    /// Time, s.
    pub t_s: f64,
    /// Leading wheel position along the track, m.
    pub wheel_x_m: f64,
    /// Contact force of the leading wheel, N (compressive positive).
    pub contact_force_n: f64,
    /// Leading wheel (unsprung mass) displacement, m.
    pub wheel_disp_m: f64,
    /// Rail displacement under the leading wheel, m.
    pub rail_disp_contact_m: f64,
    /// Rail displacement at the probe, m.
    pub rail_disp_probe_m: f64,
    /// Rail velocity at the probe, m/s.
    pub rail_vel_probe_m_s: f64,
    /// Rail acceleration at the probe, m/s².
    pub rail_acc_probe_m_s2: f64,
    /// Displacement of the sleeper nearest the probe, m.
    pub sleeper_disp_probe_m: f64,
    /// Irregularity (flat depth) under the leading wheel, m.
    pub irregularity_m: f64,
    /// Rail pad force at the sleeper nearest the probe, N (compressive positive).
    pub pad_force_probe_n: f64,
    /// Ballast force under the sleeper nearest the probe, N (compressive positive).
    pub ballast_force_probe_n: f64,
    /// Rail bending moment at the probe, N·m (sagging positive).
    pub rail_moment_probe_n_m: f64,
}

impl HistoryRow {
    /// Column names of `history.csv`.
    pub const COLUMNS: [&'static str; 13] = [
        "t_s",
        "wheel_x_m",
        "contact_force_n",
        "wheel_disp_m",
        "rail_disp_contact_m",
        "rail_disp_probe_m",
        "rail_vel_probe_m_s",
        "rail_acc_probe_m_s2",
        "sleeper_disp_probe_m",
        "irregularity_m",
        "pad_force_probe_n",
        "ballast_force_probe_n",
        "rail_moment_probe_n_m",
    ];

    /// The values in column order.
    #[must_use]
    pub fn values(&self) -> [f64; 13] {
        [
            self.t_s,
            self.wheel_x_m,
            self.contact_force_n,
            self.wheel_disp_m,
            self.rail_disp_contact_m,
            self.rail_disp_probe_m,
            self.rail_vel_probe_m_s,
            self.rail_acc_probe_m_s2,
            self.sleeper_disp_probe_m,
            self.irregularity_m,
            self.pad_force_probe_n,
            self.ballast_force_probe_n,
            self.rail_moment_probe_n_m,
        ]
    }
}

/// The 3-D track's columns of one row of `history.csv` (after the per-wheel contact forces;
/// the columns, in order, are the field names).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LateralRow {
    /// Lateral force of the leading wheel on its rail, N (towards rail 1).
    pub lateral_force_n: f64,
    /// Lateral displacement of the running surface under the leading wheel, m (towards
    /// rail 1).
    pub rail_lat_disp_contact_m: f64,
    /// Roll of the rail under the leading wheel, rad (the head towards rail 1 positive).
    pub rail_roll_contact_rad: f64,
    /// Lateral displacement of the running surface at the probe (rail 0), m.
    pub rail_lat_disp_probe_m: f64,
    /// Its lateral acceleration, m/s².
    pub rail_lat_acc_probe_m_s2: f64,
}

impl LateralRow {
    /// Column names.
    pub const COLUMNS: [&'static str; 5] = [
        "lateral_force_n",
        "rail_lat_disp_contact_m",
        "rail_roll_contact_rad",
        "rail_lat_disp_probe_m",
        "rail_lat_acc_probe_m_s2",
    ];

    /// The values in column order.
    #[must_use]
    pub fn values(&self) -> [f64; 5] {
        [
            self.lateral_force_n,
            self.rail_lat_disp_contact_m,
            self.rail_roll_contact_rad,
            self.rail_lat_disp_probe_m,
            self.rail_lat_acc_probe_m_s2,
        ]
    }
}

/// Peak values of one run (an entry of `summary.json`); maxima are of absolute values at the
/// probe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Static load of the leading wheel on a rigid rail, N.
    pub static_wheel_load_n: f64,
    /// max |rail displacement| at the probe, m.
    pub max_rail_displacement_m: f64,
    /// max |rail velocity| at the probe, m/s.
    pub max_rail_velocity_m_s: f64,
    /// max |rail acceleration| at the probe, m/s².
    pub max_rail_acceleration_m_s2: f64,
    /// Largest contact force of the leading wheel, N.
    pub max_contact_force_n: f64,
    /// Smallest contact force of the leading wheel, N (0 when contact is lost).
    pub min_contact_force_n: f64,
    /// Total time without contact of the leading wheel, s.
    pub loss_of_contact_s: f64,
    /// Largest rail pad force at the probe's sleeper, N.
    pub max_pad_force_n: f64,
    /// Largest ballast force under the probe's sleeper, N.
    pub max_ballast_force_n: f64,
    /// max |rail bending moment| at the probe, N·m.
    pub max_rail_moment_n_m: f64,
    /// Largest contact force of each wheel, N (leading wheel first).
    pub max_contact_force_per_wheel_n: Vec<f64>,
    /// The peaks of each rail that carries a wheel: its wheels' contact forces and the rail
    /// under them (vertically the element's own response included; empty for moving loads).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rails: Vec<RailPeaks>,
    /// Largest deck displacement at the bridge probe (`run.bridge_probe_x_m`), m (downward
    /// positive; only on a track with a bridge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_bridge_disp_m: Option<f64>,
    /// Largest |deck acceleration| at the bridge probe, m/s² (only on a track with a bridge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_bridge_acc_m_s2: Option<f64>,
    /// Largest |deck acceleration| anywhere on any deck (over the deck nodes: every sleeper on
    /// a deck and the span ends), m/s² (only on a track with a bridge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_bridge_acc_all_m_s2: Option<f64>,
    /// Where that largest deck acceleration was, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_bridge_acc_all_x_m: Option<f64>,
    /// Largest |vertical acceleration| of the sprung mass, or of the first car body at its
    /// centre, m/s² (ride comfort, EN 1990 Annex A2; on a track with a bridge, for a vehicle
    /// that has a body).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_body_acc_m_s2: Option<f64>,
    /// Largest ballast force at any sleeper of rail 0 (slab track: the mortar under one
    /// fastener) within 40 m of the decks (the whole slab track without one) and at least 6 m
    /// from the track's ends, N (only on a track with a bridge, a slab or a settlement; `sleeper_forces.csv`
    /// has every sleeper's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_ballast_force_all_n: Option<f64>,
    /// Where that largest ballast force was, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_ballast_force_all_x_m: Option<f64>,
    /// 3-D track: the largest |lateral force| of any wheel on its rail, N (only on the 3-D
    /// track).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_lateral_force_n: Option<f64>,
    /// 3-D track: the largest |lateral displacement| of the running surface under the leading
    /// wheel, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_rail_lat_disp_contact_m: Option<f64>,
    /// 3-D track: the largest |roll| of the rail under the leading wheel, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_rail_roll_contact_rad: Option<f64>,
    /// 3-D track: the largest |lateral displacement| of the running surface at the probe, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_rail_lat_disp_probe_m: Option<f64>,
    /// The lateral wheelset: its largest |lateral displacement| `y`, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_wheelset_lat_disp_m: Option<f64>,
    /// The lateral wheelset: its largest |yaw| `ψ`, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_wheelset_yaw_rad: Option<f64>,
    /// Time steps taken.
    pub steps: usize,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
}

/// The result of one speed.
#[derive(Debug, Clone)]
pub struct SpeedRun {
    /// Peaks.
    pub summary: RunSummary,
    /// Every step, including `t = 0`.
    pub history: Vec<HistoryRow>,
    /// Number of wheels.
    pub n_wheels: usize,
    /// Contact force of every wheel at every row, N, row-major `history.len() × n_wheels`.
    pub wheel_forces_n: Vec<f64>,
    /// Position of every wheel relative to the leading wheel, m (0, then negative behind).
    pub wheel_offsets_m: Vec<f64>,
    /// Rail of every wheel (0 or 1), leading wheel first.
    pub wheel_rails: Vec<u8>,
    /// 3-D track: the lateral columns of every row (empty on a vertical track).
    pub lateral: Vec<LateralRow>,
    /// 3-D track: lateral force of every wheel at every row, N, row-major (empty on a
    /// vertical track).
    pub lateral_forces_n: Vec<f64>,
    /// The lateral wheelset's `wheelset_lat_disp_m` and `wheelset_yaw_rad` at every row (m,
    /// rad; empty without one).
    pub wheelset: Vec<[f64; 2]>,
    /// Further columns of `history.csv`, one value per row (on a track with a bridge:
    /// `bridge_disp_m`, `bridge_vel_m_s`, `bridge_acc_m_s2`).
    pub extra: Vec<ExtraColumn>,
    /// On a track with a bridge, a slab or a settlement: the largest support forces at every sleeper.
    pub supports: Option<SupportEnvelope>,
    /// Set when the run stopped early (a wheel would have left the track).
    pub warning: Option<String>,
}

/// A further column of `history.csv`: its name and one value per row.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraColumn {
    /// Column name (with its unit).
    pub name: &'static str,
    /// One value per history row.
    pub values: Vec<f64>,
}

/// The largest forces of a run at every sleeper (on slab track: every fastener) of rail 0,
/// along the line: where a transition concentrates them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SupportEnvelope {
    /// Position of each sleeper, m.
    pub x_m: Vec<f64>,
    /// Whether it rests on a bridge deck.
    pub on_deck: Vec<bool>,
    /// The largest pad force at each, N (compressive positive).
    pub max_pad_force_n: Vec<f64>,
    /// The largest ballast (slab track: mortar share) force at each, N.
    pub max_ballast_force_n: Vec<f64>,
    /// The smallest ballast force at each, N (negative: the support pulls).
    pub min_ballast_force_n: Vec<f64>,
    /// The largest ballast force at each sleeper during each wheel's passage, N, row-major
    /// `sleepers × wheels` (wheel 0 leading): a sample counts for the wheel nearest to the
    /// sleeper at that step. The load cycles a settlement law counts (`railtrack settle`).
    pub axle_peak_ballast_n: Vec<f64>,
    /// Wheels of [`Self::axle_peak_ballast_n`].
    pub wheels: usize,
    /// The stretch that `max_ballast_force_all_n` and `sleeper_forces.png` look at, m:
    /// [`SUPPORT_PEAK_MARGIN_M`] either side of the decks (the whole track without one), and
    /// [`SUPPORT_PEAK_END_ZONE_M`] away from the track's ends.
    pub focus_m: (f64, f64),
}

/// How far around the decks `max_ballast_force_all_n` looks, m.
pub const SUPPORT_PEAK_MARGIN_M: f64 = 40.0;

/// The stretch at each end of the track that `max_ballast_force_all_n` leaves out, m: the free
/// rail ends, where a train of moving loads enters the model.
pub const SUPPORT_PEAK_END_ZONE_M: f64 = 6.0;

impl SupportEnvelope {
    /// The largest ballast force in [`Self::focus_m`] and its sleeper's position (N, m; `None`
    /// when empty).
    #[must_use]
    pub fn peak_ballast(&self) -> Option<(f64, f64)> {
        self.peak_ballast_within(self.focus_m.0, self.focus_m.1)
    }

    /// The largest ballast force of the sleepers from `a_m` to `b_m` and its position.
    #[must_use]
    pub fn peak_ballast_within(&self, a_m: f64, b_m: f64) -> Option<(f64, f64)> {
        self.max_ballast_force_n
            .iter()
            .zip(&self.x_m)
            .filter(|(_, &x)| (a_m..=b_m).contains(&x))
            .fold(None, |best: Option<(f64, f64)>, (&f, &x)| match best {
                Some((b, _)) if b >= f => best,
                _ => Some((f, x)),
            })
    }
}

/// The support forces at every sleeper while a run goes on.
#[derive(Debug, Clone)]
struct EnvelopeRecorder {
    supports: Vec<Vec<crate::track::supports::SleeperSupports>>,
    pad: Vec<f64>,
    ballast: Vec<f64>,
    scratch: Vec<f64>,
    out: SupportEnvelope,
}

impl EnvelopeRecorder {
    /// For every sleeper of `track`, the track of `scenario` (`None` with a moving window).
    fn new(track: &crate::track::LocalTrack, scenario: &Scenario) -> Option<Self> {
        let supports = track.sleeper_supports()?;
        let n = supports[0].len();
        let sp = scenario.track.sleeper_spacing_m;
        let x_m: Vec<f64> = (0..n).map(|i| i as f64 * sp).collect();
        let decks = &scenario.track.bridges;
        let (a, b) = if decks.is_empty() {
            (f64::MIN, f64::MAX)
        } else {
            decks.iter().fold((f64::MAX, f64::MIN), |(a, b), d| {
                (
                    a.min(d.start_m - SUPPORT_PEAK_MARGIN_M),
                    b.max(d.end_m() + SUPPORT_PEAK_MARGIN_M),
                )
            })
        };
        let end = x_m.last().copied().unwrap_or(0.0);
        let focus_m = (
            a.max(SUPPORT_PEAK_END_ZONE_M),
            b.min(end - SUPPORT_PEAK_END_ZONE_M),
        );
        Some(Self {
            supports,
            pad: vec![0.0; n],
            ballast: vec![0.0; n],
            scratch: vec![0.0; 2 * n],
            out: SupportEnvelope {
                x_m,
                on_deck: track.sleepers_on_deck(),
                max_pad_force_n: vec![f64::MIN; n],
                max_ballast_force_n: vec![f64::MIN; n],
                min_ballast_force_n: vec![f64::MAX; n],
                axle_peak_ballast_n: Vec::new(),
                wheels: 0,
                focus_m,
            },
        })
    }

    fn record(&mut self, track: &crate::track::LocalTrack) {
        track.support_forces_on(
            &self.supports,
            0,
            &mut self.pad,
            &mut self.ballast,
            &mut self.scratch,
        );
        self.record_axles(&track.parts()[0].state().load_x_m);
        let o = &mut self.out;
        for (m, &f) in o.max_pad_force_n.iter_mut().zip(&self.pad) {
            *m = m.max(f);
        }
        for ((hi, lo), &f) in o
            .max_ballast_force_n
            .iter_mut()
            .zip(o.min_ballast_force_n.iter_mut())
            .zip(&self.ballast)
        {
            *hi = hi.max(f);
            *lo = lo.min(f);
        }
    }
}

impl EnvelopeRecorder {
    /// The ballast forces of this step into each sleeper's peak for the wheel nearest to it
    /// (wheels at `x_m`, leading first, so in decreasing `x`).
    fn record_axles(&mut self, x_m: &[f64]) {
        let o = &mut self.out;
        let w = x_m.len();
        if w == 0 {
            return;
        }
        if o.wheels != w {
            o.wheels = w;
            o.axle_peak_ballast_n = vec![f64::MIN; o.x_m.len() * w];
        }
        // Sleepers in increasing x meet the wheels from the last (rearmost) to the first.
        let mut j = w - 1;
        for (i, (&x, &f)) in o.x_m.iter().zip(&self.ballast).enumerate() {
            while j > 0 && (x_m[j - 1] - x).abs() < (x_m[j] - x).abs() {
                j -= 1;
            }
            let p = &mut o.axle_peak_ballast_n[i * w + j];
            *p = p.max(f);
        }
    }
}

/// Records the structure of a run: the deck at the bridge probe, the largest deck
/// acceleration, and on a track with a bridge, a slab or a settlement the support forces at every sleeper
/// ([`SupportEnvelope`]).
#[derive(Debug, Clone)]
pub struct BridgeRecorder {
    probe_x_m: Option<f64>,
    rows: Vec<[f64; 3]>,
    max_all: Option<(f64, f64)>,
    envelope: Option<EnvelopeRecorder>,
}

impl BridgeRecorder {
    /// For `scenario`'s bridge probe and, on a track with a bridge, a slab or a settlement, every sleeper of
    /// `track` (nothing recorded on a track without either).
    #[must_use]
    pub fn new(scenario: &Scenario, track: &crate::track::LocalTrack) -> Self {
        let structure = !scenario.track.bridges.is_empty()
            || scenario.track.is_slab()
            || !scenario.track.settlement_m.is_empty();
        Self {
            probe_x_m: scenario.bridge_probe_x_m(),
            rows: Vec::new(),
            max_all: None,
            envelope: structure
                .then(|| EnvelopeRecorder::new(track, scenario))
                .flatten(),
        }
    }

    /// The support forces at every sleeper over the run (a track with a bridge, a slab or a settlement).
    #[must_use]
    pub fn envelope(&self) -> Option<SupportEnvelope> {
        self.envelope.as_ref().map(|e| e.out.clone())
    }

    /// Records the committed state of `track`.
    pub fn record_local(&mut self, track: &crate::track::LocalTrack) {
        if let Some(e) = &mut self.envelope {
            e.record(track);
        }
        let Some(x) = self.probe_x_m else { return };
        let (u, v, a) = track
            .deck_at(x, false)
            .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
        self.rows.push([u, v, a]);
        if let Some((amax, xa)) = track.deck_max_abs_acc() {
            if self.max_all.is_none_or(|(b, _)| amax > b) {
                self.max_all = Some((amax, xa));
            }
        }
    }

    /// Its peaks into `summary` (unchanged without a bridge, a slab or a settlement).
    pub fn summarize_into(&self, summary: &mut RunSummary) {
        self.summarize_supports_into(summary);
        if self.probe_x_m.is_none() {
            return;
        }
        let fold = |f: fn(&[f64; 3]) -> f64| self.rows.iter().map(f).fold(0.0_f64, f64::max);
        summary.max_bridge_disp_m = Some(fold(|r| r[0]));
        summary.max_abs_bridge_acc_m_s2 = Some(fold(|r| r[2].abs()));
        summary.max_abs_bridge_acc_all_m_s2 = self.max_all.map(|m| m.0);
        summary.max_abs_bridge_acc_all_x_m = self.max_all.map(|m| m.1);
    }

    /// The support envelope's peak into `summary` (unchanged without a bridge, a slab or a settlement).
    fn summarize_supports_into(&self, summary: &mut RunSummary) {
        if let Some((f, x)) = self.envelope.as_ref().and_then(|e| e.out.peak_ballast()) {
            summary.max_ballast_force_all_n = Some(f);
            summary.max_ballast_force_all_x_m = Some(x);
        }
    }

    /// The history columns `bridge_disp_m`, `bridge_vel_m_s`, `bridge_acc_m_s2` (none without a
    /// bridge).
    #[must_use]
    pub fn columns(&self) -> Vec<ExtraColumn> {
        if self.probe_x_m.is_none() {
            return Vec::new();
        }
        ["bridge_disp_m", "bridge_vel_m_s", "bridge_acc_m_s2"]
            .into_iter()
            .enumerate()
            .map(|(k, name)| ExtraColumn {
                name,
                values: self.rows.iter().map(|r| r[k]).collect(),
            })
            .collect()
    }
}

/// What [`run_coupled`] recorded.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// Every step, including `t = 0`.
    pub history: Vec<HistoryRow>,
    /// Contact force of every wheel at every row, N, row-major.
    pub wheel_forces_n: Vec<f64>,
    /// 3-D track: the lateral columns of every row (empty on a vertical track).
    pub lateral: Vec<LateralRow>,
    /// 3-D track: lateral force of every wheel at every row, N, row-major.
    pub lateral_forces_n: Vec<f64>,
    /// The lateral wheelset's `(y, ψ)` at every row, m and rad (empty without one).
    pub wheelset: Vec<[f64; 2]>,
    /// Set when the run stopped early (a wheel would have left the track).
    pub warning: Option<String>,
}

/// Runs `sim` for `total` steps or until a wheel would leave the track, recording the history;
/// `progress(step, total)` is called every 500 steps.
///
/// # Errors
/// As [`Coupled::advance`].
pub fn run_coupled<T: TrackSide>(
    sim: &mut Coupled<T>,
    total: usize,
    speed_kmh: f64,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Recorded, SimError<T::Error>> {
    run_coupled_with(sim, total, speed_kmh, progress, &mut |_| {})
}

/// As [`run_coupled`], calling `each(sim)` at every recorded row (after the row).
///
/// # Errors
/// As [`Coupled::advance`].
pub fn run_coupled_with<T: TrackSide>(
    sim: &mut Coupled<T>,
    total: usize,
    speed_kmh: f64,
    progress: &mut dyn FnMut(usize, usize),
    each: &mut dyn FnMut(&Coupled<T>),
) -> Result<Recorded, SimError<T::Error>> {
    let m = sim.n_wheels();
    sim.plan_steps(total);
    let mut history = Vec::with_capacity(total + 1);
    let mut forces = Vec::with_capacity((total + 1) * m);
    let mut lateral = Vec::new();
    let mut lateral_forces = Vec::new();
    let mut wheelset = Vec::new();
    let mut record = |sim: &Coupled<T>, history: &mut Vec<HistoryRow>, forces: &mut Vec<f64>| {
        history.push(sim.row());
        each(sim);
        forces.extend((0..m).map(|j| sim.reported_force_n(j)));
        if let Some(l) = sim.lateral_row() {
            lateral.push(l);
            lateral_forces.extend((0..m).map(|j| sim.lateral_force_n(j)));
        }
        if let Some(w) = sim.wheelset() {
            let (y, psi) = w.displacement();
            wheelset.push([y, psi]);
        }
    };
    record(sim, &mut history, &mut forces);
    let mut warning = None;
    for k in 0..total {
        if let Some(x) = sim.next_step_off_track() {
            warning = Some(format!(
                "at {speed_kmh} km/h the next step would take a wheel to x = {x:.3} m, beyond \
                 the track [0, {:.3}] m; the run stops at the last valid step t = {:.4} s ({k} of \
                 {total} steps). Lengthen track.length_m, shorten solver.duration_s or move \
                 run.start_x_m.",
                sim.track.length_m(),
                sim.time_s()
            ));
            break;
        }
        sim.advance()?;
        record(sim, &mut history, &mut forces);
        if k % 500 == 0 {
            progress(k, total);
        }
    }
    progress(total, total);
    Ok(Recorded {
        history,
        wheel_forces_n: forces,
        lateral,
        lateral_forces_n: lateral_forces,
        wheelset,
        warning,
    })
}

/// Runs one speed of a scenario in-process.
///
/// # Errors
/// As [`Coupled::from_scenario`] and [`Coupled::advance`].
pub fn run_speed(
    scenario: &Scenario,
    speed_kmh: f64,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SpeedRun, RunError> {
    if scenario.vehicle.kind == crate::scenario::model::VehicleKind::MovingLoads {
        return run_moving_loads(scenario, speed_kmh, progress);
    }
    let started = Instant::now();
    let mut sim = InProcess::from_scenario(scenario, speed_kmh)?;
    let total = scenario.run_steps(speed_kmh);
    let mut bridge = BridgeRecorder::new(scenario, sim.track.session().track());
    // Ride comfort on a bridge: the body's acceleration.
    let body = sim
        .vehicle()
        .body_dof()
        .filter(|_| !scenario.track.bridges.is_empty());
    let mut body_acc = Vec::new();
    let session = sim.track.session();
    let mut rails = rails::RailRecorder::new(
        &(0..sim.n_wheels())
            .map(|j| session.track().rail_of(j))
            .collect::<Vec<u8>>(),
        session.track().n_rails(),
        session.track().is_3d(),
    );
    let Recorded {
        history,
        wheel_forces_n: forces,
        lateral,
        lateral_forces_n,
        wheelset,
        warning,
    } = run_coupled_with(&mut sim, total, speed_kmh, progress, &mut |sim| {
        bridge.record_local(sim.track.session().track());
        rails.record(sim.track.session().output());
        if let Some(d) = body {
            body_acc.push(sim.vehicle_state().a[d]);
        }
    })?;
    let m = sim.n_wheels();
    // The closed form of the built-in vehicles where there is one, else the condensation.
    let mut static_load = scenario.vehicle.static_wheel_load_n();
    if static_load.is_nan() {
        static_load = sim
            .vehicle()
            .static_wheel_loads_n()
            .map_or(f64::NAN, |l| l[0]);
    }
    let mut summary = summarize(
        speed_kmh,
        static_load,
        scenario.solver.dt_s,
        &history,
        &forces,
        m,
        started.elapsed().as_secs_f64(),
    );
    bridge.summarize_into(&mut summary);
    summary.rails = rails.peaks(&summary.max_contact_force_per_wheel_n);
    summarize_lateral(&mut summary, &lateral, &lateral_forces_n, &wheelset);
    let mut extra = bridge.columns();
    if body.is_some() {
        summary.max_abs_body_acc_m_s2 = Some(body_acc.iter().fold(0.0_f64, |m, a| m.max(a.abs())));
        extra.push(ExtraColumn {
            name: "body_acc_m_s2",
            values: body_acc,
        });
    }
    let v = sim.vehicle();
    let wheel_rails = if v.wheel_rails.len() == m {
        v.wheel_rails.clone()
    } else {
        vec![0; m]
    };
    Ok(SpeedRun {
        summary,
        history,
        n_wheels: m,
        wheel_forces_n: forces,
        wheel_offsets_m: v.wheel_offsets_m.clone(),
        wheel_rails,
        lateral,
        lateral_forces_n,
        wheelset,
        extra,
        supports: bridge.envelope(),
        warning,
    })
}

/// The 3-D track's peaks into `summary`: every wheel's lateral force, the rail under the
/// leading wheel and at the probe, and the lateral wheelset's `y` and `ψ` (unchanged on a
/// vertical track).
pub fn summarize_lateral(
    summary: &mut RunSummary,
    lateral: &[LateralRow],
    lateral_forces_n: &[f64],
    wheelset: &[[f64; 2]],
) {
    if lateral.is_empty() {
        return;
    }
    let amax = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0_f64, |m, x| m.max(x.abs()));
    summary.max_abs_lateral_force_n = Some(amax(&mut lateral_forces_n.iter().copied()));
    summary.max_abs_rail_lat_disp_contact_m =
        Some(amax(&mut lateral.iter().map(|r| r.rail_lat_disp_contact_m)));
    summary.max_abs_rail_roll_contact_rad =
        Some(amax(&mut lateral.iter().map(|r| r.rail_roll_contact_rad)));
    summary.max_abs_rail_lat_disp_probe_m =
        Some(amax(&mut lateral.iter().map(|r| r.rail_lat_disp_probe_m)));
    if !wheelset.is_empty() {
        summary.max_abs_wheelset_lat_disp_m = Some(amax(&mut wheelset.iter().map(|w| w[0])));
        summary.max_abs_wheelset_yaw_rad = Some(amax(&mut wheelset.iter().map(|w| w[1])));
    }
}

/// The leading wheel's lift-offs in a history: how many separate spells without contact
/// (contact force ≤ 0) and the longest one, s (with `dt_s` per row).
#[must_use]
pub fn lift_offs(history: &[HistoryRow], dt_s: f64) -> (usize, f64) {
    let (mut count, mut run, mut longest) = (0, 0_usize, 0_usize);
    for r in history {
        if r.contact_force_n <= 0.0 {
            if run == 0 {
                count += 1;
            }
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    (count, longest as f64 * dt_s)
}

/// Peak values of a history (`wheel_forces_n`: row-major, `n_wheels` per row; may be empty).
#[must_use]
pub fn summarize(
    speed_kmh: f64,
    static_wheel_load_n: f64,
    dt_s: f64,
    history: &[HistoryRow],
    wheel_forces_n: &[f64],
    n_wheels: usize,
    wall_time_s: f64,
) -> RunSummary {
    let amax =
        |f: fn(&HistoryRow) -> f64| history.iter().map(f).fold(0.0_f64, |m, v| m.max(v.abs()));
    let max = |f: fn(&HistoryRow) -> f64| history.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
    let steps = history.len().saturating_sub(1);
    let q = history.iter().map(|r| r.contact_force_n);
    let per_wheel = (0..n_wheels)
        .map(|j| {
            wheel_forces_n
                .iter()
                .skip(j)
                .step_by(n_wheels.max(1))
                .fold(f64::NEG_INFINITY, |a, &v| a.max(v))
        })
        .collect();
    RunSummary {
        speed_kmh,
        static_wheel_load_n,
        max_rail_displacement_m: amax(|r| r.rail_disp_probe_m),
        max_rail_velocity_m_s: amax(|r| r.rail_vel_probe_m_s),
        max_rail_acceleration_m_s2: amax(|r| r.rail_acc_probe_m_s2),
        max_contact_force_n: q.clone().fold(f64::NEG_INFINITY, f64::max),
        min_contact_force_n: q.clone().fold(f64::INFINITY, f64::min),
        loss_of_contact_s: q.filter(|&v| v <= 0.0).count() as f64 * dt_s,
        max_pad_force_n: max(|r| r.pad_force_probe_n),
        max_ballast_force_n: max(|r| r.ballast_force_probe_n),
        max_rail_moment_n_m: amax(|r| r.rail_moment_probe_n_m),
        max_contact_force_per_wheel_n: per_wheel,
        rails: Vec::new(),
        max_bridge_disp_m: None,
        max_abs_bridge_acc_m_s2: None,
        max_abs_bridge_acc_all_m_s2: None,
        max_abs_bridge_acc_all_x_m: None,
        max_ballast_force_all_n: None,
        max_ballast_force_all_x_m: None,
        max_abs_lateral_force_n: None,
        max_abs_rail_lat_disp_contact_m: None,
        max_abs_rail_roll_contact_rad: None,
        max_abs_rail_lat_disp_probe_m: None,
        max_abs_wheelset_lat_disp_m: None,
        max_abs_wheelset_yaw_rad: None,
        max_abs_body_acc_m_s2: None,
        steps,
        wall_time_s,
    }
}

/// The track side of the in-process run: a [`TrackSession`] in force coupling, whose step 0 is
/// prepared at the start and every next step with the last; the coupled step solves the
/// hanging sleepers' supports together with the wheels
/// ([`TrackSession::start_solving_supports`]).
#[derive(Debug, Clone)]
pub struct SessionTrack {
    session: TrackSession,
    rails: Vec<u8>,
    setup: Vec<WheelSetup>,
    steps: Vec<WheelStep>,
    rail_disp: Vec<f64>,
}

impl SessionTrack {
    /// The track of `scenario` for `max_wheels` wheels on `rails` (one per wheel; empty: all on
    /// rail 0), with its probe at `run.probe_x_m`.
    ///
    /// # Errors
    /// A probe off the track, a rail profile that cannot be read, or a singular effective
    /// stiffness.
    pub fn new(scenario: &Scenario, rails: &[u8], max_wheels: usize) -> Result<Self, StepError> {
        let session = TrackSession::with_probes(scenario, max_wheels, &[scenario.run.probe_x_m])?;
        let rails = if rails.len() == max_wheels {
            rails.to_vec()
        } else {
            vec![0; max_wheels]
        };
        Ok(Self {
            session,
            rails,
            setup: Vec::with_capacity(max_wheels),
            steps: vec![WheelStep::default(); max_wheels],
            rail_disp: vec![0.0; max_wheels],
        })
    }

    /// The session.
    #[must_use]
    pub fn session(&self) -> &TrackSession {
        &self.session
    }

    fn take_rail_disp(&mut self, n: usize) {
        for (d, w) in self.rail_disp[..n]
            .iter_mut()
            .zip(&self.session.output().wheels)
        {
            *d = w.rail_disp_m;
        }
    }
}

impl TrackSide for SessionTrack {
    type Error = StepError;

    fn length_m(&self) -> f64 {
        self.session.track().length_m()
    }

    fn start(
        &mut self,
        x_m: &[f64],
        loads_n: &[f64],
        radius_m: f64,
        next_x_c: &[f64],
    ) -> Result<(), StepError> {
        let n = x_m.len();
        let max = self.session.max_wheels();
        if n > max {
            return Err(StepError::from(crate::track::TrackError::TooManyWheels {
                got: n,
                max,
            }));
        }
        self.setup.clear();
        self.setup.extend((0..n).map(|j| WheelSetup {
            x_m: x_m[j],
            static_load_n: loads_n[j],
            radius_m,
            rail: self.rails[j],
            ..WheelSetup::default()
        }));
        let next_x_m = next_x_c
            .iter()
            .all(|x| (0.0..=self.length_m()).contains(x))
            .then_some(next_x_c);
        self.session.start_solving_supports(&SessionSetup {
            wheels: &self.setup,
            coupling: Coupling::Force,
            law: None,
            next_x_m,
        })?;
        for (s, &x) in self.steps.iter_mut().zip(x_m) {
            s.x_end_m = x;
        }
        self.take_rail_disp(n);
        Ok(())
    }

    fn begin(&mut self, x_c: &[f64]) -> Result<(), StepError> {
        for (s, &x) in self.steps.iter_mut().zip(x_c) {
            s.x_m = x;
        }
        if !self.session.is_prepared_at(x_c) {
            self.session.prepare_step(x_c)?;
        }
        Ok(())
    }

    fn w_free(&self) -> &[f64] {
        self.session.points().0
    }

    fn compliance(&self) -> &[f64] {
        self.session.points().1
    }

    fn finish(
        &mut self,
        q_n: &[f64],
        x_end: &[f64],
        next_x_c: Option<&[f64]>,
    ) -> Result<(), StepError> {
        let n = x_end.len();
        for j in 0..n {
            let s = &mut self.steps[j];
            s.x_end_m = x_end[j];
            s.force_n = q_n[j];
            s.next_x_m = next_x_c.map_or(0.0, |x| x[j]);
        }
        let input = StepInput {
            wheels: &self.steps[..n],
            tentative: false,
            prepare_next: next_x_c.is_some(),
        };
        self.session.step_with_supports(&input, &q_n[n..])?;
        self.take_rail_disp(n);
        Ok(())
    }

    fn unilateral_laws(&self) -> &[ContactLaw] {
        self.session.support_laws()
    }

    fn unilateral_forces(&self) -> &[f64] {
        self.session.support_forces_n()
    }

    fn rail_disp(&self) -> &[f64] {
        &self.rail_disp[..self.session.n_wheels()]
    }

    fn rail_lateral(&self, j: usize) -> Option<(f64, f64)> {
        if !self.session.track().is_3d() {
            return None;
        }
        let w = self.session.output().wheels.get(j)?;
        Some((w.rail_lat_disp_m, w.rail_roll_rad))
    }

    fn lateral_probe(&self) -> Option<LateralValues> {
        self.session.lateral_probe_values().first().copied()
    }

    fn lateral_points(&self) -> Option<RailLateral> {
        let (free, g, r) = self.session.lateral_points();
        if free.len() != 4 || g.len() != 16 {
            return None;
        }
        let c = self.session.coefficients().k_damp;
        Some(RailLateral {
            free: [free[0], free[1]],
            vel_free: [c * free[0] - r[0], c * free[1] - r[1]],
            compliance: [g[0], g[1], g[4], g[5]],
        })
    }

    fn set_lateral_forces(&mut self, y_n: &[f64]) {
        for (s, &y) in self.steps.iter_mut().zip(y_n) {
            s.lateral_force_n = y;
        }
    }

    fn probe(&self) -> ProbeValues {
        // As the last answer reported it: before the next step was prepared (which may move
        // the window).
        self.session
            .probe_values()
            .first()
            .copied()
            .unwrap_or_else(ProbeValues::nan)
    }
}
