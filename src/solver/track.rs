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

use super::banded::{BandCholesky, BandMatrix, NotPositiveDefinite};
use super::integrator::{Integrator, StepCoefficients};
use super::kernels::{FlushDenormals, Kernels, PairedBands};
use crate::fem::{assemble, DofMap, RailPoint, TrackMatrices};
use crate::model::Track;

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
    /// The (effective) stiffness matrix could not be factorized.
    #[error("factorization failed: {0}")]
    Factorization(#[from] NotPositiveDefinite),
}

/// The assembled track (matrices built once) with its geometry.
#[derive(Debug, Clone)]
pub struct TrackSystem {
    /// The parameters it was built from.
    pub params: Track,
    /// Assembled matrices and the DOF map.
    pub matrices: TrackMatrices,
}

/// Displacement, velocity and acceleration of every track DOF (m, rad; per s; per s²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackState {
    /// Displacements `u` (m for `w` and sleepers, rad for `θ`).
    pub u: Vec<f64>,
    /// Velocities `u̇`.
    pub v: Vec<f64>,
    /// Accelerations `ü`.
    pub a: Vec<f64>,
    /// Positions of the point loads applied in the step that produced this state (the static
    /// loads of a static state), m; with [`Self::load_n`] the history term `F₀` of HHT-α.
    #[serde(default)]
    pub load_x_m: Vec<f64>,
    /// The point loads, N (downward positive).
    #[serde(default)]
    pub load_n: Vec<f64>,
}

impl TrackState {
    /// The state at rest in the reference configuration.
    #[must_use]
    pub fn zeros(n: usize) -> Self {
        Self {
            u: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            load_x_m: Vec::new(),
            load_n: Vec::new(),
        }
    }
}

impl TrackSystem {
    /// Assembles the track.
    #[must_use]
    pub fn new(params: &Track) -> Self {
        Self {
            params: params.clone(),
            matrices: assemble(params),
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
        let mut r = vec![0.0; self.n_dof()];
        for &(x, p) in loads {
            let pt = self.locate(x)?;
            for (&d, &n) in pt.dofs.iter().zip(&pt.weights) {
                r[d] += n * p;
            }
        }
        let f = BandCholesky::factor(&self.matrices.stiffness)?;
        f.solve(&mut r);
        Ok(r)
    }

    /// The static equilibrium state under point loads (zero velocity and acceleration).
    ///
    /// # Errors
    /// As [`Self::static_displacement`].
    pub fn static_state(&self, loads: &[(f64, f64)]) -> Result<TrackState, TrackError> {
        let mut s = TrackState::zeros(self.n_dof());
        s.u = self.static_displacement(loads)?;
        s.load_x_m = loads.iter().map(|l| l.0).collect();
        s.load_n = loads.iter().map(|l| l.1).collect();
        Ok(s)
    }
}

/// Relative size below which the decaying tail of `L⁻¹ N(x)` is dropped (round-off level: the
/// neglected contributions to `H` and `w_free` are below 1e-18 of the retained ones).
pub const COMPLIANCE_TAIL_TOL: f64 = 1e-18;

/// One factorized effective stiffness with the scratch for stepping up to `max_wheels` wheels.
#[derive(Debug, Clone)]
pub struct TrackStepper {
    coeffs: StepCoefficients,
    factor: BandCholesky,
    kernels: Kernels,
    mass_damping: PairedBands,
    max_wheels: usize,
    // scratch, sized once
    p: Vec<f64>,
    q: Vec<f64>,
    /// `p`, `q` hold the history of the state the last `finish` wrote.
    continuing: bool,
    z: Vec<f64>,
    uc: Vec<f64>,
    y: Vec<f64>,
    points: Vec<RailPoint>,
    x_m: Vec<f64>,
    extent: Vec<(usize, usize)>,
    w_free: Vec<f64>,
    h: Vec<f64>,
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
        let coeffs = integrator.coefficients(dt_s);
        let m = &system.matrices;
        let factor = BandCholesky::factor(&system.effective_stiffness(&coeffs))?;
        let n = system.n_dof();
        Ok(Self {
            coeffs,
            factor,
            kernels: Kernels::detect(),
            mass_damping: PairedBands::new(&m.mass, &m.damping, 2 * m.dofs.elements_per_bay + 1),
            max_wheels,
            p: vec![0.0; n],
            q: vec![0.0; n],
            continuing: false,
            z: vec![0.0; n],
            uc: vec![0.0; n],
            y: vec![0.0; n * max_wheels],
            points: Vec::with_capacity(max_wheels),
            x_m: Vec::with_capacity(max_wheels),
            extent: Vec::with_capacity(max_wheels),
            w_free: vec![0.0; max_wheels],
            h: vec![0.0; max_wheels * max_wheels],
            n_wheels: 0,
        })
    }

    /// The integrator constants in use.
    #[must_use]
    pub fn coefficients(&self) -> &StepCoefficients {
        &self.coeffs
    }

    /// Wheel capacity.
    #[must_use]
    pub fn max_wheels(&self) -> usize {
        self.max_wheels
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
            self.kernels
                .mul2(&self.mass_damping, &self.p, &self.q, &mut self.z);
            for (&x, &f) in state.load_x_m.iter().zip(&state.load_n) {
                let pt = system.locate(x)?;
                for (&d, &w) in pt.dofs.iter().zip(&pt.weights) {
                    self.z[d] -= kappa * w * f;
                }
            }
            self.begin_from_rhs();
            for (j, pt) in self.points.iter().enumerate() {
                self.w_free[j] += kappa * pt.interpolate(&state.u);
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
        self.n_wheels = m;
        Ok(())
    }

    /// Everything of `begin` after the history terms are in `p`, `q`.
    fn begin_common(&mut self) {
        self.kernels
            .mul2(&self.mass_damping, &self.p, &self.q, &mut self.z);
        self.begin_from_rhs();
    }

    /// Everything of `begin` after the right-hand side is in `z`.
    fn begin_from_rhs(&mut self) {
        let m = self.n_wheels;
        self.factor.forward(&mut self.z);
        let n = self.z.len();
        self.extent.clear();
        for (j, pt) in self.points.iter().enumerate() {
            let y = &mut self.y[j * n..(j + 1) * n];
            let s = pt.first_dof();
            let rhs_end = pt.dofs[3] + 1;
            y[s..rhs_end].fill(0.0);
            for (&d, &w) in pt.dofs.iter().zip(&pt.weights) {
                y[d] += w;
            }
            let e = self
                .factor
                .forward_decaying(y, s, rhs_end, COMPLIANCE_TAIL_TOL);
            self.extent.push((s, e));
        }
        for j in 0..m {
            let (sj, ej) = self.extent[j];
            let yj = &self.y[j * n..(j + 1) * n];
            self.w_free[j] = dot(&yj[sj..ej], &self.z[sj..ej]);
            for i in 0..=j {
                let (si, ei) = self.extent[i];
                let (lo, hi) = (si.max(sj), ei.min(ej));
                let yi = &self.y[i * n..(i + 1) * n];
                let hij = if lo < hi {
                    dot(&yi[lo..hi], &yj[lo..hi])
                } else {
                    0.0
                };
                self.h[i * m + j] = hij;
                self.h[j * m + i] = hij;
            }
        }
    }

    /// Rail displacement under each wheel without contact forces, m (after [`Self::begin`]).
    #[must_use]
    pub fn w_free(&self) -> &[f64] {
        &self.w_free[..self.n_wheels]
    }

    /// Rail compliance `H` under the wheels, row-major `m × m`, m/N (after [`Self::begin`]).
    #[must_use]
    pub fn compliance(&self) -> &[f64] {
        &self.h[..self.n_wheels * self.n_wheels]
    }

    /// Second half of a step: applies contact forces `q_n` (N, compressive positive, one per
    /// wheel of the last [`Self::begin`]) and writes the state at `t + Δt` into `next`.
    pub fn finish(&mut self, state: &TrackState, q_n: &[f64], next: &mut TrackState) {
        let _ftz = FlushDenormals::new();
        let n = self.z.len();
        let uc = &mut self.uc;
        uc.copy_from_slice(&self.z);
        for (j, &qj) in q_n.iter().enumerate().take(self.n_wheels) {
            if qj != 0.0 {
                let (s, e) = self.extent[j];
                let yj = &self.y[j * n + s..j * n + e];
                for (u, y) in uc[s..e].iter_mut().zip(yj) {
                    *u += y * qj;
                }
            }
        }
        self.factor.backward(uc);
        let kappa = self.coeffs.hht_kappa;
        if kappa != 0.0 {
            for (u, &u0) in uc.iter_mut().zip(&state.u) {
                *u += kappa * u0;
            }
        }
        next.load_x_m.clear();
        next.load_x_m.extend_from_slice(&self.x_m[..self.n_wheels]);
        next.load_n.clear();
        next.load_n
            .extend_from_slice(&q_n[..self.n_wheels.min(q_n.len())]);
        self.kernels.update(
            &self.coeffs,
            [&state.u, &state.v, &state.a],
            uc,
            [&mut next.u, &mut next.v, &mut next.a],
            [&mut self.p, &mut self.q],
        );
        self.continuing = true;
    }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
