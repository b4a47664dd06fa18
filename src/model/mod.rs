//! Pure data: the parameters of the track, the built-in vehicle, the contact law and the
//! irregularity. No I/O and no numerics here; the field names are the scenario keys.
//!
//! Conventions everywhere in the crate: SI units, vertical quantities **downward positive**,
//! compressive contact force positive. Displacements are measured from the static equilibrium of
//! the track under its own weight.

use serde::{Deserialize, Serialize};

/// Standard gravity used for the static wheel load, m/s².
pub const GRAVITY_M_S2: f64 = 9.81;

/// Euler–Bernoulli rail properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rail {
    /// Young's modulus `E`, Pa.
    pub youngs_modulus_pa: f64,
    /// Second moment of area about the horizontal axis `I`, m⁴.
    pub second_moment_m4: f64,
    /// Mass per unit length `m = ρA`, kg/m.
    pub mass_per_length_kg_m: f64,
    /// Rayleigh mass coefficient `α` of `C_rail = α M_rail + β K_rail`, 1/s.
    pub rayleigh_alpha: f64,
    /// Rayleigh stiffness coefficient `β` of `C_rail = α M_rail + β K_rail`, s.
    pub rayleigh_beta: f64,
}

impl Rail {
    /// Bending stiffness `EI`, N·m².
    #[must_use]
    pub fn bending_stiffness_nm2(&self) -> f64 {
        self.youngs_modulus_pa * self.second_moment_m4
    }
}

/// A linear spring–damper pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringDamper {
    /// Stiffness, N/m.
    pub stiffness_n_m: f64,
    /// Viscous damping, N·s/m.
    pub damping_ns_m: f64,
}

/// Lumped sleeper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sleeper {
    /// Sleeper mass carried by the modelled rail, kg.
    pub mass_kg: f64,
}

/// The discretely supported track: rail on pads on sleepers on ballast.
///
/// Sleeper `i` sits at `x = i·sleeper_spacing_m` for `i = 0 ..= bays` with
/// `bays = round(length_m / sleeper_spacing_m)`; the rail ends are free (no moment, no shear) and
/// rest on the first and last sleeper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Track {
    /// Nominal track length, m (rounded to a whole number of bays).
    pub length_m: f64,
    /// Sleeper spacing, m.
    pub sleeper_spacing_m: f64,
    /// Hermite beam elements between two sleepers (≥ 1).
    pub elements_per_bay: usize,
    /// Rail properties.
    pub rail: Rail,
    /// Rail pad between rail and sleeper.
    pub pad: SpringDamper,
    /// Sleeper mass.
    pub sleeper: Sleeper,
    /// Ballast between sleeper and ground.
    pub ballast: SpringDamper,
}

impl Track {
    /// Number of bays `round(length / spacing)`.
    #[must_use]
    pub fn bays(&self) -> usize {
        (self.length_m / self.sleeper_spacing_m).round().max(1.0) as usize
    }

    /// Modelled length `bays · spacing`, m.
    #[must_use]
    pub fn modelled_length_m(&self) -> f64 {
        self.bays() as f64 * self.sleeper_spacing_m
    }

    /// Static stiffness of one support, pad and ballast in series, N/m.
    #[must_use]
    pub fn support_stiffness_n_m(&self) -> f64 {
        let (kp, kb) = (self.pad.stiffness_n_m, self.ballast.stiffness_n_m);
        kp * kb / (kp + kb)
    }
}

/// The built-in 2-DOF vehicle: sprung mass on a suspension over the unsprung mass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle2Dof {
    /// Sprung mass (car body share) per wheel, kg.
    pub sprung_mass_kg: f64,
    /// Unsprung mass (wheel plus bogie share) per wheel, kg.
    pub unsprung_mass_kg: f64,
    /// Suspension stiffness between the two masses, N/m.
    pub suspension_stiffness_n_m: f64,
    /// Suspension damping between the two masses, N·s/m.
    pub suspension_damping_ns_m: f64,
    /// Wheel rolling radius, m.
    pub wheel_radius_m: f64,
}

impl Vehicle2Dof {
    /// Static wheel load `(m_s + m_u) g`, N.
    #[must_use]
    pub fn static_wheel_load_n(&self) -> f64 {
        (self.sprung_mass_kg + self.unsprung_mass_kg) * GRAVITY_M_S2
    }
}

/// Which wheel–rail contact law to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactModel {
    /// Linear spring `Q = k_H δ` for `δ > 0` (the seed paper), zero otherwise.
    Linear,
    /// Nonlinear Hertz `Q = (δ/G)^{3/2}` for `δ > 0`, zero otherwise.
    Hertz,
}

/// Contact parameters (scenario table `[contact]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// Contact law.
    pub model: ContactModel,
    /// Stiffness of the linear law, N/m.
    pub linear_stiffness_n_m: f64,
    /// Hertz constant `G` of `δ = G Q^{2/3}`, m/N^{2/3}.
    pub hertz_g: f64,
}

/// Wheel-flat irregularity (seed Eq. 14).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelFlat {
    /// Flat length `L`, m (0 = no flat).
    pub length_m: f64,
    /// Track position where the centre of the flat meets the rail, m. Absent: the probe position.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact_x_m: Option<f64>,
}

/// Irregularities (scenario table `[irregularity]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Irregularity {
    /// Wheel flat.
    pub wheel_flat: WheelFlat,
}

/// Time integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum IntegratorKind {
    /// Wilson-θ (unconditionally stable for θ ≥ 1.37).
    #[serde(rename = "wilson-theta")]
    WilsonTheta,
    /// Newmark average acceleration (β = 1/4, γ = 1/2).
    #[serde(rename = "newmark")]
    Newmark,
}

/// Solver settings (scenario table `[solver]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solver {
    /// Integrator.
    pub integrator: IntegratorKind,
    /// Wilson θ (used by `wilson-theta` only).
    pub theta: f64,
    /// Time step Δt, s.
    pub dt_s: f64,
    /// Simulated time per speed, s.
    pub duration_s: f64,
}

/// What to run (scenario table `[run]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// Vehicle speeds, km/h: one run each.
    pub speeds_kmh: Vec<f64>,
    /// Wheel position at t = 0, m.
    pub start_x_m: f64,
    /// Probe position along the rail, m (rail states there, sleeper states at the nearest
    /// sleeper).
    pub probe_x_m: f64,
}

/// The geometry of a wheel flat on a rolling wheel (seed Eq. 14).
///
/// On the wheel, the flat is `r(y) = ½ D [1 − cos(2π y / L)]` for `0 ≤ y ≤ L` with depth
/// `D = L²/(16 R)`. As the wheel rolls without slip, the flat meets the rail once per revolution
/// (every `2πR` of travel), centred on `impact_x_m + k·2πR` for integer `k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelFlatProfile {
    /// Flat length `L`, m.
    pub length_m: f64,
    /// Maximum depth `D = L²/(16R)`, m.
    pub depth_m: f64,
    /// Wheel circumference `2πR`, m.
    pub circumference_m: f64,
    /// A track position where the centre of the flat touches the rail, m.
    pub impact_x_m: f64,
}

impl WheelFlatProfile {
    /// A flat of length `length_m` on a wheel of radius `wheel_radius_m`, centred on the rail at
    /// `impact_x_m`.
    #[must_use]
    pub fn new(length_m: f64, wheel_radius_m: f64, impact_x_m: f64) -> Self {
        Self {
            length_m,
            depth_m: length_m * length_m / (16.0 * wheel_radius_m),
            circumference_m: 2.0 * std::f64::consts::PI * wheel_radius_m,
            impact_x_m,
        }
    }

    /// Depth of the flat under the contact when the wheel is at `x_m`, m (≥ 0).
    #[must_use]
    pub fn depth_at(&self, x_m: f64) -> f64 {
        if self.length_m <= 0.0 {
            return 0.0;
        }
        let c = self.circumference_m;
        // Rolled distance from an impact centre, folded into [−c/2, c/2).
        let s = (x_m - self.impact_x_m + 0.5 * c).rem_euclid(c) - 0.5 * c;
        let y = s + 0.5 * self.length_m;
        if (0.0..=self.length_m).contains(&y) {
            0.5 * self.depth_m * (1.0 - (2.0 * std::f64::consts::PI * y / self.length_m).cos())
        } else {
            0.0
        }
    }
}

/// Co-simulation server settings (scenario table `[cosim]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cosim {
    /// Probe positions whose rail and nearest-sleeper states come back every step, m (at most
    /// 16). Absent: the run's probe `run.probe_x_m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probes_x_m: Option<Vec<f64>>,
}
