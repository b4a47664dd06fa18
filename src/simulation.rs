//! The in-process run: the track, the built-in 2-DOF vehicle, the contact law, a wheel flat and a
//! probe, stepped together with the exact implicit contact of DESIGN §2.
//!
//! # Time points
//! Each step solves the contact law at the integrator's collocation time `t + θΔt` (θ = 1 for
//! Newmark): the wheel position, the flat depth, the rail compliance and the vehicle are all
//! taken there, so the contact force that loads the rail over the step is consistent with both
//! bodies. The reported quantities are at `t + Δt`; the reported contact force is the contact law
//! evaluated on the reported wheel and rail displacements, so the columns of a history row are
//! mutually consistent (for Newmark it equals the collocation force exactly).

use std::time::Instant;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::contact::{ContactLaw, ContactNotConverged, ContactSolver};
use crate::fem::RailPoint;
use crate::model::WheelFlatProfile;
use crate::scenario::Scenario;
use crate::solver::{
    integrator_for, TrackError, TrackState, TrackStepper, TrackSystem, VehicleState, VehicleStepper,
};

/// One row of `history.csv` (the columns, in order, are the field names).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HistoryRow {
    /// Time, s.
    pub t_s: f64,
    /// Wheel position along the track, m.
    pub wheel_x_m: f64,
    /// Contact force, N (compressive positive).
    pub contact_force_n: f64,
    /// Wheel (unsprung mass) displacement, m.
    pub wheel_disp_m: f64,
    /// Rail displacement under the wheel, m.
    pub rail_disp_contact_m: f64,
    /// Rail displacement at the probe, m.
    pub rail_disp_probe_m: f64,
    /// Rail velocity at the probe, m/s.
    pub rail_vel_probe_m_s: f64,
    /// Rail acceleration at the probe, m/s².
    pub rail_acc_probe_m_s2: f64,
    /// Displacement of the sleeper nearest the probe, m.
    pub sleeper_disp_probe_m: f64,
    /// Irregularity (flat depth) under the wheel, m.
    pub irregularity_m: f64,
}

impl HistoryRow {
    /// Column names of `history.csv`.
    pub const COLUMNS: [&'static str; 10] = [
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
    ];

    /// The values in column order.
    #[must_use]
    pub fn values(&self) -> [f64; 10] {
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
        ]
    }
}

/// Peak values of one run (an entry of `summary.json`); maxima are of absolute values at the
/// probe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Static wheel load `(m_s + m_u) g`, N.
    pub static_wheel_load_n: f64,
    /// max |rail displacement| at the probe, m.
    pub max_rail_displacement_m: f64,
    /// max |rail velocity| at the probe, m/s.
    pub max_rail_velocity_m_s: f64,
    /// max |rail acceleration| at the probe, m/s².
    pub max_rail_acceleration_m_s2: f64,
    /// Largest contact force, N.
    pub max_contact_force_n: f64,
    /// Smallest contact force, N (0 when contact is lost).
    pub min_contact_force_n: f64,
    /// Total time without contact, s.
    pub loss_of_contact_s: f64,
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
    /// Set when the run stopped early (the wheel would have left the track).
    pub warning: Option<String>,
}

/// Errors of a run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// The track solver failed.
    #[error(transparent)]
    Track(#[from] TrackError),
    /// The contact did not converge at time `t_s`.
    #[error("at t = {t_s} s: {source}")]
    Contact {
        /// Time of the failing step, s.
        t_s: f64,
        /// Details.
        source: ContactNotConverged,
    },
}

/// The track, the vehicle and their state for one speed, advanced step by step.
#[derive(Debug, Clone)]
pub struct InProcess {
    system: TrackSystem,
    stepper: TrackStepper,
    vehicle: VehicleStepper,
    contact: ContactSolver,
    laws: [ContactLaw; 1],
    flat: WheelFlatProfile,
    probe: RailPoint,
    probe_sleeper_dof: usize,
    speed_m_s: f64,
    start_x_m: f64,
    dt_s: f64,
    theta: f64,
    step: usize,
    track: TrackState,
    next: TrackState,
    wheel: VehicleState,
    q_colloc_n: f64,
}

impl InProcess {
    /// Builds the run at `speed_kmh` from static equilibrium at `run.start_x_m`.
    ///
    /// # Errors
    /// The start or probe position off the track, or a singular matrix.
    pub fn new(scenario: &Scenario, speed_kmh: f64) -> Result<Self, SimError> {
        let system = TrackSystem::new(&scenario.track);
        let integ = integrator_for(scenario.solver.integrator, scenario.solver.theta);
        let stepper = TrackStepper::new(&system, integ.as_ref(), scenario.solver.dt_s, 1)?;
        let coeffs = *stepper.coefficients();
        let vehicle = VehicleStepper::new(&scenario.vehicle, coeffs);
        let law = ContactLaw::from_params(&scenario.contact);
        let flat = WheelFlatProfile::new(
            scenario.irregularity.wheel_flat.length_m,
            scenario.vehicle.wheel_radius_m,
            scenario.flat_impact_x_m(),
        );
        let probe = system.locate(scenario.run.probe_x_m)?;
        let dofs = system.dofs();
        let probe_sleeper_dof = dofs.sleeper[dofs.nearest_sleeper(scenario.run.probe_x_m)];
        let x0 = scenario.run.start_x_m;
        let p = scenario.vehicle.static_wheel_load_n();
        let track = system.static_state(&[(x0, p)])?;
        let w0 = system.locate(x0)?.interpolate(&track.u);
        let z_u0 = w0 + flat.depth_at(x0) + law.penetration(p);
        let wheel = vehicle.static_state(z_u0);
        let n = system.n_dof();
        Ok(Self {
            system,
            stepper,
            vehicle,
            contact: ContactSolver::new(1),
            laws: [law],
            flat,
            probe,
            probe_sleeper_dof,
            speed_m_s: speed_kmh / 3.6,
            start_x_m: x0,
            dt_s: scenario.solver.dt_s,
            theta: coeffs.collocation,
            step: 0,
            track,
            next: TrackState::zeros(n),
            wheel,
            q_colloc_n: p,
        })
    }

    /// Time of the current state, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.step as f64 * self.dt_s
    }

    /// Wheel position at time `t_s`, m.
    #[must_use]
    pub fn wheel_x_at(&self, t_s: f64) -> f64 {
        self.start_x_m + self.speed_m_s * t_s
    }

    /// The track system.
    #[must_use]
    pub fn system(&self) -> &TrackSystem {
        &self.system
    }

    /// Current track state.
    #[must_use]
    pub fn track_state(&self) -> &TrackState {
        &self.track
    }

    /// Current vehicle state.
    #[must_use]
    pub fn vehicle_state(&self) -> &VehicleState {
        &self.wheel
    }

    /// Replaces the vehicle state (e.g. to lift the wheel off the rail).
    pub fn set_vehicle_state(&mut self, state: VehicleState) {
        self.wheel = state;
    }

    /// Contact force at the last collocation time, N.
    #[must_use]
    pub fn collocation_force_n(&self) -> f64 {
        self.q_colloc_n
    }

    /// The wheel position off the track that the next step would need (at `t + Δt` or at the
    /// collocation time `t + θΔt`), or `None` if the step stays on the track.
    #[must_use]
    pub fn next_step_off_track(&self) -> Option<f64> {
        // θ ≥ 1, so the collocation point is the furthest the step reaches.
        let x = self.wheel_x_at(self.time_s() + self.theta * self.dt_s);
        (!(0.0..=self.system.length_m()).contains(&x)).then_some(x)
    }

    /// Advances one time step (no allocation).
    ///
    /// # Errors
    /// The wheel off the track or a contact solve that did not converge; the state is then
    /// unchanged.
    pub fn advance(&mut self) -> Result<(), SimError> {
        let t = self.time_s();
        let x_c = self.wheel_x_at(t + self.theta * self.dt_s);
        // The track state is only ever the last finish's output (or the initial one): continue
        // from the history computed there.
        match self.stepper.begin_continuing(&self.system, &[x_c]) {
            Err(TrackError::NotContinuing) => {
                self.stepper.begin(&self.system, &self.track, &[x_c])?
            }
            r => r?,
        }
        let (z_free, h_v) = self.vehicle.begin(&self.wheel);
        let d = z_free - self.stepper.w_free()[0] - self.flat.depth_at(x_c);
        let a = self.stepper.compliance()[0] + h_v;
        let mut q = [self.q_colloc_n];
        self.contact
            .solve(&self.laws, &[d], &[a], &mut q)
            .map_err(|source| SimError::Contact { t_s: t, source })?;
        self.stepper.finish(&self.track, &q, &mut self.next);
        std::mem::swap(&mut self.track, &mut self.next);
        self.wheel = self.vehicle.finish(&self.wheel, q[0]);
        self.q_colloc_n = q[0];
        self.step += 1;
        Ok(())
    }

    /// The history row of the current state.
    ///
    /// # Errors
    /// The wheel off the track.
    pub fn row(&self) -> Result<HistoryRow, SimError> {
        let t = self.time_s();
        let x = self.wheel_x_at(t);
        let under = self.system.locate(x)?;
        let w = under.interpolate(&self.track.u);
        let r = self.flat.depth_at(x);
        let z = self.wheel.u[1];
        Ok(HistoryRow {
            t_s: t,
            wheel_x_m: x,
            contact_force_n: self.laws[0].force(z - w - r),
            wheel_disp_m: z,
            rail_disp_contact_m: w,
            rail_disp_probe_m: self.probe.interpolate(&self.track.u),
            rail_vel_probe_m_s: self.probe.interpolate(&self.track.v),
            rail_acc_probe_m_s2: self.probe.interpolate(&self.track.a),
            sleeper_disp_probe_m: self.track.u[self.probe_sleeper_dof],
            irregularity_m: r,
        })
    }
}

/// Runs one speed of a scenario. `progress(step, total)` is called every 500 steps.
///
/// # Errors
/// As [`InProcess::new`] and [`InProcess::advance`].
pub fn run_speed(
    scenario: &Scenario,
    speed_kmh: f64,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SpeedRun, SimError> {
    let started = Instant::now();
    let mut sim = InProcess::new(scenario, speed_kmh)?;
    let total = (scenario.solver.duration_s / scenario.solver.dt_s).round() as usize;
    let mut history = Vec::with_capacity(total + 1);
    history.push(sim.row()?);
    let mut warning = None;
    for k in 0..total {
        if let Some(x) = sim.next_step_off_track() {
            warning = Some(format!(
                "at {speed_kmh} km/h the next step would take the wheel to x = {x:.3} m, beyond \
                 the track [0, {:.3}] m; the run stops at the last valid step t = {:.4} s ({k} of \
                 {total} steps). Lengthen track.length_m, shorten solver.duration_s or move \
                 run.start_x_m.",
                sim.system().length_m(),
                sim.time_s()
            ));
            break;
        }
        sim.advance()?;
        history.push(sim.row()?);
        if k % 500 == 0 {
            progress(k, total);
        }
    }
    progress(total, total);
    let summary = summarize(
        speed_kmh,
        scenario.vehicle.static_wheel_load_n(),
        scenario.solver.dt_s,
        &history,
        started.elapsed().as_secs_f64(),
    );
    Ok(SpeedRun {
        summary,
        history,
        warning,
    })
}

/// Peak values of a history.
#[must_use]
pub fn summarize(
    speed_kmh: f64,
    static_wheel_load_n: f64,
    dt_s: f64,
    history: &[HistoryRow],
    wall_time_s: f64,
) -> RunSummary {
    let amax =
        |f: fn(&HistoryRow) -> f64| history.iter().map(f).fold(0.0_f64, |m, v| m.max(v.abs()));
    let steps = history.len().saturating_sub(1);
    let q = history.iter().map(|r| r.contact_force_n);
    RunSummary {
        speed_kmh,
        static_wheel_load_n,
        max_rail_displacement_m: amax(|r| r.rail_disp_probe_m),
        max_rail_velocity_m_s: amax(|r| r.rail_vel_probe_m_s),
        max_rail_acceleration_m_s2: amax(|r| r.rail_acc_probe_m_s2),
        max_contact_force_n: q.clone().fold(f64::NEG_INFINITY, f64::max),
        min_contact_force_n: q.clone().fold(f64::INFINITY, f64::min),
        loss_of_contact_s: q.filter(|&v| v <= 0.0).count() as f64 * dt_s,
        steps,
        wall_time_s,
    }
}
