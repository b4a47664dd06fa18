//! The track as an FMI Co-Simulation FMU (FMI 3.0, and FMI 2.0 for older importers).
//!
//! `railtrack fmu` packs `librailtrack.so` (which exports the `fmi3*` and `fmi2*` functions
//! of [`fmi3`] and [`fmi2`]) with a model description ([`package`]) and the resolved scenario.
//! Both standards share one model, [`Model`]: the typed track step
//! ([`crate::track::TrackSession`], the track of this process) with the FMU's variables around
//! it. The irregularity under each wheel comes from `Scenario::irregularities` with the wheels'
//! rails (`wheel_rail`): each wheel meets its own rail's profile, and the flat is on the leading
//! wheelset (wheel 0, and wheel 1 when it is on the other rail).
//!
//! ## Time semantics of `doStep(t, h)`
//! `h` is a positive multiple `m` of the track's `solver.dt_s` (Δt); the FMU takes `m`
//! internal steps. The inputs set before the call refer to the end of the communication step:
//! - `wheel_x_m`: wheel positions at `t + h`. The internal steps interpolate linearly between
//!   the positions at `t` (the previous call's) and these; the collocation positions are
//!   those at `t_i + θΔt` (exact for wheels at constant speed).
//! - `wheel_disp_m` (displacement coupling) or `wheel_force_n` (force coupling): the value at
//!   the collocation time of the last internal step, `t + h − Δt + θΔt` — for `h = Δt` that
//!   is `t + θΔt`, the time of the co-simulation protocol (θ = 1 for Newmark and HHT-α, the
//!   scheme's θ for Wilson-θ; the constant output `collocation_theta`). Earlier internal steps
//!   interpolate linearly from the previous call's value.
//! - 3-D track: `wheel_lateral_force_n` and `contact_offset_m` as `wheel_force_n`.
//!
//! The outputs after the call: `contact_force_n` and `penetration_m` at the last collocation
//! time, `w_free_m` and `compliance` of the last internal step (`w = w_free + H Q`, m and m/N,
//! row-major), `rail_disp_m` under each wheel and the probe states at `t + h`,
//! `irregularity_m` (wheel flat + rail profile) under each wheel at the last collocation
//! position.
//!
//! ## Strong coupling
//! `fmi3GetFMUState`/`fmi3SetFMUState` (in memory, a copy of the whole state) let a master
//! roll a step back and repeat it with corrected inputs until the exchanged values agree; with
//! `h = Δt` this reproduces the in-process run (`examples/fmi/master.py`). Faster: because the
//! track is linear, `w_free_m` and `compliance` of a step do not depend on its input; a master
//! can take the step once, solve the contact with its own vehicle compliance, roll back and
//! take it again with the exact input (two `doStep` calls per step).

pub mod fmi2;
pub mod fmi3;
pub mod package;

use serde::{Deserialize, Serialize};

use crate::contact::ContactLaw;
use crate::cosim::protocol::MAX_WHEELS;
use crate::scenario::irregularity::Irregularities;
use crate::scenario::Scenario;
use crate::track::lateral::MAX_CONTACT_OFFSET_M;
use crate::track::{
    SessionSetup, StepInput, TrackSession, TrackSessionSnapshot, WheelSetup, WheelStep,
};

/// Fastest a wheel may move between two communication points, m/s (720 km/h, above every
/// rail speed record): `wheel_x_m` that moves back or faster is refused.
pub const MAX_WHEEL_SPEED_M_S: f64 = 200.0;

/// Name of the FMU's configuration file under `resources/`.
pub const CONFIG_FILE: &str = "railtrack_fmu.json";
/// Name of the resolved scenario under `resources/`.
pub const SCENARIO_FILE: &str = "scenario.toml";

/// How the FMU couples to the vehicle: displacement (the master sends wheel displacements,
/// the FMU solves the contact law) or force (the master sends contact forces).
pub use crate::track::Coupling;

/// What `railtrack fmu` fixes when it writes the FMU (`resources/railtrack_fmu.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Number of wheels N (1 ..= [`crate::cosim::protocol::MAX_WHEELS`], 64).
    pub n_wheels: usize,
    /// The coupling.
    pub coupling: Coupling,
    /// 2 or 3.
    pub fmi_version: u32,
    /// The instantiation token (FMI 3.0) or GUID (FMI 2.0) of the model description.
    pub token: String,
}

/// The FMU's variables. Value references: FMI 3.0 uses the index of the variable
/// ([`Var::vr3`]); FMI 2.0 numbers every array element ([`Layout::vr2`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Var {
    /// Simulation time, s (FMI 3.0 only).
    Time,
    /// Static load of each wheel, N (parameter).
    StaticLoad,
    /// Start position of each wheel, m (parameter).
    StartX,
    /// Wheel positions at the end of the communication step, m (input).
    WheelX,
    /// `wheel_disp_m` (m) or `wheel_force_n` (N) at the last collocation time (input).
    Input,
    /// Contact force at the last collocation time, N.
    ContactForce,
    /// Rail displacement under each wheel at the end of the step, m.
    RailDisp,
    /// Penetration at the last collocation time, m.
    Penetration,
    /// Contact-free rail displacement under each wheel at the last collocation time, m.
    WFree,
    /// Rail compliance of the last internal step, m/N (N × N, row-major).
    Compliance,
    /// Wheel flat plus rail profile under each wheel at its last collocation position, m.
    Irregularity,
    /// Rail displacement at each probe, m.
    ProbeRailDisp,
    /// Rail velocity at each probe, m/s.
    ProbeRailVel,
    /// Rail acceleration at each probe, m/s².
    ProbeRailAcc,
    /// Sleeper displacement at each probe, m.
    ProbeSleeperDisp,
    /// The collocation fraction θ of the track's scheme (constant output).
    Theta,
    /// The rail of each wheel, 0 (left) or 1 (right) (parameter; default: wheelsets, wheel `j`
    /// on rail `j mod 2` of a two-rail track, all on rail 0 of a one-rail track).
    Rail,
    /// The rail's own irregularity (profile, joints, corrugation) on each wheel's rail at its
    /// last collocation position, m (`irregularity_m` without the wheel's flat).
    RailIrregularity,
    /// Rail velocity under each wheel at the end of the step, m/s.
    RailVel,
    /// Rail acceleration under each wheel at the end of the step, m/s².
    RailAcc,
    /// 3-D track: the lateral force of each wheel on its rail's running surface, N, positive
    /// towards rail 1 (input: the value at the last internal step's collocation time, the
    /// earlier internal steps interpolate linearly from the previous communication point's, as
    /// for `wheel_force_n`; its start value is the static lateral load of the initialization).
    LateralForce,
    /// 3-D track: the contact point's offset from the rail's centre line, m, positive towards
    /// rail 1, |e| ≤ 0.05 m (input, interpolated over the internal steps as the lateral force).
    ContactOffset,
    /// 3-D track: lateral displacement of the running surface under each wheel at the end of
    /// the step, m, positive towards rail 1.
    RailLatDisp,
    /// 3-D track: roll of the rail under each wheel at the end of the step, rad, positive
    /// turning the head towards rail 1.
    RailRoll,
    /// A track with a bridge deck or a slab: the displacement of the structure under each
    /// probe at the end of the step, m (zero where a probe stands on the ground).
    ProbeStructureDisp,
    /// A track with a bridge deck or a slab: its velocity, m/s.
    ProbeStructureVel,
    /// The speed at which the wheels move while the importer does not set `wheel_x_m` (a
    /// stand-alone simulation), m/s (parameter; default: the scenario's highest speed).
    WheelSpeed,
}

/// Every variable in value-reference order.
pub const VARS: [Var; 27] = [
    Var::Time,
    Var::StaticLoad,
    Var::StartX,
    Var::WheelX,
    Var::Input,
    Var::ContactForce,
    Var::RailDisp,
    Var::Penetration,
    Var::WFree,
    Var::Compliance,
    Var::Irregularity,
    Var::ProbeRailDisp,
    Var::ProbeRailVel,
    Var::ProbeRailAcc,
    Var::ProbeSleeperDisp,
    Var::Theta,
    Var::Rail,
    Var::RailIrregularity,
    Var::RailVel,
    Var::RailAcc,
    Var::LateralForce,
    Var::ContactOffset,
    Var::RailLatDisp,
    Var::RailRoll,
    Var::ProbeStructureDisp,
    Var::ProbeStructureVel,
    Var::WheelSpeed,
];

/// Causality of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// The independent variable (time).
    Independent,
    /// A parameter fixed at initialization.
    Parameter,
    /// An input.
    Input,
    /// An output.
    Output,
}

/// Shape of a variable's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// One value.
    Scalar,
    /// One value per wheel.
    Wheels,
    /// N × N (row-major).
    WheelsSquared,
    /// One value per probe.
    Probes,
    /// One value per wheel on a 3-D track (none on a vertical one).
    LateralWheels,
    /// One value per probe on a track with a bridge deck or a slab (none otherwise).
    StructureProbes,
}

impl Var {
    /// FMI 3.0 value reference.
    #[must_use]
    pub fn vr3(self) -> u32 {
        VARS.iter().position(|&v| v == self).unwrap_or(0) as u32
    }

    /// The variable of an FMI 3.0 value reference.
    #[must_use]
    pub fn from_vr3(vr: u32) -> Option<Self> {
        VARS.get(vr as usize).copied()
    }

    /// Name (the input's depends on the coupling).
    #[must_use]
    pub fn name(self, c: Coupling) -> &'static str {
        match self {
            Self::Time => "time",
            Self::StaticLoad => "wheel_static_load_n",
            Self::StartX => "wheel_start_x_m",
            Self::WheelX => "wheel_x_m",
            Self::Input => match c {
                Coupling::Displacement => "wheel_disp_m",
                Coupling::Force => "wheel_force_n",
            },
            Self::ContactForce => "contact_force_n",
            Self::RailDisp => "rail_disp_m",
            Self::Penetration => "penetration_m",
            Self::WFree => "w_free_m",
            Self::Compliance => "compliance",
            Self::Irregularity => "irregularity_m",
            Self::ProbeRailDisp => "probe_rail_disp_m",
            Self::ProbeRailVel => "probe_rail_vel_m_s",
            Self::ProbeRailAcc => "probe_rail_acc_m_s2",
            Self::ProbeSleeperDisp => "probe_sleeper_disp_m",
            Self::Theta => "collocation_theta",
            Self::Rail => "wheel_rail",
            Self::RailIrregularity => "rail_irregularity_m",
            Self::RailVel => "rail_vel_m_s",
            Self::RailAcc => "rail_acc_m_s2",
            Self::LateralForce => "wheel_lateral_force_n",
            Self::ContactOffset => "contact_offset_m",
            Self::RailLatDisp => "rail_lat_disp_m",
            Self::RailRoll => "rail_roll_rad",
            Self::ProbeStructureDisp => "probe_structure_disp_m",
            Self::ProbeStructureVel => "probe_structure_vel_m_s",
            Self::WheelSpeed => "wheel_speed_m_s",
        }
    }

    /// Unit (FMI unit name).
    #[must_use]
    pub fn unit(self, c: Coupling) -> &'static str {
        match self {
            Self::Time => "s",
            Self::StaticLoad | Self::ContactForce | Self::LateralForce => "N",
            Self::RailRoll => "rad",
            Self::Input if c == Coupling::Force => "N",
            Self::Compliance => "m/N",
            Self::ProbeRailVel | Self::RailVel | Self::ProbeStructureVel | Self::WheelSpeed => {
                "m/s"
            }
            Self::ProbeRailAcc | Self::RailAcc => "m/s2",
            Self::Theta | Self::Rail => "1",
            _ => "m",
        }
    }

    /// Causality.
    #[must_use]
    pub fn causality(self) -> Causality {
        match self {
            Self::Time => Causality::Independent,
            Self::StaticLoad | Self::StartX | Self::Rail | Self::WheelSpeed => Causality::Parameter,
            Self::WheelX | Self::Input | Self::LateralForce | Self::ContactOffset => {
                Causality::Input
            }
            _ => Causality::Output,
        }
    }

    /// Shape.
    #[must_use]
    pub fn shape(self) -> Shape {
        match self {
            Self::Time | Self::Theta | Self::WheelSpeed => Shape::Scalar,
            Self::Compliance => Shape::WheelsSquared,
            Self::ProbeRailDisp
            | Self::ProbeRailVel
            | Self::ProbeRailAcc
            | Self::ProbeSleeperDisp => Shape::Probes,
            Self::LateralForce | Self::ContactOffset | Self::RailLatDisp | Self::RailRoll => {
                Shape::LateralWheels
            }
            Self::ProbeStructureDisp | Self::ProbeStructureVel => Shape::StructureProbes,
            _ => Shape::Wheels,
        }
    }

    /// One-line description.
    #[must_use]
    pub fn description(self, c: Coupling) -> &'static str {
        match self {
            Self::Time => "Simulation time",
            Self::StaticLoad => "Static load of each wheel (the handshake's static equilibrium)",
            Self::StartX => "Position of each wheel along the track at the start time",
            Self::WheelX => "Wheel positions along the track at the end of the communication step",
            Self::Input => match c {
                Coupling::Displacement => {
                    "Vertical wheel displacement (downward positive) at the last collocation time"
                }
                Coupling::Force => {
                    "Wheel-rail contact force (compressive positive) at the last collocation time"
                }
            },
            Self::ContactForce => "Contact force at the last collocation time",
            Self::RailDisp => "Rail displacement under each wheel at the end of the step",
            Self::Penetration => "Contact penetration at the last collocation time",
            Self::WFree => {
                "Contact-free rail displacement under each wheel at the last collocation time"
            }
            Self::Compliance => "Rail compliance of the last internal step, w = w_free + H Q",
            Self::Irregularity => {
                "Wheel flat plus rail irregularity under each wheel at its collocation position"
            }
            Self::ProbeRailDisp => "Rail displacement at each probe",
            Self::ProbeRailVel => "Rail velocity at each probe",
            Self::ProbeRailAcc => "Rail acceleration at each probe",
            Self::ProbeSleeperDisp => "Displacement of the sleeper nearest each probe",
            Self::Theta => "Collocation fraction of the track's time integration scheme",
            Self::WheelSpeed => {
                "Speed of the wheels while the importer does not set wheel_x_m (stand-alone)"
            }
            Self::Rail => "Rail of each wheel: 0 (left) or 1 (right)",
            Self::RailIrregularity => {
                "Rail irregularity on each wheel's rail at its collocation position (no flat)"
            }
            Self::RailVel => "Rail velocity under each wheel at the end of the step",
            Self::RailAcc => "Rail acceleration under each wheel at the end of the step",
            Self::LateralForce => {
                "Lateral force of each wheel on its rail's running surface, towards rail 1"
            }
            Self::ContactOffset => {
                "Contact point's offset from the rail's centre line, towards rail 1"
            }
            Self::RailLatDisp => {
                "Lateral displacement of the running surface under each wheel at the end of the step"
            }
            Self::RailRoll => "Roll of the rail under each wheel at the end of the step",
            Self::ProbeStructureDisp => {
                "Displacement of the bridge deck or slab under each probe (0 on the ground)"
            }
            Self::ProbeStructureVel => {
                "Velocity of the bridge deck or slab under each probe (0 on the ground)"
            }
        }
    }
}

/// Offsets of every variable's values in the model's value vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Wheels N.
    pub n: usize,
    /// Probes P.
    pub p: usize,
    /// Whether the track is 3-D (the lateral variables are there).
    pub lateral: bool,
    /// Whether the track has a bridge deck or a slab (the structure variables are there).
    pub structure: bool,
    offsets: [usize; VARS.len() + 1],
}

impl Layout {
    /// The layout for N wheels and P probes on a vertical track.
    #[must_use]
    pub fn new(n: usize, p: usize) -> Self {
        Self::for_track(n, p, false)
    }

    /// The layout for N wheels and P probes, with the lateral variables when `lateral` (a 3-D
    /// track).
    #[must_use]
    pub fn for_track(n: usize, p: usize, lateral: bool) -> Self {
        Self::with_structure(n, p, lateral, false)
    }

    /// The layout for N wheels and P probes, with the lateral variables when `lateral` and the
    /// structure variables when `structure` (a track with a bridge deck or a slab).
    #[must_use]
    pub fn with_structure(n: usize, p: usize, lateral: bool, structure: bool) -> Self {
        let mut offsets = [0; VARS.len() + 1];
        for (i, v) in VARS.iter().enumerate() {
            let len = match v.shape() {
                Shape::Scalar => 1,
                Shape::Wheels => n,
                Shape::WheelsSquared => n * n,
                Shape::Probes => p,
                Shape::LateralWheels if lateral => n,
                Shape::LateralWheels => 0,
                Shape::StructureProbes if structure => p,
                Shape::StructureProbes => 0,
            };
            offsets[i + 1] = offsets[i] + len;
        }
        Self {
            n,
            p,
            lateral,
            structure,
            offsets,
        }
    }

    /// Whether `v` is a variable of this FMU (the probes' with probes, the lateral ones on a
    /// 3-D track).
    #[must_use]
    pub fn has(&self, v: Var) -> bool {
        self.len(v) > 0
    }

    /// Number of values of `v`.
    #[must_use]
    pub fn len(&self, v: Var) -> usize {
        let i = v.vr3() as usize;
        self.offsets[i + 1] - self.offsets[i]
    }

    /// The range of `v` in the value vector.
    #[must_use]
    pub fn range(&self, v: Var) -> std::ops::Range<usize> {
        let i = v.vr3() as usize;
        self.offsets[i]..self.offsets[i + 1]
    }

    /// Total number of values.
    #[must_use]
    pub fn total(&self) -> usize {
        self.offsets[VARS.len()]
    }

    /// FMI 2.0 value reference of element `e` of `v` (time has none: FMI 2.0 keeps it apart).
    #[must_use]
    pub fn vr2(&self, v: Var, e: usize) -> u32 {
        (self.range(v).start + e) as u32
    }

    /// The variable and element of an FMI 2.0 value reference.
    #[must_use]
    pub fn from_vr2(&self, vr: u32) -> Option<(Var, usize)> {
        let k = vr as usize;
        VARS.iter()
            .find(|&&v| self.range(v).contains(&k) && v != Var::Time)
            .map(|&v| (v, k - self.range(v).start))
    }
}

/// Where the instance is in the FMI life cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// After instantiation: parameters and inputs may be set.
    Instantiated,
    /// Initialization mode.
    Initialization,
    /// Step mode (`doStep`).
    Step,
    /// After `terminate`.
    Terminated,
}

/// The FMU model shared by FMI 3.0 and FMI 2.0: the embedded session and the variables.
#[derive(Debug, Clone)]
pub struct Model {
    /// The configuration of the FMU.
    pub config: Config,
    /// The value layout.
    pub layout: Layout,
    track: TrackSession,
    steps_in: Vec<WheelStep>,
    irr: Irregularities,
    law: ContactLaw,
    radius_m: f64,
    dt_s: f64,
    theta: f64,
    track_length_m: f64,
    n_rails: usize,
    vals: Vec<f64>,
    x_prev: Vec<f64>,
    inp_prev: Vec<f64>,
    x_set: bool,
    inp_set: bool,
    steps: i64,
    start_time_s: f64,
    mode: Mode,
}

/// An FMU state in memory (`fmi3GetFMUState`): the session's snapshot and the variables.
#[derive(Debug, Clone)]
pub struct FmuState {
    config: Config,
    session: TrackSessionSnapshot,
    vals: Vec<f64>,
    x_prev: Vec<f64>,
    inp_prev: Vec<f64>,
    x_set: bool,
    inp_set: bool,
    steps: i64,
    start_time_s: f64,
    mode: Mode,
}

/// The first bytes of a serialized FMU state.
const FMU_STATE_MAGIC: [u8; 4] = *b"RTFS";
/// Version of the serialized FMU state (2: sealed with a CRC-32C, `codec::seal`; 3: the track
/// states carry the end-of-step accelerations of generalized-α's Arnold–Brüls form; 4: the
/// session's checkpoint of format 6, with the 3-D track's lateral–torsional states; 5: the
/// previous communication point's lateral forces and contact offsets, which the internal
/// steps interpolate from).
const FMU_STATE_FORMAT: u32 = 5;

/// An input at the fraction `s` of a communication step, from the previous communication
/// point's value `prev` to the value `set`: linear in between, and `set` itself (exactly) at the
/// last internal step (`s = 1`).
fn input_at(prev: f64, set: f64, s: f64) -> f64 {
    if s >= 1.0 {
        set
    } else {
        prev + s * (set - prev)
    }
}

/// The part of the state a serialized FMU state carries besides the session.
#[derive(Serialize, Deserialize)]
struct Saved {
    session: Vec<u8>,
    vals: Vec<f64>,
    x_prev: Vec<f64>,
    inp_prev: Vec<f64>,
    x_set: bool,
    inp_set: bool,
    steps: i64,
    start_time_s: f64,
    mode: Mode,
}

impl Model {
    /// A model for `scenario` with `config`.
    ///
    /// # Errors
    /// A wheel count out of range, or a track that cannot be built.
    pub fn new(scenario: &Scenario, config: Config) -> Result<Self, String> {
        let n = config.n_wheels;
        if !(1..=MAX_WHEELS).contains(&n) {
            return Err(format!("n_wheels = {n}: must be in 1..={MAX_WHEELS}"));
        }
        let track = TrackSession::new(scenario, n).map_err(|e| e.to_string())?;
        let probes = scenario.cosim_probes_x_m().len();
        let lateral = scenario.track.model == crate::scenario::model::TrackModel::ThreeD;
        let structure = !scenario.track.bridges.is_empty() || scenario.track.is_slab();
        let layout = Layout::with_structure(n, probes, lateral, structure);
        let nr = usize::from(scenario.track.rails.max(1));
        // Wheelsets by default: wheel j on rail j mod 2 (all on rail 0 of a one-rail track).
        let rails: Vec<u8> = (0..n).map(|j| (j % nr) as u8).collect();
        let irr = scenario.irregularities(&rails)?;
        let coeffs = scenario
            .solver
            .integrator()
            .coefficients(scenario.solver.dt_s);
        let mut m = Self {
            layout: layout.clone(),
            track,
            steps_in: vec![WheelStep::default(); n],
            irr,
            law: ContactLaw::from_params(&scenario.contact),
            radius_m: scenario.vehicle.wheel_radius_m,
            dt_s: scenario.solver.dt_s,
            theta: coeffs.collocation,
            track_length_m: scenario.track.modelled_length_m(),
            n_rails: usize::from(scenario.track.rails.max(1)),
            vals: vec![0.0; layout.total()],
            x_prev: vec![0.0; n],
            inp_prev: vec![0.0; if lateral { 3 * n } else { n }],
            x_set: false,
            inp_set: false,
            steps: 0,
            start_time_s: 0.0,
            mode: Mode::Instantiated,
            config,
        };
        let (loads, starts) = default_wheels(scenario, n);
        m.vals[layout.range(Var::StaticLoad)].copy_from_slice(&loads);
        m.vals[layout.range(Var::StartX)].copy_from_slice(&starts);
        m.vals[layout.range(Var::WheelX)].copy_from_slice(&starts);
        if m.config.coupling == Coupling::Force {
            m.vals[layout.range(Var::Input)].copy_from_slice(&loads);
        }
        m.vals[layout.range(Var::Theta)][0] = m.theta;
        let top_kmh = scenario.run.speeds_kmh.iter().copied().fold(0.0, f64::max);
        m.vals[layout.range(Var::WheelSpeed)][0] = top_kmh / 3.6;
        for (r, &rail) in m.vals[layout.range(Var::Rail)].iter_mut().zip(&rails) {
            *r = f64::from(rail);
        }
        Ok(m)
    }

    /// The values of `v`.
    #[must_use]
    pub fn values(&self, v: Var) -> &[f64] {
        &self.vals[self.layout.range(v)]
    }

    /// Current time, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.start_time_s + self.steps as f64 * self.dt_s
    }

    /// Δt of the track, s.
    #[must_use]
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The life-cycle mode.
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Sets `values` into `v` (element `first` on).
    ///
    /// # Errors
    /// A variable that cannot be set in this mode, or a value out of range (the message names
    /// the variable, the value and the range).
    pub fn set(&mut self, v: Var, first: usize, values: &[f64]) -> Result<(), String> {
        self.check_set(v, first, values)?;
        let r = self.layout.range(v);
        self.vals[r.start + first..r.start + first + values.len()].copy_from_slice(values);
        match v {
            Var::WheelX => self.x_set = true,
            Var::Input => self.inp_set = true,
            Var::StartX if !self.x_set => {
                let s = self.layout.range(Var::StartX);
                let w = self.layout.range(Var::WheelX).start;
                self.vals.copy_within(s, w);
            }
            _ => {}
        }
        Ok(())
    }

    /// Whether [`Self::set`] would accept the call (nothing changes).
    ///
    /// # Errors
    /// As [`Self::set`].
    pub fn check_set(&self, v: Var, first: usize, values: &[f64]) -> Result<(), String> {
        let name = v.name(self.config.coupling);
        match v.causality() {
            Causality::Output | Causality::Independent => {
                return Err(format!(
                    "{name}: an {} cannot be set",
                    match v.causality() {
                        Causality::Independent => "independent variable",
                        _ => "output",
                    }
                ))
            }
            Causality::Parameter
                if !matches!(self.mode, Mode::Instantiated | Mode::Initialization) =>
            {
                return Err(format!(
                    "{name}: a fixed parameter can only be set before initialization ends"
                ))
            }
            _ => {}
        }
        if self.mode == Mode::Terminated {
            return Err(format!("{name}: the instance is terminated"));
        }
        let len = self.layout.len(v);
        if first + values.len() > len {
            return Err(format!(
                "{name}: {} values from element {first}; the variable has {len}",
                values.len()
            ));
        }
        for (i, &x) in values.iter().enumerate() {
            let e = first + i;
            let ok = match v {
                Var::StaticLoad => x.is_finite() && x >= 0.0,
                Var::Rail => (x == 0.0 || x == 1.0) && (x as usize) < self.n_rails,
                Var::StartX | Var::WheelX => {
                    x.is_finite() && (0.0..=self.track_length_m).contains(&x)
                }
                Var::ContactOffset => x.is_finite() && x.abs() <= MAX_CONTACT_OFFSET_M,
                Var::WheelSpeed => x.is_finite() && (0.0..=MAX_WHEEL_SPEED_M_S).contains(&x),
                _ => x.is_finite(),
            };
            if !ok {
                let range = match v {
                    Var::StaticLoad => "finite and ≥ 0 N".to_string(),
                    Var::Rail if self.n_rails == 2 => "0 (left) or 1 (right)".to_string(),
                    Var::Rail => "0 (this track has one rail)".to_string(),
                    Var::StartX | Var::WheelX => {
                        format!("in [0, {}] m (the modelled track)", self.track_length_m)
                    }
                    Var::WheelSpeed => format!(
                        "in [0, {MAX_WHEEL_SPEED_M_S}] m/s ({} km/h)",
                        MAX_WHEEL_SPEED_M_S * 3.6
                    ),
                    Var::ContactOffset => format!(
                        "in [-{MAX_CONTACT_OFFSET_M}, {MAX_CONTACT_OFFSET_M}] m (on the running \
                         surface)"
                    ),
                    _ => "finite".to_string(),
                };
                let unit = match v.unit(self.config.coupling) {
                    "1" => String::new(),
                    u => format!(" {u}"),
                };
                return Err(format!("{name}[{}] = {x}{unit}: must be {range}", e + 1));
            }
        }
        Ok(())
    }

    /// Enters initialization mode at `start_time_s`.
    ///
    /// # Errors
    /// Called out of order, or a non-finite start time.
    pub fn enter_initialization(&mut self, start_time_s: f64) -> Result<(), String> {
        if self.mode != Mode::Instantiated {
            return Err(format!(
                "enter initialization mode: the instance is in {:?} mode",
                self.mode
            ));
        }
        if !start_time_s.is_finite() {
            return Err(format!("startTime = {start_time_s}: must be finite"));
        }
        self.start_time_s = start_time_s;
        self.mode = Mode::Initialization;
        self.sync_time();
        Ok(())
    }

    /// Puts the track into static equilibrium under the static loads at the start positions
    /// and fills the outputs (called on leaving initialization mode, and before outputs are
    /// read in it).
    ///
    /// # Errors
    /// The track refused the wheels (e.g. off the track).
    pub fn initialize(&mut self) -> Result<(), String> {
        let n = self.layout.n;
        let l = self.layout.clone();
        let starts = self.vals[l.range(Var::StartX)].to_vec();
        let loads = self.vals[l.range(Var::StaticLoad)].to_vec();
        let rails = self.vals[l.range(Var::Rail)].to_vec();
        for (j, &x) in starts.iter().enumerate() {
            if !(0.0..=self.track_length_m).contains(&x) {
                return Err(format!(
                    "wheel_start_x_m[{}] = {x} m: must be in [0, {}] m (the modelled track)",
                    j + 1,
                    self.track_length_m
                ));
            }
        }
        let wheels: Vec<WheelSetup> = (0..n)
            .map(|j| {
                let (y, e) = self.lateral_inputs(&l, j, 1.0);
                WheelSetup {
                    x_m: starts[j],
                    static_load_n: loads[j],
                    radius_m: self.radius_m,
                    rail: rails[j] as u8,
                    lateral_force_n: y,
                    contact_offset_m: e,
                }
            })
            .collect();
        let setup = SessionSetup {
            wheels: &wheels,
            coupling: self.config.coupling,
            law: Some(self.law),
            next_x_m: None,
        };
        if let Err(e) = self.track.start(&setup) {
            return Err(format!(
                "initialization with wheel_start_x_m and wheel_static_load_n: {e} (wheels[j] is \
                 element j + 1 of the arrays)"
            ));
        }
        let wheel_rails: Vec<u8> = wheels.iter().map(|w| w.rail).collect();
        self.irr.set_wheel_rails(&wheel_rails);
        self.steps = 0;
        for j in 0..n {
            let o = self.track.output().wheels[j];
            self.vals[l.range(Var::ContactForce).start + j] = o.contact_force_n;
            self.vals[l.range(Var::Penetration).start + j] = o.penetration_m;
            self.vals[l.range(Var::RailDisp).start + j] = o.rail_disp_m;
            self.vals[l.range(Var::WFree).start + j] = 0.0;
            self.vals[l.range(Var::Irregularity).start + j] = self.irr.at(j, starts[j]);
            self.vals[l.range(Var::RailIrregularity).start + j] = o.rail_irregularity_m;
            self.vals[l.range(Var::RailVel).start + j] = o.rail_vel_m_s;
            self.vals[l.range(Var::RailAcc).start + j] = o.rail_acc_m_s2;
            self.write_lateral(&l, j, &o);
        }
        self.vals[l.range(Var::Compliance)].fill(0.0);
        self.read_probes();
        if !self.x_set {
            self.vals[l.range(Var::WheelX)].copy_from_slice(&starts);
        }
        if !self.inp_set {
            // Not set by the master: the static equilibrium value.
            for j in 0..n {
                let v = match self.config.coupling {
                    Coupling::Force => loads[j],
                    Coupling::Displacement => {
                        self.vals[l.range(Var::RailDisp).start + j]
                            + self.vals[l.range(Var::Irregularity).start + j]
                            + self.vals[l.range(Var::Penetration).start + j]
                    }
                };
                self.vals[l.range(Var::Input).start + j] = v;
            }
        }
        self.communication_point(&l);
        Ok(())
    }

    /// Leaves initialization mode (the track is put into static equilibrium).
    ///
    /// # Errors
    /// Called out of order, or the track refused the wheels.
    pub fn exit_initialization(&mut self) -> Result<(), String> {
        if self.mode != Mode::Initialization {
            return Err(format!(
                "exit initialization mode: the instance is in {:?} mode",
                self.mode
            ));
        }
        self.initialize()?;
        self.mode = Mode::Step;
        Ok(())
    }

    /// Terminates the instance.
    pub fn terminate(&mut self) {
        self.mode = Mode::Terminated;
    }

    /// Back to the state after instantiation (parameters and inputs at their start values).
    ///
    /// # Errors
    /// The scenario no longer builds (cannot happen for a scenario that built once).
    pub fn reset(&mut self, scenario: &Scenario) -> Result<(), String> {
        *self = Self::new(scenario, self.config.clone())?;
        Ok(())
    }

    /// Wheel `j`'s lateral force and contact offset (zero on a vertical track) at the fraction
    /// `s` of the way from the previous communication point's values to the current ones.
    fn lateral_inputs(&self, l: &Layout, j: usize, s: f64) -> (f64, f64) {
        if !l.lateral {
            return (0.0, 0.0);
        }
        let n = l.n;
        let (y0, e0) = (self.inp_prev[n + j], self.inp_prev[2 * n + j]);
        let y1 = self.vals[l.range(Var::LateralForce).start + j];
        let e1 = self.vals[l.range(Var::ContactOffset).start + j];
        (input_at(y0, y1, s), input_at(e0, e1, s))
    }

    /// Wheel `j`'s lateral outputs from its answer (a 3-D track only).
    fn write_lateral(&mut self, l: &Layout, j: usize, a: &crate::track::WheelAnswer) {
        if l.lateral {
            self.vals[l.range(Var::RailLatDisp).start + j] = a.rail_lat_disp_m;
            self.vals[l.range(Var::RailRoll).start + j] = a.rail_roll_rad;
        }
    }

    fn sync_time(&mut self) {
        let t = self.time_s();
        let i = self.layout.range(Var::Time).start;
        self.vals[i] = t;
    }

    fn read_probes(&mut self) {
        let l = &self.layout;
        let probes = &self.track.output().probes;
        let np = probes.len().min(l.p);
        for (i, p) in probes[..np].iter().enumerate() {
            self.vals[l.range(Var::ProbeRailDisp).start + i] = p.rail_disp_m;
            self.vals[l.range(Var::ProbeRailVel).start + i] = p.rail_vel_m_s;
            self.vals[l.range(Var::ProbeRailAcc).start + i] = p.rail_acc_m_s2;
            self.vals[l.range(Var::ProbeSleeperDisp).start + i] = p.sleeper_disp_m;
        }
        if l.structure {
            let s = &self.track.output().structure_probes;
            for (i, p) in s[..np.min(s.len())].iter().enumerate() {
                self.vals[l.range(Var::ProbeStructureDisp).start + i] = p.disp_m;
                self.vals[l.range(Var::ProbeStructureVel).start + i] = p.vel_m_s;
            }
        }
    }

    /// One communication step from `t` of length `h` (a multiple of Δt).
    ///
    /// # Errors
    /// Out of order, a time or step size that does not fit, or a refusal of the track (wheel
    /// off the track, contact not converged). With `h = Δt` nothing changes on an error.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        let m = self.check_step(t, h)?;
        if !self.x_set {
            self.move_unset_wheels(h)?;
        }
        let l = self.layout.clone();
        for i in 0..m {
            self.internal_step(&l, i, m)?;
        }
        self.communication_point(&l);
        Ok(())
    }

    /// While the importer does not set `wheel_x_m` (a stand-alone simulation): the wheels move on
    /// by `wheel_speed_m_s · h` over the communication step.
    ///
    /// # Errors
    /// A wheel that would leave the track; nothing changes then.
    fn move_unset_wheels(&mut self, h: f64) -> Result<(), String> {
        let l = &self.layout;
        let v = self.vals[l.range(Var::WheelSpeed)][0];
        let w = l.range(Var::WheelX).start;
        for j in 0..l.n {
            let x = self.x_prev[j] + v * h;
            if x > self.track_length_m {
                return Err(format!(
                    "wheel_x_m[{}] would reach {x} m, beyond the modelled track's {} m: the \
                     wheels move at wheel_speed_m_s = {v} m/s while the importer does not set \
                     wheel_x_m (stop the simulation earlier, or drive wheel_x_m)",
                    j + 1,
                    self.track_length_m
                ));
            }
        }
        for j in 0..l.n {
            self.vals[w + j] = self.x_prev[j] + v * h;
        }
        Ok(())
    }

    /// A communication point: the wheels' positions and inputs become the previous ones of the
    /// next step, and the time follows the steps.
    fn communication_point(&mut self, l: &Layout) {
        self.x_prev
            .copy_from_slice(&self.vals[l.range(Var::WheelX)]);
        let n = l.n;
        self.inp_prev[..n].copy_from_slice(&self.vals[l.range(Var::Input)]);
        if l.lateral {
            self.inp_prev[n..2 * n].copy_from_slice(&self.vals[l.range(Var::LateralForce)]);
            self.inp_prev[2 * n..].copy_from_slice(&self.vals[l.range(Var::ContactOffset)]);
        }
        self.sync_time();
    }

    /// The number of internal steps of a communication step from `t` of length `h`, once the
    /// mode, the time, the step size and the wheels' moves are valid.
    fn check_step(&self, t: f64, h: f64) -> Result<usize, String> {
        if self.mode != Mode::Step {
            return Err(format!(
                "doStep: the instance is in {:?} mode (expected step mode)",
                self.mode
            ));
        }
        let now = self.time_s();
        let tol = 1e-9 * self.dt_s.max(now.abs());
        if !(t.is_finite() && (t - now).abs() <= tol) {
            return Err(format!(
                "currentCommunicationPoint = {t} s: the FMU is at {now} s (steps go forward \
                 from the last communication point; use the FMU state to go back)"
            ));
        }
        let m = (h / self.dt_s).round();
        if !(h.is_finite() && m >= 1.0 && (m * self.dt_s - h).abs() <= 1e-9 * h && m <= 1e9) {
            return Err(format!(
                "communicationStepSize = {h} s: must be a positive multiple of solver.dt_s = {} s",
                self.dt_s
            ));
        }
        let l = &self.layout;
        // A wheel rolls forward, no faster than MAX_WHEEL_SPEED_M_S: a jump or a move back is
        // a master's error, not a motion the track can follow.
        for j in 0..l.n {
            let (x0, x1) = (self.x_prev[j], self.vals[l.range(Var::WheelX).start + j]);
            let dx = x1 - x0;
            if !(0.0..=MAX_WHEEL_SPEED_M_S * h).contains(&dx) {
                return Err(format!(
                    "wheel_x_m[{}] = {x1} m: the wheel was at {x0} m at t = {t} s, a move of {dx:e} m \
                     in h = {h:e} s; must move forward by 0 to {:e} m (at most {MAX_WHEEL_SPEED_M_S} \
                     m/s, {} km/h)",
                    j + 1,
                    MAX_WHEEL_SPEED_M_S * h,
                    MAX_WHEEL_SPEED_M_S * 3.6
                ));
            }
        }
        Ok(m as usize)
    }

    /// Internal step `i` of `m` of a communication step: the wheels' positions and inputs
    /// interpolated between the last communication points, one track step, its outputs.
    fn internal_step(&mut self, l: &Layout, i: usize, m: usize) -> Result<(), String> {
        let n = l.n;
        let force = self.config.coupling == Coupling::Force;
        // Fractions of the communication step.
        let s_c = (i as f64 + self.theta) / m as f64;
        let s_e = (i + 1) as f64 / m as f64;
        // The input refers to the last collocation time, the previous one to h before it:
        // the collocation time of internal step i is (i + 1)/m of the way between them.
        let s_in = (i + 1) as f64 / m as f64;
        let k = self.steps;
        for j in 0..n {
            let x0 = self.x_prev[j];
            let x1 = self.vals[l.range(Var::WheelX).start + j];
            let u0 = self.inp_prev[j];
            let u1 = self.vals[l.range(Var::Input).start + j];
            let xc = x0 + s_c * (x1 - x0);
            let u = input_at(u0, u1, s_in);
            let irr = self.irr.at(j, xc);
            let (y, e) = self.lateral_inputs(l, j, s_in);
            let w = &mut self.steps_in[j];
            *w = WheelStep {
                x_m: xc,
                x_end_m: x0 + s_e * (x1 - x0),
                lateral_force_n: y,
                contact_offset_m: e,
                ..WheelStep::default()
            };
            if force {
                w.force_n = u;
            } else {
                w.disp_m = u;
                w.irregularity_m = irr;
            }
            self.vals[l.range(Var::Irregularity).start + j] = irr;
        }
        let input = StepInput {
            wheels: &self.steps_in,
            tentative: false,
            prepare_next: false,
        };
        let (dt, t0) = (self.dt_s, self.start_time_s);
        let o = self.track.step(&input).map_err(|e| {
            format!(
                "doStep at t = {} s: the track refused step {k}: {e}",
                k as f64 * dt + t0
            )
        })?;
        let lateral = l.lateral;
        for (j, a) in o.wheels.iter().enumerate() {
            if lateral {
                self.vals[l.range(Var::RailLatDisp).start + j] = a.rail_lat_disp_m;
                self.vals[l.range(Var::RailRoll).start + j] = a.rail_roll_rad;
            }
            self.vals[l.range(Var::ContactForce).start + j] = a.contact_force_n;
            self.vals[l.range(Var::Penetration).start + j] = a.penetration_m;
            self.vals[l.range(Var::RailDisp).start + j] = a.rail_disp_m;
            self.vals[l.range(Var::WFree).start + j] = a.w_free_m;
            self.vals[l.range(Var::RailIrregularity).start + j] = a.rail_irregularity_m;
            self.vals[l.range(Var::RailVel).start + j] = a.rail_vel_m_s;
            self.vals[l.range(Var::RailAcc).start + j] = a.rail_acc_m_s2;
        }
        self.vals[l.range(Var::Compliance)].copy_from_slice(&o.compliance);
        self.steps += 1;
        self.read_probes();
        Ok(())
    }

    /// The state in memory.
    #[must_use]
    pub fn state(&self) -> FmuState {
        FmuState {
            config: self.config.clone(),
            session: self.track.snapshot(),
            vals: self.vals.clone(),
            x_prev: self.x_prev.clone(),
            inp_prev: self.inp_prev.clone(),
            x_set: self.x_set,
            inp_set: self.inp_set,
            steps: self.steps,
            start_time_s: self.start_time_s,
            mode: self.mode,
        }
    }

    /// Back to a state of [`Self::state`] (copied into this model's buffers).
    ///
    /// # Errors
    /// A state of another FMU; nothing changes then.
    pub fn set_state(&mut self, s: &FmuState) -> Result<(), String> {
        if s.config != self.config || s.vals.len() != self.vals.len() {
            return Err("FMU state of another FMU".into());
        }
        self.track
            .restore_snapshot(&s.session)
            .map_err(|e| e.to_string())?;
        self.vals.copy_from_slice(&s.vals);
        self.x_prev.copy_from_slice(&s.x_prev);
        self.inp_prev.copy_from_slice(&s.inp_prev);
        self.x_set = s.x_set;
        self.inp_set = s.inp_set;
        self.steps = s.steps;
        self.start_time_s = s.start_time_s;
        self.mode = s.mode;
        Ok(())
    }

    /// The bytes of state `s` (FMU state serialization).
    ///
    /// # Errors
    /// A state of another FMU, or the encoder failed.
    pub fn state_bytes(&self, s: &FmuState) -> Result<Vec<u8>, String> {
        let mut m = self.clone();
        m.set_state(s)?;
        m.to_bytes()
    }

    /// The model's state as bytes (FMU state serialization).
    ///
    /// # Errors
    /// The encoder failed.
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let saved = Saved {
            session: if self.track.is_started() {
                self.track.checkpoint_bytes()?
            } else {
                Vec::new()
            },
            vals: self.vals.clone(),
            x_prev: self.x_prev.clone(),
            inp_prev: self.inp_prev.clone(),
            x_set: self.x_set,
            inp_set: self.inp_set,
            steps: self.steps,
            start_time_s: self.start_time_s,
            mode: self.mode,
        };
        Ok(crate::codec::seal(
            FMU_STATE_MAGIC,
            FMU_STATE_FORMAT,
            &crate::codec::encode(&saved)?,
        ))
    }

    /// A copy of this model with the state of `bytes` (from [`Self::to_bytes`] of an instance
    /// of the same FMU).
    ///
    /// # Errors
    /// Bytes that do not decode or belong to another FMU or track.
    pub fn from_bytes(&self, bytes: &[u8]) -> Result<Self, String> {
        let payload = crate::codec::unseal("FMU state", FMU_STATE_MAGIC, FMU_STATE_FORMAT, bytes)?;
        let s: Saved = crate::codec::decode(payload)
            .map_err(|e| format!("FMU state: its content does not decode ({e})"))?;
        let n = self.layout.n;
        if s.vals.len() != self.vals.len()
            || s.x_prev.len() != n
            || s.inp_prev.len() != self.inp_prev.len()
        {
            return Err(format!(
                "serialized state of another FMU ({} values; this one has {})",
                s.vals.len(),
                self.vals.len()
            ));
        }
        let mut m = self.clone();
        if s.session.is_empty() {
            m.track.stop();
        } else {
            m.track.restore_bytes(&s.session)?;
            if m.track.step_index() != s.steps {
                return Err("serialized state is inconsistent (step counters differ)".into());
            }
        }
        m.vals = s.vals;
        m.x_prev = s.x_prev;
        m.inp_prev = s.inp_prev;
        m.x_set = s.x_set;
        m.inp_set = s.inp_set;
        m.steps = s.steps;
        m.start_time_s = s.start_time_s;
        m.mode = s.mode;
        Ok(m)
    }
}

/// Axle spacing of the default wheel positions when the scenario's vehicle has another wheel
/// count than the FMU, m: 2.5 m, a typical bogie wheelbase.
pub const DEFAULT_AXLE_SPACING_M: f64 = 2.5;

/// The FMU's default wheel count: the scenario vehicle's wheels on the scenario's track (a
/// one-rail vehicle on a two-rail track counts twice, as its copies on both rails).
#[must_use]
pub fn default_wheel_count(scenario: &Scenario) -> usize {
    let v = crate::scenario::vehicle::builtin::from_params(&scenario.vehicle);
    if scenario.track.rails == 2 && v.wheel_rails.is_empty() {
        2 * v.n_wheels()
    } else {
        v.n_wheels()
    }
}

/// Default static loads and start positions of N wheels.
///
/// - When the scenario's vehicle has N wheels on the scenario's track (a one-rail vehicle on a
///   two-rail track counts as its copies on both rails, wheel `j` on rail `j mod 2`): its
///   static wheel loads and its wheels at their offsets behind `run.start_x_m`.
/// - Otherwise every wheel carries the vehicle's mean static wheel load, and the wheels form
///   axles (one wheel per rail: wheel `j` on axle `j / rails`) `DEFAULT_AXLE_SPACING_M` apart
///   behind `run.start_x_m`.
///
/// In both cases, when the last wheel would be behind the track's start (x < 0), all wheels
/// move forward together until it is at x = 0, so that every default position is on the track.
#[must_use]
pub fn default_wheels(scenario: &Scenario, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v = crate::scenario::vehicle::builtin::from_params(&scenario.vehicle);
    let rails = usize::from(scenario.track.rails.max(1));
    if rails == 2 && v.wheel_rails.is_empty() {
        v = v.on_two_rails();
    }
    let x0 = scenario.run.start_x_m;
    let axles: Vec<f64> = (0..n)
        .map(|j| -DEFAULT_AXLE_SPACING_M * (j / rails) as f64)
        .collect();
    let (loads, offsets) = match v.static_wheel_loads_n() {
        Ok(loads) if loads.len() == n && v.wheel_offsets_m.len() == n => {
            (loads, v.wheel_offsets_m.clone())
        }
        Ok(loads) => {
            let mean = loads.iter().sum::<f64>() / loads.len().max(1) as f64;
            (vec![mean; n], axles)
        }
        Err(_) => (vec![scenario.vehicle.static_wheel_load_n(); n], axles),
    };
    let last = offsets.iter().copied().fold(0.0, f64::min);
    let lead = x0.max(-last);
    (loads, offsets.iter().map(|o| lead + o).collect())
}

/// The importer's logger.
#[derive(Clone, Copy)]
pub(crate) enum Logger {
    /// `fmi3LogMessageCallback`.
    Fmi3(Option<fmi3::LogMessage>, *mut std::ffi::c_void),
    /// `fmi2CallbackLogger` (variadic).
    Fmi2(Option<fmi2::CallbackLogger>, *mut std::ffi::c_void),
}

/// Status codes shared by FMI 2.0 and 3.0 (`fmi2Status`/`fmi3Status`: the first five agree).
pub(crate) mod st {
    use std::ffi::c_int;
    pub const OK: c_int = 0;
    pub const ERROR: c_int = 3;
    pub const FATAL: c_int = 4;
}

/// One FMU instance: the model, the scenario it was built from, and the importer's logger.
pub(crate) struct Instance {
    pub name: String,
    pub logger: Logger,
    pub logging_on: bool,
    pub scenario: Scenario,
    pub model: Model,
    /// The outputs of initialization mode must be recomputed before they are read.
    pub needs_init: bool,
    /// Start time of `fmi2SetupExperiment`, s.
    pub start_time_s: f64,
    /// Set by the first panic of a call: every later call fails with its message.
    pub poison: crate::ffi::Poison,
}

impl Instance {
    /// Reads the FMU's resources and builds the instance.
    pub fn load(
        name: &str,
        resources: &std::path::Path,
        token: Option<&str>,
        fmi_version: u32,
        logger: Logger,
        logging_on: bool,
    ) -> Result<Self, String> {
        let cfg_path = resources.join(CONFIG_FILE);
        let text = std::fs::read_to_string(&cfg_path)
            .map_err(|e| format!("{}: {e} (is the resource path right?)", cfg_path.display()))?;
        let config: Config =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", cfg_path.display()))?;
        if config.fmi_version != fmi_version {
            return Err(format!(
                "this FMU was written for FMI {}, but is instantiated through FMI {fmi_version}",
                config.fmi_version
            ));
        }
        if let Some(t) = token {
            if t != config.token {
                return Err(format!(
                    "instantiation token {t:?} does not match this FMU's {:?} (the model \
                     description and the resources come from different FMUs)",
                    config.token
                ));
            }
        }
        let sc_path = resources.join(SCENARIO_FILE);
        let scenario = Scenario::load(Some(&sc_path), &[])
            .map_err(|e| format!("{}: {e}", sc_path.display()))?;
        let model = Model::new(&scenario, config)?;
        Ok(Self {
            name: name.to_string(),
            logger,
            logging_on,
            scenario,
            model,
            needs_init: true,
            start_time_s: 0.0,
            poison: crate::ffi::Poison::default(),
        })
    }

    /// Reports `message` to the importer (errors always; the rest when logging is on).
    pub fn log(&self, status: std::ffi::c_int, message: &str) {
        if status < st::ERROR && !self.logging_on {
            return;
        }
        let category = if status >= st::ERROR {
            "logStatusError"
        } else {
            "logEvents"
        };
        log_to(self.logger, &self.name, status, category, message);
    }

    /// Refreshes the outputs of initialization mode when something they depend on was set.
    pub fn refresh(&mut self) -> Result<(), String> {
        if self.needs_init && self.model.mode() == Mode::Initialization {
            self.model.initialize()?;
            self.needs_init = false;
        }
        Ok(())
    }
}

/// Calls the logger (no-op without one).
pub(crate) fn log_to(
    logger: Logger,
    instance: &str,
    status: std::ffi::c_int,
    category: &str,
    message: &str,
) {
    use std::ffi::CString;
    let clean = |s: &str| CString::new(s.replace('\0', " ")).unwrap_or_default();
    let cat = clean(category);
    match logger {
        Logger::Fmi3(Some(cb), env) => {
            let msg = clean(message);
            // SAFETY: the importer's callback with its own environment pointer.
            unsafe { cb(env, status, cat.as_ptr(), msg.as_ptr()) };
        }
        Logger::Fmi2(Some(cb), env) => {
            // The message is a printf format: escape its percent signs.
            let msg = clean(&message.replace('%', "%%"));
            let name = clean(instance);
            // SAFETY: the importer's callback with its own environment pointer.
            unsafe { cb(env, name.as_ptr(), status, cat.as_ptr(), msg.as_ptr()) };
        }
        _ => {}
    }
}

/// Runs an entry point of an instance with panics caught; errors are logged and returned as
/// `fmiXError`.
pub(crate) unsafe fn with_instance(
    instance: *mut std::ffi::c_void,
    f: impl FnOnce(&mut Instance) -> Result<std::ffi::c_int, String>,
) -> std::ffi::c_int {
    if instance.is_null() {
        return st::ERROR;
    }
    // SAFETY: a non-null instance comes from this library's instantiate and is not yet freed.
    let inst = unsafe { &mut *instance.cast::<Instance>() };
    let mut poison = std::mem::take(&mut inst.poison);
    let r = poison.guard(|| f(inst));
    inst.poison = poison;
    match r {
        Ok(Ok(s)) => s,
        Ok(Err(msg)) => {
            inst.log(st::ERROR, &msg);
            st::ERROR
        }
        Err(msg) => {
            inst.log(st::FATAL, &msg);
            st::FATAL
        }
    }
}

/// `n` elements at `p` (an empty slice for `n = 0`).
pub(crate) unsafe fn slice_in<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], String> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(format!("{what}: null pointer for {n} elements"));
    }
    // SAFETY: the importer passes `n` readable elements (the standard's contract).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// `n` writable elements at `p`.
pub(crate) unsafe fn slice_out<'a, T>(
    p: *mut T,
    n: usize,
    what: &str,
) -> Result<&'a mut [T], String> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(format!("{what}: null pointer for {n} elements"));
    }
    // SAFETY: the importer passes `n` writable elements (the standard's contract).
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// A NUL-terminated string argument.
pub(crate) unsafe fn c_str<'a>(p: *const std::ffi::c_char, what: &str) -> Result<&'a str, String> {
    if p.is_null() {
        return Err(format!("{what}: null pointer"));
    }
    // SAFETY: a NUL-terminated string (the standard's contract).
    unsafe { std::ffi::CStr::from_ptr(p) }
        .to_str()
        .map_err(|e| format!("{what}: not UTF-8: {e}"))
}

// FMU states (shared by fmi2 and fmi3): a boxed [`FmuState`].

type Raw = *mut std::ffi::c_void;

pub(crate) unsafe fn get_state(instance: Raw, state: *mut Raw) -> std::ffi::c_int {
    unsafe {
        with_instance(instance, |i| {
            if state.is_null() {
                return Err("FMUState: null pointer".into());
            }
            // SAFETY: checked non-null; a non-null `*state` came from this library.
            let slot = &mut *state;
            if slot.is_null() {
                *slot = Box::into_raw(Box::new(i.model.state())).cast();
            } else {
                // Reuse the buffers of the state given back.
                let s = &mut *slot.cast::<FmuState>();
                if s.config == i.model.config {
                    let m = &i.model;
                    s.session = m.track.snapshot();
                    s.vals.clone_from(&m.vals);
                    s.x_prev.clone_from(&m.x_prev);
                    s.inp_prev.clone_from(&m.inp_prev);
                    (s.x_set, s.inp_set, s.steps) = (m.x_set, m.inp_set, m.steps);
                    (s.start_time_s, s.mode) = (m.start_time_s, m.mode);
                } else {
                    *s = i.model.state();
                }
            }
            Ok(st::OK)
        })
    }
}

pub(crate) unsafe fn set_state(instance: Raw, state: Raw) -> std::ffi::c_int {
    unsafe {
        with_instance(instance, |i| {
            if state.is_null() {
                return Err("FMUState: null pointer".into());
            }
            // SAFETY: a state from get_state/deserialize_state of this library.
            let s = &*state.cast::<FmuState>();
            i.model.set_state(s)?;
            i.needs_init = false;
            Ok(st::OK)
        })
    }
}

pub(crate) unsafe fn free_state(instance: Raw, state: *mut Raw) -> std::ffi::c_int {
    unsafe {
        with_instance(instance, |_| {
            if !state.is_null() && !(*state).is_null() {
                // SAFETY: from get_state/deserialize_state, freed once.
                drop(Box::from_raw((*state).cast::<FmuState>()));
                *state = std::ptr::null_mut();
            }
            Ok(st::OK)
        })
    }
}

pub(crate) unsafe fn state_size(instance: Raw, state: Raw, size: *mut usize) -> std::ffi::c_int {
    unsafe {
        with_instance(instance, |i| {
            if state.is_null() || size.is_null() {
                return Err("SerializedFMUStateSize: null pointer".into());
            }
            *size = i.model.state_bytes(&*state.cast::<FmuState>())?.len();
            Ok(st::OK)
        })
    }
}

pub(crate) unsafe fn serialize_state(
    instance: Raw,
    state: Raw,
    bytes: *mut u8,
    size: usize,
) -> std::ffi::c_int {
    unsafe {
        with_instance(instance, |i| {
            if state.is_null() {
                return Err("SerializeFMUState: null state".into());
            }
            let b = i.model.state_bytes(&*state.cast::<FmuState>())?;
            if b.len() != size {
                return Err(format!(
                    "SerializeFMUState: size = {size}; the state has {} bytes (ask \
                     SerializedFMUStateSize)",
                    b.len()
                ));
            }
            slice_out(bytes, size, "serializedState")?.copy_from_slice(&b);
            Ok(st::OK)
        })
    }
}

pub(crate) unsafe fn deserialize_state(
    instance: Raw,
    bytes: *const u8,
    size: usize,
    state: *mut Raw,
) -> std::ffi::c_int {
    unsafe {
        with_instance(instance, |i| {
            if state.is_null() {
                return Err("DeserializeFMUState: null FMUState pointer".into());
            }
            let b = slice_in(bytes, size, "serializedState")?;
            let m = i
                .model
                .from_bytes(b)
                .map_err(|e| format!("DeserializeFMUState: {e}"))?;
            if !(*state).is_null() {
                drop(Box::from_raw((*state).cast::<FmuState>()));
            }
            *state = Box::into_raw(Box::new(m.state())).cast();
            Ok(st::OK)
        })
    }
}
