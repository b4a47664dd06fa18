//! The scenario and the model data: the parameters as plain structs ([`model`]), the
//! irregularities ([`irregularity`]), the vehicles ([`vehicle`]), and scenario files (TOML):
//! the embedded default `paper2016`, user files layered over it, `--set KEY=VALUE` overrides,
//! and validation with the offending key in every error.
//!
//! A user file only needs the keys it changes: it is merged over the embedded default, so every
//! key not given keeps the paper's value. Unknown keys are errors.

use std::path::Path;

pub mod bridge;
pub mod hslm;
pub mod irregularity;
pub mod keys;
pub mod model;
pub mod vehicle;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::integrate::{WILSON_THETA_MAX, WILSON_THETA_MIN};
use crate::scenario::model::{
    Contact, Cosim, Irregularity, Receptance, Run, Solver, Track, TrackModel, Vehicle,
};

/// The embedded default scenario (the seed paper), TOML text with comments.
pub const PAPER2016_TOML: &str = include_str!("../../scenarios/paper2016.toml");

/// Most elements per bay accepted.
pub const MAX_ELEMENTS_PER_BAY: usize = 64;

/// The most degrees of freedom of a modelled track (about 1 000 km of track at one element per
/// bay; a few GB of banded matrices): a larger one is refused before anything is allocated.
pub const MAX_TRACK_DOFS: usize = 5_000_000;
/// Most time steps per run accepted (keeps memory for the history bounded: ~0.8 GB).
pub const MAX_STEPS: f64 = 1.0e7;
/// Most frequencies of a receptance grid.
pub const MAX_RECEPTANCE_POINTS: usize = 100_000;
/// Most cars in a built-in train (64 wheels in-process; a co-simulation carries at most 16).
pub const MAX_CARS: usize = 16;
/// Highest speed accepted, km/h.
pub const MAX_SPEED_KMH: f64 = 1000.0;

/// A complete, validated scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Scenario name.
    #[serde(default)]
    pub name: String,
    /// Track.
    pub track: Track,
    /// Built-in vehicle.
    pub vehicle: Vehicle,
    /// Contact law.
    pub contact: Contact,
    /// Irregularities.
    pub irregularity: Irregularity,
    /// Integration.
    pub solver: Solver,
    /// Speeds and positions.
    pub run: Run,
    /// Co-simulation server.
    pub cosim: Cosim,
    /// Frequency grid of `railtrack receptance`.
    #[serde(default)]
    pub receptance: Receptance,
}

/// What went wrong with a scenario. Every variant names the key.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {reason}")]
    Io {
        /// File path.
        path: String,
        /// OS error text.
        reason: String,
    },
    /// The file is not valid TOML.
    #[error("{source_name}: invalid TOML: {reason}")]
    Syntax {
        /// File name or `--set`.
        source_name: String,
        /// Parser message.
        reason: String,
    },
    /// A key is unknown or has the wrong type.
    #[error("{key}: {reason}")]
    Key {
        /// Dotted key path.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A value is out of its allowed range.
    #[error("{key} = {value}: {allowed}")]
    Range {
        /// Dotted key path.
        key: String,
        /// The offending value.
        value: String,
        /// The allowed range.
        allowed: String,
    },
    /// A `--set` argument is not `KEY=VALUE`.
    #[error(
        "--set {arg}: expected KEY=VALUE with a dotted key, e.g. track.length_m=100 (with a \
         space instead of `=`, the value would be read as the scenario file)"
    )]
    SetSyntax {
        /// The argument.
        arg: String,
    },
}

impl Scenario {
    /// The embedded default scenario.
    ///
    /// # Panics
    /// Never in a released build: the embedded file is checked by the tests.
    #[must_use]
    pub fn paper2016() -> Self {
        Self::load(None, &[]).expect("embedded scenario is valid")
    }

    /// The embedded default changed in code by `configure`, then validated: the builder of
    /// library users (`Scenario::paper2016_with(|s| s.track.length_m = 100.0)`).
    ///
    /// # Errors
    /// A changed value out of its range, as [`Self::validate`].
    pub fn paper2016_with(configure: impl FnOnce(&mut Scenario)) -> Result<Self, ScenarioError> {
        let mut s = Self::paper2016();
        configure(&mut s);
        s.validate()?;
        Ok(s)
    }

    /// Loads the embedded default, merges the file `path` over it (if any), applies `--set`
    /// overrides in order, then validates.
    ///
    /// # Errors
    /// I/O, syntax, unknown keys, wrong types and out-of-range values, each naming the key.
    pub fn load(path: Option<&Path>, sets: &[String]) -> Result<Self, ScenarioError> {
        // A `--set KEY VALUE` leaves its value to be read as the file: name the `--set` first.
        if let Some(bad) = sets.iter().find(|s| !s.contains('=')) {
            return Err(ScenarioError::SetSyntax { arg: bad.clone() });
        }
        let user = match path {
            Some(p) => Some(std::fs::read_to_string(p).map_err(|e| ScenarioError::Io {
                path: p.display().to_string(),
                reason: e.to_string(),
            })?),
            None => None,
        };
        let name = path.map_or_else(|| "paper2016".to_string(), |p| p.display().to_string());
        Self::from_toml_layers(user.as_deref(), &name, sets)
    }

    /// As [`Self::load`], with the user layer given as TOML text.
    ///
    /// # Errors
    /// As [`Self::load`].
    pub fn from_toml_layers(
        user_toml: Option<&str>,
        source_name: &str,
        sets: &[String],
    ) -> Result<Self, ScenarioError> {
        let mut root = parse_table(PAPER2016_TOML, "paper2016")?;
        if let Some(text) = user_toml {
            let user = parse_table(text, source_name)?;
            merge(&mut root, user);
        }
        for s in sets {
            apply_set(&mut root, s)?;
        }
        apply_vehicle_preset(&mut root)?;
        no_sleeper_keys_on_slab(&root, user_toml, sets)?;
        let mut scenario: Scenario = serde_path_to_error::deserialize(toml::Value::Table(root))
            .map_err(|e| {
                let key = e.path().to_string();
                let mut reason = e.inner().message().trim().to_string();
                if reason.ends_with("expected a sequence") {
                    reason.push_str(&format!(
                        " (a list in brackets, e.g. {key} = [300.0] in a file or --set \
                         '{key}=[300.0]')"
                    ));
                }
                ScenarioError::Key { key, reason }
            })?;
        if scenario.track.is_slab() && scenario.track.slab.is_none() {
            // A slab track without [track.slab]: the published slab of its defaults.
            scenario.track.slab = Some(crate::scenario::bridge::Slab::default());
        }
        scenario.validate()?;
        Ok(scenario)
    }

    /// The scenario as TOML (fully resolved: the flat's impact position is filled in).
    #[must_use]
    pub fn to_toml(&self) -> String {
        let mut s = self.clone();
        s.irregularity.wheel_flat.impact_x_m = Some(self.flat_impact_x_m());
        s.cosim.probes_x_m = Some(self.cosim_probes_x_m());
        toml::to_string_pretty(&s).unwrap_or_default()
    }

    /// The profile of rail `rail` (0 or 1) over the modelled track, `None` when the scenario
    /// has none ([`crate::scenario::irregularity::RailProfile::from_tables`]).
    ///
    /// # Errors
    /// A measured profile that cannot be read (the file, the line and the problem).
    pub fn rail_profile(
        &self,
        rail: u8,
    ) -> Result<Option<crate::scenario::irregularity::RailProfile>, String> {
        crate::scenario::irregularity::RailProfile::from_tables(
            &self.irregularity,
            self.track.rails,
            self.track.modelled_length_m(),
            rail,
        )
    }

    /// The irregularities of wheels on the rails `wheel_rails` (one entry per wheel): the
    /// scenario's wheel flat on the leading wheelset and each wheel's rail profile, by the one
    /// rule of [`crate::scenario::irregularity::Irregularities::for_wheels`]. Every run and adapter (the
    /// in-process run, the co-simulation session, the FMU) builds its irregularities here.
    ///
    /// # Errors
    /// A measured profile that cannot be read (the file, the line and the problem).
    pub fn irregularities(
        &self,
        wheel_rails: &[u8],
    ) -> Result<crate::scenario::irregularity::Irregularities, String> {
        let flat = crate::scenario::irregularity::WheelFlatProfile::new(
            self.irregularity.wheel_flat.length_m,
            self.vehicle.wheel_radius_m,
            self.flat_impact_x_m(),
        );
        let rail_0 = self
            .rail_profile(0)
            .map_err(|e| format!("rail 0 profile: {e}"))?;
        let rail_1 = if self.track.rails == 2 && self.irregularity.track.rails.rail_1_differs() {
            self.rail_profile(1)
                .map_err(|e| format!("rail 1 profile: {e}"))?
        } else {
            None
        };
        Ok(crate::scenario::irregularity::Irregularities::for_wheels(
            flat,
            wheel_rails,
            rail_0,
            rail_1,
        ))
    }

    /// Probe positions of the co-simulation server, m (the run's probe unless set).
    #[must_use]
    pub fn cosim_probes_x_m(&self) -> Vec<f64> {
        self.cosim
            .probes_x_m
            .clone()
            .unwrap_or_else(|| vec![self.run.probe_x_m])
    }

    /// Where the centre of the flat meets the rail, m (the probe unless set).
    #[must_use]
    pub fn flat_impact_x_m(&self) -> f64 {
        self.irregularity
            .wheel_flat
            .impact_x_m
            .unwrap_or(self.run.probe_x_m)
    }

    /// Checks every value against its allowed range.
    ///
    /// # Errors
    /// The first out-of-range value, with its key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.validate_track()?;
        self.validate_zones()?;
        self.validate_settlement()?;
        self.validate_bridges()?;
        self.validate_slab()?;
        self.validate_window()?;
        self.validate_rails()?;
        self.validate_vehicle()?;
        self.validate_vehicle_kind()?;
        self.validate_contact()?;
        self.validate_wheel_flat()?;
        self.validate_rail_irregularity()?;
        self.validate_solver()?;
        self.validate_run()?;
        self.validate_receptance()?;
        self.validate_cosim()
    }

    /// `[track]`: lengths, the mesh, the rail, pads, sleepers and ballast.
    fn validate_track(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        positive("track.length_m", t.length_m)?;
        positive("track.sleeper_spacing_m", t.sleeper_spacing_m)?;
        if t.length_m.is_finite() && t.length_m < t.sleeper_spacing_m {
            return Err(range(
                "track.length_m",
                t.length_m,
                format!(
                    "must be at least one sleeper spacing ({} m)",
                    t.sleeper_spacing_m
                ),
            ));
        }
        integer_in(
            "track.elements_per_bay",
            t.elements_per_bay,
            1,
            MAX_ELEMENTS_PER_BAY,
        )?;
        self.track_not_too_large()?;
        positive("track.rail.youngs_modulus_pa", t.rail.youngs_modulus_pa)?;
        positive("track.rail.second_moment_m4", t.rail.second_moment_m4)?;
        positive(
            "track.rail.mass_per_length_kg_m",
            t.rail.mass_per_length_kg_m,
        )?;
        non_negative("track.rail.rayleigh_alpha", t.rail.rayleigh_alpha)?;
        non_negative("track.rail.rayleigh_beta", t.rail.rayleigh_beta)?;
        positive("track.rail.shear_modulus_pa", t.rail.shear_modulus_pa)?;
        positive("track.rail.area_m2", t.rail.area_m2)?;
        if !(t.rail.shear_coefficient.is_finite()
            && t.rail.shear_coefficient > 0.0
            && t.rail.shear_coefficient <= 1.0)
        {
            return Err(range(
                "track.rail.shear_coefficient",
                t.rail.shear_coefficient,
                "must be in (0, 1]".to_string(),
            ));
        }
        positive("track.pad.stiffness_n_m", t.pad.stiffness_n_m)?;
        non_negative("track.pad.damping_ns_m", t.pad.damping_ns_m)?;
        positive("track.sleeper.mass_kg", t.sleeper.mass_kg)?;
        positive("track.ballast.stiffness_n_m", t.ballast.stiffness_n_m)?;
        non_negative("track.ballast.damping_ns_m", t.ballast.damping_ns_m)?;
        self.validate_track_3d()
    }

    /// The lateral and torsional keys of `track.model = "3d"` (checked whatever the model, so
    /// that a value set for later use is still a valid one).
    /// The modelled track fits in memory: at most [`MAX_TRACK_DOFS`] degrees of freedom, checked
    /// before anything is allocated.
    fn track_not_too_large(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        let windowed = t.window_m > 0.0 && t.window_m < t.length_m;
        let length = if windowed { t.window_m } else { t.length_m };
        let per_bay = (2 * t.elements_per_bay + 1) as f64 * f64::from(t.rails.max(1));
        let dofs = (length / t.sleeper_spacing_m + 1.0) * per_bay;
        if dofs <= MAX_TRACK_DOFS as f64 {
            return Ok(());
        }
        let (key, value) = if windowed {
            ("track.window_m", t.window_m)
        } else if t.sleeper_spacing_m < 0.3 {
            ("track.sleeper_spacing_m", t.sleeper_spacing_m)
        } else {
            ("track.length_m", t.length_m)
        };
        Err(range(
            key,
            value,
            format!(
                "the modelled track would have {dofs:.3e} degrees of freedom ({length} m / {} m \
                 bays × {per_bay} per bay), more than the {MAX_TRACK_DOFS} this program \
                 allocates; for a long line model a moving window of it (track.window_m, e.g. 60)",
                t.sleeper_spacing_m
            ),
        ))
    }

    fn validate_track_3d(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        let r = &t.rail;
        positive(
            "track.rail.lateral_second_moment_m4",
            r.lateral_second_moment_m4,
        )?;
        positive("track.rail.torsion_constant_m4", r.torsion_constant_m4)?;
        positive(
            "track.rail.polar_second_moment_m4",
            r.polar_second_moment_m4,
        )?;
        non_negative("track.rail.shear_centre_height_m", r.shear_centre_height_m)?;
        non_negative("track.rail.head_height_m", r.head_height_m)?;
        positive(
            "track.pad.lateral_stiffness_n_m",
            t.pad.lateral_stiffness_n_m,
        )?;
        non_negative("track.pad.lateral_damping_ns_m", t.pad.lateral_damping_ns_m)?;
        positive(
            "track.pad.roll_stiffness_n_m_rad",
            t.pad.roll_stiffness_n_m_rad,
        )?;
        non_negative(
            "track.pad.roll_damping_n_m_s_rad",
            t.pad.roll_damping_n_m_s_rad,
        )?;
        positive(
            "track.ballast.lateral_stiffness_n_m",
            t.ballast.lateral_stiffness_n_m,
        )?;
        non_negative(
            "track.ballast.lateral_damping_ns_m",
            t.ballast.lateral_damping_ns_m,
        )?;
        if t.model == TrackModel::ThreeD {
            self.no_hanging_sleepers(
                "with track.model = \"3d\" (hanging sleepers are modelled in the vertical track \
                 only)",
            )?;
        }
        Ok(())
    }

    /// `[vehicle]`: the 2-DOF parameters and the wheel radius.
    fn validate_vehicle(&self) -> Result<(), ScenarioError> {
        let v = &self.vehicle;
        positive("vehicle.sprung_mass_kg", v.sprung_mass_kg)?;
        positive("vehicle.unsprung_mass_kg", v.unsprung_mass_kg)?;
        positive(
            "vehicle.suspension_stiffness_n_m",
            v.suspension_stiffness_n_m,
        )?;
        non_negative("vehicle.suspension_damping_ns_m", v.suspension_damping_ns_m)?;
        positive("vehicle.wheel_radius_m", v.wheel_radius_m)?;
        Ok(())
    }

    /// `[contact]`.
    fn validate_contact(&self) -> Result<(), ScenarioError> {
        positive(
            "contact.linear_stiffness_n_m",
            self.contact.linear_stiffness_n_m,
        )?;
        positive("contact.hertz_g", self.contact.hertz_g)?;
        Ok(())
    }

    /// `[irregularity.wheel_flat]`.
    fn validate_wheel_flat(&self) -> Result<(), ScenarioError> {
        let v = &self.vehicle;
        let len = self.track.modelled_length_m();
        let f = &self.irregularity.wheel_flat;
        non_negative("irregularity.wheel_flat.length_m", f.length_m)?;
        if f.length_m > v.wheel_radius_m {
            return Err(range(
                "irregularity.wheel_flat.length_m",
                f.length_m,
                format!(
                    "must not exceed the wheel radius vehicle.wheel_radius_m = {} m",
                    v.wheel_radius_m
                ),
            ));
        }
        if let Some(x) = f.impact_x_m {
            within("irregularity.wheel_flat.impact_x_m", x, 0.0, len)?;
        }
        Ok(())
    }

    /// `[solver]`: the scheme's parameter, Δt and the duration.
    fn validate_solver(&self) -> Result<(), ScenarioError> {
        let s = &self.solver;
        if s.integrator == crate::scenario::model::IntegratorKind::WilsonTheta {
            interval(
                "solver.theta",
                s.theta,
                (WILSON_THETA_MIN, WILSON_THETA_MAX),
                "Wilson-θ is unconditionally stable for θ ≥ 1.37",
            )?;
        }
        if s.integrator == crate::scenario::model::IntegratorKind::Hht
            && !(s.hht_alpha.is_finite()
                && (crate::integrate::HHT_ALPHA_MIN..=0.0).contains(&s.hht_alpha))
        {
            return Err(range(
                "solver.hht_alpha",
                s.hht_alpha,
                "must be in [-1/3, 0] (HHT-α is second order and unconditionally stable there)"
                    .to_string(),
            ));
        }
        if s.integrator == crate::scenario::model::IntegratorKind::GeneralizedAlpha {
            interval(
                "solver.rho_infinity",
                s.rho_infinity,
                (0.0, 1.0),
                "generalized-α's spectral radius at infinity",
            )?;
        }
        positive("solver.dt_s", s.dt_s)?;
        positive("solver.duration_s", s.duration_s)?;
        if s.dt_s > s.duration_s {
            return Err(range(
                "solver.dt_s",
                s.dt_s,
                format!("must not exceed solver.duration_s = {} s", s.duration_s),
            ));
        }
        let steps = (s.duration_s / s.dt_s).round();
        if steps > MAX_STEPS {
            return Err(range(
                "solver.duration_s",
                s.duration_s,
                format!(
                    "gives {steps:.0} steps of solver.dt_s = {} s; at most {MAX_STEPS:.0} allowed",
                    s.dt_s
                ),
            ));
        }
        Ok(())
    }

    /// `[run]`: speeds, the start (the whole vehicle on the track) and the probe.
    fn validate_run(&self) -> Result<(), ScenarioError> {
        let len = self.track.modelled_length_m();
        let r = &self.run;
        if r.speeds_kmh.is_empty() {
            return Err(range(
                "run.speeds_kmh",
                "[]",
                "must list at least one speed".to_string(),
            ));
        }
        for (i, &sp) in r.speeds_kmh.iter().enumerate() {
            let key = format!("run.speeds_kmh[{i}]");
            if !(sp.is_finite() && sp > 0.0 && sp <= MAX_SPEED_KMH) {
                return Err(range(
                    &key,
                    sp,
                    format!("must be in (0, {MAX_SPEED_KMH}] km/h"),
                ));
            }
        }
        let moving = self.vehicle.kind == crate::scenario::model::VehicleKind::MovingLoads;
        if moving {
            // Loads may start before the track and leave past its end.
            if !r.start_x_m.is_finite() {
                return Err(range(
                    "run.start_x_m",
                    r.start_x_m,
                    "must be a finite position, m".to_string(),
                ));
            }
        } else {
            within("run.start_x_m", r.start_x_m, 0.0, len)?;
        }
        let span = self.wheel_span_m();
        if !moving && r.start_x_m - span < 0.0 {
            return Err(range(
                "run.start_x_m",
                r.start_x_m,
                format!(
                    "must be at least {span} m (run.start_x_m is the leading wheel; the \
                     vehicle's last wheel is {span} m behind it and must start on the track)"
                ),
            ));
        }
        within("run.probe_x_m", r.probe_x_m, 0.0, len)?;
        self.validate_bridge_run()
    }

    /// `run.bridge_probe_x_m` on a deck, `run.end = "after-bridges"` on a track with a bridge.
    fn validate_bridge_run(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        let r = &self.run;
        if let Some(x) = r.bridge_probe_x_m {
            let on = t
                .bridges
                .iter()
                .any(|b| x.is_finite() && x >= b.start_m && x <= b.end_m());
            if !on {
                let decks: Vec<String> = t
                    .bridges
                    .iter()
                    .map(|b| format!("[{}, {}] m", b.start_m, b.end_m()))
                    .collect();
                return Err(range(
                    "run.bridge_probe_x_m",
                    x,
                    if decks.is_empty() {
                        "needs a bridge (track.bridge): the track has none".to_string()
                    } else {
                        format!("must lie on a deck: {}", decks.join(", "))
                    },
                ));
            }
        }
        if r.end == crate::scenario::model::RunEnd::AfterBridges && t.bridges.is_empty() {
            return Err(range(
                "run.end",
                "\"after-bridges\"",
                "needs a bridge (track.bridge); the track has none (use \"duration\")".to_string(),
            ));
        }
        Ok(())
    }

    /// The deck probe's position: `run.bridge_probe_x_m`, else the middle of the first span of
    /// the first bridge (`None` without a bridge).
    #[must_use]
    pub fn bridge_probe_x_m(&self) -> Option<f64> {
        let b = self.track.bridges.first()?;
        Some(
            self.run
                .bridge_probe_x_m
                .unwrap_or(b.start_m + 0.5 * b.spans_m.first().copied().unwrap_or(0.0)),
        )
    }

    /// The number of steps of a run at `speed_kmh`: `solver.duration_s / solver.dt_s`, or with
    /// `run.end = "after-bridges"` until [`crate::scenario::model::AFTER_BRIDGES_S`] after the
    /// last axle has left the last deck.
    #[must_use]
    pub fn run_steps(&self, speed_kmh: f64) -> usize {
        let dt = self.solver.dt_s;
        match self.run.end {
            crate::scenario::model::RunEnd::Duration => {
                (self.solver.duration_s / dt).round() as usize
            }
            crate::scenario::model::RunEnd::AfterBridges => {
                let end = self
                    .track
                    .bridges
                    .iter()
                    .map(|b| b.end_m())
                    .fold(f64::NEG_INFINITY, f64::max);
                let travel = end - self.run.start_x_m + self.wheel_span_m();
                let t =
                    travel.max(0.0) / (speed_kmh / 3.6) + crate::scenario::model::AFTER_BRIDGES_S;
                (t / dt).ceil() as usize
            }
        }
    }

    /// `[receptance]`: the frequency grid.
    fn validate_receptance(&self) -> Result<(), ScenarioError> {
        let rc = &self.receptance;
        positive("receptance.min_hz", rc.min_hz)?;
        if !(rc.max_hz.is_finite() && rc.max_hz > rc.min_hz) {
            return Err(range(
                "receptance.max_hz",
                rc.max_hz,
                format!(
                    "must be a finite number > receptance.min_hz = {} Hz",
                    rc.min_hz
                ),
            ));
        }
        if !(2..=MAX_RECEPTANCE_POINTS).contains(&rc.points) {
            return Err(range(
                "receptance.points",
                rc.points,
                format!("must be an integer in 2..={MAX_RECEPTANCE_POINTS}"),
            ));
        }
        Ok(())
    }

    /// `[cosim]`: the server's probes.
    fn validate_cosim(&self) -> Result<(), ScenarioError> {
        let len = self.track.modelled_length_m();
        let probes = self.cosim_probes_x_m();
        if probes.len() > crate::scenario::model::MAX_COSIM_PROBES {
            return Err(range(
                "cosim.probes_x_m",
                format!("{} entries", probes.len()),
                format!(
                    "at most {} probes",
                    crate::scenario::model::MAX_COSIM_PROBES
                ),
            ));
        }
        for (i, &x) in probes.iter().enumerate() {
            within(&format!("cosim.probes_x_m[{i}]"), x, 0.0, len)?;
        }
        Ok(())
    }
}

impl Scenario {
    /// Distance from the leading to the last wheel of the built-in vehicle, m.
    #[must_use]
    pub fn wheel_span_m(&self) -> f64 {
        let v = &self.vehicle;
        match v.kind {
            crate::scenario::model::VehicleKind::TwoDof
            | crate::scenario::model::VehicleKind::WheelsetLateral => 0.0,
            crate::scenario::model::VehicleKind::MovingLoads => {
                v.axle_offsets_m.last().copied().unwrap_or(0.0)
            }
            crate::scenario::model::VehicleKind::Linear => v.linear.as_ref().map_or(0.0, |p| {
                -p.wheel_offsets_m.iter().copied().fold(0.0_f64, f64::min)
            }),
            crate::scenario::model::VehicleKind::HalfCar => {
                let h = &v.half_car;
                2.0 * (h.bogie_pivot_half_distance_m + h.wheelbase_m / 2.0)
                    + (v.cars.max(1) - 1) as f64 * v.car_length_m
            }
            crate::scenario::model::VehicleKind::FullCar => {
                let f = &v.full_car;
                2.0 * (f.bogie_pivot_half_distance_m + f.wheelbase_m / 2.0)
                    + (v.cars.max(1) - 1) as f64 * v.car_length_m
            }
        }
    }

    fn validate_rails(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        note_rule("track.rails", || "1 or 2".to_string());
        if t.rails != 1 && t.rails != 2 {
            return Err(range("track.rails", t.rails, "must be 1 or 2".to_string()));
        }
        positive("track.rail_spacing_m", t.rail_spacing_m)?;
        if let Some(i) = t.sleeper.roll_inertia_kg_m2 {
            positive("track.sleeper.roll_inertia_kg_m2", i)?;
        }
        if t.rails == 2 {
            self.no_hanging_sleepers(
                "on a two-rail track (track.rails = 2): hanging sleepers are modelled on one rail",
            )?;
        }
        Ok(())
    }

    /// `track.settlement_m`: one finite value ≥ 0 per sleeper of the line at most.
    fn validate_settlement(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        let sleepers = t.bays() + 1;
        if t.settlement_m.len() > sleepers {
            return Err(range(
                "track.settlement_m",
                format!("[… {} values]", t.settlement_m.len()),
                format!("must give at most one value per sleeper of the line: {sleepers} sleepers"),
            ));
        }
        for (i, &v) in t.settlement_m.iter().enumerate() {
            non_negative(&format!("track.settlement_m[{i}]"), v)?;
        }
        if t.is_slab() {
            if let Some((i, &v)) = t.settlement_m.iter().enumerate().find(|(_, &v)| v > 0.0) {
                return Err(range(
                    &format!("track.settlement_m[{i}]"),
                    v,
                    "must be 0 on slab track (track.structure = \"slab\" has no ballast)"
                        .to_string(),
                ));
            }
        }
        Ok(())
    }

    /// Refuses a zone with hanging sleepers (`ballast_gap_m > 0`) and settled sleepers
    /// (`track.settlement_m`, which may hang), saying `why` not.
    fn no_hanging_sleepers(&self, why: &str) -> Result<(), ScenarioError> {
        if let Some((i, &v)) = self
            .track
            .settlement_m
            .iter()
            .enumerate()
            .find(|(_, &v)| v > 0.0)
        {
            return Err(range(
                &format!("track.settlement_m[{i}]"),
                v,
                format!("must be 0 {why} (a settled sleeper may hang)"),
            ));
        }
        let hanging = self
            .track
            .zones
            .iter()
            .enumerate()
            .find_map(|(i, z)| z.ballast_gap_m.filter(|&g| g > 0.0).map(|g| (i, g)));
        match hanging {
            Some((i, g)) => Err(range(
                &format!("track.zones[{i}].ballast_gap_m"),
                g,
                format!("must be 0 {why}"),
            )),
            None => Ok(()),
        }
    }

    fn validate_window(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        non_negative("track.window_m", t.window_m)?;
        if t.window_m == 0.0 || t.window_bays().is_none() {
            // Off, or at least as long as the line (then the whole line is modelled).
            return Ok(());
        }
        let margin = crate::scenario::model::WINDOW_MARGIN_M;
        let needed = self.wheel_span_m() + 2.0 * margin;
        let w = t.window_bays().unwrap_or(0) as f64 * t.sleeper_spacing_m;
        if w < needed {
            return Err(range(
                "track.window_m",
                t.window_m,
                format!(
                    "must be at least the vehicle's wheel span ({} m) plus {margin} m before the \
                     first wheel and behind the last: ≥ {needed} m",
                    self.wheel_span_m()
                ),
            ));
        }
        self.no_hanging_sleepers(
            "with a moving window (track.window_m > 0): hanging sleepers need the whole line \
             modelled (track.window_m = 0)",
        )?;
        Ok(())
    }

    fn validate_rail_irregularity(&self) -> Result<(), ScenarioError> {
        let tr = &self.irregularity.track;
        positive("irregularity.track.wavelength_min_m", tr.wavelength_min_m)?;
        if !(tr.wavelength_max_m.is_finite() && tr.wavelength_max_m > tr.wavelength_min_m) {
            return Err(range(
                "irregularity.track.wavelength_max_m",
                tr.wavelength_max_m,
                format!(
                    "must be a finite number > irregularity.track.wavelength_min_m = {} m",
                    tr.wavelength_min_m
                ),
            ));
        }
        if tr.psd == crate::scenario::model::Psd::ChinaHsr {
            // The standard defines the law over 2–200 m only: no extrapolation beyond it.
            let (lo, hi) = crate::scenario::irregularity::CHINA_HSR_WAVELENGTHS_M;
            if tr.wavelength_min_m < lo {
                return Err(range(
                    "irregularity.track.wavelength_min_m",
                    tr.wavelength_min_m,
                    format!(
                        "must be ≥ {lo} m with psd = \"china-hsr\": TB/T 3352-2014 defines the \
                         spectrum for wavelengths {lo}–{hi} m (set wavelength_min_m = {lo})"
                    ),
                ));
            }
            if tr.wavelength_max_m > hi {
                return Err(range(
                    "irregularity.track.wavelength_max_m",
                    tr.wavelength_max_m,
                    format!(
                        "must be ≤ {hi} m with psd = \"china-hsr\": TB/T 3352-2014 defines the \
                         spectrum for wavelengths {lo}–{hi} m"
                    ),
                ));
            }
        }
        if let Some(p) = &tr.profile_csv {
            if tr.psd != crate::scenario::model::Psd::None {
                return Err(ScenarioError::Key {
                    key: "irregularity.track.profile_csv".into(),
                    reason: "give either a measured profile or a psd, not both".into(),
                });
            }
            crate::scenario::irregularity::read_profile_csv(std::path::Path::new(p)).map_err(
                |e| ScenarioError::Key {
                    key: "irregularity.track.profile_csv".into(),
                    reason: e,
                },
            )?;
            if self.track.rails == 2
                && tr.rails == crate::scenario::model::RailsProfile::Independent
            {
                crate::scenario::irregularity::read_profile_csv_rail(std::path::Path::new(p), 1)
                    .map_err(|e| ScenarioError::Key {
                        key: "irregularity.track.profile_csv".into(),
                        reason: e,
                    })?;
            }
        }
        if tr.rails == crate::scenario::model::RailsProfile::Independent && self.track.rails != 2 {
            return Err(range(
                "irregularity.track.rails",
                "\"independent\"",
                "needs two rails (track.rails = 2); a one-rail track has one profile (\"same\")"
                    .to_string(),
            ));
        }
        if tr.rails == crate::scenario::model::RailsProfile::CrossLevel {
            if self.track.rails != 2 {
                return Err(range(
                    "irregularity.track.rails",
                    "\"cross-level\"",
                    "needs two rails (track.rails = 2); a one-rail track has one profile \
                     (\"same\")"
                        .to_string(),
                ));
            }
            if !crate::scenario::irregularity::has_cross_level(tr.psd) {
                return Err(range(
                    "irregularity.track.rails",
                    "\"cross-level\"",
                    "needs a spectrum that defines a cross-level density: irregularity.track.psd \
                     = \"china-hsr\" (with another spectrum or a measured profile use \
                     \"independent\" or \"same\")"
                        .to_string(),
                ));
            }
        }
        self.validate_joints_and_corrugation()
    }

    /// `[[irregularity.joints]]` and `[irregularity.corrugation]`.
    fn validate_joints_and_corrugation(&self) -> Result<(), ScenarioError> {
        let irr = &self.irregularity;
        let len = self.track.modelled_length_m();
        for (i, j) in irr.joints.iter().enumerate() {
            let key = |f: &str| format!("irregularity.joints[{i}].{f}");
            within(&key("x_m"), j.x_m, 0.0, len)?;
            if !j.depth_m.is_finite() {
                return Err(range(
                    &key("depth_m"),
                    j.depth_m,
                    "must be finite".to_string(),
                ));
            }
            positive(&key("length_m"), j.length_m)?;
        }
        if let Some(c) = &irr.corrugation {
            positive("irregularity.corrugation.wavelength_m", c.wavelength_m)?;
            non_negative("irregularity.corrugation.amplitude_m", c.amplitude_m)?;
            within("irregularity.corrugation.from_m", c.from_m, 0.0, len)?;
            within("irregularity.corrugation.to_m", c.to_m, 0.0, len)?;
            if c.to_m <= c.from_m {
                return Err(range(
                    "irregularity.corrugation.to_m",
                    c.to_m,
                    format!("must be greater than from_m = {} m", c.from_m),
                ));
            }
        }
        Ok(())
    }

    fn validate_zones(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        let len = t.modelled_length_m();
        for (i, z) in t.zones.iter().enumerate() {
            let key = |f: &str| format!("track.zones[{i}].{f}");
            within(&key("from_m"), z.from_m, 0.0, len)?;
            within(&key("to_m"), z.to_m, 0.0, len)?;
            if !(z.to_m.is_finite() && z.to_m > z.from_m) {
                return Err(range(
                    &key("to_m"),
                    z.to_m,
                    format!("must be greater than from_m = {} m", z.from_m),
                ));
            }
            for (f, v, strict) in [
                ("pad_stiffness_n_m", z.pad_stiffness_n_m, true),
                ("pad_damping_ns_m", z.pad_damping_ns_m, false),
                ("sleeper_mass_kg", z.sleeper_mass_kg, true),
                ("ballast_stiffness_n_m", z.ballast_stiffness_n_m, true),
                ("ballast_damping_ns_m", z.ballast_damping_ns_m, false),
                ("ballast_gap_m", z.ballast_gap_m, false),
            ] {
                if let Some(v) = v {
                    if strict {
                        positive(&key(f), v)?;
                    } else {
                        non_negative(&key(f), v)?;
                    }
                }
            }
            for (k, o) in t.zones[..i].iter().enumerate() {
                if z.from_m < o.to_m && o.from_m < z.to_m {
                    return Err(range(
                        &key("from_m"),
                        z.from_m,
                        format!(
                            "zone [{}, {}) m overlaps track.zones[{k}] = [{}, {}) m",
                            z.from_m, z.to_m, o.from_m, o.to_m
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// `track.structure = "slab"`: `[track.slab]` with its keys in range, panels of whole
    /// fastener spacings, and none of what a slab track does not have or does not model yet.
    fn validate_slab(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        if !t.is_slab() {
            return Ok(());
        }
        let Some(slab) = &t.slab else {
            return Err(ScenarioError::Key {
                key: "track.slab".into(),
                reason: "track.structure = \"slab\" needs the table [track.slab] \
                         (youngs_modulus_pa, second_moment_m4, mass_per_length_kg_m, \
                         mortar_stiffness_n_m2, mortar_damping_ns_m2; panel_length_m optional)"
                    .into(),
            });
        };
        positive("track.slab.youngs_modulus_pa", slab.youngs_modulus_pa)?;
        positive("track.slab.second_moment_m4", slab.second_moment_m4)?;
        positive("track.slab.mass_per_length_kg_m", slab.mass_per_length_kg_m)?;
        positive(
            "track.slab.mortar_stiffness_n_m2",
            slab.mortar_stiffness_n_m2,
        )?;
        non_negative("track.slab.mortar_damping_ns_m2", slab.mortar_damping_ns_m2)?;
        if let Some(l) = slab.panel_length_m {
            let sp = t.sleeper_spacing_m;
            let n = (l / sp).round();
            if !(l.is_finite() && n >= 2.0 && (l - n * sp).abs() <= 1e-9 * l) {
                return Err(range(
                    "track.slab.panel_length_m",
                    l,
                    format!(
                        "must be a whole number (at least 2) of fastener spacings \
                         (track.sleeper_spacing_m = {sp} m): the joints lie midway between two \
                         fasteners"
                    ),
                ));
            }
        }
        self.slab_refusals()
    }

    /// What slab track does not have or does not model yet: two rails, the 3-D track, a moving
    /// window, zones with sleeper or ballast keys.
    fn slab_refusals(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        let refuse = |key: &str, value: String, why: &str| Err(range(key, value, why.to_string()));
        if t.rails != 1 {
            return refuse(
                "track.rails",
                t.rails.to_string(),
                "must be 1 on slab track (track.structure = \"slab\" is modelled with one rail)",
            );
        }
        if t.model != TrackModel::Vertical {
            return refuse(
                "track.model",
                "\"3d\"".into(),
                "slab track is vertical (track.model = \"vertical\")",
            );
        }
        if t.window_m > 0.0 && t.window_bays().is_some() {
            return refuse(
                "track.window_m",
                t.window_m.to_string(),
                "must be 0 on slab track",
            );
        }
        for (i, z) in t.zones.iter().enumerate() {
            for (f, v) in [
                ("sleeper_mass_kg", z.sleeper_mass_kg),
                ("ballast_stiffness_n_m", z.ballast_stiffness_n_m),
                ("ballast_damping_ns_m", z.ballast_damping_ns_m),
                ("ballast_gap_m", z.ballast_gap_m),
            ] {
                if let Some(v) = v {
                    return Err(range(
                        &format!("track.zones[{i}].{f}"),
                        v,
                        "a slab track has no sleepers or ballast: a zone there sets the pad only"
                            .to_string(),
                    ));
                }
            }
        }
        Ok(())
    }

    /// `vehicle.kind = "moving-loads"`: as many loads as offsets, offsets from 0 increasing,
    /// loads finite; a vertical track without a moving window.
    fn validate_moving_loads(&self) -> Result<(), ScenarioError> {
        let v = &self.vehicle;
        self.no_hanging_sleepers(
            "with vehicle.kind = \"moving-loads\" (moving loads are applied without the contact \
             solve, which is where the hanging sleepers' unilateral supports are solved)",
        )?;
        if v.axle_loads_n.is_empty() {
            return Err(range(
                "vehicle.axle_loads_n",
                "[]",
                "a moving-load train needs at least one load (N per wheel on the modelled rail), \
                 or vehicle.preset = \"hslm-a1\" … \"hslm-a10\""
                    .to_string(),
            ));
        }
        if v.axle_offsets_m.len() != v.axle_loads_n.len() {
            return Err(range(
                "vehicle.axle_offsets_m",
                format!("{:?}", v.axle_offsets_m),
                format!(
                    "must give one offset per load: {} loads in vehicle.axle_loads_n",
                    v.axle_loads_n.len()
                ),
            ));
        }
        if v.axle_offsets_m[0] != 0.0 {
            return Err(range(
                "vehicle.axle_offsets_m[0]",
                v.axle_offsets_m[0],
                "must be 0 (offsets are distances behind the first axle)".to_string(),
            ));
        }
        for (k, w) in v.axle_offsets_m.windows(2).enumerate() {
            if !(w[1].is_finite() && w[1] >= w[0]) {
                return Err(range(
                    &format!("vehicle.axle_offsets_m[{}]", k + 1),
                    w[1],
                    format!("must be finite and ≥ the one before ({} m)", w[0]),
                ));
            }
        }
        for (k, &p) in v.axle_loads_n.iter().enumerate() {
            if !p.is_finite() {
                return Err(range(
                    &format!("vehicle.axle_loads_n[{k}]"),
                    p,
                    "must be a finite force, N".to_string(),
                ));
            }
        }
        if self.track.model != TrackModel::Vertical {
            return Err(range(
                "track.model",
                "\"3d\"",
                "moving loads run on the vertical track (track.model = \"vertical\")".to_string(),
            ));
        }
        if self.track.window_m > 0.0 && self.track.window_bays().is_some() {
            return Err(range(
                "track.window_m",
                self.track.window_m,
                "must be 0 with moving loads: loads enter and leave the whole line".to_string(),
            ));
        }
        Ok(())
    }

    /// `[[track.bridge]]`: each deck's keys in range, on the track, not overlapping another,
    /// its supports where the mesh can hold them, and no feature that a deck does not support.
    fn validate_bridges(&self) -> Result<(), ScenarioError> {
        let t = &self.track;
        let len = t.modelled_length_m();
        for (i, b) in t.bridges.iter().enumerate() {
            let key = |f: &str| format!("track.bridge[{i}].{f}");
            within(&key("start_m"), b.start_m, 0.0, len)?;
            if b.spans_m.is_empty() {
                return Err(range(
                    &key("spans_m"),
                    "[]",
                    "must hold at least one span length, m".to_string(),
                ));
            }
            for (k, &l) in b.spans_m.iter().enumerate() {
                positive(&format!("track.bridge[{i}].spans_m[{k}]"), l)?;
            }
            if b.end_m() > len + crate::scenario::bridge::SUPPORT_TOLERANCE_M {
                return Err(range(
                    &key("spans_m"),
                    format!("{:?}", b.spans_m),
                    format!(
                        "the deck from start_m = {} m ends at {} m, beyond the track's end at \
                         {len} m (lengthen track.length_m or shorten the spans)",
                        b.start_m,
                        b.end_m()
                    ),
                ));
            }
            positive(&key("youngs_modulus_pa"), b.youngs_modulus_pa)?;
            positive(&key("second_moment_m4"), b.second_moment_m4)?;
            positive(&key("mass_per_length_kg_m"), b.mass_per_length_kg_m)?;
            self.validate_bridge_damping(i)?;
            if let Some(k) = b.bearing_stiffness_n_m {
                positive(&key("bearing_stiffness_n_m"), k)?;
            }
            self.validate_bridge_supports(i)?;
            for (k, o) in t.bridges[..i].iter().enumerate() {
                if b.start_m < o.end_m() && o.start_m < b.end_m() {
                    return Err(range(
                        &key("start_m"),
                        b.start_m,
                        format!(
                            "the deck [{}, {}] m overlaps track.bridge[{k}] = [{}, {}] m",
                            b.start_m,
                            b.end_m(),
                            o.start_m,
                            o.end_m()
                        ),
                    ));
                }
            }
            self.no_hanging_sleepers_on_deck(i)?;
        }
        if !t.bridges.is_empty() && t.window_m > 0.0 && t.window_bays().is_some() {
            return Err(range(
                "track.window_m",
                t.window_m,
                "must be 0 on a track with a bridge (track.bridge): the decks need the whole \
                 line modelled"
                    .to_string(),
            ));
        }
        Ok(())
    }

    /// A deck's damping: a ratio in [0, 1), or Rayleigh coefficients ≥ 0, not both.
    fn validate_bridge_damping(&self, i: usize) -> Result<(), ScenarioError> {
        let b = &self.track.bridges[i];
        let key = |f: &str| format!("track.bridge[{i}].{f}");
        if let Some(z) = b.damping_ratio {
            if !(z.is_finite() && (0.0..1.0).contains(&z)) {
                return Err(range(
                    &key("damping_ratio"),
                    z,
                    "must be a fraction in [0, 1) (0.01 = 1 %)".to_string(),
                ));
            }
            if b.rayleigh_alpha.is_some() || b.rayleigh_beta.is_some() {
                return Err(range(
                    &key("damping_ratio"),
                    z,
                    "give either damping_ratio or rayleigh_alpha / rayleigh_beta, not both"
                        .to_string(),
                ));
            }
        }
        for (f, v) in [
            ("rayleigh_alpha", b.rayleigh_alpha),
            ("rayleigh_beta", b.rayleigh_beta),
        ] {
            if let Some(v) = v {
                non_negative(&key(f), v)?;
            }
        }
        Ok(())
    }

    /// The rule for a deck's supports: each at a sleeper (within
    /// [`crate::scenario::bridge::SUPPORT_TOLERANCE_M`]) or at least
    /// [`crate::scenario::bridge::MIN_END_GAP_SPACINGS`] sleeper spacings from the nearest one.
    fn validate_bridge_supports(&self, i: usize) -> Result<(), ScenarioError> {
        use crate::scenario::bridge::{MIN_END_GAP_SPACINGS, SUPPORT_TOLERANCE_M};
        let t = &self.track;
        let b = &t.bridges[i];
        let sp = t.sleeper_spacing_m;
        for (k, x) in b.supports_m().into_iter().enumerate() {
            let near = (x / sp).round() * sp;
            let d = (x - near).abs();
            if d > SUPPORT_TOLERANCE_M && d < MIN_END_GAP_SPACINGS * sp {
                let what = if k == 0 {
                    "start_m".to_string()
                } else {
                    format!("spans_m[{}]", k - 1)
                };
                return Err(range(
                    &format!("track.bridge[{i}].{what}"),
                    if k == 0 { b.start_m } else { b.spans_m[k - 1] },
                    format!(
                        "puts a support at x = {x} m, {d:.4} m from the sleeper at {near} m: a \
                         support must be at a sleeper (within {SUPPORT_TOLERANCE_M} m) or at \
                         least {MIN_END_GAP_SPACINGS} sleeper spacings ({} m) from the nearest",
                        MIN_END_GAP_SPACINGS * sp
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Refuses hanging sleepers (`ballast_gap_m > 0`) on deck `i`: their unilateral support
    /// acts against the ground.
    fn no_hanging_sleepers_on_deck(&self, i: usize) -> Result<(), ScenarioError> {
        let t = &self.track;
        let b = &t.bridges[i];
        let sp = t.sleeper_spacing_m;
        for (k, &v) in t.settlement_m.iter().enumerate() {
            let x = k as f64 * sp;
            if v > 0.0 && b.start_m <= x && x <= b.end_m() {
                return Err(range(
                    &format!("track.settlement_m[{k}]"),
                    v,
                    format!(
                        "must be 0 on the deck track.bridge[{i}] = [{}, {}] m (sleeper {k} at \
                         x = {x} m): the ballast there rests on the deck, which does not settle",
                        b.start_m,
                        b.end_m()
                    ),
                ));
            }
        }
        for (k, z) in t.zones.iter().enumerate() {
            if let Some(g) = z.ballast_gap_m.filter(|&g| g > 0.0) {
                if z.from_m <= b.end_m() && b.start_m < z.to_m {
                    return Err(range(
                        &format!("track.zones[{k}].ballast_gap_m"),
                        g,
                        format!(
                            "must be 0 over the deck track.bridge[{i}] = [{}, {}] m: a hanging \
                             sleeper's support acts against the ground",
                            b.start_m,
                            b.end_m()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    fn validate_vehicle_kind(&self) -> Result<(), ScenarioError> {
        let v = &self.vehicle;
        if !(1..=MAX_CARS).contains(&v.cars) {
            return Err(range(
                "vehicle.cars",
                v.cars,
                format!("must be an integer in 1..={MAX_CARS}"),
            ));
        }
        match v.kind {
            crate::scenario::model::VehicleKind::Linear => self.validate_linear_vehicle(),
            crate::scenario::model::VehicleKind::FullCar => self.validate_full_car(),
            crate::scenario::model::VehicleKind::TwoDof => {
                if v.cars != 1 {
                    return Err(range(
                        "vehicle.cars",
                        v.cars,
                        "a train needs vehicle.kind = \"half-car\" (the 2-DOF vehicle is one \
                         wheel)"
                            .to_string(),
                    ));
                }
                Ok(())
            }
            crate::scenario::model::VehicleKind::HalfCar => self.validate_half_car(),
            crate::scenario::model::VehicleKind::WheelsetLateral => self.validate_wheelset(),
            crate::scenario::model::VehicleKind::MovingLoads => self.validate_moving_loads(),
        }
    }

    /// `vehicle.kind = "wheelset-lateral"`: on the 3-D track with two rails, one wheelset, its
    /// keys in range.
    fn validate_wheelset(&self) -> Result<(), ScenarioError> {
        use crate::scenario::model::{TrackModel, MAX_WHEELSET_LATERAL_M};
        let v = &self.vehicle;
        if self.track.model != TrackModel::ThreeD {
            return Err(range(
                "track.model",
                format!("\"{}\"", self.track.model),
                "vehicle.kind = \"wheelset-lateral\" loads the rails laterally: must be \"3d\""
                    .to_string(),
            ));
        }
        if self.track.rails != 2 {
            return Err(range(
                "track.rails",
                self.track.rails,
                "vehicle.kind = \"wheelset-lateral\" runs on both rails: must be 2".to_string(),
            ));
        }
        if v.cars != 1 {
            return Err(range(
                "vehicle.cars",
                v.cars,
                "vehicle.kind = \"wheelset-lateral\" is one wheelset: must be 1".to_string(),
            ));
        }
        let w = &v.wheelset;
        positive("vehicle.wheelset.mass_kg", w.mass_kg)?;
        positive("vehicle.wheelset.yaw_inertia_kg_m2", w.yaw_inertia_kg_m2)?;
        non_negative(
            "vehicle.wheelset.primary_lateral_stiffness_n_m",
            w.primary_lateral_stiffness_n_m,
        )?;
        non_negative(
            "vehicle.wheelset.primary_yaw_stiffness_n_m_rad",
            w.primary_yaw_stiffness_n_m_rad,
        )?;
        if !(w.conicity.is_finite() && w.conicity > 0.0 && w.conicity <= 0.5) {
            return Err(range(
                "vehicle.wheelset.conicity",
                w.conicity,
                "must be in (0, 0.5]".to_string(),
            ));
        }
        if let Some(f) = w.creep_f11_n {
            positive("vehicle.wheelset.creep_f11_n", f)?;
        }
        if let Some(f) = w.creep_f22_n {
            positive("vehicle.wheelset.creep_f22_n", f)?;
        }
        positive(
            "vehicle.wheelset.rail_crown_radius_m",
            w.rail_crown_radius_m,
        )?;
        if let Some(r) = w.wheel_tread_radius_m {
            positive("vehicle.wheelset.wheel_tread_radius_m", r)?;
        }
        positive("vehicle.wheelset.shear_modulus_pa", w.shear_modulus_pa)?;
        if !(w.poisson_ratio.is_finite() && (0.0..=0.5).contains(&w.poisson_ratio)) {
            return Err(range(
                "vehicle.wheelset.poisson_ratio",
                w.poisson_ratio,
                "must be in [0, 0.5] (Kalker's table)".to_string(),
            ));
        }
        if !(w.initial_lateral_m.is_finite() && w.initial_lateral_m.abs() <= MAX_WHEELSET_LATERAL_M)
        {
            return Err(range(
                "vehicle.wheelset.initial_lateral_m",
                w.initial_lateral_m,
                format!(
                    "must be in [-{MAX_WHEELSET_LATERAL_M}, {MAX_WHEELSET_LATERAL_M}] m (within \
                     the flange clearance, where the linear model holds)"
                ),
            ));
        }
        Ok(())
    }

    /// `vehicle.kind = "linear"`: one vehicle, its matrices checked.
    fn validate_linear_vehicle(&self) -> Result<(), ScenarioError> {
        let v = &self.vehicle;
        if v.cars != 1 {
            return Err(range(
                "vehicle.cars",
                v.cars,
                "a train needs vehicle.kind = \"half-car\" (a linear vehicle is given whole)"
                    .to_string(),
            ));
        }
        let Some(p) = &v.linear else {
            return Err(ScenarioError::Key {
                key: "vehicle.linear".into(),
                reason: "vehicle.kind = \"linear\" needs the table [vehicle.linear] (mass, \
                         damping, stiffness, loads_n, wheel_dofs)"
                    .into(),
            });
        };
        let lv = crate::scenario::vehicle::builtin::from_matrices(p, v.wheel_radius_m);
        lv.check().map_err(|e| {
            let text = e.to_string();
            let reason = text.split_once(": ").map_or(text.as_str(), |x| x.1);
            ScenarioError::Key {
                key: "vehicle.linear".into(),
                reason: reason.to_string(),
            }
        })
    }

    /// `vehicle.kind = "full-car"`: two rails, positive parameters, the wheels on the rails.
    fn validate_full_car(&self) -> Result<(), ScenarioError> {
        let v = &self.vehicle;
        if self.track.rails != 2 {
            return Err(range(
                "vehicle.kind",
                "\"full-car\"",
                "needs two rails: set track.rails = 2".to_string(),
            ));
        }
        let f = &v.full_car;
        for (key, val) in [
            ("car_body_mass_kg", f.car_body_mass_kg),
            (
                "car_body_pitch_inertia_kg_m2",
                f.car_body_pitch_inertia_kg_m2,
            ),
            ("car_body_roll_inertia_kg_m2", f.car_body_roll_inertia_kg_m2),
            ("bogie_mass_kg", f.bogie_mass_kg),
            ("bogie_pitch_inertia_kg_m2", f.bogie_pitch_inertia_kg_m2),
            ("bogie_roll_inertia_kg_m2", f.bogie_roll_inertia_kg_m2),
            ("wheelset_mass_kg", f.wheelset_mass_kg),
            ("wheelset_roll_inertia_kg_m2", f.wheelset_roll_inertia_kg_m2),
            ("primary_stiffness_n_m", f.primary_stiffness_n_m),
            ("secondary_stiffness_n_m", f.secondary_stiffness_n_m),
            ("bogie_pivot_half_distance_m", f.bogie_pivot_half_distance_m),
            ("wheelbase_m", f.wheelbase_m),
            (
                "primary_lateral_half_spacing_m",
                f.primary_lateral_half_spacing_m,
            ),
            (
                "secondary_lateral_half_spacing_m",
                f.secondary_lateral_half_spacing_m,
            ),
            ("wheel_contact_spacing_m", f.wheel_contact_spacing_m),
        ] {
            positive(&format!("vehicle.full_car.{key}"), val)?;
        }
        non_negative(
            "vehicle.full_car.primary_damping_ns_m",
            f.primary_damping_ns_m,
        )?;
        non_negative(
            "vehicle.full_car.secondary_damping_ns_m",
            f.secondary_damping_ns_m,
        )?;
        if (f.wheel_contact_spacing_m - self.track.rail_spacing_m).abs()
            > 1e-9 * self.track.rail_spacing_m
        {
            return Err(range(
                "vehicle.full_car.wheel_contact_spacing_m",
                f.wheel_contact_spacing_m,
                format!(
                    "must equal track.rail_spacing_m = {} m (the wheels run on the rails)",
                    self.track.rail_spacing_m
                ),
            ));
        }
        Ok(())
    }

    /// `vehicle.kind = "half-car"` (and trains of half cars).
    fn validate_half_car(&self) -> Result<(), ScenarioError> {
        let v = &self.vehicle;
        let h = &v.half_car;
        for (key, value) in [
            ("vehicle.half_car.car_body_mass_kg", h.car_body_mass_kg),
            (
                "vehicle.half_car.car_body_pitch_inertia_kg_m2",
                h.car_body_pitch_inertia_kg_m2,
            ),
            ("vehicle.half_car.bogie_mass_kg", h.bogie_mass_kg),
            (
                "vehicle.half_car.bogie_pitch_inertia_kg_m2",
                h.bogie_pitch_inertia_kg_m2,
            ),
            ("vehicle.half_car.wheelset_mass_kg", h.wheelset_mass_kg),
            (
                "vehicle.half_car.primary_stiffness_n_m",
                h.primary_stiffness_n_m,
            ),
            (
                "vehicle.half_car.secondary_stiffness_n_m",
                h.secondary_stiffness_n_m,
            ),
            (
                "vehicle.half_car.bogie_pivot_half_distance_m",
                h.bogie_pivot_half_distance_m,
            ),
            ("vehicle.half_car.wheelbase_m", h.wheelbase_m),
        ] {
            positive(key, value)?;
        }
        non_negative(
            "vehicle.half_car.primary_damping_ns_m",
            h.primary_damping_ns_m,
        )?;
        non_negative(
            "vehicle.half_car.secondary_damping_ns_m",
            h.secondary_damping_ns_m,
        )?;
        if h.wheelbase_m / 2.0 >= h.bogie_pivot_half_distance_m {
            return Err(range(
                "vehicle.half_car.wheelbase_m",
                h.wheelbase_m,
                format!(
                    "must be less than the bogie pivot distance 2 × \
                     vehicle.half_car.bogie_pivot_half_distance_m = {} m (the bogies would \
                     overlap)",
                    2.0 * h.bogie_pivot_half_distance_m
                ),
            ));
        }
        let car_span = 2.0 * (h.bogie_pivot_half_distance_m + h.wheelbase_m / 2.0);
        if v.cars > 1 && !(v.car_length_m.is_finite() && v.car_length_m > car_span) {
            return Err(range(
                "vehicle.car_length_m",
                v.car_length_m,
                format!(
                    "must exceed one car's wheel span {car_span} m (consecutive cars' wheels \
                     would overlap)"
                ),
            ));
        }
        non_negative("vehicle.coupler_stiffness_n_m", v.coupler_stiffness_n_m)?;
        non_negative("vehicle.coupler_damping_ns_m", v.coupler_damping_ns_m)?;
        Ok(())
    }
}

fn range(key: &str, value: impl std::fmt::Display, allowed: String) -> ScenarioError {
    ScenarioError::Range {
        key: key.to_string(),
        value: value.to_string(),
        allowed,
    }
}

thread_local! {
    /// While [`Scenario::checked_rules`] runs: the key and rule of every check of one key.
    static RULES: std::cell::RefCell<Option<Vec<(String, String)>>> =
        const { std::cell::RefCell::new(None) };
}

/// Notes the rule `rule` of `key` when [`Scenario::checked_rules`] listens.
fn note_rule(key: &str, rule: impl FnOnce() -> String) {
    RULES.with(|r| {
        if let Some(v) = r.borrow_mut().as_mut() {
            v.push((key.to_string(), rule()));
        }
    });
}

impl Scenario {
    /// The rules [`Self::validate`] checks this scenario's keys by, one key at a time
    /// (`(key, rule)`; checks that tie several keys together are not listed).
    #[must_use]
    pub fn checked_rules(&self) -> Vec<(String, String)> {
        RULES.with(|r| *r.borrow_mut() = Some(Vec::new()));
        let _ = self.validate();
        RULES.with(|r| r.borrow_mut().take()).unwrap_or_default()
    }
}

/// `lo ≤ v ≤ hi` for `key`, the reason `why` after the range in the error.
fn interval(key: &str, v: f64, (lo, hi): (f64, f64), why: &str) -> Result<(), ScenarioError> {
    note_rule(key, || format!("in [{lo}, {hi}]"));
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(range(key, v, format!("must be in [{lo}, {hi}] ({why})")))
    }
}

/// An integer `lo ≤ v ≤ hi` for `key`.
fn integer_in(key: &str, v: usize, lo: usize, hi: usize) -> Result<(), ScenarioError> {
    note_rule(key, || format!("an integer in {lo}..={hi}"));
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(range(key, v, format!("must be an integer in {lo}..={hi}")))
    }
}

fn positive(key: &str, v: f64) -> Result<(), ScenarioError> {
    note_rule(key, || "> 0".to_string());
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(range(key, v, "must be a finite number > 0".to_string()))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), ScenarioError> {
    note_rule(key, || "≥ 0".to_string());
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(range(key, v, "must be a finite number ≥ 0".to_string()))
    }
}

fn within(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ScenarioError> {
    note_rule(key, || format!("on the track, in [{lo}, {hi}] m"));
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(range(
            key,
            v,
            format!("must lie on the track, in [{lo}, {hi}] m"),
        ))
    }
}

fn parse_table(text: &str, source_name: &str) -> Result<toml::Table, ScenarioError> {
    text.parse::<toml::Table>()
        .map_err(|e| ScenarioError::Syntax {
            source_name: source_name.to_string(),
            reason: e.message().to_string(),
        })
}

/// Deep merge: tables merge key by key, everything else is replaced.
/// Fills the `[vehicle.full_car]` and `[vehicle.half_car]` keys that no layer gave from the
/// preset `vehicle.preset` names ([`crate::scenario::model::VehiclePreset`]).
fn apply_vehicle_preset(root: &mut toml::Table) -> Result<(), ScenarioError> {
    use crate::scenario::model::VehiclePreset;
    let Some(vehicle) = root.get_mut("vehicle").and_then(toml::Value::as_table_mut) else {
        return Ok(());
    };
    let Some(p) = vehicle.get("preset") else {
        return Ok(());
    };
    if let Some(train) = p.as_str().and_then(crate::scenario::hslm::Hslm::by_name) {
        return apply_hslm_preset(vehicle, train);
    }
    let preset = p
        .as_str()
        .and_then(VehiclePreset::by_name)
        .ok_or_else(|| ScenarioError::Key {
            key: "vehicle.preset".into(),
            reason: format!(
                "{p}: must be one of {}, or an HSLM train {}",
                VehiclePreset::names(),
                crate::scenario::hslm::Hslm::names()
            ),
        })?;
    let half = preset.half_car();
    for (table, values) in [("full_car", preset.full_car), ("half_car", half.as_slice())] {
        let entry = vehicle
            .entry(table)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        // A non-table here is refused when the scenario is read, naming the key.
        if let Some(t) = entry.as_table_mut() {
            for &(k, v) in values {
                t.entry(k).or_insert(toml::Value::Float(v));
            }
        }
    }
    Ok(())
}

/// `vehicle.preset = "hslm-a…"`: the train's axle offsets and wheel loads fill
/// `vehicle.axle_offsets_m` and `vehicle.axle_loads_n` where not given; the vehicle must be
/// moving loads.
fn apply_hslm_preset(
    vehicle: &mut toml::Table,
    train: &crate::scenario::hslm::Hslm,
) -> Result<(), ScenarioError> {
    let kind = vehicle.get("kind").and_then(toml::Value::as_str);
    if kind != Some("moving-loads") {
        return Err(ScenarioError::Range {
            key: "vehicle.preset".into(),
            value: format!("\"{}\"", train.name),
            allowed: format!(
                "an HSLM train is a train of moving loads: needs vehicle.kind = \"moving-loads\" \
                 (vehicle.kind is {})",
                kind.map_or("\"2dof\" by default".to_string(), |k| format!("\"{k}\""))
            ),
        });
    }
    let floats = |v: Vec<f64>| toml::Value::Array(v.into_iter().map(toml::Value::Float).collect());
    vehicle
        .entry("axle_offsets_m")
        .or_insert_with(|| floats(train.axle_offsets_m()));
    vehicle
        .entry("axle_loads_n")
        .or_insert_with(|| floats(train.wheel_loads_n()));
    Ok(())
}

/// On slab track (`track.structure = "slab"` after every layer), a key of `[track.sleeper]` or
/// `[track.ballast]` given by the user's file or a `--set` is an error: there are no sleepers
/// (the embedded default's values stay unused).
fn no_sleeper_keys_on_slab(
    root: &toml::Table,
    user_toml: Option<&str>,
    sets: &[String],
) -> Result<(), ScenarioError> {
    let track = root.get("track").and_then(toml::Value::as_table);
    let slab = track
        .and_then(|t| t.get("structure"))
        .and_then(toml::Value::as_str)
        == Some("slab");
    if !slab {
        return Ok(());
    }
    let error = |key: String| ScenarioError::Key {
        key,
        reason: "a slab track (track.structure = \"slab\") has no sleepers or ballast: the rails \
                 are fastened to the slab, which rests on [track.slab]'s mortar layer"
            .into(),
    };
    if let Some(user) = user_toml.and_then(|t| t.parse::<toml::Table>().ok()) {
        if let Some(ut) = user.get("track").and_then(toml::Value::as_table) {
            for table in ["sleeper", "ballast"] {
                if let Some(k) = ut
                    .get(table)
                    .and_then(toml::Value::as_table)
                    .and_then(|t| t.keys().next())
                {
                    return Err(error(format!("track.{table}.{k}")));
                }
            }
        }
    }
    for s in sets {
        let key = s.split('=').next().unwrap_or("").trim();
        if key.starts_with("track.sleeper.") || key.starts_with("track.ballast.") {
            return Err(error(key.to_string()));
        }
    }
    Ok(())
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Applies one `KEY=VALUE` (VALUE in TOML syntax; a bare word is taken as a string).
fn apply_set(root: &mut toml::Table, arg: &str) -> Result<(), ScenarioError> {
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| ScenarioError::SetSyntax {
            arg: arg.to_string(),
        })?;
    let key = key.trim();
    let parts: Vec<&str> = key.split('.').collect();
    if key.is_empty() || parts.iter().any(|p| p.is_empty()) {
        return Err(ScenarioError::SetSyntax {
            arg: arg.to_string(),
        });
    }
    let raw = raw.trim();
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let mut table = root;
    for (i, part) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = table
            .entry((*part).to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(ScenarioError::Key {
                    key: parts[..=i].join("."),
                    reason: "is a value, not a table".to_string(),
                })
            }
        };
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}
