//! The track: its finite elements ([`fem`]), the assembled and factorized linear system in
//! time ([`system`]: statics, the contact-ready step), the track of this process (one rail, or
//! two rails as their symmetric and antisymmetric parts, each with its moving window:
//! [`LocalTrack`]) and [`TrackSession`], the one place where the track side of a step is
//! computed (contact set-up, the compliance `w = w_free + H Q`, penetration, rail
//! irregularities, probes). The server, the C ABI, the FMU and the Python package are
//! conversions to and from its typed step.

use serde::{Deserialize, Serialize};

pub mod deck;
pub mod fem;
pub mod lateral;
pub mod lateral_part;
mod local;
mod points;
mod session;
pub mod supports;
pub mod system;

pub use local::{two_rail_parts, LocalTrack, ModalTrack, Probe};
pub use session::{
    integrator_code, Coupling, IntegratorInfo, ProbeAnswer, SessionSetup, StepError, StepErrorKind,
    StepInput, StepOutput, TrackSession, TrackSessionSnapshot, WheelAnswer, WheelSetup, WheelStep,
};
pub use system::{TrackError, TrackState, TrackStepper, TrackSystem};

/// What carries the track under a point: the ground, a bridge deck or a slab.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum StructureKind {
    /// Ballast or mortar on rigid ground (the structure does not move).
    #[default]
    Ground,
    /// A bridge deck (`[[track.bridge]]`).
    Deck,
    /// A slab (`track.structure = "slab"`) on the ground.
    Slab,
}

impl StructureKind {
    /// The wire and C code: 0 ground, 1 deck, 2 slab.
    #[must_use]
    pub fn code(self) -> u32 {
        match self {
            Self::Ground => 0,
            Self::Deck => 1,
            Self::Slab => 2,
        }
    }

    /// The kind of a wire or C code (`None` for an unknown one).
    #[must_use]
    pub fn from_code(code: u32) -> Option<Self> {
        match code {
            0 => Some(Self::Ground),
            1 => Some(Self::Deck),
            2 => Some(Self::Slab),
            _ => None,
        }
    }
}

/// The motion of the structure under a probe (downward positive; zero on the ground).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StructureValues {
    /// What is under the probe.
    pub kind: StructureKind,
    /// Its displacement there, m.
    pub disp_m: f64,
    /// Its velocity, m/s.
    pub vel_m_s: f64,
    /// Its acceleration, m/s².
    pub acc_m_s2: f64,
}

impl StructureValues {
    /// Values of [`Self::row`].
    pub const COLUMNS: usize = 4;

    /// The values as one row, as the C ABI and the Python package lay them out:
    /// `kind (0 ground, 1 deck, 2 slab), disp_m, vel_m_s, acc_m_s2`.
    #[must_use]
    pub fn row(&self) -> [f64; Self::COLUMNS] {
        [
            f64::from(self.kind.code()),
            self.disp_m,
            self.vel_m_s,
            self.acc_m_s2,
        ]
    }
}

/// Rail, sleeper and support values at a probe (m, m/s, m/s², N, N·m; downward positive,
/// support forces compressive positive, moment sagging positive).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProbeValues {
    /// Probe position, m.
    pub x_m: f64,
    /// Rail displacement at the probe, m.
    pub rail_disp_m: f64,
    /// Rail velocity, m/s.
    pub rail_vel_m_s: f64,
    /// Rail acceleration, m/s².
    pub rail_acc_m_s2: f64,
    /// Displacement of the nearest sleeper, m.
    pub sleeper_disp_m: f64,
    /// Its velocity, m/s.
    pub sleeper_vel_m_s: f64,
    /// Its acceleration, m/s².
    pub sleeper_acc_m_s2: f64,
    /// Rail pad force at the nearest sleeper `k_p (w_r − z_s) + c_p (ẇ_r − ż_s)`, N.
    pub pad_force_n: f64,
    /// Ballast force under the nearest sleeper `k_b z_s + c_b ż_s`, N.
    pub ballast_force_n: f64,
    /// Rail bending moment at the probe `−EI w''`, N·m.
    pub rail_moment_n_m: f64,
}

impl ProbeValues {
    /// Every value NaN (a probe the track side does not report).
    #[must_use]
    pub fn nan() -> Self {
        Self {
            x_m: f64::NAN,
            rail_disp_m: f64::NAN,
            rail_vel_m_s: f64::NAN,
            rail_acc_m_s2: f64::NAN,
            sleeper_disp_m: f64::NAN,
            sleeper_vel_m_s: f64::NAN,
            sleeper_acc_m_s2: f64::NAN,
            pad_force_n: f64::NAN,
            ballast_force_n: f64::NAN,
            rail_moment_n_m: f64::NAN,
        }
    }
}
