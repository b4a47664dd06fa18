//! The track as a linear time-invariant system, its state, and the contact-ready step.
//!
//! # The step (`docs/ARCHITECTURE.md`, "The compliance method")
//! With `K̂ = L Lᵀ` factorized once, one step with wheels at `x_j` (collocation time) is
//!
//! ```text
//! z   = L⁻¹ r̂                        r̂: integrator history terms (no contact force)
//! y_j = L⁻¹ N(x_j)                   forward sweep from the first non-zero of N(x_j)
//! w_free_j = y_j · z                 rail displacement under wheel j without contact forces
//! H_ij     = y_i · y_j               rail compliance: w = w_free + H Q
//! u_c = L⁻ᵀ (z + Σ_j y_j Q_j)        once the contact forces Q are known
//! ```
//!
//! so the rail displacement under every wheel is affine in the contact forces and the nonlinear
//! contact law can be solved exactly in `m` unknowns. The step never allocates.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::integrate::{Integrator, StepCoefficients};
use crate::linalg::banded::BandCholesky;
use crate::linalg::matrix::{BandMatrix, NotPositiveDefinite};

use crate::linalg::kernels::{FlushDenormals, Kernels};
use crate::linalg::stretched::StretchedPairs;
use crate::scenario::model::Track;
use crate::track::fem::{assemble, DofMap, RailPoint, TrackMatrices};

/// Errors of the track solver.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrackError {
    /// A wheel or load position lies outside the modelled rail.
    #[error("position x = {x_m} m is outside the track [0, {length_m}] m")]
    OffTrack {
        /// The offending position, m.
        x_m: f64,
        /// Modelled track length, m.
        length_m: f64,
    },
    /// More wheels than the stepper was built for.
    #[error("{got} wheels, but the solver was built for at most {max}")]
    TooManyWheels {
        /// Requested wheel count.
        got: usize,
        /// Capacity.
        max: usize,
    },
    /// [`TrackStepper::begin_continuing`] without a preceding [`TrackStepper::finish`].
    #[error("no step to continue from: use begin() with the state")]
    NotContinuing,
    /// A state vector of the wrong size (e.g. a checkpoint of another track).
    #[error("state of {got} DOFs, but the track has {expected}")]
    StateSize {
        /// DOFs of the state.
        got: usize,
        /// DOFs of the track.
        expected: usize,
    },
    /// A matrix of a frequency-domain or static analysis is singular.
    #[error("singular matrix: {what}")]
    Singular {
        /// Which matrix, and where.
        what: String,
    },
    /// The rail profile of the scenario cannot be read.
    #[error("rail profile: {0}")]
    Profile(String),
    /// A wheel on a rail the track does not have.
    #[error("wheel {wheel} on rail {rail}: the track has {rails} rail(s) (indices 0..{rails})")]
    Rail {
        /// The wheel.
        wheel: usize,
        /// Its rail index.
        rail: u8,
        /// Rails of the track.
        rails: usize,
    },
    /// The moving window cannot hold the wheels with their margins.
    #[error(
        "track.window_m = {window_m} m cannot hold wheels spread over {span_m} m with {margin_m} m \
         of track before the first and behind the last (needs ≥ {needed_m} m)"
    )]
    WindowTooShort {
        /// The window, m.
        window_m: f64,
        /// Distance between the first and the last wheel, m.
        span_m: f64,
        /// The margin kept on each side, m.
        margin_m: f64,
        /// The window needed, m.
        needed_m: f64,
    },
    /// The (effective) stiffness matrix could not be factorized.
    #[error("factorization failed: {0}")]
    Factorization(#[from] NotPositiveDefinite),
    /// A capability the track model does not have yet.
    #[error("{what}")]
    Unsupported {
        /// What, and what to do instead.
        what: String,
    },
    /// A lateral quantity asked of the vertical track.
    #[error("{what}: that needs track.model = \"3d\" (the track is vertical)")]
    NeedsThreeD {
        /// What asked for it.
        what: String,
    },
}

/// The assembled track (matrices built once) with its geometry.
#[derive(Debug, Clone)]
pub struct TrackSystem {
    /// The parameters it was built from.
    pub params: Track,
    /// Assembled matrices and the DOF map.
    pub matrices: TrackMatrices,
    /// The hanging sleepers' unilateral ballast supports (not in the matrices).
    pub hanging: Vec<HangingSupport>,
    /// The constant loads of the settled sleepers (`track.settlement_m`): DOF and load, N,
    /// downward positive ([`crate::scenario::model::Support::settlement_load_n`]).
    pub settlement_loads: Vec<(usize, f64)>,
    /// The ballast damping taken out of the damping matrix for the sleepers of
    /// [`SupportKind::Rest`]: DOF and damping, N·s/m (the step's product of the mass and
    /// damping matrices keeps the track's period and takes these off afterwards).
    pub rest_damping: Vec<(usize, f64)>,
}

/// The ballast under a hanging sleeper: a spring–damper that acts only while the sleeper has
/// moved down by more than the gap (`track.zones[].ballast_gap_m`); or the lift-off support of
/// a settled sleeper (`track.settlement_m`), which acts once the sleeper has risen above `g`.
/// Its force `Q ≥ 0` pushes the sleeper up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HangingSupport {
    /// Sleeper index.
    pub sleeper: usize,
    /// The sleeper's DOF.
    pub dof: usize,
    /// Ballast stiffness, N/m.
    pub stiffness_n_m: f64,
    /// Ballast damping, N·s/m.
    pub damping_ns_m: f64,
    /// Gap, m (a settled sleeper: the position `g` below which it has lifted off).
    pub gap_m: f64,
    /// Which support it is.
    pub kind: SupportKind,
}

/// The kinds of [`HangingSupport`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SupportKind {
    /// A hanging sleeper's ballast (`track.zones[].ballast_gap_m`):
    /// [`crate::contact::ContactLaw::Support`].
    Gap,
    /// A settled sleeper resting on its ballast at rest, its spring–damper in the matrices:
    /// the lift-off support [`crate::contact::ContactLaw::LiftOff`].
    LiftOff,
    /// A settled sleeper hanging at rest, its ballast outside the matrices:
    /// [`crate::contact::ContactLaw::Rest`].
    Rest,
}

impl HangingSupport {
    /// The contact law of this support in a step whose collocation velocity is
    /// `v = rate z − offset` (static: `rate = offset = 0`).
    #[must_use]
    pub fn law(&self, rate_per_s: f64, offset_m_s: f64) -> crate::contact::ContactLaw {
        let (k, c, g) = (self.stiffness_n_m, self.damping_ns_m, self.gap_m);
        match self.kind {
            SupportKind::LiftOff => {
                return crate::contact::ContactLaw::LiftOff {
                    stiffness_n_m: k,
                    damping_ns_m: c,
                    gap_m: g,
                    rate_per_s,
                    offset_m_s,
                }
            }
            SupportKind::Rest => {
                return crate::contact::ContactLaw::Rest {
                    stiffness_n_m: k,
                    damping_ns_m: c,
                    gap_m: g,
                    rate_per_s,
                    offset_m_s,
                }
            }
            SupportKind::Gap => {}
        }
        crate::contact::ContactLaw::Support {
            stiffness_n_m: self.stiffness_n_m,
            damping_ns_m: self.damping_ns_m,
            gap_m: self.gap_m,
            rate_per_s,
            offset_m_s,
        }
    }

    /// The load point of the support force: −1 on the sleeper DOF (it pushes up).
    #[must_use]
    pub fn point(&self) -> RailPoint {
        RailPoint {
            dofs: [self.dof; 4],
            weights: [-1.0, 0.0, 0.0, 0.0],
        }
    }
}

/// Displacement, velocity and acceleration of every track DOF (m, rad; per s; per s²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackState {
    /// Displacements `u` (m for `w` and sleepers, rad for `θ`).
    pub u: Vec<f64>,
    /// Velocities `u̇`.
    pub v: Vec<f64>,
    /// Accelerations `ü` (generalized-α in the Arnold–Brüls form: its auxiliary acceleration).
    pub a: Vec<f64>,
    /// Generalized-α in the Arnold–Brüls form: the accelerations that satisfy the equation of
    /// motion in this state ([`crate::integrate::StepCoefficients::end_acceleration`]); empty
    /// for the other schemes and for a state at rest, where they are [`Self::a`]. See
    /// [`Self::acceleration`].
    #[serde(default)]
    pub acc: Vec<f64>,
    /// Positions of the point loads applied in the step that produced this state (the static
    /// loads of a static state), m; with [`Self::load_n`] the history term `F₀` of HHT-α.
    #[serde(default)]
    pub load_x_m: Vec<f64>,
    /// The point loads, N (downward positive).
    #[serde(default)]
    pub load_n: Vec<f64>,
    /// Forces of the hanging sleepers' supports in that step, N (upward on the sleepers; one
    /// per [`TrackSystem::hanging`]).
    #[serde(default)]
    pub support_n: Vec<f64>,
    /// First sleeper of the modelled stretch on the line when the track is a moving window
    /// (`TrackSystem::params.origin_sleepers` of the system this state belongs to; 0 otherwise).
    #[serde(default)]
    pub origin_sleepers: usize,
}

impl TrackState {
    /// The state at rest in the reference configuration.
    #[must_use]
    pub fn zeros(n: usize) -> Self {
        Self {
            u: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            acc: Vec::new(),
            load_x_m: Vec::new(),
            load_n: Vec::new(),
            support_n: Vec::new(),
            origin_sleepers: 0,
        }
    }

    /// The accelerations of this state: [`Self::acc`] where the scheme keeps them apart from
    /// its auxiliary ones, else [`Self::a`].
    #[must_use]
    pub fn acceleration(&self) -> &[f64] {
        if self.acc.is_empty() {
            &self.a
        } else {
            &self.acc
        }
    }
}

impl TrackSystem {
    /// Assembles the track.
    #[must_use]
    pub fn new(params: &Track) -> Self {
        let matrices = assemble(params);
        let sleepers = matrices.dofs.sleeper.len();
        let hanging = (0..sleepers)
            .filter_map(|i| {
                let s = params.support(i);
                let lift_off = s.lift_off_gap_m();
                (s.is_unilateral() || lift_off.is_some()).then_some(HangingSupport {
                    sleeper: i,
                    dof: matrices.dofs.sleeper[i],
                    stiffness_n_m: s.ballast_stiffness_n_m,
                    damping_ns_m: s.ballast_damping_ns_m,
                    gap_m: lift_off.unwrap_or_else(|| s.unilateral_gap_m()),
                    kind: if lift_off.is_some() {
                        SupportKind::LiftOff
                    } else {
                        SupportKind::Gap
                    },
                })
            })
            .collect();
        let settlement_loads = (0..sleepers)
            .filter_map(|i| {
                let f = params.support(i).settlement_load_n();
                (f != 0.0).then_some((matrices.dofs.sleeper[i], f))
            })
            .collect();
        let mut system = Self {
            params: params.clone(),
            matrices,
            hanging,
            settlement_loads,
            rest_damping: Vec::new(),
        };
        system.rest_forms();
        system
    }

    /// Every settled sleeper that hangs with the track at rest takes the form whose support is
    /// open at rest ([`SupportKind::Rest`]: its ballast out of the matrices, the constant load
    /// `W` instead of `k_b s`), so that a run on a settled track solves only the supports that
    /// change during a passage. Both forms give the same ballast law.
    fn rest_forms(&mut self) {
        if !self.hanging.iter().any(|h| h.kind == SupportKind::LiftOff) {
            return;
        }
        let Ok((_, forces)) = self.static_solution(&[]) else {
            return;
        };
        for (h, &f) in self.hanging.iter_mut().zip(&forces) {
            if h.kind != SupportKind::LiftOff || f <= 0.0 {
                continue;
            }
            h.kind = SupportKind::Rest;
            let m = &mut self.matrices;
            m.stiffness.add(h.dof, h.dof, -h.stiffness_n_m);
            m.damping.add(h.dof, h.dof, -h.damping_ns_m);
            self.rest_damping.push((h.dof, h.damping_ns_m));
            let sup = self.params.support(h.sleeper);
            if let Some(load) = self.settlement_loads.iter_mut().find(|l| l.0 == h.dof) {
                load.1 = sup.preload_n;
            }
        }
    }

    /// DOF numbering.
    #[must_use]
    pub fn dofs(&self) -> &DofMap {
        &self.matrices.dofs
    }

    /// Number of DOFs.
    #[must_use]
    pub fn n_dof(&self) -> usize {
        self.matrices.dofs.n_dof
    }

    /// Modelled rail length, m.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.matrices.dofs.length_m()
    }

    /// The element and shape functions at `x`.
    ///
    /// # Errors
    /// [`TrackError::OffTrack`] outside `[0, length]`.
    pub fn locate(&self, x_m: f64) -> Result<RailPoint, TrackError> {
        self.matrices.dofs.locate(x_m).ok_or(TrackError::OffTrack {
            x_m,
            length_m: self.length_m(),
        })
    }

    /// The effective stiffness `K̂ = K + c_M M + c_C C` of an implicit step.
    #[must_use]
    pub fn effective_stiffness(&self, c: &StepCoefficients) -> BandMatrix {
        let m = &self.matrices;
        BandMatrix::combine(
            1.0,
            &m.stiffness,
            1.0,
            &BandMatrix::combine(c.k_mass, &m.mass, c.k_damp, &m.damping),
        )
    }

    /// Static displacements `K⁻¹ Σ N(x_j) P_j` under point loads `(x_j, P_j)` (m, N), downward
    /// positive.
    ///
    /// # Errors
    /// A load off the track, or a singular stiffness.
    pub fn static_displacement(&self, loads: &[(f64, f64)]) -> Result<Vec<f64>, TrackError> {
        Ok(self.static_solution(loads)?.0)
    }

    /// Static displacements and the forces of the hanging sleepers' supports (N, one per entry
    /// of [`Self::hanging`]). The supports are solved exactly by an active set: a support is
    /// active (its spring `k (z − g)` acts) exactly where the solution has `z > g`; starting from
    /// all active, the set is corrected and the linear problem solved again until it is
    /// consistent.
    ///
    /// # Errors
    /// A load off the track, a singular stiffness, or an active set that does not settle.
    pub fn static_solution(
        &self,
        loads: &[(f64, f64)],
    ) -> Result<(Vec<f64>, Vec<f64>), TrackError> {
        let mut rhs = vec![0.0; self.n_dof()];
        for &(d, f) in &self.settlement_loads {
            rhs[d] += f;
        }
        for &(x, p) in loads {
            let pt = self.locate(x)?;
            for (&d, &n) in pt.dofs.iter().zip(&pt.weights) {
                rhs[d] += n * p;
            }
        }
        if self.hanging.is_empty() {
            let f = BandCholesky::factor(&self.matrices.stiffness)?;
            f.solve(&mut rhs);
            return Ok((rhs, Vec::new()));
        }
        let h = self.hanging.len();
        // Start from every hanging sleeper on its ballast and every settled one resting.
        let mut active: Vec<bool> = self
            .hanging
            .iter()
            .map(|s| s.kind != SupportKind::LiftOff)
            .collect();
        for _ in 0..4 * h + 10 {
            let mut k = self.matrices.stiffness.clone();
            let mut r = rhs.clone();
            for (s, &on) in self.hanging.iter().zip(&active) {
                // A support k (z − g) upward, a lift-off support k (g − z) upward: ±k on the
                // diagonal and ±k g on the right.
                let lift_off = s.kind == SupportKind::LiftOff;
                let sign = if lift_off { -1.0 } else { 1.0 };
                if on {
                    k.add(s.dof, s.dof, sign * s.stiffness_n_m);
                    r[s.dof] += sign * s.stiffness_n_m * s.gap_m;
                }
            }
            BandCholesky::factor(&k)?.solve(&mut r);
            let mut changed = false;
            for (s, on) in self.hanging.iter().zip(active.iter_mut()) {
                let want = if s.kind == SupportKind::LiftOff {
                    r[s.dof] < s.gap_m
                } else {
                    r[s.dof] > s.gap_m
                };
                if want != *on {
                    *on = want;
                    changed = true;
                }
            }
            if !changed {
                let forces = self
                    .hanging
                    .iter()
                    .zip(&active)
                    .map(|(s, &on)| match (on, s.kind == SupportKind::LiftOff) {
                        (false, _) => 0.0,
                        (true, false) => s.stiffness_n_m * (r[s.dof] - s.gap_m),
                        (true, true) => s.stiffness_n_m * (s.gap_m - r[s.dof]),
                    })
                    .collect();
                return Ok((r, forces));
            }
        }
        Err(TrackError::Singular {
            what: "the active set of the hanging sleepers did not settle".into(),
        })
    }

    /// The static equilibrium state under point loads (zero velocity and acceleration).
    ///
    /// # Errors
    /// As [`Self::static_displacement`].
    pub fn static_state(&self, loads: &[(f64, f64)]) -> Result<TrackState, TrackError> {
        let mut s = TrackState::zeros(self.n_dof());
        let (u, support) = self.static_solution(loads)?;
        s.u = u;
        s.load_x_m = loads.iter().map(|l| l.0).collect();
        s.load_n = loads.iter().map(|l| l.1).collect();
        s.support_n = support;
        Ok(s)
    }
}

use super::points::PointSolves;
pub use super::points::COMPLIANCE_TAIL_TOL;

/// One factorized effective stiffness with the scratch for stepping up to `max_wheels` wheels.
#[derive(Debug, Clone)]
pub struct TrackStepper {
    coeffs: StepCoefficients,
    factor: BandCholesky,
    kernels: Kernels,
    mass_damping: StretchedPairs,
    max_wheels: usize,
    // scratch, sized once
    p: Vec<f64>,
    q: Vec<f64>,
    /// `p`, `q` hold the history of the state the last `finish` wrote.
    continuing: bool,
    z: Vec<f64>,
    uc: Vec<f64>,
    /// The load points' solves, free displacements and compliance.
    solves: PointSolves,
    points: Vec<RailPoint>,
    /// Load points of the hanging sleepers' supports, after the wheels in `points`.
    supports: Vec<RailPoint>,
    /// The settled sleepers' constant loads as the step's right-hand side takes them (N, with
    /// HHT-α's `1 − κ`).
    constant_loads: Vec<(usize, f64)>,
    /// [`TrackSystem::rest_damping`]: taken off the periodic product.
    rest_damping: Vec<(usize, f64)>,
    x_m: Vec<f64>,
    n_wheels: usize,
}

impl TrackStepper {
    /// Factorizes `K̂ = K + c_M M + c_C C` for the integrator and Δt.
    ///
    /// # Errors
    /// [`TrackError::Factorization`] if `K̂` is not positive definite.
    pub fn new(
        system: &TrackSystem,
        integrator: &dyn Integrator,
        dt_s: f64,
        max_wheels: usize,
    ) -> Result<Self, TrackError> {
        Self::with_coefficients(system, integrator.coefficients(dt_s), max_wheels)
    }

    /// As [`Self::new`], with the integrator's constants for the step already computed.
    ///
    /// # Errors
    /// A singular effective stiffness.
    pub fn with_coefficients(
        system: &TrackSystem,
        coeffs: StepCoefficients,
        max_wheels: usize,
    ) -> Result<Self, TrackError> {
        let m = &system.matrices;
        let factor = BandCholesky::factor(&system.effective_stiffness(&coeffs))?;
        let n = system.n_dof();
        let supports: Vec<RailPoint> = system.hanging.iter().map(HangingSupport::point).collect();
        let cap = max_wheels + supports.len();
        Ok(Self {
            coeffs,
            factor,
            kernels: Kernels::detect(),
            mass_damping: {
                // The damping with the rest sleepers' ballast dampers back in: periodic.
                let mut c = m.damping.clone();
                for &(d, v) in &system.rest_damping {
                    c.add(d, d, v);
                }
                StretchedPairs::new(&m.mass, &c, m.dofs.bay_dofs(), m.dofs.deck_bay_dofs())
            },
            rest_damping: system.rest_damping.clone(),
            max_wheels,
            p: vec![0.0; n],
            q: vec![0.0; n],
            continuing: false,
            z: vec![0.0; n],
            uc: vec![0.0; n],
            solves: {
                let mut s = PointSolves::new(n, cap);
                s.set_fixed(supports.len());
                s
            },
            points: Vec::with_capacity(cap),
            supports,
            constant_loads: system
                .settlement_loads
                .iter()
                .map(|&(d, f)| (d, (1.0 - coeffs.hht_kappa) * f))
                .collect(),
            x_m: Vec::with_capacity(max_wheels),
            n_wheels: 0,
        })
    }

    /// The integrator constants in use.
    #[must_use]
    pub fn coefficients(&self) -> &StepCoefficients {
        &self.coeffs
    }

    /// Adds `v` (m/N) to the compliance between wheels `i` and `j` of the last `begin` (the
    /// rail elements' own response, which the nodal system does not see:
    /// [`crate::track::fem::RailBubble`]).
    pub(crate) fn add_compliance(&mut self, i: usize, j: usize, v: f64) {
        if i < self.n_wheels && j < self.n_wheels {
            self.solves.add_compliance(i, j, v);
        }
    }

    /// Wheel capacity.
    #[must_use]
    pub fn max_wheels(&self) -> usize {
        self.max_wheels
    }

    /// Number of hanging-sleeper supports: they follow the wheels in [`Self::w_free`],
    /// [`Self::compliance`] and the forces of [`Self::finish`].
    #[must_use]
    pub fn n_supports(&self) -> usize {
        self.supports.len()
    }

    /// Points of the last `begin`: wheels, then supports.
    #[must_use]
    pub fn n_points(&self) -> usize {
        self.n_wheels + self.supports.len()
    }

    /// First half of a step from `state`: the contact-free solution and the compliance for
    /// wheels at `wheel_x_m` (positions at the collocation time). Afterwards [`Self::w_free`]
    /// and [`Self::compliance`] describe `w = w_free + H Q` under the wheels.
    ///
    /// # Errors
    /// Too many wheels, or a wheel off the track; call `begin` again before `finish`.
    pub fn begin(
        &mut self,
        system: &TrackSystem,
        state: &TrackState,
        wheel_x_m: &[f64],
    ) -> Result<(), TrackError> {
        self.locate_wheels(system, wheel_x_m)?;
        let _ftz = FlushDenormals::new();
        self.kernels.history(
            &self.coeffs,
            [&state.u, &state.v, &state.a],
            &mut self.p,
            &mut self.q,
        );
        self.continuing = false;
        let kappa = self.coeffs.hht_kappa;
        if kappa != 0.0 {
            // HHT-α: the previous step's loads enter as −κ F₀ (u_c gets + κ u₀ in `finish`).
            self.mass_damping_product();
            self.add_constant_loads();
            for (&x, &f) in state.load_x_m.iter().zip(&state.load_n) {
                let pt = system.locate(x)?;
                for (&d, &w) in pt.dofs.iter().zip(&pt.weights) {
                    self.z[d] -= kappa * w * f;
                }
            }
            for (pt, &f) in self.supports.iter().zip(&state.support_n) {
                self.z[pt.dofs[0]] -= kappa * pt.weights[0] * f;
            }
            self.begin_from_rhs();
            for (w, pt) in self.solves.free_mut().iter_mut().zip(&self.points) {
                *w += kappa * pt.interpolate(&state.u);
            }
            return Ok(());
        }
        self.begin_common();
        Ok(())
    }

    /// As [`Self::begin`] from the state the last [`Self::finish`] wrote (its history terms
    /// were computed there, so the state is not read again).
    ///
    /// # Errors
    /// As [`Self::begin`], and [`TrackError::NotContinuing`] if no `finish` came since the last
    /// `begin` from an explicit state.
    pub fn begin_continuing(
        &mut self,
        system: &TrackSystem,
        wheel_x_m: &[f64],
    ) -> Result<(), TrackError> {
        // HHT-α needs the state itself (its κ u₀ term): always `begin` from it.
        if !self.continuing || self.coeffs.hht_kappa != 0.0 {
            return Err(TrackError::NotContinuing);
        }
        self.locate_wheels(system, wheel_x_m)?;
        let _ftz = FlushDenormals::new();
        self.begin_common();
        Ok(())
    }

    /// Forgets the history terms of the last `finish` (the next step must start with
    /// [`Self::begin`] from an explicit state).
    pub fn invalidate(&mut self) {
        self.continuing = false;
    }

    fn locate_wheels(&mut self, system: &TrackSystem, wheel_x_m: &[f64]) -> Result<(), TrackError> {
        let m = wheel_x_m.len();
        if m > self.max_wheels {
            return Err(TrackError::TooManyWheels {
                got: m,
                max: self.max_wheels,
            });
        }
        self.points.clear();
        self.x_m.clear();
        for &x in wheel_x_m {
            let pt = system.locate(x)?;
            self.points.push(pt);
            self.x_m.push(x);
        }
        self.points.extend_from_slice(&self.supports);
        self.n_wheels = m;
        Ok(())
    }

    /// Everything of `begin` after the history terms are in `p`, `q`.
    fn begin_common(&mut self) {
        self.mass_damping_product();
        self.add_constant_loads();
        self.begin_from_rhs();
    }

    /// `z = M p + C q`.
    fn mass_damping_product(&mut self) {
        self.mass_damping
            .mul2(&self.kernels, &self.p, &self.q, &mut self.z);
        for &(d, c) in &self.rest_damping {
            self.z[d] -= c * self.q[d];
        }
    }

    /// The settled sleepers' constant loads into the right-hand side `z`.
    fn add_constant_loads(&mut self) {
        for &(d, f) in &self.constant_loads {
            self.z[d] += f;
        }
    }

    /// Everything of `begin` after the right-hand side is in `z`.
    fn begin_from_rhs(&mut self) {
        self.factor.forward(&mut self.z);
        self.solves
            .solve(&self.factor, &self.kernels, &self.z, &self.points);
    }

    /// Displacement along each load point without point forces (after [`Self::begin`]): the
    /// rail under each wheel (m), then minus the displacement of each hanging sleeper (its
    /// support pushes up).
    #[must_use]
    pub fn w_free(&self) -> &[f64] {
        self.solves.free()
    }

    /// Compliance `H` between the load points (wheels, then supports), row-major
    /// `n_points × n_points`, m/N (after [`Self::begin`]).
    #[must_use]
    pub fn compliance(&self) -> &[f64] {
        self.solves.compliance()
    }

    /// A whole step under prescribed point loads (moving loads: no contact, no compliance):
    /// `K̂ u_c = r̂ + Σ_j N(x_j) P_j` with the loads `p_n` (N, downward positive) at `x_m` (their
    /// collocation positions; a load off the track does nothing), one forward and one backward
    /// sweep; writes the state at `t + Δt` into `next`. Reuses the history terms of the last
    /// step when `state` is the one it wrote (as [`Self::begin_continuing`]).
    pub fn step_loads(
        &mut self,
        system: &TrackSystem,
        state: &TrackState,
        x_m: &[f64],
        p_n: &[f64],
        next: &mut TrackState,
    ) {
        let _ftz = FlushDenormals::new();
        let kappa = self.coeffs.hht_kappa;
        if !self.continuing || kappa != 0.0 {
            self.kernels.history(
                &self.coeffs,
                [&state.u, &state.v, &state.a],
                &mut self.p,
                &mut self.q,
            );
        }
        self.mass_damping_product();
        self.add_constant_loads();
        if kappa != 0.0 {
            for (&x, &f) in state.load_x_m.iter().zip(&state.load_n) {
                if let Ok(pt) = system.locate(x) {
                    for (&d, &w) in pt.dofs.iter().zip(&pt.weights) {
                        self.z[d] -= kappa * w * f;
                    }
                }
            }
        }
        next.load_x_m.clear();
        next.load_n.clear();
        for (&x, &f) in x_m.iter().zip(p_n) {
            if let Ok(pt) = system.locate(x) {
                for (&d, &w) in pt.dofs.iter().zip(&pt.weights) {
                    self.z[d] += w * f;
                }
                next.load_x_m.push(x);
                next.load_n.push(f);
            }
        }
        let uc = &mut self.uc;
        uc.copy_from_slice(&self.z);
        self.factor.forward(uc);
        self.factor.backward(uc);
        next.support_n.clear();
        next.support_n.resize(self.supports.len(), 0.0);
        self.complete(state, next);
    }

    /// Second half of a step: applies the point forces `q_n` (N, compressive positive: one per
    /// wheel of the last [`Self::begin`], then one per hanging-sleeper support; missing ones
    /// are zero) and writes the state at `t + Δt` into `next`.
    pub fn finish(&mut self, state: &TrackState, q_n: &[f64], next: &mut TrackState) {
        let _ftz = FlushDenormals::new();
        let uc = &mut self.uc;
        self.solves.collocation_rhs(&self.z, q_n, uc);
        self.factor.backward(uc);
        next.load_x_m.clear();
        next.load_x_m.extend_from_slice(&self.x_m[..self.n_wheels]);
        next.load_n.clear();
        next.load_n
            .extend_from_slice(&q_n[..self.n_wheels.min(q_n.len())]);
        next.support_n.clear();
        for k in 0..self.supports.len() {
            next.support_n
                .push(q_n.get(self.n_wheels + k).copied().unwrap_or(0.0));
        }
        self.complete(state, next);
    }

    /// The end of every step: the collocation displacement in `uc` (plus `κ u₀` for HHT-α)
    /// gives the state at `t + Δt` in `next` and the history terms of the next step.
    fn complete(&mut self, state: &TrackState, next: &mut TrackState) {
        let kappa = self.coeffs.hht_kappa;
        if kappa != 0.0 {
            for (u, &u0) in self.uc.iter_mut().zip(&state.u) {
                *u += kappa * u0;
            }
        }
        self.kernels.update(
            &self.coeffs,
            [&state.u, &state.v, &state.a],
            &self.uc,
            [&mut next.u, &mut next.v, &mut next.a],
            [&mut self.p, &mut self.q],
        );
        self.coeffs
            .end_accelerations(&next.a, &state.a, state.acceleration(), &mut next.acc);
        self.continuing = true;
    }
}
