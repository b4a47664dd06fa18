//! Pure data: the parameters of the track, the built-in vehicle, the contact law and the
//! irregularity. No I/O and no numerics here; the field names are the scenario keys.
//!
//! Conventions everywhere in the crate: SI units, vertical quantities **downward positive**,
//! compressive contact force positive. Displacements are measured from the static equilibrium of
//! the track under its own weight.

use serde::{Deserialize, Serialize};

use crate::integrate::{GeneralizedAlpha, Hht, Integrator, Newmark, WilsonTheta};

/// Standard gravity used for the static wheel load, m/s².
pub const GRAVITY_M_S2: f64 = 9.81;

/// Which beam theory the rail elements follow (`track.rail.element`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RailElement {
    /// Euler–Bernoulli: cubic Hermite elements (default; the seed's model).
    #[default]
    #[serde(rename = "euler-bernoulli")]
    EulerBernoulli,
    /// Timoshenko (shear deformation and rotary inertia): the interdependent-interpolation
    /// element, exact in statics.
    #[serde(rename = "timoshenko")]
    Timoshenko,
}

fn default_shear_modulus_pa() -> f64 {
    8.1e10
}
fn default_shear_coefficient() -> f64 {
    0.4
}
fn default_area_m2() -> f64 {
    7.172e-3
}

/// Rail properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rail {
    /// Beam theory of the rail elements (default Euler–Bernoulli).
    #[serde(default)]
    pub element: RailElement,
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
    /// Timoshenko: shear modulus `G`, Pa (default 8.1e10, rail steel).
    #[serde(default = "default_shear_modulus_pa")]
    pub shear_modulus_pa: f64,
    /// Timoshenko: shear coefficient `κ` (default 0.4, a common value for the vertical bending
    /// of a flat-bottom rail).
    #[serde(default = "default_shear_coefficient")]
    pub shear_coefficient: f64,
    /// Timoshenko: cross-section area `A`, m² (default 7.172e-3, the seed's UIC60 value).
    #[serde(default = "default_area_m2")]
    pub area_m2: f64,
    /// 3-D track: second moment of area about the vertical axis `I_z` (lateral bending), m⁴
    /// (default 5.24e-6, the 60 kg/m rail of Zhai, Wang & Cai, Vehicle System Dynamics 47
    /// (2009) 1349–1376; EN 13674-1 gives 5.123e-6 for 60E1).
    #[serde(default = "default_lateral_second_moment_m4")]
    pub lateral_second_moment_m4: f64,
    /// 3-D track: St-Venant torsion constant `K` (torsional stiffness `G K`), m⁴ (default
    /// 2.418e-6: with the default `G` = 8.1e10 Pa, `G K` = 1.9587e5 N·m², the torsional
    /// stiffness of the 60 kg/m rail of Zhai, Wang & Cai 2009).
    #[serde(default = "default_torsion_constant_m4")]
    pub torsion_constant_m4: f64,
    /// 3-D track: polar second moment of area `I_p` of the torsional inertia `ρ I_p = m I_p / A`,
    /// m⁴ (default 3.741e-5, Zhai, Wang & Cai 2009: `I_y + I_z` of their rail).
    #[serde(default = "default_polar_second_moment_m4")]
    pub polar_second_moment_m4: f64,
    /// 3-D track: height of the shear centre above the rail foot `h_f`, m, where the rail's
    /// lateral displacement `v` and roll `φ` are taken; the fastening's lateral spring acts at
    /// the foot, on `v − h_f φ` (default 0.038: the thin-walled estimate
    /// `h_f = t_f/2 + d · I_head / (I_head + I_foot)` for a 60E1 section, head 72 × 40 mm, foot
    /// 150 × 17 mm mean, flange centroids `d` = 143.5 mm apart).
    #[serde(default = "default_shear_centre_height_m")]
    pub shear_centre_height_m: f64,
    /// 3-D track: height of the running surface above the shear centre `h`, m; a lateral wheel
    /// force `Y` there twists the rail by `h Y` (default 0.134 = 172 mm rail height − 38 mm).
    #[serde(default = "default_head_height_m")]
    pub head_height_m: f64,
}

fn default_lateral_second_moment_m4() -> f64 {
    5.24e-6
}
fn default_torsion_constant_m4() -> f64 {
    2.418e-6
}
fn default_polar_second_moment_m4() -> f64 {
    3.741e-5
}
fn default_shear_centre_height_m() -> f64 {
    0.038
}
fn default_head_height_m() -> f64 {
    0.134
}

impl Rail {
    /// Bending stiffness `EI`, N·m².
    #[must_use]
    pub fn bending_stiffness_nm2(&self) -> f64 {
        self.youngs_modulus_pa * self.second_moment_m4
    }

    /// Shear stiffness `κ G A`, N.
    #[must_use]
    pub fn shear_stiffness_n(&self) -> f64 {
        self.shear_coefficient * self.shear_modulus_pa * self.area_m2
    }

    /// Rotary inertia per length `ρ I = m I / A`, kg·m.
    #[must_use]
    pub fn rotary_inertia_kg_m(&self) -> f64 {
        self.mass_per_length_kg_m * self.second_moment_m4 / self.area_m2
    }

    /// Lateral bending stiffness `E I_z`, N·m².
    #[must_use]
    pub fn lateral_bending_stiffness_nm2(&self) -> f64 {
        self.youngs_modulus_pa * self.lateral_second_moment_m4
    }

    /// Lateral rotary inertia per length `ρ I_z = m I_z / A`, kg·m.
    #[must_use]
    pub fn lateral_rotary_inertia_kg_m(&self) -> f64 {
        self.mass_per_length_kg_m * self.lateral_second_moment_m4 / self.area_m2
    }

    /// Torsional stiffness `G K`, N·m².
    #[must_use]
    pub fn torsional_stiffness_nm2(&self) -> f64 {
        self.shear_modulus_pa * self.torsion_constant_m4
    }

    /// Torsional inertia per length `ρ I_p = m I_p / A`, kg·m.
    #[must_use]
    pub fn torsional_inertia_kg_m(&self) -> f64 {
        self.mass_per_length_kg_m * self.polar_second_moment_m4 / self.area_m2
    }
}

/// Which track model a scenario solves (`track.model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TrackModel {
    /// Vertical bending of the rails on pads, sleepers and ballast (default).
    #[default]
    #[serde(rename = "vertical")]
    Vertical,
    /// Vertical bending as `"vertical"`, and the rails' lateral bending and St-Venant torsion on
    /// lateral and roll fastenings and lateral ballast; the sleepers move laterally too.
    #[serde(rename = "3d")]
    ThreeD,
}

/// The rail pad and fastening at one rail seat.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pad {
    /// Vertical stiffness, N/m.
    pub stiffness_n_m: f64,
    /// Vertical viscous damping, N·s/m.
    pub damping_ns_m: f64,
    /// 3-D track: lateral stiffness of the fastening between the rail foot and the sleeper, N/m
    /// (default 2.94e7, the fastening of Zhai, Wang & Cai 2009).
    #[serde(default = "default_pad_lateral_stiffness")]
    pub lateral_stiffness_n_m: f64,
    /// 3-D track: lateral damping of the fastening, N·s/m (default 6.0e4, Zhai, Wang & Cai
    /// 2009).
    #[serde(default = "default_pad_lateral_damping")]
    pub lateral_damping_ns_m: f64,
    /// 3-D track: roll stiffness of the fastening between rail and sleeper, N·m/rad (a fixed
    /// default, 3.75e5 = `k b²/12` of the *default* vertical pad `k` = 2e8 N/m spread evenly
    /// over the 150 mm rail foot `b`; it does not follow `stiffness_n_m` when that is changed:
    /// set it with the pad).
    #[serde(default = "default_pad_roll_stiffness")]
    pub roll_stiffness_n_m_rad: f64,
    /// 3-D track: roll damping of the fastening, N·m·s/rad (a fixed default, 131.25 = `c b²/12`
    /// of the default vertical pad damping 7e4 N·s/m over the 150 mm foot; set it with the pad).
    #[serde(default = "default_pad_roll_damping")]
    pub roll_damping_n_m_s_rad: f64,
}

fn default_pad_lateral_stiffness() -> f64 {
    2.94e7
}
fn default_pad_lateral_damping() -> f64 {
    6.0e4
}
fn default_pad_roll_stiffness() -> f64 {
    2.0e8 * 0.15 * 0.15 / 12.0
}
fn default_pad_roll_damping() -> f64 {
    7.0e4 * 0.15 * 0.15 / 12.0
}

/// The ballast under one rail seat.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ballast {
    /// Vertical stiffness, N/m.
    pub stiffness_n_m: f64,
    /// Vertical viscous damping, N·s/m.
    pub damping_ns_m: f64,
    /// 3-D track: lateral stiffness of the ballast under one rail seat, N/m (default 5.0e7,
    /// Zhai, Wang & Cai 2009).
    #[serde(default = "default_ballast_lateral_stiffness")]
    pub lateral_stiffness_n_m: f64,
    /// 3-D track: lateral damping of the ballast under one rail seat, N·s/m (default 4.0e4,
    /// Zhai, Wang & Cai 2009).
    #[serde(default = "default_ballast_lateral_damping")]
    pub lateral_damping_ns_m: f64,
}

fn default_ballast_lateral_stiffness() -> f64 {
    5.0e7
}
fn default_ballast_lateral_damping() -> f64 {
    4.0e4
}

/// Lumped sleeper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sleeper {
    /// Sleeper mass carried by the modelled rail, kg (two rails: the whole sleeper).
    pub mass_kg: f64,
    /// Roll inertia about the track's centre line, kg·m² (`track.sleeper.roll_inertia_kg_m2`,
    /// two rails; default that of a uniform bar 2.6 m long, `mass_kg · 2.6² / 12`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_inertia_kg_m2: Option<f64>,
}

/// Margin of track kept before the first and behind the last wheel inside a moving window
/// (`track.window_m`), m: at least this much, more when the window is longer (the wheels sit at
/// its centre).
pub const WINDOW_MARGIN_M: f64 = 15.0;

/// Length of the uniform bar whose roll inertia is the default, m.
pub const SLEEPER_LENGTH_M: f64 = 2.6;

impl Sleeper {
    /// The roll inertia, kg·m² (the given one, or the uniform bar's).
    #[must_use]
    pub fn roll_inertia(&self) -> f64 {
        self.roll_inertia_kg_m2
            .unwrap_or(self.mass_kg * SLEEPER_LENGTH_M * SLEEPER_LENGTH_M / 12.0)
    }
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
    /// Rail pad and fastening between rail and sleeper.
    pub pad: Pad,
    /// Sleeper mass.
    pub sleeper: Sleeper,
    /// Ballast between sleeper and ground.
    pub ballast: Ballast,
    /// Stretches of line whose supports differ from the uniform values (`[[track.zones]]`),
    /// default none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub zones: Vec<Zone>,
    /// Length of the moving window modelled around the wheels, m (`track.window_m`; 0: off,
    /// the whole `length_m` is modelled). With a window, `length_m` is the length of the line
    /// and the solver models `round(window_m / sleeper_spacing_m)` bays that follow the wheels
    /// one bay at a time ([`crate::track::LocalTrack`]).
    #[serde(default)]
    pub window_m: f64,
    /// Rails (`track.rails`): 1 (default: one rail, the sleeper mass being what that rail
    /// carries) or 2 (left rail 0 and right rail 1 on shared rigid sleepers with heave and roll;
    /// `sleeper.mass_kg` is then the whole sleeper, pads and ballast are per rail seat).
    #[serde(default = "default_rails")]
    pub rails: u8,
    /// Distance between the two rail seats' centres, m (`track.rail_spacing_m`, default 1.5;
    /// two rails).
    #[serde(default = "default_rail_spacing")]
    pub rail_spacing_m: f64,
    /// First sleeper of the modelled stretch on the line (0 for the whole line; set by the
    /// moving window, not a scenario key): sleeper `i` of the model is sleeper
    /// `origin_sleepers + i` of the line, whose supports (zones) it takes.
    #[serde(skip)]
    pub origin_sleepers: usize,
    /// The track model (`track.model`): `"vertical"` (default) or `"3d"` (lateral bending and
    /// torsion of the rails too).
    #[serde(default)]
    pub model: TrackModel,
    /// Bridge decks under the track (`[[track.bridge]]`, default none): the ballast of every
    /// sleeper on a deck rests on it ([`crate::scenario::bridge`]). The deck is vertical: on the
    /// 3-D track the sleepers' lateral and roll DOFs rest on the ground over a bridge too.
    #[serde(default, rename = "bridge", skip_serializing_if = "Vec::is_empty")]
    pub bridges: Vec<crate::scenario::bridge::Bridge>,
    /// What carries the rails (`track.structure`): `"ballasted"` (default) or `"slab"`.
    #[serde(default, skip_serializing_if = "is_ballasted")]
    pub structure: crate::scenario::bridge::Structure,
    /// The slab and its mortar layer of a slab track (`[track.slab]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slab: Option<crate::scenario::bridge::Slab>,
    /// Settlement of the ballast surface under each sleeper of the line, m, downward positive
    /// (`track.settlement_m`, sleeper 0 first; missing sleepers: 0; default none). A settled
    /// sleeper's ballast acts from the lowered surface, and the track's own weight pulls the
    /// track into the dip: see [`Support::settlement_m`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub settlement_m: Vec<f64>,
}

fn is_ballasted(s: &crate::scenario::bridge::Structure) -> bool {
    *s == crate::scenario::bridge::Structure::Ballasted
}

fn default_rails() -> u8 {
    1
}

fn default_rail_spacing() -> f64 {
    1.5
}

/// A stretch of line with other support values: every sleeper with `from_m ≤ x < to_m` takes
/// the values given here; the others keep the uniform ones.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Zone {
    /// Start of the zone (inclusive), m.
    pub from_m: f64,
    /// End of the zone (exclusive), m.
    pub to_m: f64,
    /// Rail pad stiffness, N/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pad_stiffness_n_m: Option<f64>,
    /// Rail pad damping, N·s/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pad_damping_ns_m: Option<f64>,
    /// Sleeper mass, kg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sleeper_mass_kg: Option<f64>,
    /// Ballast stiffness, N/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ballast_stiffness_n_m: Option<f64>,
    /// Ballast damping, N·s/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ballast_damping_ns_m: Option<f64>,
    /// Void between sleeper and ballast at the track's equilibrium under its own weight, m
    /// (a hanging sleeper; 0 = none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ballast_gap_m: Option<f64>,
}

/// The support of one sleeper: pad, sleeper mass, ballast.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Support {
    /// Pad stiffness, N/m.
    pub pad_stiffness_n_m: f64,
    /// Pad damping, N·s/m.
    pub pad_damping_ns_m: f64,
    /// Sleeper mass, kg.
    pub sleeper_mass_kg: f64,
    /// Ballast stiffness, N/m.
    pub ballast_stiffness_n_m: f64,
    /// Ballast damping, N·s/m.
    pub ballast_damping_ns_m: f64,
    /// Void under the sleeper, m.
    pub ballast_gap_m: f64,
    /// Settlement of the ballast surface under the sleeper, m (`track.settlement_m`).
    ///
    /// The state is measured from the unsettled track's equilibrium under its own weight, in
    /// which the ballast carries the preload `W` ([`Self::preload_n`]). The ballast's force
    /// over that preload is then `k_b (z − s) + c_b ż` while the sleeper rests on the lowered
    /// surface, and never below `−W` (the ballast does not pull): `max(k_b (z − s) + c_b ż,
    /// −W)`. The spring–damper stays in the track's matrices with the constant load `k_b s` on
    /// the sleeper, and a lift-off support ([`crate::contact::ContactLaw::LiftOff`]) solved
    /// with the wheels keeps the ballast from pulling: a sleeper may hang over a deep dip.
    pub settlement_m: f64,
    /// The ballast's preload under the track's own weight, N: the sleeper and one bay of rail,
    /// `(m_s + μ a) g` (one rail's share on the one-rail track).
    pub preload_n: f64,
}

impl Support {
    /// Whether the ballast is a unilateral support outside the matrices: a hanging sleeper
    /// (`ballast_gap_m > 0`).
    #[must_use]
    pub fn is_unilateral(&self) -> bool {
        self.ballast_gap_m > 0.0
    }

    /// The gap of a hanging sleeper's unilateral support, m: `ballast_gap_m + s` (the track's
    /// equilibrium has the sleeper hanging, without preload).
    #[must_use]
    pub fn unilateral_gap_m(&self) -> f64 {
        self.ballast_gap_m + self.settlement_m
    }

    /// The position `g = s − W / k_b` below which a settled sleeper (not a hanging one) has
    /// lifted off its ballast, m (`None`: no settlement, the ballast is bilateral).
    #[must_use]
    pub fn lift_off_gap_m(&self) -> Option<f64> {
        (self.settlement_m > 0.0 && !self.is_unilateral())
            .then(|| self.settlement_m - self.preload_n / self.ballast_stiffness_n_m)
    }

    /// The constant downward load the settlement puts on the sleeper, N: `k_b s` (0 on a
    /// hanging sleeper, whose ballast is not in the matrices).
    #[must_use]
    pub fn settlement_load_n(&self) -> f64 {
        if self.is_unilateral() {
            0.0
        } else {
            self.ballast_stiffness_n_m * self.settlement_m
        }
    }

    /// The ballast's force over its preload for the sleeper at `z` moving at `ż` (m, m/s), N,
    /// upward on the sleeper (a hanging sleeper's without its first-contact ramp).
    #[must_use]
    pub fn ballast_force_n(&self, z_m: f64, v_m_s: f64) -> f64 {
        let (k, c) = (self.ballast_stiffness_n_m, self.ballast_damping_ns_m);
        if self.is_unilateral() {
            let g = self.unilateral_gap_m();
            return if z_m > g {
                (k * (z_m - g) + c * v_m_s).max(0.0)
            } else {
                0.0
            };
        }
        let linear = k * (z_m - self.settlement_m) + c * v_m_s;
        if self.settlement_m > 0.0 {
            linear.max(-self.preload_n)
        } else {
            linear
        }
    }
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

    /// Bays of the moving window (`None`: no window, or one that covers the whole line).
    #[must_use]
    pub fn window_bays(&self) -> Option<usize> {
        if self.window_m > 0.0 {
            let b = (self.window_m / self.sleeper_spacing_m).round().max(1.0) as usize;
            (b < self.bays()).then_some(b)
        } else {
            None
        }
    }

    /// The support of sleeper `i` (at `x = i·spacing`): the uniform values, overridden by the
    /// zone that contains it.
    #[must_use]
    pub fn support(&self, i: usize) -> Support {
        self.support_of_sleeper(i + self.origin_sleepers)
    }

    /// The support of sleeper `k` of the line (counted from the line's start, whatever
    /// `origin_sleepers` is).
    #[must_use]
    pub fn support_of_sleeper(&self, k: usize) -> Support {
        let mut s = Support {
            pad_stiffness_n_m: self.pad.stiffness_n_m,
            pad_damping_ns_m: self.pad.damping_ns_m,
            sleeper_mass_kg: self.sleeper.mass_kg,
            ballast_stiffness_n_m: self.ballast.stiffness_n_m,
            ballast_damping_ns_m: self.ballast.damping_ns_m,
            ballast_gap_m: 0.0,
            settlement_m: self.settlement_m.get(k).copied().unwrap_or(0.0),
            preload_n: 0.0,
        };
        if let Some(slab) = self.slab.as_ref().filter(|_| self.is_slab()) {
            // No sleepers: the fastener's node carries no lumped mass, and the mortar under one
            // fastener's share of the slab (one rail's half) stands for the ballast where a
            // force at the support is reported (the matrices take the consistent layer).
            let share = 0.5 * self.sleeper_spacing_m;
            s.sleeper_mass_kg = 0.0;
            s.ballast_stiffness_n_m = share * slab.mortar_stiffness_n_m2;
            s.ballast_damping_ns_m = share * slab.mortar_damping_ns_m2;
        }
        let x = k as f64 * self.sleeper_spacing_m;
        if let Some(z) = self.zones.iter().find(|z| z.from_m <= x && x < z.to_m) {
            let pick = |o: Option<f64>, d: f64| o.unwrap_or(d);
            s.pad_stiffness_n_m = pick(z.pad_stiffness_n_m, s.pad_stiffness_n_m);
            s.pad_damping_ns_m = pick(z.pad_damping_ns_m, s.pad_damping_ns_m);
            s.sleeper_mass_kg = pick(z.sleeper_mass_kg, s.sleeper_mass_kg);
            s.ballast_stiffness_n_m = pick(z.ballast_stiffness_n_m, s.ballast_stiffness_n_m);
            s.ballast_damping_ns_m = pick(z.ballast_damping_ns_m, s.ballast_damping_ns_m);
            s.ballast_gap_m = pick(z.ballast_gap_m, 0.0);
        }
        s.preload_n = (s.sleeper_mass_kg + self.rail.mass_per_length_kg_m * self.sleeper_spacing_m)
            * GRAVITY_M_S2;
        s
    }

    /// Whether the rails rest on a slab (`track.structure = "slab"`).
    #[must_use]
    pub fn is_slab(&self) -> bool {
        self.structure == crate::scenario::bridge::Structure::Slab
    }

    /// Static stiffness of one support, pad and ballast in series, N/m.
    #[must_use]
    pub fn support_stiffness_n_m(&self) -> f64 {
        let (kp, kb) = (self.pad.stiffness_n_m, self.ballast.stiffness_n_m);
        kp * kb / (kp + kb)
    }
}

/// Which built-in vehicle a scenario runs (`vehicle.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum VehicleKind {
    /// The seed's 2-DOF wheel (sprung mass on a suspension over the unsprung mass), the keys
    /// `vehicle.sprung_mass_kg` … `vehicle.suspension_damping_ns_m`.
    #[default]
    #[serde(rename = "2dof")]
    TwoDof,
    /// The 10-DOF half car of Zhai & Sun (1994) on four wheels, `[vehicle.half_car]`; with
    /// `vehicle.cars > 1` a train of them.
    #[serde(rename = "half-car")]
    HalfCar,
    /// A vertical 3-D car on eight wheels on two rails (`track.rails = 2`), `[vehicle.full_car]`:
    /// car body bounce, pitch and roll, two bogies' bounce, pitch and roll, four wheelsets'
    /// bounce and roll; with `vehicle.cars > 1` a train of them.
    #[serde(rename = "full-car")]
    FullCar,
    /// Any linear vehicle given by its matrices, `[vehicle.linear]`.
    #[serde(rename = "linear")]
    Linear,
    /// A wheelset with lateral and yaw DOFs under a bogie frame running straight at the speed
    /// (`[vehicle.wheelset]`), on the 3-D track with two rails: conical wheels, Kalker's linear
    /// creep; vertically each wheel carries the 2-DOF vehicle's masses.
    #[serde(rename = "wheelset-lateral")]
    WheelsetLateral,
    /// A train of constant vertical forces moving at the speed, `vehicle.axle_offsets_m` and
    /// `vehicle.axle_loads_n` (or an HSLM train of EN 1991-2, `vehicle.preset = "hslm-a1"` …
    /// `"hslm-a10"`): no vehicle dynamics and no contact, the loads on the rail.
    #[serde(rename = "moving-loads")]
    MovingLoads,
}

/// The lateral wheelset (`[vehicle.wheelset]`, `vehicle.kind = "wheelset-lateral"`): Wickens'
/// linear model of a wheelset on conical wheels with linear creep (spin creep and the
/// gravitational stiffness neglected), restrained by primary lateral and yaw springs to a bogie
/// frame that runs straight at the speed. The half distance between the contact points is
/// half of `track.rail_spacing_m`, the rolling radius `vehicle.wheel_radius_m`.
///
/// Creep coefficients: Kalker's `f₁₁ = G a b C₁₁`, `f₂₂ = G a b C₂₂` of the Hertz ellipse
/// (`a`, `b`) of the static wheel load on the wheel's rolling radius and tread radius and the
/// rail's crown radius, with `C₁₁`, `C₂₂` from Kalker's Table E.3
/// ([`crate::contact::creep`]); `creep_f11_n` / `creep_f22_n` override them. The rail crown
/// radius is the 300 mm head radius of a 60E1 rail (EN 13674-1); the steels are
/// `E = 210 GPa`, `ν = 0.3`. Mass, yaw inertia and primary stiffnesses are typical values
/// assumed here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Wheelset {
    /// Wheelset mass for the lateral motion, kg (default 1 500).
    pub mass_kg: f64,
    /// Yaw inertia, kg·m² (default 700).
    pub yaw_inertia_kg_m2: f64,
    /// Primary lateral stiffness to the bogie frame, N/m (both axle boxes; 0 = free; default
    /// 2.0e6).
    pub primary_lateral_stiffness_n_m: f64,
    /// Primary yaw stiffness, N·m/rad (0 = free; default 2.0e6).
    pub primary_yaw_stiffness_n_m_rad: f64,
    /// Conicity `λ` of the wheel treads (default 0.15).
    pub conicity: f64,
    /// Kalker's longitudinal creep coefficient `f₁₁` per wheel, N (absent: from Kalker's
    /// table for the Hertz ellipse).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub creep_f11_n: Option<f64>,
    /// Kalker's lateral creep coefficient `f₂₂` per wheel, N (absent: from Kalker's table for
    /// the Hertz ellipse).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub creep_f22_n: Option<f64>,
    /// Transverse radius of the rail head's crown at the contact, m (default 0.3: 60E1).
    pub rail_crown_radius_m: f64,
    /// Transverse radius of the wheel tread at the contact, m (convex; absent: a straight
    /// cone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel_tread_radius_m: Option<f64>,
    /// Shear modulus of wheel and rail steel, Pa (default 8.077e10: `E = 210 GPa`, `ν = 0.3`).
    pub shear_modulus_pa: f64,
    /// Poisson's ratio of wheel and rail steel (default 0.3; Kalker's table covers 0 to 0.5).
    pub poisson_ratio: f64,
    /// Lateral displacement at the start, m (towards rail 1; default 0.001).
    pub initial_lateral_m: f64,
}

impl Default for Wheelset {
    fn default() -> Self {
        Self {
            mass_kg: 1500.0,
            yaw_inertia_kg_m2: 700.0,
            primary_lateral_stiffness_n_m: 2.0e6,
            primary_yaw_stiffness_n_m_rad: 2.0e6,
            conicity: 0.15,
            creep_f11_n: None,
            creep_f22_n: None,
            rail_crown_radius_m: 0.3,
            wheel_tread_radius_m: None,
            shear_modulus_pa: 210e9 / (2.0 * 1.3),
            poisson_ratio: 0.3,
            initial_lateral_m: 0.001,
        }
    }
}

/// Largest `|vehicle.wheelset.initial_lateral_m|`, m: the flange clearance of a standard
/// wheelset in standard gauge is about 7 mm; the linear model holds within it.
pub const MAX_WHEELSET_LATERAL_M: f64 = 0.007;

/// The full car (`[vehicle.full_car]`): whole-car masses, the suspensions per wheel (primary, at
/// each axle box) and per bogie side (secondary), and the lateral positions of the springs and
/// of the wheel–rail contacts.
///
/// Sources: masses, pitch inertias, suspensions, spacings and wheelbase are those of the half
/// car (twice its one-rail shares: a TGV-type car after Zhai & Sun 1994); the roll inertias take
/// the radii of gyration of the high-speed car of Huo & Dai, "Formulation of a Linearized Model
/// for Vehicle-Track Interactions", Shock and Vibration 2019, Table 1 (I_cx/M_c = 124 304/34 500
/// m², I_tx/M_t = 2 522/3 500 m², I_wx/M_w = 730/2 200 m²); the lateral half-spacings of the primary
/// (1.0 m) and secondary (1.0 m) springs are typical values assumed here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FullCar {
    /// Car body mass, kg (default 53.5 t).
    pub car_body_mass_kg: f64,
    /// Car body pitch inertia, kg·m² (default 53.5 t · 22² / 12).
    pub car_body_pitch_inertia_kg_m2: f64,
    /// Car body roll inertia, kg·m² (default 53.5 t · 124 304 / 34 500).
    pub car_body_roll_inertia_kg_m2: f64,
    /// Bogie mass, kg (default 3.6 t).
    pub bogie_mass_kg: f64,
    /// Bogie pitch inertia, kg·m² (default 3.6 t · 3² / 12).
    pub bogie_pitch_inertia_kg_m2: f64,
    /// Bogie roll inertia, kg·m² (default 3.6 t · 2 522 / 3 500).
    pub bogie_roll_inertia_kg_m2: f64,
    /// Wheelset mass, kg (default 2.0 t).
    pub wheelset_mass_kg: f64,
    /// Wheelset roll inertia, kg·m² (default 2.0 t · 730 / 2 200).
    pub wheelset_roll_inertia_kg_m2: f64,
    /// Primary stiffness per axle box (per wheel), N/m (default 1.31 MN/m).
    pub primary_stiffness_n_m: f64,
    /// Primary damping per axle box, N·s/m (default 30 kN·s/m).
    pub primary_damping_ns_m: f64,
    /// Secondary stiffness per bogie side, N/m (default 3.8 MN/m).
    pub secondary_stiffness_n_m: f64,
    /// Secondary damping per bogie side, N·s/m (default 90 kN·s/m).
    pub secondary_damping_ns_m: f64,
    /// Half the distance between the bogie pivots, m (default 7.0).
    pub bogie_pivot_half_distance_m: f64,
    /// Bogie wheelbase, m (default 3.0).
    pub wheelbase_m: f64,
    /// Half the lateral distance between the axle boxes (primary springs), m (default 1.0).
    pub primary_lateral_half_spacing_m: f64,
    /// Half the lateral distance between the secondary springs, m (default 1.0).
    pub secondary_lateral_half_spacing_m: f64,
    /// Distance between the wheel–rail contacts of a wheelset, m (default 1.5; must equal
    /// `track.rail_spacing_m`).
    pub wheel_contact_spacing_m: f64,
}

impl Default for FullCar {
    fn default() -> Self {
        Self {
            car_body_mass_kg: 53.5e3,
            car_body_pitch_inertia_kg_m2: 53.5e3 * 22.0 * 22.0 / 12.0,
            car_body_roll_inertia_kg_m2: 53.5e3 * 124_304.0 / 34_500.0,
            bogie_mass_kg: 3.6e3,
            bogie_pitch_inertia_kg_m2: 3.6e3 * 9.0 / 12.0,
            bogie_roll_inertia_kg_m2: 3.6e3 * 2_522.0 / 3_500.0,
            wheelset_mass_kg: 2.0e3,
            wheelset_roll_inertia_kg_m2: 2.0e3 * 730.0 / 2_200.0,
            primary_stiffness_n_m: 1.31e6,
            primary_damping_ns_m: 3.0e4,
            secondary_stiffness_n_m: 3.8e6,
            secondary_damping_ns_m: 9.0e4,
            bogie_pivot_half_distance_m: 7.0,
            wheelbase_m: 3.0,
            primary_lateral_half_spacing_m: 1.0,
            secondary_lateral_half_spacing_m: 1.0,
            wheel_contact_spacing_m: 1.5,
        }
    }
}

/// A published parameter set of a car, `vehicle.preset = NAME`: it fills every
/// `[vehicle.full_car]` and `[vehicle.half_car]` key that no layer of the scenario gives (a key
/// the user sets wins). The half car takes half of every mass and inertia (one rail's share),
/// the same spring per axle box and per bogie side, and the same geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehiclePreset {
    /// Its name in `vehicle.preset`.
    pub name: &'static str,
    /// What it is and where its values come from.
    pub source: &'static str,
    /// Full-car values by `[vehicle.full_car]` key, SI units.
    pub full_car: &'static [(&'static str, f64)],
}

/// The trailer and motor car of a high-speed EMU: Shock and Vibration (2014), article 304219,
/// "Numerical simulation of vertical random vibration of train–slab track–bridge interaction
/// system by PEM", Table 1. Its suspensions are given per bogie (secondary) and per wheelset
/// (primary) of the vertical plane model; here they are halved per bogie side and per axle box,
/// which reproduces the table's own fundamental frequencies (`tests/vehicles.rs`). Not in the
/// table, and assumed: the roll inertias (the default's ratios to the mass, after Huo & Dai
/// 2019) and the lateral spacings (the default's).
///
/// The passenger coach is the Manchester Benchmark vehicle (Iwnicki, "Manchester benchmarks for
/// rail vehicle simulation", Vehicle System Dynamics 30 (1998) 295–313), a conventional
/// passenger coach on two-axle bogies, with its vertical values per axle box and bogie side.
/// Two public copies disagree: the TTB-2D toolbox (Cantero, NTNU) gives a primary stiffness of
/// 1.20 MN/m and a wheelbase of 2.56 m, OpenVSD's full 3-D model 1.22 MN/m and 2.50 m. The
/// preset takes 1.22 MN/m, which OpenVSD and a second study of the same vehicle (doi
/// 10.1007/s42452-026-08531-2, Table 2) agree on, and the 2.56 m wheelbase that the benchmark's
/// descriptions give; roll inertias and lateral spacings assumed as above.
///
/// The `zhai-…` presets are the vehicles of Zhai's *Vehicle–Track Coupled Dynamics*
/// (appendix Tables 6 and 7): the speed-up passenger coach (also Zhai, Wang & Cai 2009,
/// Vehicle System Dynamics 47(11)), and the freight wagon on three-piece bogies, loaded and
/// empty. For the wagon the "bogie" is its two side frames and bolster lumped (2 × 330 + 470 =
/// 1 130 kg, pitch inertia that of the side frames, 2 × 100 kg·m²); the axle box sits on the
/// side frame (no primary suspension: a stiff 1 GN/m stands for it); the secondary per bogie
/// side is the central spring nest and the wedge spring in parallel (5.32 + 0.769 MN/m, one
/// nest per side, so the loaded body bounces at 2.8 Hz on four of them); the friction wedges
/// are replaced by a viscous damper giving 10 % of critical damping in the body's bounce (an
/// assumption: the source's damping is friction).
pub const VEHICLE_PRESETS: [VehiclePreset; 6] = [
    VehiclePreset {
        name: "high-speed-trailer",
        source: "high-speed EMU trailer car: Shock and Vibration 2014, article 304219, Table 1",
        full_car: &[
            ("car_body_mass_kg", 44.0e3),
            ("car_body_pitch_inertia_kg_m2", 2.7e6),
            ("car_body_roll_inertia_kg_m2", 44.0e3 * 124_304.0 / 34_500.0),
            ("bogie_mass_kg", 2.4e3),
            ("bogie_pitch_inertia_kg_m2", 2.2e3),
            ("bogie_roll_inertia_kg_m2", 2.4e3 * 2_522.0 / 3_500.0),
            ("wheelset_mass_kg", 2.4e3),
            ("wheelset_roll_inertia_kg_m2", 2.4e3 * 730.0 / 2_200.0),
            ("primary_stiffness_n_m", 1.4e6 / 2.0),
            ("primary_damping_ns_m", 8.0e4 / 2.0),
            ("secondary_stiffness_n_m", 6.0e5 / 2.0),
            ("secondary_damping_ns_m", 8.0e4 / 2.0),
            ("bogie_pivot_half_distance_m", 8.6875),
            ("wheelbase_m", 2.5),
        ],
    },
    VehiclePreset {
        name: "high-speed-motor",
        source: "high-speed EMU motor car: Shock and Vibration 2014, article 304219, Table 1",
        full_car: &[
            ("car_body_mass_kg", 48.0e3),
            ("car_body_pitch_inertia_kg_m2", 2.7e6),
            ("car_body_roll_inertia_kg_m2", 48.0e3 * 124_304.0 / 34_500.0),
            ("bogie_mass_kg", 3.2e3),
            ("bogie_pitch_inertia_kg_m2", 7.2e3),
            ("bogie_roll_inertia_kg_m2", 3.2e3 * 2_522.0 / 3_500.0),
            ("wheelset_mass_kg", 2.4e3),
            ("wheelset_roll_inertia_kg_m2", 2.4e3 * 730.0 / 2_200.0),
            ("primary_stiffness_n_m", 2.08e6 / 2.0),
            ("primary_damping_ns_m", 6.0e4 / 2.0),
            ("secondary_stiffness_n_m", 8.0e5 / 2.0),
            ("secondary_damping_ns_m", 9.0e4 / 2.0),
            ("bogie_pivot_half_distance_m", 8.6875),
            ("wheelbase_m", 2.5),
        ],
    },
    VehiclePreset {
        name: "passenger-coach",
        source: "the Manchester Benchmark passenger vehicle: Iwnicki, Vehicle System Dynamics \
                 30 (1998) 295-313",
        full_car: &[
            ("car_body_mass_kg", 32.0e3),
            ("car_body_pitch_inertia_kg_m2", 1.97e6),
            ("car_body_roll_inertia_kg_m2", 32.0e3 * 124_304.0 / 34_500.0),
            ("bogie_mass_kg", 2615.0),
            ("bogie_pitch_inertia_kg_m2", 1476.0),
            ("bogie_roll_inertia_kg_m2", 2615.0 * 2_522.0 / 3_500.0),
            ("wheelset_mass_kg", 1813.0),
            ("wheelset_roll_inertia_kg_m2", 1813.0 * 730.0 / 2_200.0),
            ("primary_stiffness_n_m", 1.22e6),
            ("primary_damping_ns_m", 4.0e3),
            ("secondary_stiffness_n_m", 4.3e5),
            ("secondary_damping_ns_m", 2.0e4),
            ("bogie_pivot_half_distance_m", 9.5),
            ("wheelbase_m", 2.56),
        ],
    },
    VehiclePreset {
        name: "zhai-passenger-coach",
        source: "speed-up passenger coach: Zhai, Vehicle-Track Coupled Dynamics, appendix \
                 Table 6; Zhai, Wang & Cai, Vehicle System Dynamics 47 (2009)",
        full_car: &[
            ("car_body_mass_kg", 29_600.0),
            ("car_body_pitch_inertia_kg_m2", 2.139e6),
            ("car_body_roll_inertia_kg_m2", 5.802e4),
            ("bogie_mass_kg", 1700.0),
            ("bogie_pitch_inertia_kg_m2", 1700.0),
            ("bogie_roll_inertia_kg_m2", 1600.0),
            ("wheelset_mass_kg", 1900.0),
            ("wheelset_roll_inertia_kg_m2", 1067.0),
            ("primary_stiffness_n_m", 0.873e6),
            ("primary_damping_ns_m", 30.0e3),
            ("secondary_stiffness_n_m", 0.41e6),
            ("secondary_damping_ns_m", 108.7e3),
            ("bogie_pivot_half_distance_m", 9.0),
            ("wheelbase_m", 2.4),
        ],
    },
    VehiclePreset {
        name: "zhai-freight-loaded",
        source: "loaded freight wagon on three-piece bogies: Zhai, Vehicle-Track Coupled \
                 Dynamics, appendix Table 7",
        full_car: &FREIGHT_LOADED,
    },
    VehiclePreset {
        name: "zhai-freight-empty",
        source: "empty freight wagon on three-piece bogies: Zhai, Vehicle-Track Coupled \
                 Dynamics, appendix Table 7",
        full_car: &FREIGHT_EMPTY,
    },
];

/// Zhai's freight wagon with a car body of `mass` (kg), pitch and roll inertias (kg·m²) and the
/// secondary damping `damping` (N·s/m); the rest is the same loaded or empty.
const fn freight(mass: f64, pitch: f64, roll: f64, damping: f64) -> [(&'static str, f64); 14] {
    [
        ("car_body_mass_kg", mass),
        ("car_body_pitch_inertia_kg_m2", pitch),
        ("car_body_roll_inertia_kg_m2", roll),
        ("bogie_mass_kg", 1130.0),
        ("bogie_pitch_inertia_kg_m2", 200.0),
        ("bogie_roll_inertia_kg_m2", 1130.0 * 2_522.0 / 3_500.0),
        ("wheelset_mass_kg", 1200.0),
        ("wheelset_roll_inertia_kg_m2", 740.0),
        ("primary_stiffness_n_m", 1.0e9),
        ("primary_damping_ns_m", 0.0),
        ("secondary_stiffness_n_m", 5.32e6 + 0.769e6),
        ("secondary_damping_ns_m", damping),
        ("bogie_pivot_half_distance_m", 4.25),
        ("wheelbase_m", 1.75),
    ]
}

const FREIGHT_LOADED: [(&str, f64); 14] = freight(
    77_000.0,
    1.2e6,
    1.0e5,
    FREIGHT_LOADED_SECONDARY_DAMPING_NS_M,
);
const FREIGHT_EMPTY: [(&str, f64); 14] = freight(
    14_600.0,
    2.66e5,
    2.66e4,
    FREIGHT_EMPTY_SECONDARY_DAMPING_NS_M,
);

/// The wagon's equivalent viscous secondary damping per bogie side, N·s/m: 10 % of critical
/// damping in the body's bounce on its four spring nests, `c = 2 · 0.1 · √(4 k m) / 4` with
/// `k = 6.089 MN/m` and the loaded body of 77 t.
pub const FREIGHT_LOADED_SECONDARY_DAMPING_NS_M: f64 = 68_473.0;

/// As [`FREIGHT_LOADED_SECONDARY_DAMPING_NS_M`] for the empty body of 14.6 t.
pub const FREIGHT_EMPTY_SECONDARY_DAMPING_NS_M: f64 = 29_816.0;

impl VehiclePreset {
    /// The preset of `name`.
    #[must_use]
    pub fn by_name(name: &str) -> Option<&'static Self> {
        VEHICLE_PRESETS.iter().find(|p| p.name == name)
    }

    /// The names, quoted and comma-separated (for messages).
    #[must_use]
    pub fn names() -> String {
        VEHICLE_PRESETS
            .iter()
            .map(|p| format!("\"{}\"", p.name))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Its `[vehicle.half_car]` values: masses and inertias halved, springs, dampers and
    /// geometry as for the full car.
    #[must_use]
    pub fn half_car(&self) -> Vec<(&'static str, f64)> {
        const HALF: [&str; 5] = [
            "car_body_mass_kg",
            "car_body_pitch_inertia_kg_m2",
            "bogie_mass_kg",
            "bogie_pitch_inertia_kg_m2",
            "wheelset_mass_kg",
        ];
        const SAME: [&str; 6] = [
            "primary_stiffness_n_m",
            "primary_damping_ns_m",
            "secondary_stiffness_n_m",
            "secondary_damping_ns_m",
            "bogie_pivot_half_distance_m",
            "wheelbase_m",
        ];
        self.full_car
            .iter()
            .filter_map(|&(k, v)| {
                if HALF.contains(&k) {
                    Some((k, v / 2.0))
                } else if SAME.contains(&k) {
                    Some((k, v))
                } else {
                    None
                }
            })
            .collect()
    }
}

/// A user-defined linear vehicle (`[vehicle.linear]`): `M z̈ + C ż + K z = loads − Σ_j e_{w_j} Q_j`,
/// downward positive, the contact forces `Q_j` acting upward on the wheel DOFs.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearVehicleParams {
    /// Mass matrix, `n` rows of `n`, kg (kg·m² for rotations); symmetric positive definite.
    pub mass: Vec<Vec<f64>>,
    /// Damping matrix, `n × n`, N·s/m; symmetric.
    pub damping: Vec<Vec<f64>>,
    /// Stiffness matrix, `n × n`, N/m; symmetric.
    pub stiffness: Vec<Vec<f64>>,
    /// Constant loads (weights), `n` values, N (N·m for rotations), downward positive.
    pub loads_n: Vec<f64>,
    /// The DOF (0-based) of each wheel, leading wheel first.
    pub wheel_dofs: Vec<usize>,
    /// Position of each wheel relative to the leading wheel, m (≤ 0; default all 0).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wheel_offsets_m: Vec<f64>,
    /// Rail of each wheel on a two-rail track (0 or 1; default: empty, the vehicle is copied
    /// onto both rails, one wheelset per wheel).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wheel_rails: Vec<u8>,
}

/// The 10-DOF half car on one rail (`[vehicle.half_car]`): car body bounce and pitch, two
/// bogies' bounce and pitch, four wheelsets' bounce, primary (bogie–wheelset) and secondary
/// (car body–bogie) suspensions. Every value is the share of one rail (half the vehicle).
///
/// Defaults: the seed's Table 1 (TGV power car after Lei 2008) where it gives the value — car
/// body 53.5 t, bogie 3.6 t, wheelset 2.0 t, primary 1.31 MN/m and 30 kN·s/m per axle box,
/// secondary 3.8 MN/m and 90 kN·s/m per bogie side, wheelbase 3.0 m; assumed where it does
/// not — pitch inertias of uniform slender bodies (car body 22 m long: `m L²/12`; bogie 3 m)
/// and a bogie pivot spacing of 14 m (the TGV power car's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HalfCar {
    /// Car body mass carried by one rail, kg (default 53.5 t / 2).
    pub car_body_mass_kg: f64,
    /// Car body pitch inertia (one rail's share), kg·m² (default 53.5 t · 22² / 12 / 2).
    pub car_body_pitch_inertia_kg_m2: f64,
    /// Bogie mass (one rail's share), kg (default 3.6 t / 2).
    pub bogie_mass_kg: f64,
    /// Bogie pitch inertia (one rail's share), kg·m² (default 3.6 t · 3² / 12 / 2).
    pub bogie_pitch_inertia_kg_m2: f64,
    /// Wheelset mass (one rail's share: one wheel), kg (default 2.0 t / 2).
    pub wheelset_mass_kg: f64,
    /// Primary stiffness per wheel, N/m (default 1.31 MN/m).
    pub primary_stiffness_n_m: f64,
    /// Primary damping per wheel, N·s/m (default 30 kN·s/m).
    pub primary_damping_ns_m: f64,
    /// Secondary stiffness per bogie (one rail), N/m (default 3.8 MN/m).
    pub secondary_stiffness_n_m: f64,
    /// Secondary damping per bogie (one rail), N·s/m (default 90 kN·s/m).
    pub secondary_damping_ns_m: f64,
    /// Half the distance between the bogie pivots, m (default 7.0).
    pub bogie_pivot_half_distance_m: f64,
    /// Bogie wheelbase, m (default 3.0).
    pub wheelbase_m: f64,
}

impl Default for HalfCar {
    fn default() -> Self {
        Self {
            car_body_mass_kg: 53.5e3 / 2.0,
            car_body_pitch_inertia_kg_m2: 53.5e3 * 22.0 * 22.0 / 12.0 / 2.0,
            bogie_mass_kg: 3.6e3 / 2.0,
            bogie_pitch_inertia_kg_m2: 3.6e3 * 9.0 / 12.0 / 2.0,
            wheelset_mass_kg: 2.0e3 / 2.0,
            primary_stiffness_n_m: 1.31e6,
            primary_damping_ns_m: 3.0e4,
            secondary_stiffness_n_m: 3.8e6,
            secondary_damping_ns_m: 9.0e4,
            bogie_pivot_half_distance_m: 7.0,
            wheelbase_m: 3.0,
        }
    }
}

fn default_cars() -> usize {
    1
}

fn default_car_length_m() -> f64 {
    22.0
}

/// The built-in vehicle (scenario table `[vehicle]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Which model (default `"2dof"`).
    #[serde(default)]
    pub kind: VehicleKind,
    /// A published car ([`VEHICLE_PRESETS`]) whose values fill the `[vehicle.full_car]` and
    /// `[vehicle.half_car]` keys not given (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// 2-DOF: sprung mass (car body share) per wheel, kg.
    pub sprung_mass_kg: f64,
    /// 2-DOF: unsprung mass (wheel plus bogie share) per wheel, kg.
    pub unsprung_mass_kg: f64,
    /// 2-DOF: suspension stiffness between the two masses, N/m.
    pub suspension_stiffness_n_m: f64,
    /// 2-DOF: suspension damping between the two masses, N·s/m.
    pub suspension_damping_ns_m: f64,
    /// Wheel rolling radius, m (every wheel).
    pub wheel_radius_m: f64,
    /// Half car: its parameters.
    #[serde(default)]
    pub half_car: HalfCar,
    /// Full car: its parameters.
    #[serde(default)]
    pub full_car: FullCar,
    /// Half car: number of cars in the train (default 1).
    #[serde(default = "default_cars")]
    pub cars: usize,
    /// Half car: distance between the centres of consecutive cars, m (default 22.0, the car body
    /// length assumed for its pitch inertia).
    #[serde(default = "default_car_length_m")]
    pub car_length_m: f64,
    /// Half car: vertical coupler stiffness between the ends of consecutive car bodies, N/m
    /// (default 0: uncoupled cars).
    #[serde(default)]
    pub coupler_stiffness_n_m: f64,
    /// Half car: vertical coupler damping, N·s/m (default 0).
    #[serde(default)]
    pub coupler_damping_ns_m: f64,
    /// Linear: the matrices (`vehicle.kind = "linear"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear: Option<LinearVehicleParams>,
    /// Lateral wheelset: its parameters (`vehicle.kind = "wheelset-lateral"`).
    #[serde(default)]
    pub wheelset: Wheelset,
    /// Moving loads: the distance of each axle behind the first, m (`[0, …]`, increasing).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub axle_offsets_m: Vec<f64>,
    /// Moving loads: the load of each axle's wheel on the modelled rail, N (downward; with two
    /// rails both rails carry it).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub axle_loads_n: Vec<f64>,
}

impl Vehicle {
    /// Static load of the leading wheel on a rigid rail, N: `(m_s + m_u) g` for the 2-DOF
    /// vehicle; a quarter of one half car's weight for the half car; NaN for a linear vehicle
    /// (its loads need its static condensation:
    /// `railtrack::scenario::vehicle::LinearVehicle::static_wheel_loads_n`).
    #[must_use]
    pub fn static_wheel_load_n(&self) -> f64 {
        match self.kind {
            VehicleKind::TwoDof | VehicleKind::WheelsetLateral => {
                (self.sprung_mass_kg + self.unsprung_mass_kg) * GRAVITY_M_S2
            }
            VehicleKind::MovingLoads => self.axle_loads_n.first().copied().unwrap_or(f64::NAN),
            VehicleKind::HalfCar => {
                let h = &self.half_car;
                (h.car_body_mass_kg + 2.0 * h.bogie_mass_kg + 4.0 * h.wheelset_mass_kg)
                    * GRAVITY_M_S2
                    / 4.0
            }
            VehicleKind::FullCar => {
                let f = &self.full_car;
                (f.car_body_mass_kg + 2.0 * f.bogie_mass_kg + 4.0 * f.wheelset_mass_kg)
                    * GRAVITY_M_S2
                    / 8.0
            }
            VehicleKind::Linear => f64::NAN,
        }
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
    /// Random vertical rail profile from a standard spectrum, or a measured one.
    #[serde(default)]
    pub track: TrackIrregularity,
    /// Dipped joints (`[[irregularity.joints]]`), default none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<Joint>,
    /// Rail corrugation over a stretch (`[irregularity.corrugation]`), default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrugation: Option<Corrugation>,
}

/// A standard spectrum of the vertical rail profile (`irregularity.track.psd`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Psd {
    /// No random profile (default).
    #[default]
    #[serde(rename = "none")]
    None,
    /// German high-speed spectrum, low interference.
    #[serde(rename = "german-low")]
    GermanLow,
    /// German high-speed spectrum, high interference.
    #[serde(rename = "german-high")]
    GermanHigh,
    /// FRA (US Federal Railroad Administration) class 1 … 6.
    #[serde(rename = "fra-1")]
    Fra1,
    /// FRA class 2.
    #[serde(rename = "fra-2")]
    Fra2,
    /// FRA class 3.
    #[serde(rename = "fra-3")]
    Fra3,
    /// FRA class 4.
    #[serde(rename = "fra-4")]
    Fra4,
    /// FRA class 5.
    #[serde(rename = "fra-5")]
    Fra5,
    /// FRA class 6.
    #[serde(rename = "fra-6")]
    Fra6,
    /// Chinese high-speed ballastless track, vertical profile (TB/T 3352-2014), defined for
    /// wavelengths 2–200 m (see [`crate::scenario::irregularity::CHINA_HSR_VERTICAL`]).
    #[serde(rename = "china-hsr")]
    ChinaHsr,
}

/// How the profiles of two rails relate (`irregularity.track.rails`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RailsProfile {
    /// Both rails have the same profile (default; the only one for a one-rail track).
    #[default]
    #[serde(rename = "same")]
    Same,
    /// Independent profiles from the same spectrum (two-rail tracks).
    #[serde(rename = "independent")]
    Independent,
    /// The track's vertical profile `z` and its cross level `c` (the difference rail 1 − rail 0),
    /// each from its own spectrum with its own phases: rail 0 is `z − c/2`, rail 1 `z + c/2`
    /// (two-rail tracks, with a spectrum that defines a cross-level density: `"china-hsr"`).
    #[serde(rename = "cross-level")]
    CrossLevel,
}

impl RailsProfile {
    /// Whether rail 1 has a profile of its own (not rail 0's).
    #[must_use]
    pub fn rail_1_differs(self) -> bool {
        self != Self::Same
    }
}

fn default_wavelength_min_m() -> f64 {
    1.0
}
fn default_wavelength_max_m() -> f64 {
    80.0
}
fn default_seed() -> u64 {
    1
}

/// The random or measured vertical rail profile (`[irregularity.track]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackIrregularity {
    /// Spectrum (default `"none"`).
    #[serde(default)]
    pub psd: Psd,
    /// Shortest wavelength generated, m (default 1.0).
    #[serde(default = "default_wavelength_min_m")]
    pub wavelength_min_m: f64,
    /// Longest wavelength generated, m (default 80.0).
    #[serde(default = "default_wavelength_max_m")]
    pub wavelength_max_m: f64,
    /// Seed of the random phases (default 1): the same seed gives the same profile.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Two rails: the same or independent profiles (default `"same"`).
    #[serde(default)]
    pub rails: RailsProfile,
    /// A measured profile instead: CSV with columns `x_m, rail_0_m[, rail_1_m]` (m, downward
    /// positive), linearly interpolated, zero outside its range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile_csv: Option<String>,
}

impl Default for TrackIrregularity {
    fn default() -> Self {
        Self {
            psd: Psd::None,
            wavelength_min_m: default_wavelength_min_m(),
            wavelength_max_m: default_wavelength_max_m(),
            seed: default_seed(),
            rails: RailsProfile::Same,
            profile_csv: None,
        }
    }
}

/// A dipped rail joint: a cosine dip `r = D/2 (1 + cos(2π (x − x_j)/L))` for `|x − x_j| ≤ L/2`
/// (depth `D` at the joint, zero with zero slope at both ends), the common smooth idealization
/// of a dipped (welded or fishplated) joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    /// Position of the joint, m.
    pub x_m: f64,
    /// Depth of the dip, m (downward positive).
    pub depth_m: f64,
    /// Length of the dip, m.
    pub length_m: f64,
}

/// Rail corrugation: `r = a sin(2π (x − from)/λ)` for `from ≤ x < to`, tapered by a raised
/// cosine over the first and the last wavelength so that the profile starts and ends smoothly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Corrugation {
    /// Wavelength λ, m.
    pub wavelength_m: f64,
    /// Amplitude `a` (half the peak-to-peak depth), m.
    pub amplitude_m: f64,
    /// Start, m.
    pub from_m: f64,
    /// End, m.
    pub to_m: f64,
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
    /// Hilber–Hughes–Taylor α (`solver.hht_alpha`): Newmark with numerical damping of the
    /// high frequencies.
    #[serde(rename = "hht")]
    Hht,
    /// Generalized-α (`solver.rho_infinity`, `solver.alpha_variant`): second order with
    /// controllable high-frequency damping, the default scheme of many multibody codes.
    #[serde(rename = "generalized-alpha")]
    GeneralizedAlpha,
}

/// The form of generalized-α (`solver.alpha_variant`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum AlphaVariant {
    /// Chung & Hulbert 1993: the equation of motion weighted between the step's ends.
    #[default]
    #[serde(rename = "chung-hulbert")]
    ChungHulbert,
    /// Arnold & Brüls 2007 (the form of Exudyn's solver): the equation of motion at the step's
    /// end, Newmark's relations in an auxiliary acceleration. The same displacements,
    /// velocities and forces as Chung–Hulbert; the reported accelerations (rail and sleeper at
    /// the probes, the rail under the wheels) satisfy the equation of motion at the step's end.
    #[serde(rename = "arnold-bruls")]
    ArnoldBruls,
}

/// Default ρ∞ of generalized-α: 0.9, light damping of the highest modes (a common choice in
/// multibody codes).
pub const DEFAULT_RHO_INFINITY: f64 = 0.9;

fn default_rho_infinity() -> f64 {
    DEFAULT_RHO_INFINITY
}

/// Default HHT α: −0.05, light numerical damping of the highest modes (ρ∞ = 0.905), a common
/// choice for structural dynamics; α = 0 is Newmark's average acceleration.
pub const DEFAULT_HHT_ALPHA: f64 = -0.05;

fn default_hht_alpha() -> f64 {
    DEFAULT_HHT_ALPHA
}

/// Solver settings (scenario table `[solver]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solver {
    /// Integrator.
    pub integrator: IntegratorKind,
    /// Wilson θ (used by `wilson-theta` only).
    pub theta: f64,
    /// HHT α in [−1/3, 0] (used by `hht` only; default −0.05).
    #[serde(default = "default_hht_alpha")]
    pub hht_alpha: f64,
    /// Generalized-α's spectral radius at infinity ρ∞ in [0, 1] (used by `generalized-alpha`
    /// only; default 0.9; 1: no numerical damping).
    #[serde(default = "default_rho_infinity")]
    pub rho_infinity: f64,
    /// Generalized-α's form (used by `generalized-alpha` only; default `chung-hulbert`).
    #[serde(default)]
    pub alpha_variant: AlphaVariant,
    /// Time step Δt, s.
    pub dt_s: f64,
    /// Simulated time per speed, s.
    pub duration_s: f64,
}

impl IntegratorKind {
    /// The integrator of this kind (Wilson-θ with `theta`; HHT-α with [`DEFAULT_HHT_ALPHA`];
    /// generalized-α in Chung–Hulbert's form with [`DEFAULT_RHO_INFINITY`]).
    #[must_use]
    pub fn integrator(self, theta: f64) -> Box<dyn Integrator> {
        match self {
            Self::WilsonTheta => Box::new(WilsonTheta { theta }),
            Self::Newmark => Box::new(Newmark::average_acceleration()),
            Self::Hht => Box::new(Hht {
                alpha: DEFAULT_HHT_ALPHA,
            }),
            Self::GeneralizedAlpha => {
                Box::new(GeneralizedAlpha::chung_hulbert(DEFAULT_RHO_INFINITY))
            }
        }
    }
}

impl Solver {
    /// The integrator this `[solver]` table asks for.
    #[must_use]
    pub fn integrator(&self) -> Box<dyn Integrator> {
        match self.integrator {
            IntegratorKind::Hht => Box::new(Hht {
                alpha: self.hht_alpha,
            }),
            IntegratorKind::GeneralizedAlpha => Box::new(GeneralizedAlpha {
                rho_infinity: self.rho_infinity,
                arnold_bruls: self.alpha_variant == AlphaVariant::ArnoldBruls,
            }),
            k => k.integrator(self.theta),
        }
    }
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
    /// Where the deck's displacement, velocity and acceleration are recorded, m
    /// (`run.bridge_probe_x_m`; default: the middle of the first span of the first bridge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bridge_probe_x_m: Option<f64>,
    /// When a run ends (`run.end`): `"duration"` (default) after `solver.duration_s`;
    /// `"after-bridges"` 0.5 s after the last axle has left the last deck.
    #[serde(default, skip_serializing_if = "RunEnd::is_duration")]
    pub end: RunEnd,
}

/// When a run ends (`run.end`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RunEnd {
    /// After `solver.duration_s`.
    #[default]
    #[serde(rename = "duration")]
    Duration,
    /// 0.5 s ([`AFTER_BRIDGES_S`]) after the last axle has left the last deck, whatever
    /// `solver.duration_s` says (one scenario serves every speed of a sweep).
    #[serde(rename = "after-bridges")]
    AfterBridges,
}

/// How long a run with `run.end = "after-bridges"` goes on after the last axle has left the last
/// deck, s (the deck's free vibration, several periods of a 3–10 Hz span).
pub const AFTER_BRIDGES_S: f64 = 0.5;

impl RunEnd {
    /// Whether it is the default.
    #[must_use]
    pub fn is_duration(&self) -> bool {
        *self == Self::Duration
    }
}

/// Frequency grid of `railtrack receptance` (scenario table `[receptance]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Receptance {
    /// Lowest frequency, Hz (default 10).
    pub min_hz: f64,
    /// Highest frequency, Hz (default 5000: beyond the pinned–pinned resonance near 1 kHz).
    pub max_hz: f64,
    /// Frequencies, log-spaced, both ends included (default 400).
    pub points: usize,
}

impl Default for Receptance {
    fn default() -> Self {
        Self {
            min_hz: 10.0,
            max_hz: 5000.0,
            points: 400,
        }
    }
}

/// Most probes a co-simulation server reports (`cosim.probes_x_m`; the protocol's
/// `MAX_PROBES`).
pub const MAX_COSIM_PROBES: usize = 16;

/// Co-simulation server settings (scenario table `[cosim]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cosim {
    /// Probe positions whose rail and nearest-sleeper states come back every step, m (at most
    /// 16). Absent: the run's probe `run.probe_x_m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probes_x_m: Option<Vec<f64>>,
}

/// The scenario file's name of each value of these enumerations (`"wilson-theta"`,
/// `"half-car"`, …) is also how they print.
macro_rules! display_as_scenario_value {
    ($($t:ty),*) => {$(
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                match serde_json::to_value(self) {
                    Ok(serde_json::Value::String(s)) => f.write_str(&s),
                    _ => write!(f, "{self:?}"),
                }
            }
        }
    )*};
}

display_as_scenario_value!(
    RailElement,
    TrackModel,
    VehicleKind,
    ContactModel,
    Psd,
    RailsProfile,
    IntegratorKind,
    AlphaVariant
);

/// A number as error texts print it: plainly between 1e-4 and 1e9 (and 0), in exponent form
/// outside (`1e308`, not 309 digits), so the value stays readable in a message of any length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if self.0 == 0.0 || !self.0.is_finite() || (1e-4..1e9).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

#[cfg(test)]
mod num_tests {
    use super::Num;

    #[test]
    fn numbers_in_messages_stay_short() {
        assert_eq!(Num(1e308).to_string(), "1e308");
        assert_eq!(Num(-2.5e-12).to_string(), "-2.5e-12");
        assert_eq!(Num(51.7).to_string(), "51.7");
        assert_eq!(Num(0.0).to_string(), "0");
        assert_eq!(Num(f64::NAN).to_string(), "NaN");
        assert_eq!(Num(f64::INFINITY).to_string(), "inf");
    }

    #[test]
    fn enumerations_print_as_in_a_scenario_file() {
        use super::{ContactModel, IntegratorKind, Psd, RailElement, VehicleKind};
        assert_eq!(IntegratorKind::WilsonTheta.to_string(), "wilson-theta");
        assert_eq!(VehicleKind::TwoDof.to_string(), "2dof");
        assert_eq!(ContactModel::Hertz.to_string(), "hertz");
        assert_eq!(Psd::GermanLow.to_string(), "german-low");
        assert_eq!(RailElement::EulerBernoulli.to_string(), "euler-bernoulli");
    }
}
