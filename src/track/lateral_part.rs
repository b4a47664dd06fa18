//! The lateral–torsional half of one part of a 3-D track in time (`track.model = "3d"`): the
//! stepped counterpart of [`super::lateral::LateralSystem`], owned by a
//! [`super::ModalTrack`] next to its vertical system and moved with the same window.
//!
//! At each wheel the part carries two generalized load points
//! ([`LateralLoadPoint`]): a lateral force on the running surface (response: the running
//! surface's lateral displacement `v + h φ`) and a moment about the rail's axis (response: the
//! roll `φ`). [`LateralPart::begin`] lays them out as `[surface₀ … surfaceₙ₋₁, roll₀ … rollₙ₋₁]`;
//! the free responses and the compliance between them follow that order.

use crate::integrate::StepCoefficients;
use crate::scenario::model::Track;
use crate::track::lateral::{
    assemble_lateral, LateralDofMap, LateralLoad, LateralLoadPoint, LateralPoint, LateralState,
    LateralStepper, LateralSystem, SleeperLateral,
};
use crate::track::system::TrackError;

/// The lateral and roll motion of the rail at one point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LateralValues {
    /// Lateral displacement of the running surface `v + h φ`, m (towards rail 1).
    pub lat_disp_m: f64,
    /// Its velocity, m/s.
    pub lat_vel_m_s: f64,
    /// Its acceleration, m/s².
    pub lat_acc_m_s2: f64,
    /// Roll of the rail `φ`, rad (right-hand about `x`: the head towards rail 1).
    pub roll_rad: f64,
    /// Roll rate, rad/s.
    pub roll_rate_rad_s: f64,
    /// Roll acceleration, rad/s².
    pub roll_acc_rad_s2: f64,
}

impl LateralValues {
    /// Values of [`Self::row`].
    pub const COLUMNS: usize = 6;

    /// `lat_disp_m, lat_vel_m_s, lat_acc_m_s2, roll_rad, roll_rate_rad_s, roll_acc_rad_s2` (the
    /// lateral probe row of the C library and Python).
    #[must_use]
    pub fn row(&self) -> [f64; Self::COLUMNS] {
        [
            self.lat_disp_m,
            self.lat_vel_m_s,
            self.lat_acc_m_s2,
            self.roll_rad,
            self.roll_rate_rad_s,
            self.roll_acc_rad_s2,
        ]
    }

    /// Every value NaN (a point outside the modelled stretch).
    #[must_use]
    pub fn nan() -> Self {
        Self {
            lat_disp_m: f64::NAN,
            lat_vel_m_s: f64::NAN,
            lat_acc_m_s2: f64::NAN,
            roll_rad: f64::NAN,
            roll_rate_rad_s: f64::NAN,
            roll_acc_rad_s2: f64::NAN,
        }
    }

    /// `self + s · other`, value by value (the two-rail combination).
    #[must_use]
    pub fn plus(self, s: f64, other: Self) -> Self {
        Self {
            lat_disp_m: self.lat_disp_m + s * other.lat_disp_m,
            lat_vel_m_s: self.lat_vel_m_s + s * other.lat_vel_m_s,
            lat_acc_m_s2: self.lat_acc_m_s2 + s * other.lat_acc_m_s2,
            roll_rad: self.roll_rad + s * other.roll_rad,
            roll_rate_rad_s: self.roll_rate_rad_s + s * other.roll_rate_rad_s,
            roll_acc_rad_s2: self.roll_acc_rad_s2 + s * other.roll_acc_rad_s2,
        }
    }
}

/// The lateral–torsional system of one part, its factorized step and its states.
#[derive(Debug, Clone)]
pub struct LateralPart {
    sleepers: SleeperLateral,
    dofs: LateralDofMap,
    head_height_m: f64,
    stepper: LateralStepper,
    state: LateralState,
    next: LateralState,
    initial: LateralState,
    points: Vec<LateralLoadPoint>,
    /// `gᵀ (vq₀ u + vq₁ u̇ + vq₂ ü)` of each point of the last `begin` in the committed state.
    velocity_offsets: Vec<f64>,
}

impl LateralPart {
    /// Assembles `stretch`'s lateral–torsional system and factorizes its step for `coeffs`,
    /// with room for `max_wheels` wheels; at rest.
    ///
    /// # Errors
    /// A singular effective stiffness.
    pub fn new(
        stretch: &Track,
        sleepers: SleeperLateral,
        coeffs: StepCoefficients,
        max_wheels: usize,
    ) -> Result<Self, TrackError> {
        let matrices = assemble_lateral(stretch, sleepers);
        let stepper = LateralStepper::with_coefficients(&matrices, coeffs, 2 * max_wheels)?;
        let n = matrices.dofs.n_dof;
        let zeros = || {
            let mut s = LateralState::zeros(n);
            s.load_points.reserve(2 * max_wheels);
            s.load_n.reserve(2 * max_wheels);
            if coeffs.end_acceleration.is_some() {
                s.acc.reserve(n);
            }
            s
        };
        Ok(Self {
            sleepers,
            dofs: matrices.dofs,
            head_height_m: stretch.rail.head_height_m,
            stepper,
            state: zeros(),
            next: zeros(),
            initial: zeros(),
            points: Vec::with_capacity(2 * max_wheels),
            velocity_offsets: Vec::with_capacity(2 * max_wheels),
        })
    }

    /// The same part on another stretch with the same mesh (other supports): new matrices and
    /// factorization, the states kept.
    ///
    /// # Errors
    /// A singular effective stiffness; nothing changes then.
    pub fn reassemble(&mut self, stretch: &Track) -> Result<(), TrackError> {
        let matrices = assemble_lateral(stretch, self.sleepers);
        let points = self.points.capacity();
        self.stepper =
            LateralStepper::with_coefficients(&matrices, *self.stepper.coefficients(), points)?;
        Ok(())
    }

    /// DOFs of one bay (the period of the numbering).
    fn dofs_per_bay(&self) -> usize {
        3 * self.dofs.elements_per_bay + usize::from(self.sleepers == SleeperLateral::Free)
    }

    /// Number of DOFs.
    #[must_use]
    pub fn n_dof(&self) -> usize {
        self.dofs.n_dof
    }

    /// The committed state.
    #[must_use]
    pub fn state(&self) -> &LateralState {
        &self.state
    }

    /// The state [`Self::reset`] returns to.
    #[must_use]
    pub fn initial_state(&self) -> &LateralState {
        &self.initial
    }

    /// Copies `state` and `initial` (of this part, as [`Self::state`] and
    /// [`Self::initial_state`] gave them) in.
    ///
    /// # Errors
    /// States of another size; nothing changes then.
    pub fn copy_states_from(
        &mut self,
        state: &LateralState,
        initial: &LateralState,
    ) -> Result<(), TrackError> {
        self.check_states(state, initial)?;
        self.state.clone_from(state);
        self.initial.clone_from(initial);
        self.stepper.invalidate();
        Ok(())
    }

    /// Whether `state` and `initial` fit this part ([`Self::copy_states_from`] would take them).
    ///
    /// # Errors
    /// [`TrackError::StateSize`].
    pub fn check_states(
        &self,
        state: &LateralState,
        initial: &LateralState,
    ) -> Result<(), TrackError> {
        let n = self.dofs.n_dof;
        for s in [state, initial] {
            if s.u.len() != n || s.v.len() != n || s.a.len() != n {
                return Err(TrackError::StateSize {
                    got: s.u.len(),
                    expected: n,
                });
            }
        }
        Ok(())
    }

    /// Static equilibrium under `loads` (model positions) on `stretch` becomes the committed
    /// and the initial state.
    ///
    /// # Errors
    /// A load off the stretch or a singular stiffness; nothing changes then.
    pub fn set_static(&mut self, stretch: &Track, loads: &[LateralLoad]) -> Result<(), TrackError> {
        let u = if loads
            .iter()
            .all(|l| l.lateral_n == 0.0 && l.moment_n_m == 0.0)
        {
            vec![0.0; self.dofs.n_dof]
        } else {
            LateralSystem::new(stretch, self.sleepers)?.static_displacement(loads)?
        };
        // A static state carries its static loads (HHT-α's `F₀` of the first step): a lateral
        // force at the shear centre and the moment about it.
        let mut static_points = Vec::with_capacity(2 * loads.len());
        for l in loads
            .iter()
            .filter(|l| l.lateral_n != 0.0 || l.moment_n_m != 0.0)
        {
            let p = self.locate(l.x_m)?;
            static_points.push((LateralLoadPoint::lateral_on_surface(&p, 0.0), l.lateral_n));
            static_points.push((LateralLoadPoint::moment(&p), l.moment_n_m));
        }
        let s = &mut self.state;
        s.u.copy_from_slice(&u);
        s.v.fill(0.0);
        s.a.fill(0.0);
        s.acc.clear();
        if self.stepper.coefficients().end_acceleration.is_some() {
            s.acc.resize(u.len(), 0.0);
        }
        s.load_points.clear();
        s.load_n.clear();
        for (p, f) in static_points {
            s.load_points.push(p);
            s.load_n.push(f);
        }
        self.initial.clone_from(&self.state);
        self.stepper.invalidate();
        Ok(())
    }

    /// Back to the initial state.
    pub fn reset(&mut self) {
        self.state.clone_from(&self.initial);
        self.stepper.invalidate();
    }

    /// Shifts the committed state by `k` bays (the window moved `k` bays ahead): bays that stay
    /// keep their state, new ones start at rest; the last step's load points move with the
    /// rail (those left behind drop out).
    pub fn shift(&mut self, k: i64) {
        self.stepper.invalidate();
        let d = (k.unsigned_abs() as usize) * self.dofs_per_bay();
        let st = &mut self.state;
        for v in [&mut st.u, &mut st.v, &mut st.a, &mut st.acc] {
            crate::track::fem::shift_rows(v, k, d);
        }
        let n = self.dofs.n_dof;
        for (p, f) in st.load_points.iter_mut().zip(st.load_n.iter_mut()) {
            for dof in &mut p.dofs {
                let moved = if k > 0 {
                    dof.checked_sub(d)
                } else {
                    Some(*dof + d).filter(|&x| x < n)
                };
                match moved {
                    Some(m) => *dof = m,
                    None => {
                        *dof = 0;
                        *f = 0.0;
                    }
                }
            }
        }
    }

    /// First half of a step from the committed state with wheels at the model positions `x`:
    /// afterwards [`Self::free`] and [`Self::compliance`] hold the responses at the points
    /// `[surface₀ … surfaceₙ₋₁, roll₀ … rollₙ₋₁]`.
    ///
    /// # Errors
    /// A position off the stretch, or more wheels than the part has room for.
    pub fn begin(&mut self, x: &[f64]) -> Result<(), TrackError> {
        self.points.clear();
        for &xj in x {
            let p = self.locate(xj)?;
            self.points
                .push(LateralLoadPoint::lateral_on_surface(&p, self.head_height_m));
        }
        for &xj in x {
            let p = self.locate(xj)?;
            self.points.push(LateralLoadPoint::moment(&p));
        }
        let vq = self.stepper.coefficients().vq;
        let s = &self.state;
        self.velocity_offsets.clear();
        self.velocity_offsets.extend(
            self.points
                .iter()
                .map(|g| vq[0] * g.apply(&s.u) + vq[1] * g.apply(&s.v) + vq[2] * g.apply(&s.a)),
        );
        match self.stepper.begin_continuing(&self.state, &self.points) {
            Err(TrackError::NotContinuing) => self.stepper.begin(&self.state, &self.points),
            r => r,
        }
    }

    /// The next [`Self::begin`] computes the history terms from the committed state.
    pub fn invalidate(&mut self) {
        self.stepper.invalidate();
    }

    fn locate(&self, x_m: f64) -> Result<LateralPoint, TrackError> {
        self.dofs.locate(x_m).ok_or(TrackError::OffTrack {
            x_m,
            length_m: self.dofs.length_m(),
        })
    }

    /// Responses without point loads at the points of the last [`Self::begin`] (m, rad).
    #[must_use]
    pub fn free(&self) -> &[f64] {
        self.stepper.free()
    }

    /// At each point of the last [`Self::begin`], `r` of its collocation velocity
    /// `u̇_c = c_C u_c − r` (`r = vq · (u, u̇, ü)` of the committed state,
    /// [`StepCoefficients::vq`]): the velocity is affine in the displacement within the step.
    #[must_use]
    pub fn velocity_offsets(&self) -> &[f64] {
        &self.velocity_offsets
    }

    /// Compliance between the points of the last [`Self::begin`], row-major `2n × 2n`.
    #[must_use]
    pub fn compliance(&self) -> &[f64] {
        self.stepper.compliance()
    }

    /// Second half of a step: the loads `f` at the points of the last [`Self::begin`] (lateral
    /// forces N, then moments N·m; missing ones zero) give the state at `t + Δt`, committed by
    /// [`Self::commit`].
    pub fn finish(&mut self, f: &[f64]) {
        self.stepper.finish(&self.state, f, &mut self.next);
    }

    /// Makes the last finished step the committed state.
    pub fn commit(&mut self) {
        std::mem::swap(&mut self.state, &mut self.next);
    }

    /// The rail's lateral and roll motion at the model position `x_m`, in the committed state
    /// (`tentative`: the last finished one).
    ///
    /// # Errors
    /// [`TrackError::OffTrack`].
    pub fn at(&self, x_m: f64, tentative: bool) -> Result<LateralValues, TrackError> {
        let p = self.locate(x_m)?;
        let s = if tentative { &self.next } else { &self.state };
        let surface = LateralLoadPoint::lateral_on_surface(&p, self.head_height_m);
        Ok(LateralValues {
            lat_disp_m: surface.apply(&s.u),
            lat_vel_m_s: surface.apply(&s.v),
            lat_acc_m_s2: surface.apply(s.acceleration()),
            roll_rad: p.roll(&s.u),
            roll_rate_rad_s: p.roll(&s.v),
            roll_acc_rad_s2: p.roll(s.acceleration()),
        })
    }
}
