//! [`TrackSession`]: the typed track side of a co-simulation step, the one place where it is
//! computed. A session is opened with the wheels ([`TrackSession::start`]: their positions,
//! static loads, rails, the coupling and the contact law) and then stepped
//! ([`TrackSession::step`]): per wheel its collocation and end positions and either its
//! displacement (the session solves the contact law, the wheel prescribed) or its contact
//! force (the client solved it); out come the contact forces, penetrations, the rail under each
//! wheel, the compliance `w = w_free + H Q` of the step (and of the next one, prepared), the
//! rail irregularities and the probes.
//!
//! Every input is validated before anything changes: a refused call leaves the session exactly
//! as it was, and its [`StepError`] names the field, the value and the allowed range.

use serde::{Deserialize, Serialize};

use super::LocalTrack;
use super::{ProbeValues, StructureValues, TrackError, TrackState};
use crate::contact::{ContactLaw, ContactSolver};
use crate::integrate::StepCoefficients;
use crate::scenario::irregularity::Irregularities;
use crate::scenario::model::IntegratorKind;
use crate::scenario::model::Num;
use crate::scenario::Scenario;
use crate::track::lateral::{LateralState, MAX_CONTACT_OFFSET_M};
use crate::track::lateral_part::LateralValues;

/// How a session couples the contact: fixed when it starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Coupling {
    /// The client prescribes each wheel's displacement at the collocation time; the session
    /// solves the contact law (with the rail compliance alone) and returns the contact force.
    #[default]
    Displacement,
    /// The client sends the contact forces (it solved the contact itself, e.g. with the
    /// compliance of the answer); the session returns the rail's response.
    Force,
}

/// The track's integrator as a client needs it to step its own bodies with the same scheme
/// (an exact coupling through the compliance needs the same scheme on both sides).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IntegratorInfo {
    /// The scheme (`solver.integrator`).
    pub kind: IntegratorKind,
    /// Collocation fraction θ: loads and contact at `t + θΔt` (Wilson-θ's θ; 1 otherwise).
    pub theta: f64,
    /// Newmark β of the step (Wilson-θ: 1/6, linear acceleration over θΔt; Newmark: 1/4;
    /// HHT-α: (1 − α)²/4; generalized-α: ¼ (1 − α_m + α_f)²).
    pub beta: f64,
    /// Newmark γ (1/2; HHT-α: (1 − 2α)/2; generalized-α: ½ − α_m + α_f).
    pub gamma: f64,
    /// HHT α (`solver.hht_alpha`, in [−1/3, 0]; 0 for the other schemes): the equation of
    /// motion is enforced as `M a_{n+1} + (1 + α)(C v_{n+1} + K u_{n+1}) − α (C v_n + K u_n) =
    /// (1 + α) F_{n+1} − α F_n`.
    pub alpha: f64,
    /// Generalized-α `α_m` in the Chung–Hulbert form (0 for the other schemes):
    /// `M [(1 − α_m) a_{n+1} + α_m a_n] + (1 − α_f)(C v_{n+1} + K u_{n+1}) + α_f (C v_n + K u_n)
    /// = (1 − α_f) F_{n+1} + α_f F_n`.
    pub alpha_m: f64,
    /// Generalized-α `α_f` in that form (HHT-α: −α; 0 for Wilson-θ and Newmark).
    pub alpha_f: f64,
    /// Generalized-α in the Arnold–Brüls form (`solver.alpha_variant = "arnold-bruls"`): the
    /// same displacements, velocities and forces, accelerations at the step's end.
    #[serde(default)]
    pub arnold_bruls: bool,
}

impl IntegratorInfo {
    /// The scheme of `solver` settings.
    #[must_use]
    pub fn of(solver: &crate::scenario::model::Solver) -> Self {
        let plain = |theta: f64, beta: f64| Self {
            kind: solver.integrator,
            theta,
            beta,
            gamma: 0.5,
            alpha: 0.0,
            alpha_m: 0.0,
            alpha_f: 0.0,
            arnold_bruls: false,
        };
        match solver.integrator {
            IntegratorKind::WilsonTheta => plain(solver.theta, 1.0 / 6.0),
            IntegratorKind::Newmark => plain(1.0, 0.25),
            IntegratorKind::Hht => {
                let a = solver.hht_alpha;
                Self {
                    beta: (1.0 - a) * (1.0 - a) / 4.0,
                    gamma: (1.0 - 2.0 * a) / 2.0,
                    alpha: a,
                    alpha_f: -a,
                    ..plain(1.0, 0.0)
                }
            }
            IntegratorKind::GeneralizedAlpha => {
                let (am, af, b, g) =
                    crate::integrate::GeneralizedAlpha::chung_hulbert(solver.rho_infinity)
                        .parameters();
                Self {
                    beta: b,
                    gamma: g,
                    alpha_m: am,
                    alpha_f: af,
                    arnold_bruls: solver.alpha_variant
                        == crate::scenario::model::AlphaVariant::ArnoldBruls,
                    ..plain(1.0, 0.0)
                }
            }
        }
    }

    /// The scheme of a code ([`Self::code`]) and its coefficients as a handshake answer
    /// carries them; `None` for an unknown code.
    #[must_use]
    pub fn from_code(
        code: u32,
        theta: f64,
        beta: f64,
        gamma: f64,
        alpha_m: f64,
        alpha_f: f64,
    ) -> Option<Self> {
        use integrator_code as c;
        let kind = match code {
            c::WILSON_THETA => IntegratorKind::WilsonTheta,
            c::NEWMARK => IntegratorKind::Newmark,
            c::HHT => IntegratorKind::Hht,
            c::GENERALIZED_ALPHA | c::GENERALIZED_ALPHA_AB => IntegratorKind::GeneralizedAlpha,
            _ => return None,
        };
        Some(Self {
            kind,
            theta,
            beta,
            gamma,
            alpha: if kind == IntegratorKind::Hht {
                -alpha_f
            } else {
                0.0
            },
            alpha_m,
            alpha_f,
            arnold_bruls: code == c::GENERALIZED_ALPHA_AB,
        })
    }

    /// The scheme's code in the C ABI and the protocol: 1 Wilson-θ, 2 Newmark, 3 HHT-α,
    /// 4 generalized-α (Chung–Hulbert), 5 generalized-α (Arnold–Brüls).
    #[must_use]
    pub fn code(&self) -> u32 {
        use integrator_code as c;
        match self.kind {
            IntegratorKind::WilsonTheta => c::WILSON_THETA,
            IntegratorKind::Newmark => c::NEWMARK,
            IntegratorKind::Hht => c::HHT,
            IntegratorKind::GeneralizedAlpha if self.arnold_bruls => c::GENERALIZED_ALPHA_AB,
            IntegratorKind::GeneralizedAlpha => c::GENERALIZED_ALPHA,
        }
    }
}

/// The integrator codes of the C ABI and the protocol ([`IntegratorInfo::code`]).
pub mod integrator_code {
    /// Wilson-θ: loads and contact at `t + θΔt`, linear acceleration over θΔt.
    pub const WILSON_THETA: u32 = 1;
    /// Newmark, average acceleration (β = 1/4, γ = 1/2).
    pub const NEWMARK: u32 = 2;
    /// HHT-α (`alpha_f` = −α, `alpha_m` = 0).
    pub const HHT: u32 = 3;
    /// Generalized-α, Chung–Hulbert form (`alpha_m`, `alpha_f` of ρ∞).
    pub const GENERALIZED_ALPHA: u32 = 4;
    /// Generalized-α, Arnold–Brüls form (Exudyn's): the same coefficients, displacements,
    /// velocities and forces as [`GENERALIZED_ALPHA`](self::GENERALIZED_ALPHA); the rail accelerations reported are
    /// those at the step's end.
    pub const GENERALIZED_ALPHA_AB: u32 = 5;
}

/// One wheel of a session as it starts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelSetup {
    /// Position along the track for the static equilibrium, m.
    pub x_m: f64,
    /// Static wheel load, N (≥ 0).
    pub static_load_n: f64,
    /// Wheel radius, m (> 0).
    pub radius_m: f64,
    /// The rail the wheel runs on: 0 (left), 1 (right; two-rail tracks only).
    pub rail: u8,
    /// Static lateral force on the running surface, N (towards rail 1; 3-D track only).
    pub lateral_force_n: f64,
    /// Offset of the contact point from the rail's centre line, m (towards rail 1, within
    /// ±[`MAX_CONTACT_OFFSET_M`]; 3-D track only).
    pub contact_offset_m: f64,
}

/// Everything a session starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionSetup<'a> {
    /// The wheels (1 ..= the session's capacity).
    pub wheels: &'a [WheelSetup],
    /// The coupling of every step.
    pub coupling: Coupling,
    /// The contact law of every wheel (`None`: the scenario's, `contact.model`).
    pub law: Option<ContactLaw>,
    /// Collocation positions of step 0 (one per wheel, m): the answer then carries the
    /// compliance of step 0 (`next_*`), which a force-coupled client needs before it steps.
    pub next_x_m: Option<&'a [f64]>,
}

/// One wheel's input to a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelStep {
    /// Position at the collocation time `t + θΔt`, m.
    pub x_m: f64,
    /// Position at the end of the step `t + Δt`, m (where the rail state is reported).
    pub x_end_m: f64,
    /// Wheel displacement at the collocation time, m (displacement coupling).
    pub disp_m: f64,
    /// Wheel velocity at the collocation time, m/s (displacement coupling; the contact laws
    /// are elastic, so it is checked but not used).
    pub vel_m_s: f64,
    /// The whole irregularity under the wheel at `x_m` (its flat plus the rail's profile), m
    /// (displacement coupling).
    pub irregularity_m: f64,
    /// Contact force at the collocation time, N (force coupling).
    pub force_n: f64,
    /// Collocation position of the next step, m (with [`StepInput::prepare_next`]).
    pub next_x_m: f64,
    /// Lateral force on the running surface at the collocation time, N (towards rail 1; 3-D
    /// track only, else 0). It is given in both couplings.
    pub lateral_force_n: f64,
    /// Offset of the contact point from the rail's centre line at the collocation time, m
    /// (towards rail 1, within ±[`MAX_CONTACT_OFFSET_M`]; 3-D track only, else 0).
    pub contact_offset_m: f64,
}

/// The input of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInput<'a> {
    /// The wheels, as many as the session started with.
    pub wheels: &'a [WheelStep],
    /// Solve the step from the committed state without committing it (the same step may be
    /// solved again, e.g. in an iteration; a committing step ends it).
    pub tentative: bool,
    /// After the step, prepare the next one at the wheels' `next_x_m`: its `w_free` and
    /// compliance come in the answer (`next_*`). Only with a committing step.
    pub prepare_next: bool,
}

/// One wheel's answer.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WheelAnswer {
    /// Contact force at the collocation time, N.
    pub contact_force_n: f64,
    /// Penetration `δ = disp − w − r` at the collocation time, m (displacement coupling; in
    /// force coupling, and at the start, the contact law's penetration for the force).
    pub penetration_m: f64,
    /// Rail displacement under the wheel at the collocation time, `w_free + H Q`, m (3-D track:
    /// of the contact point, `w + e φ`).
    pub rail_disp_colloc_m: f64,
    /// Rail displacement under the wheel at the end of the step (at `x_end_m`), m (3-D track:
    /// of the contact point, `w + e φ`, with the step's offset `e`).
    pub rail_disp_m: f64,
    /// Rail velocity there, m/s.
    pub rail_vel_m_s: f64,
    /// Rail acceleration there, m/s².
    pub rail_acc_m_s2: f64,
    /// Rail displacement under the wheel at the collocation time without vertical contact
    /// forces, m (3-D track: of the contact point, with the step's lateral forces).
    pub w_free_m: f64,
    /// `w_free_m` of the prepared next step, m.
    pub next_w_free_m: f64,
    /// The rail's irregularity (profile, joints, corrugation) on the wheel's rail at its
    /// collocation position (at the start: at `x_m`), m.
    pub rail_irregularity_m: f64,
    /// The same at the prepared next collocation position, m.
    pub next_rail_irregularity_m: f64,
    /// The same at the wheel's end-of-step position `x_end_m` (at the start: at `x_m`), m; it
    /// differs from [`Self::rail_irregularity_m`] for Wilson-θ (θ > 1) only.
    pub rail_irregularity_end_m: f64,
    /// 3-D track: lateral displacement of the running surface under the wheel at the
    /// collocation time, `v + h φ`, m (towards rail 1; 0 on a vertical track).
    pub rail_lat_disp_colloc_m: f64,
    /// 3-D track: the same without any wheel force, m.
    pub lat_free_m: f64,
    /// 3-D track: roll of the rail under the wheel at the collocation time, rad.
    pub rail_roll_colloc_rad: f64,
    /// 3-D track: lateral displacement of the running surface at the end of the step (at
    /// `x_end_m`), m.
    pub rail_lat_disp_m: f64,
    /// 3-D track: its velocity, m/s.
    pub rail_lat_vel_m_s: f64,
    /// 3-D track: roll of the rail there, rad.
    pub rail_roll_rad: f64,
    /// 3-D track: its rate, rad/s.
    pub rail_roll_rate_rad_s: f64,
    /// 3-D track: the running surface's lateral velocity at the collocation time without any
    /// wheel force, m/s; with forces it is `lat_vel_free_m_s + c (v_c − lat_free_m)`, `c` the
    /// scheme's velocity gain `γ/(β θ Δt)` ([`StepCoefficients::k_damp`]).
    pub lat_vel_free_m_s: f64,
    /// 3-D track: `lat_free_m` of the prepared next step, m.
    pub next_lat_free_m: f64,
    /// 3-D track: `lat_vel_free_m_s` of the prepared next step, m/s.
    pub next_lat_vel_free_m_s: f64,
}

impl WheelAnswer {
    /// The rail under the wheel at the end of the step: the vertical displacement, velocity
    /// and acceleration `(w, ẇ, ẅ)` of the rail's centre line, the lateral values (zero on a
    /// vertical track) and the contact offset `e`: the contact point moves by `w + e φ`.
    fn set_rail(&mut self, vertical: (f64, f64, f64), lateral: &LateralValues, e: f64) {
        let (u, v, a) = vertical;
        // Without an offset the centre line's values as they are (−0.0 stays −0.0).
        let at = |x: f64, roll: f64| if e == 0.0 { x } else { x + e * roll };
        self.rail_disp_m = at(u, lateral.roll_rad);
        self.rail_vel_m_s = at(v, lateral.roll_rate_rad_s);
        self.rail_acc_m_s2 = at(a, lateral.roll_acc_rad_s2);
        self.rail_lat_disp_m = lateral.lat_disp_m;
        self.rail_lat_vel_m_s = lateral.lat_vel_m_s;
        self.rail_roll_rad = lateral.roll_rad;
        self.rail_roll_rate_rad_s = lateral.roll_rate_rad_s;
    }
}

/// The states at one probe at the end of the step (rail at `x_m`, the sleeper nearest to it).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ProbeAnswer {
    /// Probe position, m.
    pub x_m: f64,
    /// Rail displacement, m.
    pub rail_disp_m: f64,
    /// Rail velocity, m/s.
    pub rail_vel_m_s: f64,
    /// Rail acceleration, m/s².
    pub rail_acc_m_s2: f64,
    /// Sleeper displacement (at the probe's rail seat), m.
    pub sleeper_disp_m: f64,
    /// Sleeper velocity, m/s.
    pub sleeper_vel_m_s: f64,
    /// Sleeper acceleration, m/s².
    pub sleeper_acc_m_s2: f64,
    /// The probe's rail (0 or 1).
    pub rail: u8,
}

impl ProbeAnswer {
    /// Values of [`Self::row`].
    pub const COLUMNS: usize = 8;

    /// The answer as one row of numbers, as the C ABI and the Python package lay probes out:
    /// `x_m, rail_disp_m, rail_vel_m_s, rail_acc_m_s2, sleeper_disp_m, sleeper_vel_m_s,
    /// sleeper_acc_m_s2, rail`.
    #[must_use]
    pub fn row(&self) -> [f64; Self::COLUMNS] {
        [
            self.x_m,
            self.rail_disp_m,
            self.rail_vel_m_s,
            self.rail_acc_m_s2,
            self.sleeper_disp_m,
            self.sleeper_vel_m_s,
            self.sleeper_acc_m_s2,
            f64::from(self.rail),
        ]
    }
}

/// The answer of a start or a step, owned by the session and overwritten by the next call.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepOutput {
    /// Index of the state the answer describes (a committed step counts; a tentative one does
    /// not: its answer describes the state it would commit).
    pub step_index: i64,
    /// One per wheel.
    pub wheels: Vec<WheelAnswer>,
    /// The compliance of the step at the wheels' collocation positions, row-major
    /// `n × n`, m/N (zero at the start; 3-D track: `H_QQ = H + E G_φφ E` of the contact points
    /// with this step's offsets `E = diag(e)`).
    pub compliance: Vec<f64>,
    /// The compliance of the prepared next step, row-major `n × n`, m/N (3-D track: formed
    /// with this step's contact offsets).
    pub next_compliance: Vec<f64>,
    /// 3-D track: the vertical displacement of each contact point per lateral force of each
    /// wheel, `H_QY = E G_φY`, row-major `n × n`, m/N; the lateral displacement per vertical
    /// force is its transpose (empty on a vertical track).
    pub compliance_qy: Vec<f64>,
    /// 3-D track: the lateral displacement of each running surface per lateral force of each
    /// wheel, `H_YY`, row-major `n × n`, m/N (empty on a vertical track).
    pub compliance_yy: Vec<f64>,
    /// 3-D track: `compliance_qy` of the prepared next step (with this step's offsets), m/N.
    pub next_compliance_qy: Vec<f64>,
    /// 3-D track: `compliance_yy` of the prepared next step, m/N.
    pub next_compliance_yy: Vec<f64>,
    /// Whether `next_*` hold a prepared next step.
    pub prepared: bool,
    /// Every probe on rail 0, then (two rails) on rail 1.
    pub probes: Vec<ProbeAnswer>,
    /// 3-D track: every probe's lateral and roll motion, in the order of `probes` (the
    /// running surface's lateral displacement, velocity and acceleration, the roll, its rate
    /// and acceleration); empty on a vertical track.
    pub lateral_probes: Vec<LateralValues>,
    /// On a track with a bridge deck or a slab: the structure under every probe (deck, slab or
    /// ground), in the order of `probes`; empty on a track without either.
    pub structure_probes: Vec<StructureValues>,
}

/// What kind of input a session refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepErrorKind {
    /// A step before a successful start.
    NotStarted,
    /// A value NaN, infinite or out of its range.
    InvalidValue,
    /// A wheel count out of range, or other than the start's.
    WheelCount,
    /// A wheel position outside the track.
    OffTrack,
    /// The contact solve did not converge.
    ContactFailed,
    /// A state or checkpoint of another session.
    State,
}

/// A refused call: what kind, and a text naming the field, the value and the allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct StepError {
    /// The kind (the co-simulation status derives from it).
    pub kind: StepErrorKind,
    /// The explanation.
    pub message: String,
}

impl From<TrackError> for StepError {
    fn from(e: TrackError) -> Self {
        let kind = match e {
            TrackError::OffTrack { .. } => StepErrorKind::OffTrack,
            TrackError::TooManyWheels { .. } => StepErrorKind::WheelCount,
            TrackError::StateSize { .. } => StepErrorKind::State,
            _ => StepErrorKind::InvalidValue,
        };
        Self {
            kind,
            message: e.to_string(),
        }
    }
}

fn refuse<T>(kind: StepErrorKind, message: String) -> Result<T, StepError> {
    Err(StepError { kind, message })
}

/// The dynamic state of a [`TrackSession`] in memory ([`TrackSession::snapshot`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackSessionSnapshot {
    started: bool,
    n_wheels: usize,
    coupling: Coupling,
    laws: Vec<ContactLaw>,
    warm_start_n: Vec<f64>,
    step_index: i64,
    state: TrackState,
    initial: TrackState,
    lateral: Vec<(LateralState, LateralState)>,
}

/// Everything a restore needs, as written by [`TrackSession::checkpoint_bytes`]: the track it
/// belongs to (compared whole on restore), the integrator, the wheels, coupling, contact laws,
/// warm start and probes, and both states.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Checkpoint {
    format: u32,
    dt_s: f64,
    theta: f64,
    /// The track data as JSON (self-describing: the track is compared whole on restore).
    track_json: String,
    track_length_m: f64,
    n_dof: usize,
    n_wheels: usize,
    coupling: Coupling,
    rails: Vec<u8>,
    laws: Vec<ContactLaw>,
    warm_start_n: Vec<f64>,
    probes_x_m: Vec<f64>,
    step_index: i64,
    state: TrackState,
    initial: TrackState,
    /// 3-D track: the lateral–torsional state and initial state of every part (empty on a
    /// vertical track).
    lateral: Vec<(LateralState, LateralState)>,
}

/// Version of the checkpoint format (4: sealed with a CRC-32C, `codec::seal`; 5: the track
/// states carry the end-of-step accelerations of generalized-α's Arnold–Brüls form; 6: the
/// lateral–torsional states of the 3-D track).
const CHECKPOINT_FORMAT: u32 = 6;
/// The first bytes of a checkpoint.
const CHECKPOINT_MAGIC: [u8; 4] = *b"RTCK";

fn track_json(t: &crate::scenario::model::Track) -> String {
    serde_json::to_string(t).unwrap_or_default()
}

/// The track side of a co-simulation: a [`LocalTrack`], the contact solver of displacement
/// coupling, the scenario's rail irregularities, and the wheels of the session.
#[derive(Debug, Clone)]
pub struct TrackSession {
    track: LocalTrack,
    contact: ContactSolver,
    dt_s: f64,
    integrator: IntegratorInfo,
    coefficients: StepCoefficients,
    max_wheels: usize,
    scenario_law: ContactLaw,
    rail_irr: Irregularities,
    started: bool,
    n_wheels: usize,
    coupling: Coupling,
    /// Force coupling in which the caller solves the hanging sleepers' supports with its wheels
    /// ([`TrackSession::start_solving_supports`]).
    caller_supports: bool,
    laws: Vec<ContactLaw>,
    step_index: i64,
    /// Whether `track` holds the compliance of a `begin` at `prepared_x` (wheel positions).
    prepared: bool,
    prepared_x: Vec<f64>,
    x: Vec<f64>,
    // per point: the wheels, then the hanging sleepers' supports
    q: Vec<f64>,
    irr: Vec<f64>,
    disp: Vec<f64>,
    point_laws: Vec<ContactLaw>,
    out: StepOutput,
    /// Every probe's values as of the last answer (in the order of `out.probes`).
    probe_values: Vec<ProbeValues>,
    /// 3-D track: the lateral forces (N) and contact offsets (m) of the wheels in the step.
    y_lat: Vec<f64>,
    e_off: Vec<f64>,
    /// 3-D track: the contact points' free vertical displacements and compliance (per point).
    w_eff: Vec<f64>,
    h_eff: Vec<f64>,
}

/// The contact points' free displacements and compliance: `track`'s on a vertical track, the
/// combined `w_eff`, `h_eff` on a 3-D one (a function of the fields, so that the caller may
/// borrow the others mutably).
/// 3-D track (after a `begin`): the compliance blocks of the contact points under `n` wheels
/// with offsets `e_off`: `H_QY = E G_φY` into `qy` and `H_YY` into `yy` (row-major `n × n`).
fn lateral_blocks(track: &LocalTrack, e_off: &[f64], qy: &mut [f64], yy: &mut [f64]) {
    let n = e_off.len();
    let m = 2 * n;
    let g = track.lateral_compliance();
    for i in 0..n {
        let (surface, roll) = (&g[i * m..(i + 1) * m], &g[(n + i) * m..(n + i + 1) * m]);
        for j in 0..n {
            qy[i * n + j] = e_off[i] * roll[j];
            yy[i * n + j] = surface[j];
        }
    }
}

fn contact_arrays<'a>(
    track: &'a LocalTrack,
    w_eff: &'a [f64],
    h_eff: &'a [f64],
) -> (&'a [f64], &'a [f64]) {
    if track.is_3d() {
        let p = track.w_free().len();
        (&w_eff[..p], &h_eff[..p * p])
    } else {
        (track.w_free(), track.compliance())
    }
}

/// Checks a wheel's lateral force and contact offset: finite, the offset on the rail head,
/// both zero on a vertical track.
fn check_lateral(three_d: bool, j: usize, y: f64, e: f64) -> Result<(), StepError> {
    finite("lateral_force_n", j, y)?;
    finite("contact_offset_m", j, e)?;
    if !three_d {
        for (what, v) in [("lateral_force_n", y), ("contact_offset_m", e)] {
            if v != 0.0 {
                return refuse(
                    StepErrorKind::InvalidValue,
                    format!(
                        "wheels[{j}].{what} = {}: a lateral force or contact offset needs \
                         track.model = \"3d\" (this track is vertical); must be 0",
                        Num(v)
                    ),
                );
            }
        }
    }
    if e.abs() > MAX_CONTACT_OFFSET_M {
        return refuse(
            StepErrorKind::InvalidValue,
            format!(
                "wheels[{j}].contact_offset_m = {} m: must be in [-{MAX_CONTACT_OFFSET_M}, \
                 {MAX_CONTACT_OFFSET_M}] m (on the rail head)",
                Num(e)
            ),
        );
    }
    Ok(())
}

fn finite(what: &str, j: usize, v: f64) -> Result<(), StepError> {
    if v.is_finite() {
        Ok(())
    } else {
        refuse(
            StepErrorKind::InvalidValue,
            format!("wheels[{j}].{what} = {}: must be finite", Num(v)),
        )
    }
}

impl TrackSession {
    /// A session on the track of `scenario` with room for `max_wheels` wheels, at rest until
    /// [`Self::start`].
    ///
    /// # Errors
    /// A probe off the track, a rail profile that cannot be read, or a singular effective
    /// stiffness.
    pub fn new(scenario: &Scenario, max_wheels: usize) -> Result<Self, TrackError> {
        Self::with_probes(scenario, max_wheels, &scenario.cosim_probes_x_m())
    }

    /// As [`Self::new`], with the probes at `probes_x_m` (m) instead of the scenario's
    /// co-simulation probes (the in-process run reports `run.probe_x_m`).
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn with_probes(
        scenario: &Scenario,
        max_wheels: usize,
        probes_x_m: &[f64],
    ) -> Result<Self, TrackError> {
        let integ = scenario.solver.integrator();
        let track = LocalTrack::new(
            &scenario.track,
            integ.as_ref(),
            scenario.solver.dt_s,
            max_wheels,
            probes_x_m,
        )?;
        let rail_irr = scenario.irregularities(&[]).map_err(TrackError::Profile)?;
        let hanging = track.system().hanging.len();
        let points = max_wheels + hanging;
        let coefficients = *track.coefficients();
        Ok(Self {
            track,
            contact: ContactSolver::new(points),
            dt_s: scenario.solver.dt_s,
            integrator: IntegratorInfo::of(&scenario.solver),
            coefficients,
            max_wheels,
            scenario_law: ContactLaw::from_params(&scenario.contact),
            rail_irr,
            started: false,
            n_wheels: 0,
            coupling: Coupling::Displacement,
            caller_supports: false,
            laws: Vec::with_capacity(max_wheels),
            step_index: 0,
            prepared: false,
            prepared_x: vec![0.0; max_wheels],
            x: vec![0.0; max_wheels],
            q: vec![0.0; points],
            irr: vec![0.0; points],
            disp: vec![0.0; points],
            point_laws: Vec::with_capacity(points),
            out: StepOutput::default(),
            probe_values: Vec::new(),
            y_lat: vec![0.0; max_wheels],
            e_off: vec![0.0; max_wheels],
            w_eff: vec![0.0; points],
            h_eff: vec![0.0; points * points],
        })
    }

    /// Time step, s.
    #[must_use]
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The track's integrator: its scheme and coefficients.
    #[must_use]
    pub fn integrator(&self) -> IntegratorInfo {
        self.integrator
    }

    /// The coefficients of the track's integrator (collocation θ, Newmark β and γ, HHT α, and
    /// the step's mass and damping factors).
    #[must_use]
    pub fn coefficients(&self) -> &StepCoefficients {
        &self.coefficients
    }

    /// The collocation fraction θ of the track's step (1 for Newmark and HHT-α).
    #[must_use]
    pub fn theta(&self) -> f64 {
        self.coefficients.collocation
    }

    /// The most wheels a session can start with.
    #[must_use]
    pub fn max_wheels(&self) -> usize {
        self.max_wheels
    }

    /// Whether a start has been accepted.
    #[must_use]
    pub fn is_started(&self) -> bool {
        self.started
    }

    /// Wheels of the session (0 before a start).
    #[must_use]
    pub fn n_wheels(&self) -> usize {
        self.n_wheels
    }

    /// The coupling of the session.
    #[must_use]
    pub fn coupling(&self) -> Coupling {
        self.coupling
    }

    /// Index of the committed state.
    #[must_use]
    pub fn step_index(&self) -> i64 {
        self.step_index
    }

    /// The track.
    #[must_use]
    pub fn track(&self) -> &LocalTrack {
        &self.track
    }

    /// The committed track state (two rails: the symmetric part, then the antisymmetric one).
    #[must_use]
    pub fn track_state(&self) -> TrackState {
        self.track.state()
    }

    /// The last answer.
    #[must_use]
    pub fn output(&self) -> &StepOutput {
        &self.out
    }

    /// Ends the session (a new start begins a new one; the track keeps its state until then).
    pub fn stop(&mut self) {
        self.started = false;
        self.prepared = false;
    }

    /// Whether the track has hanging sleepers (their unilateral supports make the rail's
    /// response under the wheels non-affine in the wheel forces: force coupling is refused).
    #[must_use]
    pub fn has_hanging_sleepers(&self) -> bool {
        !self.track.support_laws().is_empty()
    }

    fn on_track(&self, what: &str, j: usize, x: f64) -> Result<(), StepError> {
        let len = self.track.length_m();
        finite(what, j, x)?;
        if !(0.0..=len).contains(&x) {
            return refuse(
                StepErrorKind::OffTrack,
                format!(
                    "wheels[{j}].{what} = {} m: outside the track [0, {len}] m",
                    Num(x)
                ),
            );
        }
        Ok(())
    }

    fn check_setup(
        &self,
        setup: &SessionSetup<'_>,
        caller_supports: bool,
    ) -> Result<(), StepError> {
        let n = setup.wheels.len();
        if !(1..=self.max_wheels).contains(&n) {
            return refuse(
                StepErrorKind::WheelCount,
                format!("n_wheels = {n}: must be in 1..={}", self.max_wheels),
            );
        }
        if setup.coupling == Coupling::Force && self.has_hanging_sleepers() && !caller_supports {
            return refuse(
                StepErrorKind::InvalidValue,
                format!(
                    "coupling = force: this track has {} hanging sleeper(s), whose unilateral \
                     supports make the rail's response under the wheels non-affine in the wheel \
                     forces; use displacement coupling, which the track side solves exactly",
                    self.track.support_laws().len()
                ),
            );
        }
        match setup.law {
            None | Some(ContactLaw::Linear { .. } | ContactLaw::Hertz { .. }) => {}
            Some(other) => {
                return refuse(
                    StepErrorKind::InvalidValue,
                    format!("law = {other:?}: a wheel's contact law is linear or Hertz"),
                )
            }
        }
        let rails = self.track.n_rails();
        for (j, w) in setup.wheels.iter().enumerate() {
            self.on_track("x_m", j, w.x_m)?;
            if !(w.static_load_n.is_finite() && w.static_load_n >= 0.0) {
                return refuse(
                    StepErrorKind::InvalidValue,
                    format!(
                        "wheels[{j}].static_load_n = {}: must be finite and ≥ 0",
                        Num(w.static_load_n)
                    ),
                );
            }
            if !(w.radius_m.is_finite() && w.radius_m > 0.0) {
                return refuse(
                    StepErrorKind::InvalidValue,
                    format!(
                        "wheels[{j}].radius_m = {}: must be finite and > 0",
                        Num(w.radius_m)
                    ),
                );
            }
            check_lateral(self.track.is_3d(), j, w.lateral_force_n, w.contact_offset_m)?;
            if usize::from(w.rail) >= rails {
                let allowed = if rails == 2 {
                    "0 (left) or 1 (right)"
                } else {
                    "0"
                };
                return refuse(
                    StepErrorKind::InvalidValue,
                    format!(
                        "wheels[{j}].rail = {}: this track has {rails} rail(s); must be {allowed}",
                        w.rail
                    ),
                );
            }
        }
        if let Some(next) = setup.next_x_m {
            if next.len() != n {
                return refuse(
                    StepErrorKind::WheelCount,
                    format!("next_x_m: {} positions for {n} wheels", next.len()),
                );
            }
            for (j, &x) in next.iter().enumerate() {
                self.on_track("next_x_m", j, x)?;
            }
        }
        Ok(())
    }

    /// Starts a session: the track in static equilibrium under the wheels' static loads, at
    /// step 0. Replaces any previous session.
    ///
    /// # Errors
    /// A wheel count out of range, a value out of range, a wheel off the track, a rail the
    /// track does not have, or force coupling on a track with hanging sleepers; nothing
    /// changes then.
    pub fn start(&mut self, setup: &SessionSetup<'_>) -> Result<&StepOutput, StepError> {
        self.start_checked(setup, false)
    }

    /// As [`Self::start`], for a caller that solves the hanging sleepers' unilateral supports
    /// together with its wheels: in force coupling it reads their laws ([`Self::support_laws`]),
    /// their free displacements and compliances ([`Self::points`]), and sends their forces with
    /// each step ([`Self::step_with_supports`]). The in-process run does; the protocol has no
    /// room for the supports, so a server refuses force coupling on such a track.
    ///
    /// # Errors
    /// As [`Self::start`], but for force coupling on a track with hanging sleepers.
    pub fn start_solving_supports(
        &mut self,
        setup: &SessionSetup<'_>,
    ) -> Result<&StepOutput, StepError> {
        self.start_checked(setup, true)
    }

    fn start_checked(
        &mut self,
        setup: &SessionSetup<'_>,
        caller_supports: bool,
    ) -> Result<&StepOutput, StepError> {
        self.check_setup(setup, caller_supports)?;
        let n = setup.wheels.len();
        let law = setup.law.unwrap_or(self.scenario_law);
        let rails: Vec<u8> = setup.wheels.iter().map(|w| w.rail).collect();
        let loads: Vec<(f64, f64)> = setup
            .wheels
            .iter()
            .map(|w| (w.x_m, w.static_load_n))
            .collect();
        let lateral: Vec<f64> = setup.wheels.iter().map(|w| w.lateral_force_n).collect();
        let offsets: Vec<f64> = setup.wheels.iter().map(|w| w.contact_offset_m).collect();
        let previous: Vec<u8> = (0..self.max_wheels)
            .map(|j| self.track.rail_of(j))
            .collect();
        let invalid = |e: TrackError| StepError {
            kind: StepErrorKind::InvalidValue,
            message: e.to_string(),
        };
        self.track.set_rails(&rails).map_err(invalid)?;
        // set_static changes nothing when it fails.
        if let Err(e) = self.track.set_static_3d(&loads, &lateral, &offsets) {
            let _ = self.track.set_rails(&previous);
            return Err(invalid(e));
        }
        self.step_index = 0;
        self.n_wheels = n;
        self.coupling = setup.coupling;
        self.caller_supports = caller_supports && setup.coupling == Coupling::Force;
        self.laws.clear();
        self.laws.resize(n, law);
        self.started = true;
        self.prepared = false;
        self.q.fill(0.0);
        self.size_output(n);
        for (j, w) in setup.wheels.iter().enumerate() {
            let mut o = WheelAnswer {
                contact_force_n: w.static_load_n,
                penetration_m: law.penetration(w.static_load_n),
                rail_irregularity_m: self.rail_irregularity(j, w.x_m),
                rail_irregularity_end_m: self.rail_irregularity(j, w.x_m),
                ..WheelAnswer::default()
            };
            if let Ok(vertical) = self.track.rail_at_on(w.x_m, w.rail, false) {
                let lateral = if self.track.is_3d() {
                    self.track
                        .lateral_at_on(w.x_m, w.rail, false)
                        .unwrap_or_default()
                } else {
                    LateralValues::default()
                };
                o.set_rail(vertical, &lateral, w.contact_offset_m);
                o.rail_lat_disp_colloc_m = lateral.lat_disp_m;
                o.rail_roll_colloc_rad = lateral.roll_rad;
            }
            o.rail_disp_colloc_m = o.rail_disp_m;
            self.out.wheels[j] = o;
            self.y_lat[j] = w.lateral_force_n;
            self.e_off[j] = w.contact_offset_m;
        }
        self.report_probes(false);
        if let Some(next) = setup.next_x_m {
            // Checked above: positions on the track.
            self.x[..n].copy_from_slice(next);
            self.prepare()?;
        }
        Ok(&self.out)
    }

    fn size_output(&mut self, n: usize) {
        let o = &mut self.out;
        o.step_index = 0;
        o.prepared = false;
        o.wheels.clear();
        o.wheels.resize(n, WheelAnswer::default());
        o.compliance.clear();
        o.compliance.resize(n * n, 0.0);
        o.next_compliance.clear();
        o.next_compliance.resize(n * n, 0.0);
        let lateral = if self.track.is_3d() { n * n } else { 0 };
        o.compliance_qy.clear();
        o.compliance_qy.resize(lateral, 0.0);
        o.compliance_yy.clear();
        o.compliance_yy.resize(lateral, 0.0);
        o.next_compliance_qy.clear();
        o.next_compliance_qy.resize(lateral, 0.0);
        o.next_compliance_yy.clear();
        o.next_compliance_yy.resize(lateral, 0.0);
        let np = self.track.probe_x_m().len() * self.track.n_rails();
        o.probes.clear();
        o.probes.resize(np, ProbeAnswer::default());
    }

    fn require_started(&self) -> Result<(), StepError> {
        if self.started {
            Ok(())
        } else {
            refuse(
                StepErrorKind::NotStarted,
                "no session: start one (a handshake) first".to_string(),
            )
        }
    }

    fn check_step(&self, input: &StepInput<'_>, supports_n: &[f64]) -> Result<(), StepError> {
        self.require_started()?;
        let h = if self.caller_supports {
            self.track.support_laws().len()
        } else {
            0
        };
        if supports_n.len() != h {
            return refuse(
                StepErrorKind::InvalidValue,
                format!(
                    "{} support forces: this session expects {h} (the hanging sleepers whose \
                     supports the caller solves)",
                    supports_n.len()
                ),
            );
        }
        if let Some((k, &f)) = supports_n.iter().enumerate().find(|(_, f)| !f.is_finite()) {
            return refuse(
                StepErrorKind::InvalidValue,
                format!("supports[{k}].force_n = {}: must be finite", Num(f)),
            );
        }
        let n = self.n_wheels;
        if input.wheels.len() != n {
            return refuse(
                StepErrorKind::WheelCount,
                format!(
                    "n_wheels = {}: the session started with {n}",
                    input.wheels.len()
                ),
            );
        }
        if input.tentative && input.prepare_next {
            return refuse(
                StepErrorKind::InvalidValue,
                "flags: PREPARE_NEXT needs a committing step (not TENTATIVE)".to_string(),
            );
        }
        for (j, w) in input.wheels.iter().enumerate() {
            self.on_track("x_m", j, w.x_m)?;
            self.on_track("x_end_m", j, w.x_end_m)?;
            if input.prepare_next {
                self.on_track("next_x_m", j, w.next_x_m)?;
            }
            check_lateral(self.track.is_3d(), j, w.lateral_force_n, w.contact_offset_m)?;
            match self.coupling {
                Coupling::Displacement => {
                    finite("disp_m", j, w.disp_m)?;
                    finite("vel_m_s", j, w.vel_m_s)?;
                    finite("irregularity_m", j, w.irregularity_m)?;
                }
                Coupling::Force => finite("force_n", j, w.force_n)?,
            }
        }
        Ok(())
    }

    /// One step from the committed state: validate, solve, write the answer.
    ///
    /// # Errors
    /// A step before a start, another wheel count, a value out of range, a wheel off the track,
    /// or a contact solve that did not converge; nothing changes then.
    pub fn step(&mut self, input: &StepInput<'_>) -> Result<&StepOutput, StepError> {
        self.step_with_supports(input, &[])
    }

    /// As [`Self::step`], in a session of [`Self::start_solving_supports`] in force coupling:
    /// `supports_n` are the forces of the hanging sleepers' supports at the collocation time
    /// (N, compressive positive; one per law of [`Self::support_laws`], empty otherwise).
    ///
    /// # Errors
    /// As [`Self::step`], and another number of support forces than the session has.
    pub fn step_with_supports(
        &mut self,
        input: &StepInput<'_>,
        supports_n: &[f64],
    ) -> Result<&StepOutput, StepError> {
        self.check_step(input, supports_n)?;
        self.solve(input, supports_n)?;
        self.write(input)?;
        Ok(&self.out)
    }

    /// Prepares the step at the collocation positions `x_m` (one per wheel, m) from the
    /// committed state: the answer's `next_*` then hold its free rail displacements and
    /// compliance, and a step at these positions reuses them.
    ///
    /// # Errors
    /// No session, another wheel count, or a position off the track; nothing changes then.
    pub fn prepare_step(&mut self, x_m: &[f64]) -> Result<&StepOutput, StepError> {
        self.require_started()?;
        let n = self.n_wheels;
        if x_m.len() != n {
            return refuse(
                StepErrorKind::WheelCount,
                format!("next_x_m: {} positions for {n} wheels", x_m.len()),
            );
        }
        for (j, &x) in x_m.iter().enumerate() {
            self.on_track("next_x_m", j, x)?;
        }
        self.x[..n].copy_from_slice(x_m);
        self.prepare()?;
        Ok(&self.out)
    }

    /// Whether the step at the collocation positions `x_m` is prepared (by the last answer or
    /// [`Self::prepare_step`]): a step there reuses its compliance.
    #[must_use]
    pub fn is_prepared_at(&self, x_m: &[f64]) -> bool {
        self.prepared && x_m.len() == self.n_wheels && self.prepared_x[..self.n_wheels] == *x_m
    }

    /// The free rail displacements (m) and the compliance (row-major `p × p`, m/N) of the last
    /// prepared or solved step at all its points: the wheels, then the hanging sleepers'
    /// supports ([`Self::support_laws`]).
    #[must_use]
    pub fn points(&self) -> (&[f64], &[f64]) {
        self.contact_arrays()
    }

    /// The free displacements and compliance of the contact points: the track's on a vertical
    /// track, with the lateral forces and offsets in `y_lat`, `e_off` on a 3-D one.
    fn contact_arrays(&self) -> (&[f64], &[f64]) {
        contact_arrays(&self.track, &self.w_eff, &self.h_eff)
    }

    /// 3-D track (after a `begin`): the contact points' vertical free displacements
    /// `w_free + e φ_free + e G_φY Y` and compliance `H + E G_φφ E` into `w_eff`, `h_eff`.
    fn combine_contact(&mut self) {
        let n = self.n_wheels;
        let (w, h) = (self.track.w_free(), self.track.compliance());
        let p = w.len();
        let (lf, g) = (self.track.lateral_free(), self.track.lateral_compliance());
        let m = 2 * n;
        self.w_eff[..p].copy_from_slice(w);
        self.h_eff[..p * p].copy_from_slice(h);
        for i in 0..n {
            let ei = self.e_off[i];
            if ei == 0.0 {
                continue;
            }
            let row = &g[(n + i) * m..(n + i + 1) * m];
            let mut phi = lf[n + i];
            for j in 0..n {
                phi += row[j] * self.y_lat[j];
            }
            self.w_eff[i] += ei * phi;
            for j in 0..n {
                self.h_eff[i * p + j] += ei * self.e_off[j] * row[n + j];
            }
        }
    }

    /// Every probe's values as of the last answer, in the order of [`StepOutput::probes`]: the
    /// rail and sleeper states and also the pad and ballast forces and the rail's bending
    /// moment (which the protocol does not carry).
    #[must_use]
    pub fn probe_values(&self) -> &[ProbeValues] {
        &self.probe_values
    }

    /// 3-D track, for the last prepared or solved step: the free responses at each wheel's
    /// lateral points (`[surface₀ … surfaceₙ₋₁, roll₀ … rollₙ₋₁]`: the running surface's lateral
    /// displacement, m, then the roll, rad, without any wheel force), the compliance between
    /// them for lateral forces and moments (row-major `2n × 2n`), and the offsets `r` of their
    /// collocation velocities `u̇_c = c_C u_c − r` ([`StepCoefficients::vq`]). Empty on a
    /// vertical track.
    #[must_use]
    pub fn lateral_points(&self) -> (&[f64], &[f64], &[f64]) {
        (
            self.track.lateral_free(),
            self.track.lateral_compliance(),
            self.track.lateral_velocity_offsets(),
        )
    }

    /// 3-D track: every probe's lateral and roll motion as of the last answer, in the order of
    /// [`StepOutput::probes`] (the running surface's lateral displacement, velocity and
    /// acceleration, the roll and its rate); empty on a vertical track.
    #[must_use]
    pub fn lateral_probe_values(&self) -> &[LateralValues] {
        &self.out.lateral_probes
    }

    /// The unilateral laws of the hanging sleepers' supports for the last prepared or solved
    /// step (empty on a track without hanging sleepers).
    #[must_use]
    pub fn support_laws(&self) -> &[ContactLaw] {
        self.track.support_laws()
    }

    /// The forces of the hanging sleepers' supports in the committed state, N.
    #[must_use]
    pub fn support_forces_n(&self) -> &[f64] {
        self.track.support_forces_n()
    }

    /// The contact forces of the step (into `q`) and the track's collocation state.
    fn solve(&mut self, input: &StepInput<'_>, supports_n: &[f64]) -> Result<(), StepError> {
        let n = self.n_wheels;
        for (x, w) in self.x.iter_mut().zip(input.wheels) {
            *x = w.x_m;
        }
        // The compliance of this step is reused when the last answer prepared these positions.
        let reuse = self.prepared && self.prepared_x[..n] == self.x[..n];
        if !reuse {
            self.track.begin(&self.x[..n]).map_err(|e| StepError {
                kind: StepErrorKind::OffTrack,
                message: e.to_string(),
            })?;
            self.prepared_x[..n].copy_from_slice(&self.x[..n]);
            self.prepared = true;
        }
        if self.track.is_3d() {
            for (j, w) in input.wheels.iter().enumerate() {
                self.y_lat[j] = w.lateral_force_n;
                self.e_off[j] = w.contact_offset_m;
            }
            self.combine_contact();
        }
        match self.coupling {
            Coupling::Displacement => self.solve_contact(input)?,
            Coupling::Force => {
                for (q, w) in self.q.iter_mut().zip(input.wheels) {
                    *q = w.force_n;
                }
                self.q[n..n + supports_n.len()].copy_from_slice(supports_n);
            }
        }
        Ok(())
    }

    /// Displacement coupling: the wheels' displacements are prescribed (V = 0), the compliance
    /// method with the rail's compliance alone; the points are the wheels, then the hanging
    /// sleepers' supports.
    fn solve_contact(&mut self, input: &StepInput<'_>) -> Result<(), StepError> {
        let n = self.n_wheels;
        let p = n + self.track.support_laws().len();
        for (j, w) in input.wheels.iter().enumerate() {
            self.disp[j] = w.disp_m;
            self.irr[j] = w.irregularity_m;
            self.q[j] = self.q[j].max(0.0);
        }
        self.point_laws.clear();
        self.point_laws.extend_from_slice(&self.laws);
        self.point_laws.extend_from_slice(self.track.support_laws());
        for k in n..p {
            self.disp[k] = 0.0;
            self.irr[k] = 0.0;
            self.q[k] = self.q[k].max(0.0);
        }
        let (w_free, hm) = contact_arrays(&self.track, &self.w_eff, &self.h_eff);
        self.contact
            .solve_compliance(
                &self.point_laws,
                &self.disp[..p],
                w_free,
                &self.irr[..p],
                hm,
                None,
                &mut self.q[..p],
            )
            .map(|_| ())
            .map_err(|e| StepError {
                kind: StepErrorKind::ContactFailed,
                message: e.to_string(),
            })
    }

    /// Finishes the step with the forces `q`, commits it unless tentative, and writes the answer.
    fn write(&mut self, input: &StepInput<'_>) -> Result<(), StepError> {
        let n = self.n_wheels;
        let p = n + self.track.support_laws().len();
        let displacement = self.coupling == Coupling::Displacement;
        let three_d = self.track.is_3d();
        {
            let (w_free, hm) = contact_arrays(&self.track, &self.w_eff, &self.h_eff);
            for j in 0..n {
                let mut hq = 0.0;
                for k in 0..p {
                    hq += hm[j * p + k] * self.q[k];
                }
                let o = &mut self.out.wheels[j];
                o.contact_force_n = self.q[j];
                o.penetration_m = if displacement {
                    self.disp[j] - w_free[j] - self.irr[j] - hq
                } else {
                    self.laws[j].penetration(self.q[j])
                };
                o.rail_disp_colloc_m = w_free[j] + hq;
                o.w_free_m = w_free[j];
                o.next_w_free_m = 0.0;
                o.next_rail_irregularity_m = 0.0;
                o.next_lat_free_m = 0.0;
                o.next_lat_vel_free_m_s = 0.0;
                o.rail_irregularity_m = self.rail_irr.on_rail(self.track.rail_of(j), self.x[j]);
            }
            for i in 0..n {
                self.out.compliance[i * n..(i + 1) * n].copy_from_slice(&hm[i * p..i * p + n]);
            }
        }
        if three_d {
            self.write_lateral_colloc();
        }
        self.track
            .finish_3d(&self.q[..p], &self.y_lat[..n], &self.e_off[..n]);
        if !input.tentative {
            self.track.commit();
            self.step_index += 1;
            self.prepared = false;
        }
        for (j, w) in input.wheels.iter().enumerate() {
            let (u, v, a) = self
                .track
                .rail_at_on(w.x_end_m, self.track.rail_of(j), input.tentative)
                .map_err(|e| StepError {
                    kind: StepErrorKind::OffTrack,
                    message: e.to_string(),
                })?;
            let end = self.rail_irregularity(j, w.x_end_m);
            let lateral = if three_d {
                self.track
                    .lateral_at_on(w.x_end_m, self.track.rail_of(j), input.tentative)
                    .map_err(|e| StepError {
                        kind: StepErrorKind::OffTrack,
                        message: e.to_string(),
                    })?
            } else {
                LateralValues::default()
            };
            let e = self.e_off[j];
            let o = &mut self.out.wheels[j];
            o.set_rail((u, v, a), &lateral, e);
            o.rail_irregularity_end_m = end;
        }
        self.report_probes(input.tentative);
        self.out.step_index = self.step_index + i64::from(input.tentative);
        self.out.prepared = false;
        if input.prepare_next {
            // Only with a committing step: the state is the last finish's.
            for (x, w) in self.x.iter_mut().zip(input.wheels) {
                *x = w.next_x_m;
            }
            self.prepare()?;
        }
        Ok(())
    }

    /// 3-D track: the lateral answers at the collocation time and the compliance blocks of the
    /// step, from the contact forces in `q` and the lateral inputs.
    fn write_lateral_colloc(&mut self) {
        let n = self.n_wheels;
        let m = 2 * n;
        let c = self.coefficients.k_damp;
        let (lf, g) = (self.track.lateral_free(), self.track.lateral_compliance());
        let r = self.track.lateral_velocity_offsets();
        for i in 0..n {
            let (surface, roll) = (&g[i * m..(i + 1) * m], &g[(n + i) * m..(n + i + 1) * m]);
            let (mut v, mut phi) = (lf[i], lf[n + i]);
            for j in 0..n {
                let (y, eq) = (self.y_lat[j], self.e_off[j] * self.q[j]);
                v += surface[j] * y + surface[n + j] * eq;
                phi += roll[j] * y + roll[n + j] * eq;
            }
            let o = &mut self.out.wheels[i];
            o.lat_free_m = lf[i];
            o.lat_vel_free_m_s = c * lf[i] - r[i];
            o.rail_lat_disp_colloc_m = v;
            o.rail_roll_colloc_rad = phi;
        }
        lateral_blocks(
            &self.track,
            &self.e_off[..n],
            &mut self.out.compliance_qy,
            &mut self.out.compliance_yy,
        );
    }

    /// `begin` at the next collocation positions (in `x`) from the committed state, into
    /// `next_*`.
    fn prepare(&mut self) -> Result<(), StepError> {
        let n = self.n_wheels;
        self.track.begin(&self.x[..n]).map_err(|e| StepError {
            kind: StepErrorKind::OffTrack,
            message: e.to_string(),
        })?;
        self.prepared_x[..n].copy_from_slice(&self.x[..n]);
        self.prepared = true;
        if self.track.is_3d() {
            self.combine_contact();
        }
        let (w_free, hm) = contact_arrays(&self.track, &self.w_eff, &self.h_eff);
        for (j, &x) in self.x[..n].iter().enumerate() {
            let o = &mut self.out.wheels[j];
            o.next_w_free_m = w_free[j];
            o.next_rail_irregularity_m = self.rail_irr.on_rail(self.track.rail_of(j), x);
        }
        let p = n + self.track.support_laws().len();
        for i in 0..n {
            self.out.next_compliance[i * n..(i + 1) * n].copy_from_slice(&hm[i * p..i * p + n]);
        }
        if self.track.is_3d() {
            let c = self.coefficients.k_damp;
            let (lf, r) = (
                self.track.lateral_free(),
                self.track.lateral_velocity_offsets(),
            );
            for (j, o) in self.out.wheels.iter_mut().enumerate() {
                o.next_lat_free_m = lf[j];
                o.next_lat_vel_free_m_s = c * lf[j] - r[j];
            }
            lateral_blocks(
                &self.track,
                &self.e_off[..n],
                &mut self.out.next_compliance_qy,
                &mut self.out.next_compliance_yy,
            );
        }
        self.out.prepared = true;
        Ok(())
    }

    /// The scenario's rail irregularity under wheel `j` at `x`, m.
    fn rail_irregularity(&self, j: usize, x: f64) -> f64 {
        self.rail_irr.on_rail(self.track.rail_of(j), x)
    }

    /// The probes into the answer: every probe on rail 0, then (two rails) on rail 1.
    fn report_probes(&mut self, tentative: bool) {
        let np = self.track.probe_x_m().len();
        let total = np * self.track.n_rails();
        if self.out.probes.len() != total {
            self.out.probes.resize(total, ProbeAnswer::default());
        }
        if self.probe_values.len() != total {
            self.probe_values.resize(total, ProbeValues::nan());
        }
        if self.track.is_3d() {
            self.out.lateral_probes.clear();
            for k in 0..total {
                let (i, rail) = (k % np, (k / np) as u8);
                self.out
                    .lateral_probes
                    .push(self.track.lateral_probe_on(i, rail, tentative));
            }
        }
        self.out.structure_probes.clear();
        if self.track.has_structure() {
            for k in 0..total {
                self.out
                    .structure_probes
                    .push(self.track.structure_probe(k % np, tentative));
            }
        }
        for (k, (o, full)) in self
            .out
            .probes
            .iter_mut()
            .zip(&mut self.probe_values)
            .enumerate()
        {
            let (i, rail) = (k % np, (k / np) as u8);
            let p = self.track.probe_values_on(i, rail, tentative);
            *full = p;
            *o = ProbeAnswer {
                x_m: p.x_m,
                rail_disp_m: p.rail_disp_m,
                rail_vel_m_s: p.rail_vel_m_s,
                rail_acc_m_s2: p.rail_acc_m_s2,
                sleeper_disp_m: p.sleeper_disp_m,
                sleeper_vel_m_s: p.sleeper_vel_m_s,
                sleeper_acc_m_s2: p.sleeper_acc_m_s2,
                rail,
            };
        }
    }

    /// Back to the static equilibrium of the start, step 0 (the answer holds the probes).
    ///
    /// # Errors
    /// No session.
    pub fn reset(&mut self) -> Result<&StepOutput, StepError> {
        self.require_started()?;
        self.track.reset();
        self.step_index = 0;
        self.prepared = false;
        self.out.step_index = 0;
        self.out.prepared = false;
        self.report_probes(false);
        Ok(&self.out)
    }

    /// The session's dynamic state in memory (what [`Self::checkpoint_bytes`] holds, without
    /// the track data): cheap to take and to restore, for hosts that roll steps back.
    #[must_use]
    pub fn snapshot(&self) -> TrackSessionSnapshot {
        TrackSessionSnapshot {
            started: self.started,
            n_wheels: self.n_wheels,
            coupling: self.coupling,
            laws: self.laws.clone(),
            warm_start_n: self.q.clone(),
            step_index: self.step_index,
            state: self.track.state(),
            initial: self.track.initial_state(),
            lateral: self.track.lateral_states(),
        }
    }

    /// Copies a snapshot of this session back in (into this session's buffers: no allocation
    /// when the sizes agree).
    ///
    /// # Errors
    /// A snapshot of another session (other sizes); nothing changes then.
    pub fn restore_snapshot(&mut self, s: &TrackSessionSnapshot) -> Result<(), StepError> {
        if s.warm_start_n.len() != self.q.len() || s.n_wheels != self.n_wheels {
            return refuse(
                StepErrorKind::State,
                "snapshot of another session (other sizes)".into(),
            );
        }
        // Checked whole first, then copied: nothing changes on an error, and nothing of the
        // track is cloned (a state is small, the track's matrices are not).
        let state_error = |e: TrackError| StepError {
            kind: StepErrorKind::State,
            message: e.to_string(),
        };
        self.track
            .check_states(&s.state, &s.initial, &s.lateral)
            .map_err(state_error)?;
        self.track
            .copy_states_from(&s.state, &s.initial)
            .and_then(|()| self.track.copy_lateral_states_from(&s.lateral))
            .map_err(state_error)?;
        self.started = s.started;
        self.coupling = s.coupling;
        self.laws.clone_from(&s.laws);
        self.q.copy_from_slice(&s.warm_start_n);
        self.step_index = s.step_index;
        self.prepared = false;
        Ok(())
    }

    /// The session's complete state as bytes (a checkpoint; the in-memory form for embedding
    /// hosts: C ABI, FMU state serialization).
    ///
    /// # Errors
    /// The encoder failed.
    pub fn checkpoint_bytes(&self) -> Result<Vec<u8>, String> {
        let n = self.n_wheels;
        let cp = Checkpoint {
            format: CHECKPOINT_FORMAT,
            dt_s: self.dt_s,
            theta: self.theta(),
            track_json: track_json(self.track.line()),
            track_length_m: self.track.length_m(),
            n_dof: self.track.n_dof(),
            n_wheels: n,
            coupling: self.coupling,
            rails: (0..n).map(|j| self.track.rail_of(j)).collect(),
            laws: self.laws.clone(),
            warm_start_n: self.q[..n + self.track.support_laws().len()].to_vec(),
            probes_x_m: self.track.probe_x_m().to_vec(),
            step_index: self.step_index,
            state: self.track.state(),
            initial: self.track.initial_state(),
            lateral: self.track.lateral_states(),
        };
        Ok(crate::codec::seal(
            CHECKPOINT_MAGIC,
            CHECKPOINT_FORMAT,
            &crate::codec::encode(&cp)?,
        ))
    }

    /// Restores a state written by [`Self::checkpoint_bytes`]. The checkpoint must belong to
    /// this track (the same track data, Δt and integrator); it brings its own wheels and their
    /// rails, coupling, contact laws, warm start and probes, and starts the session. Nothing
    /// changes when it is refused.
    ///
    /// # Errors
    /// Bytes that do not decode, or a checkpoint of another track, step or integrator.
    pub fn restore_bytes(&mut self, bytes: &[u8]) -> Result<(), String> {
        let payload =
            crate::codec::unseal("checkpoint", CHECKPOINT_MAGIC, CHECKPOINT_FORMAT, bytes)?;
        let cp: Checkpoint = crate::codec::decode(payload)
            .map_err(|e| format!("checkpoint: its content does not decode ({e})"))?;
        let n = self.track.n_dof();
        let here = self.track.line();
        if cp.format != CHECKPOINT_FORMAT {
            return Err(format!(
                "checkpoint of format {}, this build reads format {CHECKPOINT_FORMAT}",
                cp.format
            ));
        }
        if cp.dt_s != self.dt_s || cp.theta != self.theta() {
            return Err(format!(
                "checkpoint with Δt = {} s, θ = {}; this track integrates with Δt = {} s, θ = {}",
                cp.dt_s,
                cp.theta,
                self.dt_s,
                self.theta()
            ));
        }
        if cp.track_json != track_json(here) || cp.n_dof != n {
            return Err(format!(
                "checkpoint of another track ({} m, {} DOF) than this one ({} m, {n} DOF), or \
                 of the same size with other track data",
                cp.track_length_m,
                cp.n_dof,
                here.modelled_length_m()
            ));
        }
        let h = self.track.support_laws().len();
        let sizes_ok = [&cp.state, &cp.initial].iter().all(|s| {
            s.u.len() == n
                && s.v.len() == n
                && s.a.len() == n
                && (s.acc.is_empty() || s.acc.len() == n)
        });
        if !sizes_ok
            || cp.n_wheels == 0
            || cp.n_wheels > self.max_wheels
            || cp.laws.len() != cp.n_wheels
            || cp.rails.len() != cp.n_wheels
            || cp
                .rails
                .iter()
                .any(|&r| usize::from(r) >= self.track.n_rails())
            || cp.warm_start_n.len() != cp.n_wheels + h
        {
            return Err("checkpoint is inconsistent (sizes, wheel count or rails)".into());
        }
        // Everything that can still fail, on a copy: nothing changes when it does.
        let mut track = self.track.clone();
        if cp.probes_x_m != track.probe_x_m() {
            track
                .set_probes(&cp.probes_x_m)
                .map_err(|e| format!("checkpoint probes: {e}"))?;
        }
        track
            .copy_lateral_states_from(&cp.lateral)
            .map_err(|e| format!("checkpoint of the lateral–torsional states: {e}"))?;
        track
            .set_states(cp.state, cp.initial)
            .map_err(|e| e.to_string())?;
        track.set_rails(&cp.rails).map_err(|e| e.to_string())?;
        self.track = track;
        self.n_wheels = cp.n_wheels;
        self.coupling = cp.coupling;
        self.laws = cp.laws;
        self.q[..cp.warm_start_n.len()].copy_from_slice(&cp.warm_start_n);
        self.step_index = cp.step_index;
        self.prepared = false;
        self.started = true;
        self.size_output(cp.n_wheels);
        self.report_probes(false);
        Ok(())
    }
}
