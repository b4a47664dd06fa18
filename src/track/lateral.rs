//! The lateral–torsional system of a rail (`track.model = "3d"`).
//!
//! A rail section symmetric about its vertical axis bends vertically (`w`, `θ_y`: the vertical
//! track of [`super::fem`]) independently of its lateral bending (`v`, `θ_z = v′`) and St-Venant
//! torsion (`φ`). Lateral bending and torsion couple through heights: the lateral force of a
//! wheel acts on the running surface `h` above the shear centre, the fastening's lateral spring
//! at the rail foot `h_f` below it. This module assembles and solves that second system; the
//! two meet only at the wheels, where a vertical force `Q` at the contact offset `e` twists the
//! rail by `e Q`.
//!
//! ## Conventions
//! Axes: `x` along the track, `y` lateral from rail 0 towards rail 1 (on both rails), `z`
//! downward (the vertical track's "downward positive"). The roll `φ` turns about `x` by the
//! right-hand rule, so a positive roll moves the rail head towards `+y` (towards rail 1) and
//! the head's lateral displacement is `v + h φ`. `v` and `φ` are those of the shear centre. A
//! contact point at offset `e` (positive towards `+y`) on the running surface moves laterally
//! by `v + h φ` and vertically by `w + e φ`; its forces `(Q, Y)` (`Q` downward, `Y` towards
//! `+y`) load the rail with `Y` on `v` and the moment `M_x = e Q + h Y` on `φ`.
//!
//! ## Elements and supports
//! Lateral bending: the Hermite (or Timoshenko, with the rail's `κ G A`) element of the
//! vertical track with `E I_z`, mass `m` and (Timoshenko) rotary inertia `ρ I_z`. Torsion:
//! linear elements with `G K` and the torsional inertia `ρ I_p`. Rayleigh damping of the rail
//! as in the vertical track, `α M + β K`. At each rail seat the fastening's lateral spring–damper
//! acts between the rail foot (`v − h_f φ`) and the sleeper's lateral DOF, its roll
//! spring–damper on `φ` (the sleeper's roll belongs to the vertical track and does not enter
//! here, so the two systems stay separate); the ballast's lateral spring–damper holds the
//! sleeper. One rail: the sleeper moves laterally with the mass that rail carries. Two rails
//! (rigid sleepers): the part symmetric in `y` (`v₀ = v₁`) moves the sleepers with half their
//! mass each, the antisymmetric part (`v₀ = −v₁`) leaves them in place
//! ([`SleeperLateral::Held`]); a rail's value is the sum or the difference of the two, as for
//! the vertical track.

use crate::integrate::{Integrator, StepCoefficients};
use crate::linalg::banded::BandCholesky;
use crate::linalg::kernels::{Kernels, PairedBands};
use crate::linalg::matrix::BandMatrix;
use crate::scenario::model::{RailElement, Track};
use crate::track::fem::{
    element_at, hermite_mass, hermite_stiffness, shear_parameter, timoshenko_mass,
    timoshenko_shape, timoshenko_stiffness,
};
use crate::track::points::{GeneralizedPoint, PointSolves};
use crate::track::system::TrackError;

/// Largest contact offset `|e|` from the rail's centre line a load may have, m (a rail head is
/// 65–75 mm wide).
pub const MAX_CONTACT_OFFSET_M: f64 = 0.05;

/// Half-bandwidth of the lateral–torsional matrices, whatever the mesh density: an element's
/// bending couples `v, θ_z` of its two nodes (five rows apart when a sleeper's lateral DOF sits
/// between them), its torsion `φ` of both (four apart), a fastening `v, φ` and the sleeper of
/// one node.
pub const LATERAL_HALF_BANDWIDTH: usize = 5;

/// The half-bandwidth of a part's matrices: [`LATERAL_HALF_BANDWIDTH`] when the sleepers move,
/// four when they are held (no sleeper DOFs between the nodes).
#[must_use]
pub fn lateral_half_bandwidth(sleepers: SleeperLateral) -> usize {
    match sleepers {
        SleeperLateral::Free => LATERAL_HALF_BANDWIDTH,
        SleeperLateral::Held => 4,
    }
}

/// Whether the sleepers move laterally in a part of the track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SleeperLateral {
    /// The sleepers move laterally on the lateral ballast (one rail; the symmetric part of two).
    Free,
    /// The sleepers stay in place (the antisymmetric part of two rails on rigid sleepers).
    Held,
}

/// The DOF numbering of a lateral–torsional mesh: at each rail node `v`, `θ_z`, `φ`; after a
/// node on a sleeper, that sleeper's lateral displacement (when the sleepers move).
#[derive(Debug, Clone, PartialEq)]
pub struct LateralDofMap {
    /// Index of `v` of each rail node (`θ_z` and `φ` are the next two).
    pub rail_v: Vec<usize>,
    /// Index of each sleeper's lateral displacement (`None`: held).
    pub sleeper: Vec<Option<usize>>,
    /// Elements per bay.
    pub elements_per_bay: usize,
    /// Element length, m.
    pub element_length_m: f64,
    /// Sleeper spacing, m.
    pub sleeper_spacing_m: f64,
    /// Total number of DOFs.
    pub n_dof: usize,
    /// Shear parameter Φ of the lateral bending elements (0: Euler–Bernoulli).
    pub shear_phi: f64,
}

/// Where a point of the rail sits in the lateral–torsional mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralPoint {
    /// DOFs `v₁, θ₁, v₂, θ₂` of the element.
    pub v_dofs: [usize; 4],
    /// Their shape-function values.
    pub v_weights: [f64; 4],
    /// DOFs `φ₁, φ₂` of the element.
    pub phi_dofs: [usize; 2],
    /// Their (linear) shape-function values.
    pub phi_weights: [f64; 2],
}

impl LateralPoint {
    /// The lateral displacement of the shear centre `v(x)`, m.
    #[must_use]
    pub fn lateral(&self, u: &[f64]) -> f64 {
        self.v_dofs
            .iter()
            .zip(&self.v_weights)
            .map(|(&d, &n)| n * u[d])
            .sum()
    }

    /// The roll `φ(x)`, rad.
    #[must_use]
    pub fn roll(&self, u: &[f64]) -> f64 {
        self.phi_dofs
            .iter()
            .zip(&self.phi_weights)
            .map(|(&d, &n)| n * u[d])
            .sum()
    }
}

impl LateralDofMap {
    /// The numbering for `bays` bays of `elements_per_bay` elements each.
    #[must_use]
    pub fn new(
        bays: usize,
        elements_per_bay: usize,
        sleeper_spacing_m: f64,
        sleepers: SleeperLateral,
    ) -> Self {
        let n_nodes = bays * elements_per_bay + 1;
        let mut rail_v = Vec::with_capacity(n_nodes);
        let mut sleeper = Vec::with_capacity(bays + 1);
        let mut next = 0;
        for k in 0..n_nodes {
            rail_v.push(next);
            next += 3;
            if k % elements_per_bay == 0 {
                match sleepers {
                    SleeperLateral::Free => {
                        sleeper.push(Some(next));
                        next += 1;
                    }
                    SleeperLateral::Held => sleeper.push(None),
                }
            }
        }
        Self {
            rail_v,
            sleeper,
            elements_per_bay,
            element_length_m: sleeper_spacing_m / elements_per_bay as f64,
            sleeper_spacing_m,
            n_dof: next,
            shear_phi: 0.0,
        }
    }

    /// Number of rail elements.
    #[must_use]
    pub fn n_elements(&self) -> usize {
        self.rail_v.len() - 1
    }

    /// Rail length covered by the mesh, m.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        (self.sleeper.len() - 1) as f64 * self.sleeper_spacing_m
    }

    /// The element under `x` and its shape functions, or `None` outside `[0, length]`.
    #[must_use]
    pub fn locate(&self, x_m: f64) -> Option<LateralPoint> {
        let le = self.element_length_m;
        let (e, xi) = element_at(x_m, self.length_m(), le, self.n_elements())?;
        let (a, b) = (self.rail_v[e], self.rail_v[e + 1]);
        Some(LateralPoint {
            v_dofs: [a, a + 1, b, b + 1],
            v_weights: timoshenko_shape(xi, le, self.shear_phi),
            phi_dofs: [a + 2, b + 2],
            phi_weights: [1.0 - xi, xi],
        })
    }
}

/// Assembled lateral–torsional matrices of one rail (or one part of two rails).
#[derive(Debug, Clone)]
pub struct LateralMatrices {
    /// DOF numbering.
    pub dofs: LateralDofMap,
    /// Mass matrix, kg (kg·m² on `φ`).
    pub mass: BandMatrix,
    /// Damping matrix `α M_rail + β K_rail + C_fastening + C_ballast`.
    pub damping: BandMatrix,
    /// Stiffness matrix `K_rail + K_fastening + K_ballast`.
    pub stiffness: BandMatrix,
}

/// Adds `k g gᵀ` to `m` for a spring on the combination `Σ g_i u_{d_i}`.
fn add_spring(m: &mut BandMatrix, k: f64, g: &[(usize, f64)]) {
    for &(i, gi) in g {
        for &(j, gj) in g {
            m.add(i, j, k * gi * gj);
        }
    }
}

/// Assembles the lateral–torsional `M`, `C`, `K` of `track` (one rail, or one part of two rails
/// as [`super::two_rail_parts`] gives them: its sleeper mass is the lateral one of that part).
#[must_use]
pub fn assemble_lateral(track: &Track, sleepers: SleeperLateral) -> LateralMatrices {
    let mut dofs = LateralDofMap::new(
        track.bays(),
        track.elements_per_bay,
        track.sleeper_spacing_m,
        sleepers,
    );
    let n = dofs.n_dof;
    let b = lateral_half_bandwidth(sleepers);
    let le = dofs.element_length_m;
    let r = &track.rail;
    let ei = r.lateral_bending_stiffness_nm2();
    let m = r.mass_per_length_kg_m;
    let (ke, me) = match r.element {
        RailElement::EulerBernoulli => (hermite_stiffness(ei, le), hermite_mass(m, le)),
        RailElement::Timoshenko => {
            let phi = shear_parameter(ei, r.shear_stiffness_n(), le);
            dofs.shear_phi = phi;
            (
                timoshenko_stiffness(ei, phi, le),
                timoshenko_mass(m, r.lateral_rotary_inertia_kg_m(), phi, le),
            )
        }
    };
    let gk = r.torsional_stiffness_nm2() / le;
    let kt = [[gk, -gk], [-gk, gk]];
    let jt = r.torsional_inertia_kg_m() * le / 6.0;
    let mt = [[2.0 * jt, jt], [jt, 2.0 * jt]];
    let (alpha, beta) = (r.rayleigh_alpha, r.rayleigh_beta);
    let mut mass = BandMatrix::zeros(n, b);
    let mut damping = BandMatrix::zeros(n, b);
    let mut stiffness = BandMatrix::zeros(n, b);
    for e in 0..dofs.n_elements() {
        let (a, c) = (dofs.rail_v[e], dofs.rail_v[e + 1]);
        let bend = [a, a + 1, c, c + 1];
        for (p, &i) in bend.iter().enumerate() {
            for (q, &j) in bend.iter().enumerate() {
                mass.add(i, j, me[p][q]);
                stiffness.add(i, j, ke[p][q]);
                damping.add(i, j, alpha * me[p][q] + beta * ke[p][q]);
            }
        }
        let twist = [a + 2, c + 2];
        for (p, &i) in twist.iter().enumerate() {
            for (q, &j) in twist.iter().enumerate() {
                mass.add(i, j, mt[p][q]);
                stiffness.add(i, j, kt[p][q]);
                damping.add(i, j, alpha * mt[p][q] + beta * kt[p][q]);
            }
        }
    }
    let hf = r.shear_centre_height_m;
    let (pad, ballast) = (&track.pad, &track.ballast);
    for (i, s) in dofs.sleeper.clone().into_iter().enumerate() {
        let v = dofs.rail_v[i * dofs.elements_per_bay];
        let phi = v + 2;
        // The fastening's lateral spring on the rail foot's displacement relative to the
        // sleeper, v − h_f φ − u_s.
        let mut foot = vec![(v, 1.0), (phi, -hf)];
        if let Some(s) = s {
            foot.push((s, -1.0));
            stiffness.add(s, s, ballast.lateral_stiffness_n_m);
            damping.add(s, s, ballast.lateral_damping_ns_m);
            mass.add(s, s, track.support(i).sleeper_mass_kg);
        }
        add_spring(&mut stiffness, pad.lateral_stiffness_n_m, &foot);
        add_spring(&mut damping, pad.lateral_damping_ns_m, &foot);
        stiffness.add(phi, phi, pad.roll_stiffness_n_m_rad);
        damping.add(phi, phi, pad.roll_damping_n_m_s_rad);
    }
    LateralMatrices {
        dofs,
        mass,
        damping,
        stiffness,
    }
}

/// A load on the rail's lateral–torsional system: a lateral force on the running surface and
/// a moment about the shear centre's axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralLoad {
    /// Position, m.
    pub x_m: f64,
    /// Lateral force `Y` (towards rail 1), N.
    pub lateral_n: f64,
    /// Moment about `x` through the shear centre, N·m: `h Y + e Q` for a wheel with lateral
    /// force `Y`, vertical force `Q` at offset `e` ([`Self::of_wheel`]).
    pub moment_n_m: f64,
}

impl LateralLoad {
    /// The lateral load of a wheel with vertical force `q_n` and lateral force `y_n` at the
    /// contact offset `e_m` on a rail with running surface `head_height_m` above its shear
    /// centre.
    #[must_use]
    pub fn of_wheel(x_m: f64, q_n: f64, y_n: f64, e_m: f64, head_height_m: f64) -> Self {
        Self {
            x_m,
            lateral_n: y_n,
            moment_n_m: head_height_m * y_n + e_m * q_n,
        }
    }
}

/// The assembled lateral–torsional system with its factorized stiffness (statics).
#[derive(Debug, Clone)]
pub struct LateralSystem {
    /// Matrices and DOF map.
    pub matrices: LateralMatrices,
    stiffness: BandCholesky,
}

impl LateralSystem {
    /// Assembles and factorizes.
    ///
    /// # Errors
    /// A stiffness that is not positive definite.
    pub fn new(track: &Track, sleepers: SleeperLateral) -> Result<Self, TrackError> {
        let matrices = assemble_lateral(track, sleepers);
        let stiffness = BandCholesky::factor(&matrices.stiffness)?;
        Ok(Self {
            matrices,
            stiffness,
        })
    }

    /// DOF numbering.
    #[must_use]
    pub fn dofs(&self) -> &LateralDofMap {
        &self.matrices.dofs
    }

    /// The point of the rail at `x`.
    ///
    /// # Errors
    /// `x` off the track.
    pub fn locate(&self, x_m: f64) -> Result<LateralPoint, TrackError> {
        self.dofs().locate(x_m).ok_or(TrackError::OffTrack {
            x_m,
            length_m: self.dofs().length_m(),
        })
    }

    /// The consistent load vector of `loads`.
    ///
    /// # Errors
    /// A load off the track.
    pub fn load_vector(&self, loads: &[LateralLoad]) -> Result<Vec<f64>, TrackError> {
        let mut f = vec![0.0; self.dofs().n_dof];
        for l in loads {
            let p = self.locate(l.x_m)?;
            for (&d, &n) in p.v_dofs.iter().zip(&p.v_weights) {
                f[d] += n * l.lateral_n;
            }
            for (&d, &n) in p.phi_dofs.iter().zip(&p.phi_weights) {
                f[d] += n * l.moment_n_m;
            }
        }
        Ok(f)
    }

    /// Static displacements `K⁻¹ f` under `loads` (m and rad).
    ///
    /// # Errors
    /// A load off the track.
    pub fn static_displacement(&self, loads: &[LateralLoad]) -> Result<Vec<f64>, TrackError> {
        let mut u = self.load_vector(loads)?;
        self.stiffness.solve(&mut u);
        Ok(u)
    }
}

/// A generalized load point of the lateral–torsional mesh: a unit load there is the vector
/// `g` (weights on up to six DOFs), and the response there is `gᵀ u`. A lateral force on the
/// running surface has `g = N_v + h N_φ`, a moment about the rail's axis `g = N_φ`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LateralLoadPoint {
    /// DOFs `v₁, θ₁, v₂, θ₂, φ₁, φ₂` of the element.
    pub dofs: [usize; 6],
    /// Their weights.
    pub weights: [f64; 6],
}

impl GeneralizedPoint<6> for LateralLoadPoint {
    fn point_dofs(&self) -> &[usize; 6] {
        &self.dofs
    }
    fn point_weights(&self) -> &[f64; 6] {
        &self.weights
    }
}

impl LateralLoadPoint {
    /// A lateral force on the running surface, `head_height_m` above the shear centre, at `p`:
    /// its response is the running surface's lateral displacement `v + h φ`.
    #[must_use]
    pub fn lateral_on_surface(p: &LateralPoint, head_height_m: f64) -> Self {
        let [v1, t1, v2, t2] = p.v_dofs;
        let [n1, m1, n2, m2] = p.v_weights;
        let [f1, f2] = p.phi_dofs;
        let [w1, w2] = p.phi_weights;
        Self {
            dofs: [v1, t1, v2, t2, f1, f2],
            weights: [n1, m1, n2, m2, head_height_m * w1, head_height_m * w2],
        }
    }

    /// A moment about the rail's axis at `p`: its response is the roll `φ`.
    #[must_use]
    pub fn moment(p: &LateralPoint) -> Self {
        let [v1, t1, v2, t2] = p.v_dofs;
        let [f1, f2] = p.phi_dofs;
        let [w1, w2] = p.phi_weights;
        Self {
            dofs: [v1, t1, v2, t2, f1, f2],
            weights: [0.0, 0.0, 0.0, 0.0, w1, w2],
        }
    }

    /// `gᵀ u`.
    #[must_use]
    pub fn apply(&self, u: &[f64]) -> f64 {
        self.dofs
            .iter()
            .zip(&self.weights)
            .map(|(&d, &w)| w * u[d])
            .sum()
    }

    /// `y += f g`.
    fn add_to(&self, y: &mut [f64], f: f64) {
        for (&d, &w) in self.dofs.iter().zip(&self.weights) {
            y[d] += f * w;
        }
    }
}

/// Displacement, velocity and acceleration of every lateral–torsional DOF (m and rad; per s;
/// per s²), with the generalized loads of the step that produced it (HHT-α's `F₀`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LateralState {
    /// Displacements `u`.
    pub u: Vec<f64>,
    /// Velocities `u̇`.
    pub v: Vec<f64>,
    /// Accelerations `ü` (generalized-α in the Arnold–Brüls form: its auxiliary acceleration).
    pub a: Vec<f64>,
    /// Generalized-α in the Arnold–Brüls form: the accelerations that satisfy the equation of
    /// motion (empty otherwise; see [`Self::acceleration`]).
    pub acc: Vec<f64>,
    /// The load points of the step that produced this state.
    pub load_points: Vec<LateralLoadPoint>,
    /// Their generalized loads (N on a lateral point, N·m on a moment).
    pub load_n: Vec<f64>,
}

impl LateralState {
    /// At rest, unloaded.
    #[must_use]
    pub fn zeros(n: usize) -> Self {
        Self {
            u: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            acc: Vec::new(),
            load_points: Vec::new(),
            load_n: Vec::new(),
        }
    }

    /// The accelerations that satisfy the equation of motion: [`Self::acc`] where the scheme
    /// keeps them apart, else [`Self::a`].
    #[must_use]
    pub fn acceleration(&self) -> &[f64] {
        if self.acc.is_empty() {
            &self.a
        } else {
            &self.acc
        }
    }
}

/// The lateral–torsional system's implicit step, factorized once: the same scheme as the
/// vertical track's [`super::system::TrackStepper`] (module docs of [`crate::integrate`]), for
/// generalized load points. [`Self::begin`] gives, at the collocation time, the response at
/// each point without the point loads (`free`) and the compliance `G` between the points:
/// `gᵢᵀ u_c = freeᵢ + Σⱼ Gᵢⱼ fⱼ`; [`Self::finish`] applies the loads `f` and advances.
#[derive(Debug, Clone)]
pub struct LateralStepper {
    coeffs: StepCoefficients,
    factor: BandCholesky,
    kernels: Kernels,
    mass_damping: PairedBands,
    max_points: usize,
    p: Vec<f64>,
    q: Vec<f64>,
    z: Vec<f64>,
    uc: Vec<f64>,
    /// `L⁻¹ g` of each point over its extent (beyond it the solution has decayed below
    /// [`crate::track::system::COMPLIANCE_TAIL_TOL`] and counts as zero), the free responses and the compliance.
    solves: PointSolves,
    points: Vec<LateralLoadPoint>,
    /// `p`, `q` hold the history terms of the last `finish`'s state.
    continuing: bool,
}

impl LateralStepper {
    /// Factorizes `K̂ = K + c_M M + c_C C` for `integrator` and `dt_s`, with room for
    /// `max_points` load points.
    ///
    /// # Errors
    /// A `K̂` that is not positive definite.
    pub fn new(
        matrices: &LateralMatrices,
        integrator: &dyn Integrator,
        dt_s: f64,
        max_points: usize,
    ) -> Result<Self, TrackError> {
        Self::with_coefficients(matrices, integrator.coefficients(dt_s), max_points)
    }

    /// As [`Self::new`], for the constants of a step (a refactorization of another stretch).
    ///
    /// # Errors
    /// A `K̂` that is not positive definite.
    pub fn with_coefficients(
        matrices: &LateralMatrices,
        coeffs: StepCoefficients,
        max_points: usize,
    ) -> Result<Self, TrackError> {
        let khat = BandMatrix::combine(
            1.0,
            &matrices.stiffness,
            1.0,
            &BandMatrix::combine(
                coeffs.k_mass,
                &matrices.mass,
                coeffs.k_damp,
                &matrices.damping,
            ),
        );
        let factor = BandCholesky::factor(&khat)?;
        let d = &matrices.dofs;
        let n = d.n_dof;
        // A bay repeats every 3 epb + 1 rows when the sleepers move, 3 epb when they are held.
        let period =
            3 * d.elements_per_bay + usize::from(d.sleeper.first().is_some_and(Option::is_some));
        Ok(Self {
            coeffs,
            factor,
            kernels: Kernels::detect(),
            mass_damping: PairedBands::new(&matrices.mass, &matrices.damping, period),
            max_points,
            p: vec![0.0; n],
            q: vec![0.0; n],
            z: vec![0.0; n],
            uc: vec![0.0; n],
            solves: PointSolves::new(n, max_points),
            points: Vec::with_capacity(max_points),
            continuing: false,
        })
    }

    /// The step's constants.
    #[must_use]
    pub fn coefficients(&self) -> &StepCoefficients {
        &self.coeffs
    }

    /// First half of a step from `state` with load points `points` (at the collocation
    /// time).
    ///
    /// # Errors
    /// More points than the stepper has room for.
    pub fn begin(
        &mut self,
        state: &LateralState,
        points: &[LateralLoadPoint],
    ) -> Result<(), TrackError> {
        if points.len() > self.max_points {
            return Err(TrackError::TooManyWheels {
                got: points.len(),
                max: self.max_points,
            });
        }
        self.kernels.history(
            &self.coeffs,
            [&state.u, &state.v, &state.a],
            &mut self.p,
            &mut self.q,
        );
        self.begin_common(state, points);
        Ok(())
    }

    /// As [`Self::begin`] from the state the last [`Self::finish`] wrote, whose history terms
    /// that finish computed already (the same arithmetic: bit-identical).
    ///
    /// # Errors
    /// [`TrackError::NotContinuing`] without such a finish (or with HHT-α, whose step needs the
    /// state itself), and as [`Self::begin`].
    pub fn begin_continuing(
        &mut self,
        state: &LateralState,
        points: &[LateralLoadPoint],
    ) -> Result<(), TrackError> {
        if !self.continuing || self.coeffs.hht_kappa != 0.0 {
            return Err(TrackError::NotContinuing);
        }
        if points.len() > self.max_points {
            return Err(TrackError::TooManyWheels {
                got: points.len(),
                max: self.max_points,
            });
        }
        self.begin_common(state, points);
        Ok(())
    }

    /// The next begin computes the history terms from its state.
    pub fn invalidate(&mut self) {
        self.continuing = false;
    }

    fn begin_common(&mut self, state: &LateralState, points: &[LateralLoadPoint]) {
        self.continuing = false;
        self.kernels
            .mul2(&self.mass_damping, &self.p, &self.q, &mut self.z);
        let kappa = self.coeffs.hht_kappa;
        if kappa != 0.0 {
            // HHT-α: the previous step's loads enter as −κ F₀ (u_c gets + κ u₀ in `finish`).
            for (pt, &f) in state.load_points.iter().zip(&state.load_n) {
                pt.add_to(&mut self.z, -kappa * f);
            }
        }
        self.factor.forward(&mut self.z);
        self.points.clear();
        self.points.extend_from_slice(points);
        self.solves
            .solve(&self.factor, &self.kernels, &self.z, &self.points);
        if kappa != 0.0 {
            for (f, pt) in self.solves.free_mut().iter_mut().zip(points) {
                *f += kappa * pt.apply(&state.u);
            }
        }
    }

    /// The response at each point of the last [`Self::begin`] without the point loads.
    #[must_use]
    pub fn free(&self) -> &[f64] {
        self.solves.free()
    }

    /// The compliance between the points of the last [`Self::begin`], row-major, m/N (rad/(N·m)
    /// between moments, m/(N·m) or rad/N across).
    #[must_use]
    pub fn compliance(&self) -> &[f64] {
        self.solves.compliance()
    }

    /// Second half of a step: applies the generalized loads `f` (one per point of the last
    /// [`Self::begin`]; missing ones are zero) and writes the state at `t + Δt` into `next`.
    pub fn finish(&mut self, state: &LateralState, f: &[f64], next: &mut LateralState) {
        self.solves.collocation_rhs(&self.z, f, &mut self.uc);
        self.factor.backward(&mut self.uc);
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
        next.load_points.clear();
        next.load_points.extend_from_slice(&self.points);
        next.load_n.clear();
        next.load_n
            .extend((0..self.points.len()).map(|j| f.get(j).copied().unwrap_or(0.0)));
        self.continuing = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_matrices_fit_the_half_bandwidth_for_any_mesh_density() {
        // `BandMatrix::add` refuses an entry outside the band: assembling is the check. And the
        // band is not wider than it needs to be: some entry sits on its edge.
        for epb in 1..=5 {
            for element in [RailElement::EulerBernoulli, RailElement::Timoshenko] {
                for s in [SleeperLateral::Free, SleeperLateral::Held] {
                    let sc = crate::scenario::Scenario::paper2016_with(|sc| {
                        sc.track.length_m = 4.2;
                        sc.run.start_x_m = 0.0;
                        sc.run.probe_x_m = 0.0;
                        sc.track.elements_per_bay = epb;
                        sc.track.rail.element = element;
                    })
                    .unwrap();
                    let m = assemble_lateral(&sc.track, s);
                    let k = &m.stiffness;
                    let b = lateral_half_bandwidth(s);
                    assert_eq!(k.half_bandwidth(), b);
                    let edge = (b..k.dim()).any(|i| k.get(i, i - b) != 0.0);
                    assert!(edge, "epb {epb}, {s:?}: band wider than needed");
                }
            }
        }
    }

    #[test]
    fn a_node_interpolates_its_own_v_and_phi() {
        let d = LateralDofMap::new(4, 2, 0.6, SleeperLateral::Free);
        // Node 2 sits on sleeper 1: v, θ, φ, then the sleeper's lateral DOF.
        let p = d.locate(0.6).unwrap();
        let v = d.rail_v[2];
        assert_eq!((v, d.sleeper[1]), (7, Some(10)));
        assert!((p.lateral(&unit(d.n_dof, v)) - 1.0).abs() < 1e-15);
        assert!((p.roll(&unit(d.n_dof, v + 2)) - 1.0).abs() < 1e-15);
        assert!(p.lateral(&unit(d.n_dof, v + 2)).abs() < 1e-15);
        let mid = d.locate(0.75).unwrap();
        assert!((mid.roll(&unit(d.n_dof, v + 2)) - 0.5).abs() < 1e-15);
    }

    fn unit(n: usize, k: usize) -> Vec<f64> {
        let mut u = vec![0.0; n];
        u[k] = 1.0;
        u
    }
}
