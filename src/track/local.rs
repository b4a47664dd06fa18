//! The track solved in this process: a [`TrackSystem`], its factorized step, the committed and
//! the tentative state, and the probes. The in-process run and the co-simulation server both
//! step the track through this type.

use super::supports::SleeperSupports;
use super::{ProbeValues, StructureKind, StructureValues};
use super::{TrackError, TrackState, TrackStepper, TrackSystem};
use crate::integrate::Integrator;
use crate::scenario::model::{Track, TrackModel};
use crate::track::fem::{RailBubble, RailFunctional, RailPoint};
use crate::track::lateral::{LateralLoad, LateralState, SleeperLateral};
use crate::track::lateral_part::{LateralPart, LateralValues};

/// A point of the line whose rail, sleeper and support forces are reported.
#[derive(Debug, Clone)]
pub struct Probe {
    /// Position along the rail, m.
    pub x_m: f64,
    rail: RailPoint,
    moment: RailFunctional,
    /// The supports at the nearest sleeper.
    supports: SleeperSupports,
    /// The structure under the probe (a deck, else a slab) and its point there (`None`: the
    /// ground).
    structure: Option<(StructureKind, RailPoint)>,
    /// Position in the system's coordinates, m.
    local_x_m: f64,
    /// The rail element's own response to the loads it carries.
    bubble: RailBubble,
}

impl Probe {
    /// The probe at `x_m`: rail at `x`, sleeper and support forces at the nearest sleeper.
    ///
    /// # Errors
    /// [`TrackError::OffTrack`].
    pub fn new(system: &TrackSystem, x_m: f64) -> Result<Self, TrackError> {
        let dofs = system.dofs();
        let rail = system.locate(x_m)?;
        let p: &Track = &system.params;
        let moment = dofs
            .bending_moment_at(x_m, p.rail.bending_stiffness_nm2())
            .ok_or(TrackError::OffTrack {
                x_m,
                length_m: system.length_m(),
            })?;
        let s = dofs.nearest_sleeper(x_m);
        Ok(Self {
            x_m,
            rail,
            moment,
            supports: SleeperSupports::at(system, s),
            structure: dofs
                .locate_deck(x_m)
                .map(|p| (StructureKind::Deck, p))
                .or_else(|| dofs.locate_slab(x_m).map(|p| (StructureKind::Slab, p))),
            local_x_m: x_m,
            bubble: RailBubble::vertical(p, dofs),
        })
    }

    /// The structure under the probe in `state` (zero on the ground).
    #[must_use]
    pub fn structure_values(&self, s: &TrackState) -> StructureValues {
        self.structure
            .as_ref()
            .map_or_else(StructureValues::default, |(kind, p)| StructureValues {
                kind: *kind,
                disp_m: p.interpolate(&s.u),
                vel_m_s: p.interpolate(&s.v),
                acc_m_s2: p.interpolate(s.acceleration()),
            })
    }

    /// The pad force `k_p (w − z) + c_p (ẇ − ż)` and the ballast force at the probe's sleeper
    /// in `state`, N (the support forces of [`Self::values`] alone).
    #[must_use]
    pub fn support_forces(&self, s: &TrackState) -> (f64, f64) {
        self.supports.forces(s)
    }

    /// The probe's values in `state`.
    #[must_use]
    pub fn values(&self, s: &TrackState) -> ProbeValues {
        let z = self.supports.sleeper_dof();
        let (pad_force_n, ballast_force_n) = self.supports.forces(s);
        ProbeValues {
            x_m: self.x_m,
            rail_disp_m: self.rail.interpolate(&s.u)
                + self
                    .bubble
                    .deflection_under(self.local_x_m, &s.load_x_m, &s.load_n),
            rail_vel_m_s: self.rail.interpolate(&s.v),
            rail_acc_m_s2: self.rail.interpolate(s.acceleration()),
            sleeper_disp_m: s.u[z],
            sleeper_vel_m_s: s.v[z],
            sleeper_acc_m_s2: s.acceleration()[z],
            pad_force_n,
            ballast_force_n,
            rail_moment_n_m: self.moment.apply(&s.u),
        }
    }
}

use crate::scenario::model::WINDOW_MARGIN_M;

/// The moving window of a [`ModalTrack`]: which stretch of the line is modelled.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Window {
    /// Bays modelled.
    bays: usize,
    /// Bays of the line.
    line_bays: usize,
    /// DOFs of one bay (a period of the DOF map).
    dofs_per_bay: usize,
}

/// One decoupled track system with its committed state `state`, a tentative `next`, the state
/// to reset to (`initial`) and its probes: the whole track of a one-rail model, or the
/// symmetric or the antisymmetric part of a two-rail one ([`LocalTrack`]).
///
/// ## Moving window (`track.window_m > 0`)
/// Then `track.length_m` is the line and the model is a window of `window_m` (whole bays) that
/// follows the wheels: every position given to and returned by this type is on the line. At
/// [`Self::begin`] and [`Self::set_static`] the window is placed with the wheels' centre at its
/// centre (to the nearest sleeper, and never beyond the ends of the line); when that moves it
/// by `k` bays, the state is shifted by `k` bays (`k (2 n_e + 1)` DOFs), the bays left behind
/// are dropped and the new bays ahead start at rest (the equilibrium under the track's own
/// weight). The window keeps at least [`WINDOW_MARGIN_M`] of track before the first wheel and
/// behind the last ([`TrackError::WindowTooShort`] otherwise). Supports and zones stay fixed to
/// the line: the window takes those of the stretch it covers, and its matrices are assembled and
/// factorized again after a shift only when that stretch's supports differ from the previous
/// ones (never on a uniform line). Probes stay fixed on the line; outside the window their values
/// are NaN.
#[derive(Debug, Clone)]
pub struct ModalTrack {
    /// The line (for a window: the whole line; `system.params` is the modelled stretch).
    line: Track,
    window: Option<Window>,
    system: TrackSystem,
    stepper: TrackStepper,
    /// Committed state.
    state: TrackState,
    /// Output of the last `finish`.
    next: TrackState,
    initial: TrackState,
    /// `next` holds a finished step that is not committed.
    pending: bool,
    /// Probe positions on the line, m.
    probe_x_m: Vec<f64>,
    /// The probes inside the modelled stretch.
    probes: Vec<Option<Probe>>,
    x_end: Vec<RailPoint>,
    rail_disp: Vec<f64>,
    /// Scratch: positions in model coordinates.
    local_x: Vec<f64>,
    /// Laws of the hanging sleepers' supports for the step of the last `begin`.
    support_laws: Vec<crate::contact::ContactLaw>,
    /// The 3-D track's lateral–torsional half (`track.model = "3d"`).
    lateral: Option<LateralPart>,
    /// The rail elements' own response to the loads they carry.
    bubble: RailBubble,
}

impl ModalTrack {
    /// Assembles the track (the window at the start of the line, for a moving window),
    /// factorizes its step for `integrator` and `dt_s`, with room for `max_wheels` wheels and
    /// probes at `probes_x_m` (on the line); the state is at rest. A 3-D track
    /// (`track.model = "3d"`) gets its lateral–torsional half with sleepers that move
    /// laterally (one rail).
    ///
    /// # Errors
    /// A probe off the line, or a singular effective stiffness.
    pub fn new(
        track: &Track,
        integrator: &dyn Integrator,
        dt_s: f64,
        max_wheels: usize,
        probes_x_m: &[f64],
    ) -> Result<Self, TrackError> {
        Self::new_part(
            track,
            integrator,
            dt_s,
            max_wheels,
            probes_x_m,
            SleeperLateral::Free,
        )
    }

    /// As [`Self::new`], for a part of a two-rail track whose sleepers move laterally or not
    /// (the symmetric and the antisymmetric part, [`LocalTrack`]).
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn new_part(
        track: &Track,
        integrator: &dyn Integrator,
        dt_s: f64,
        max_wheels: usize,
        probes_x_m: &[f64],
        sleepers: SleeperLateral,
    ) -> Result<Self, TrackError> {
        let line = Track {
            origin_sleepers: 0,
            ..track.clone()
        };
        let window = line.window_bays().map(|bays| Window {
            bays,
            line_bays: line.bays(),
            dofs_per_bay: 2 * line.elements_per_bay + 1,
        });
        let stretch = Self::stretch(&line, window.as_ref(), 0);
        let system = TrackSystem::new(&stretch);
        let stepper = TrackStepper::new(&system, integrator, dt_s, max_wheels)?;
        let lateral = match line.model {
            TrackModel::Vertical => None,
            TrackModel::ThreeD => Some(LateralPart::new(
                &stretch,
                sleepers,
                *stepper.coefficients(),
                max_wheels,
            )?),
        };
        let n = system.n_dof();
        let h = system.hanging.len();
        // The Arnold–Brüls form keeps the end-of-step accelerations too: room for them once.
        let acc = if stepper.coefficients().end_acceleration.is_some() {
            n
        } else {
            0
        };
        let zeros = || {
            let mut s = TrackState::zeros(n);
            s.load_x_m.reserve(max_wheels);
            s.load_n.reserve(max_wheels);
            s.support_n.resize(h, 0.0);
            s.acc.reserve(acc);
            s
        };
        let support_laws = system.hanging.iter().map(|s| s.law(0.0, 0.0)).collect();
        let bubble = RailBubble::vertical(&stretch, system.dofs());
        let mut t = Self {
            line,
            window,
            system,
            stepper,
            state: zeros(),
            next: zeros(),
            initial: zeros(),
            pending: false,
            probe_x_m: Vec::new(),
            probes: Vec::new(),
            x_end: Vec::with_capacity(max_wheels),
            rail_disp: vec![0.0; max_wheels],
            local_x: Vec::with_capacity(max_wheels),
            support_laws,
            lateral,
            bubble,
        };
        t.set_probes(probes_x_m)?;
        Ok(t)
    }

    /// The next `begin` computes the history terms from the committed state (the last finish's
    /// are not those of the committed state).
    fn invalidate_steps(&mut self) {
        self.stepper.invalidate();
        if let Some(l) = &mut self.lateral {
            l.invalidate();
        }
    }

    /// The parameters of the stretch of `line` modelled from sleeper `origin`.
    fn stretch(line: &Track, window: Option<&Window>, origin: usize) -> Track {
        match window {
            None => line.clone(),
            Some(w) => Track {
                length_m: w.bays as f64 * line.sleeper_spacing_m,
                window_m: 0.0,
                origin_sleepers: origin,
                ..line.clone()
            },
        }
    }

    /// Length of the line, m (for a moving window, not of the modelled stretch).
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.line.modelled_length_m()
    }

    /// The line's parameters (for a moving window, [`Self::system`] holds those of the modelled
    /// stretch).
    #[must_use]
    pub fn line(&self) -> &Track {
        &self.line
    }

    /// Where the modelled stretch starts on the line, m (0 without a moving window).
    #[must_use]
    pub fn origin_m(&self) -> f64 {
        self.system.params.origin_sleepers as f64 * self.line.sleeper_spacing_m
    }

    /// The assembled track (for a moving window: of the stretch modelled now).
    #[must_use]
    pub fn system(&self) -> &TrackSystem {
        &self.system
    }

    /// The factorized step.
    #[must_use]
    pub fn stepper(&self) -> &TrackStepper {
        &self.stepper
    }

    /// The committed state.
    #[must_use]
    pub fn state(&self) -> &TrackState {
        &self.state
    }

    /// The output of the last [`Self::finish`] (the committed state after [`Self::commit`]).
    #[must_use]
    pub fn next_state(&self) -> &TrackState {
        &self.next
    }

    /// The state [`Self::reset`] returns to.
    #[must_use]
    pub fn initial_state(&self) -> &TrackState {
        &self.initial
    }

    /// The probe positions on the line, m.
    #[must_use]
    pub fn probe_x_m(&self) -> &[f64] {
        &self.probe_x_m
    }

    /// Replaces the probes by those at `probes_x_m` (on the line).
    ///
    /// # Errors
    /// A probe off the line; nothing changes then.
    pub fn set_probes(&mut self, probes_x_m: &[f64]) -> Result<(), TrackError> {
        let len = self.length_m();
        for &x in probes_x_m {
            if !(0.0..=len).contains(&x) {
                return Err(TrackError::OffTrack {
                    x_m: x,
                    length_m: len,
                });
            }
        }
        self.probe_x_m = probes_x_m.to_vec();
        self.locate_probes()
    }

    fn locate_probes(&mut self) -> Result<(), TrackError> {
        let o = self.origin_m();
        let w = self.system.length_m();
        let mut probes = std::mem::take(&mut self.probes);
        probes.clear();
        for &x in &self.probe_x_m {
            let xl = x - o;
            if self.window.is_some() && !(0.0..=w).contains(&xl) {
                probes.push(None);
                continue;
            }
            match Probe::new(&self.system, xl.clamp(0.0, w)) {
                Ok(mut p) => {
                    p.x_m = x;
                    probes.push(Some(p));
                }
                Err(e) => {
                    self.probes = probes;
                    return Err(e);
                }
            }
        }
        self.probes = probes;
        Ok(())
    }

    /// Static equilibrium under point loads `(x_m, P_n)` becomes the committed and the initial
    /// state (a moving window is first placed around the loads).
    ///
    /// # Errors
    /// A load off the track (or a window too short for the loads) or a singular stiffness;
    /// nothing changes then.
    pub fn set_static(&mut self, loads: &[(f64, f64)]) -> Result<(), TrackError> {
        self.set_static_3d(loads, &[])
    }

    /// As [`Self::set_static`], with the lateral loads `lateral` (line positions) on a 3-D
    /// track's lateral–torsional half (which is otherwise at rest, unloaded).
    ///
    /// # Errors
    /// As [`Self::set_static`], and lateral loads on a vertical track
    /// ([`TrackError::NeedsThreeD`]).
    pub fn set_static_3d(
        &mut self,
        loads: &[(f64, f64)],
        lateral: &[LateralLoad],
    ) -> Result<(), TrackError> {
        if self.lateral.is_none() && !lateral.is_empty() {
            return Err(TrackError::NeedsThreeD {
                what: "lateral static loads".into(),
            });
        }
        let xs: Vec<f64> = loads.iter().map(|l| l.0).collect();
        let target = self.target_origin(&xs)?;
        let before = (
            self.system.clone(),
            self.stepper.clone(),
            self.state.origin_sleepers,
            self.lateral.clone(),
        );
        self.move_to(target, false)?;
        let o = self.origin_m();
        let local: Vec<(f64, f64)> = loads.iter().map(|&(x, p)| (x - o, p)).collect();
        let local_lateral: Vec<LateralLoad> = lateral
            .iter()
            .map(|l| LateralLoad {
                x_m: l.x_m - o,
                ..*l
            })
            .collect();
        let stretch = self.system.params.clone();
        let solved = self.system.static_state(&local).and_then(|s| {
            if let Some(lat) = &mut self.lateral {
                lat.set_static(&stretch, &local_lateral)?;
            }
            Ok(s)
        });
        let mut s = match solved {
            Ok(s) => s,
            Err(e) => {
                (
                    self.system,
                    self.stepper,
                    self.state.origin_sleepers,
                    self.lateral,
                ) = before;
                let _ = self.locate_probes();
                return Err(e);
            }
        };
        s.origin_sleepers = self.system.params.origin_sleepers;
        let m = self.stepper.max_wheels();
        s.load_x_m.reserve(m);
        s.load_n.reserve(m);
        s.support_n.reserve(self.system.hanging.len());
        if self.stepper.coefficients().end_acceleration.is_some() {
            s.acc.reserve(s.u.len());
        }
        self.initial.clone_from(&s);
        self.state = s;
        self.pending = false;
        self.invalidate_steps();
        Ok(())
    }

    /// Copies `state` and `initial` (states of this track, as [`Self::state`] and
    /// [`Self::initial_state`] returned them) in, without allocating (unless a moving window
    /// must be placed elsewhere for them).
    ///
    /// # Errors
    /// States of another size or beyond the line; nothing changes then.
    pub fn copy_states_from(
        &mut self,
        state: &TrackState,
        initial: &TrackState,
    ) -> Result<(), TrackError> {
        self.check_states(state, initial)?;
        if state.origin_sleepers != self.system.params.origin_sleepers {
            self.move_to(state.origin_sleepers, false)?;
        }
        self.state.clone_from(state);
        self.initial.clone_from(initial);
        self.pending = false;
        self.invalidate_steps();
        Ok(())
    }

    /// Whether `state` and `initial` fit this track ([`Self::copy_states_from`] would take
    /// them: their sizes, and a window's origin on the line).
    ///
    /// # Errors
    /// [`TrackError::StateSize`], or [`TrackError::OffTrack`] for a window's origin.
    pub fn check_states(&self, state: &TrackState, initial: &TrackState) -> Result<(), TrackError> {
        let n = self.system.n_dof();
        for s in [state, initial] {
            if s.u.len() != n
                || s.v.len() != n
                || s.a.len() != n
                || !(s.acc.is_empty() || s.acc.len() == n)
            {
                return Err(TrackError::StateSize {
                    got: s.u.len(),
                    expected: n,
                });
            }
            let max = self.window.as_ref().map_or(0, |w| w.line_bays - w.bays);
            if s.origin_sleepers > max {
                return Err(TrackError::OffTrack {
                    x_m: s.origin_sleepers as f64 * self.line.sleeper_spacing_m,
                    length_m: self.length_m(),
                });
            }
        }
        Ok(())
    }

    /// Back to the initial state.
    pub fn reset(&mut self) {
        if self.initial.origin_sleepers != self.system.params.origin_sleepers {
            // The supports of a stretch the track was factorized for once: cannot fail.
            let _ = self.move_to(self.initial.origin_sleepers, false);
        }
        if let Some(l) = &mut self.lateral {
            l.reset();
        }
        self.state.clone_from(&self.initial);
        self.pending = false;
        self.invalidate_steps();
    }

    /// The window origin (sleepers) that centres the wheels at `xs` (line positions).
    fn target_origin(&self, xs: &[f64]) -> Result<usize, TrackError> {
        let len = self.length_m();
        for &x in xs {
            if !(x.is_finite() && (0.0..=len).contains(&x)) {
                return Err(TrackError::OffTrack {
                    x_m: x,
                    length_m: len,
                });
            }
        }
        let Some(w) = &self.window else {
            return Ok(0);
        };
        if xs.is_empty() {
            return Ok(self.system.params.origin_sleepers);
        }
        let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let s = self.line.sleeper_spacing_m;
        let wl = w.bays as f64 * s;
        let needed = hi - lo + 2.0 * WINDOW_MARGIN_M;
        if needed > wl {
            return Err(TrackError::WindowTooShort {
                window_m: wl,
                span_m: hi - lo,
                margin_m: WINDOW_MARGIN_M,
                needed_m: needed,
            });
        }
        let centre = 0.5 * (lo + hi);
        let o = ((centre - 0.5 * wl) / s).round().max(0.0) as usize;
        Ok(o.min(w.line_bays - w.bays))
    }

    /// Moves the modelled stretch to start at sleeper `target` of the line; with `shift`, the
    /// committed state moves with it (bays that stay keep their state, new ones start at
    /// rest). Reassembles and refactorizes only when the new stretch's supports differ.
    fn move_to(&mut self, target: usize, shift: bool) -> Result<(), TrackError> {
        let Some(w) = self.window else {
            return Ok(());
        };
        let from = self.system.params.origin_sleepers;
        if target == from {
            return Ok(());
        }
        // A uniform line looks the same from every sleeper: no new matrices (and no
        // allocation). Elsewhere the stretch is re-assembled when its supports change.
        let line = &self.line;
        let same = line.zones.is_empty()
            || (0..=w.bays)
                .all(|i| line.support_of_sleeper(from + i) == line.support_of_sleeper(target + i));
        if same {
            self.system.params.origin_sleepers = target;
        } else {
            let params = Self::stretch(&self.line, Some(&w), target);
            let system = TrackSystem::new(&params);
            let stepper = TrackStepper::with_coefficients(
                &system,
                *self.stepper.coefficients(),
                self.stepper.max_wheels(),
            )?;
            if let Some(l) = &mut self.lateral {
                l.reassemble(&params)?;
            }
            self.system = system;
            self.stepper = stepper;
        }
        if shift {
            let k = target as i64 - from as i64;
            let d = (k.unsigned_abs() as usize) * w.dofs_per_bay;
            let ds = k as f64 * self.line.sleeper_spacing_m;
            let st = &mut self.state;
            for v in [&mut st.u, &mut st.v, &mut st.a, &mut st.acc] {
                crate::track::fem::shift_rows(v, k, d);
            }
            for x in &mut st.load_x_m {
                *x -= ds;
            }
            st.origin_sleepers = target;
            if let Some(l) = &mut self.lateral {
                l.shift(k);
            }
            self.pending = false;
        }
        self.invalidate_steps();
        self.locate_probes()
    }

    /// Converts line positions to the modelled stretch's (into `local_x`).
    fn fill_local(&mut self, xs: &[f64]) {
        let o = self.origin_m();
        self.local_x.clear();
        self.local_x.extend(xs.iter().map(|x| x - o));
    }

    /// First half of a step from the committed state with wheels at `x_c` (collocation
    /// positions on the line): afterwards [`Self::w_free`] and [`Self::compliance`] hold
    /// `w = w_free + H Q`. Reuses the history terms of the last commit when there is one. A
    /// moving window follows the wheels first.
    ///
    /// # Errors
    /// A wheel off the track or too many wheels; nothing changes then.
    pub fn begin(&mut self, x_c: &[f64]) -> Result<(), TrackError> {
        if self.window.is_some() {
            let target = self.target_origin(x_c)?;
            if target != self.system.params.origin_sleepers {
                self.move_to(target, true)?;
            }
        }
        if self.pending {
            self.invalidate_steps();
        }
        let mut local = std::mem::take(&mut self.local_x);
        let o = self.origin_m();
        local.clear();
        local.extend(x_c.iter().map(|x| x - o));
        let mut r = match self.stepper.begin_continuing(&self.system, &local) {
            Err(TrackError::NotContinuing) => self.stepper.begin(&self.system, &self.state, &local),
            r => r,
        };
        if let (Ok(()), Some(l)) = (&r, &mut self.lateral) {
            r = l.begin(&local);
        }
        self.local_x = local;
        r.map_err(|e| self.on_line(e))?;
        self.add_bubbles();
        // The supports' collocation velocity is affine in their displacement within the step.
        let c = *self.stepper.coefficients();
        let s = &self.state;
        for (law, hs) in self.support_laws.iter_mut().zip(&self.system.hanging) {
            let d = hs.dof;
            let offset = c.vq[0] * s.u[d] + c.vq[1] * s.v[d] + c.vq[2] * s.a[d];
            *law = hs.law(c.k_damp, offset);
        }
        Ok(())
    }

    /// The nodes see a wheel inside an element as its nodal loads: the element's own (clamped)
    /// response between the wheels it carries completes the compliance of the last `begin`.
    fn add_bubbles(&mut self) {
        let (b, x) = (self.bubble, &self.local_x);
        for (i, &xi) in x.iter().enumerate() {
            for (j, &xj) in x.iter().enumerate() {
                if let Some((a, c)) = b.pair(xi, xj) {
                    self.stepper.add_compliance(i, j, b.clamped(a, c));
                }
            }
        }
    }

    /// An error about a modelled-stretch position, in line positions.
    fn on_line(&self, e: TrackError) -> TrackError {
        match e {
            TrackError::OffTrack { x_m, .. } => TrackError::OffTrack {
                x_m: x_m + self.origin_m(),
                length_m: self.length_m(),
            },
            e => e,
        }
    }

    /// Rail displacement under each wheel at its last located end position, m.
    #[must_use]
    pub fn rail_disp(&self) -> &[f64] {
        &self.rail_disp[..self.x_end.len()]
    }

    /// Laws of the hanging sleepers' supports for the step of the last [`Self::begin`].
    #[must_use]
    pub fn support_laws(&self) -> &[crate::contact::ContactLaw] {
        &self.support_laws
    }

    /// Rail displacement under each wheel without contact forces, m (after [`Self::begin`]).
    #[must_use]
    pub fn w_free(&self) -> &[f64] {
        self.stepper.w_free()
    }

    /// Rail compliance under the wheels, row-major `m × m`, m/N (after [`Self::begin`]).
    #[must_use]
    pub fn compliance(&self) -> &[f64] {
        self.stepper.compliance()
    }

    /// Second half of a step: the contact forces `q_n` (N) give the state at `t + Δt` in
    /// [`Self::next_state`]; the committed state is unchanged until [`Self::commit`].
    pub fn finish(&mut self, q_n: &[f64]) {
        self.finish_3d(q_n, &[]);
    }

    /// As [`Self::finish`], with the lateral loads `f` at the lateral points of the last
    /// [`Self::begin`] (lateral forces N, then moments N·m; [`LateralPart::begin`]); a 3-D
    /// track's lateral half steps unloaded without them, a vertical track ignores them.
    pub fn finish_3d(&mut self, q_n: &[f64], f: &[f64]) {
        self.stepper.finish(&self.state, q_n, &mut self.next);
        self.next.origin_sleepers = self.state.origin_sleepers;
        if let Some(l) = &mut self.lateral {
            l.finish(f);
        }
        self.pending = true;
    }

    /// A whole step under prescribed loads `p_n` (N) at `x_c` (collocation positions on the
    /// line; a load off the modelled track does nothing): the state at `t + Δt` in
    /// [`Self::next_state`], committed by [`Self::commit`]. A vertical track without a moving
    /// window (moving loads are refused elsewhere).
    pub fn step_loads(&mut self, x_c: &[f64], p_n: &[f64]) {
        if self.pending {
            self.invalidate_steps();
        }
        self.fill_local(x_c);
        self.stepper.step_loads(
            &self.system,
            &self.state,
            &self.local_x,
            p_n,
            &mut self.next,
        );
        self.next.origin_sleepers = self.state.origin_sleepers;
        self.pending = true;
    }

    /// The deck under `x_m` (on the line): displacement, velocity and acceleration, m, m/s,
    /// m/s² (downward positive), in the committed state (`tentative`: the last finished one);
    /// `None` off the decks.
    #[must_use]
    pub fn deck_at(&self, x_m: f64, tentative: bool) -> Option<(f64, f64, f64)> {
        let pt = self.system.dofs().locate_deck(x_m - self.origin_m())?;
        Some(self.motion_at(&pt, tentative))
    }

    /// The structure under probe `i` (deck, slab or ground) in the committed state
    /// (`tentative`: the last finished one); the ground outside a moving window.
    #[must_use]
    pub fn structure_probe(&self, i: usize, tentative: bool) -> StructureValues {
        let s = if tentative { &self.next } else { &self.state };
        self.probes
            .get(i)
            .and_then(Option::as_ref)
            .map_or_else(StructureValues::default, |p| p.structure_values(s))
    }

    /// The supports of every sleeper (fastener) of the modelled track, for envelopes along the
    /// line (`None` with a moving window: its sleepers change).
    #[must_use]
    pub fn sleeper_supports(&self) -> Option<Vec<SleeperSupports>> {
        if self.window.is_some() {
            return None;
        }
        let n = self.system.dofs().sleeper.len();
        Some(
            (0..n)
                .map(|i| SleeperSupports::at(&self.system, i))
                .collect(),
        )
    }

    /// Whether each sleeper (fastener) of the modelled track rests on a bridge deck.
    #[must_use]
    pub fn sleepers_on_deck(&self) -> Vec<bool> {
        let d = self.system.dofs();
        (0..d.sleeper.len())
            .map(|i| d.decks.sleeper_node.get(i).is_some_and(Option::is_some))
            .collect()
    }

    /// The pad and ballast force at every sleeper of `supports` ([`Self::sleeper_supports`]) in
    /// the committed state, N, into `pad` and `ballast`.
    pub fn support_forces(
        &self,
        supports: &[SleeperSupports],
        pad: &mut [f64],
        ballast: &mut [f64],
    ) {
        for ((s, f), b) in supports.iter().zip(pad).zip(ballast) {
            (*f, *b) = s.forces(&self.state);
        }
    }

    /// Whether the track has a structure that moves: a deck or a slab.
    #[must_use]
    pub fn has_structure(&self) -> bool {
        let d = self.system.dofs();
        !d.decks.nodes.is_empty() || !d.slab_rot.is_empty()
    }

    /// Displacement, velocity and acceleration of the point `pt` in the committed state
    /// (`tentative`: the last finished one).
    fn motion_at(&self, pt: &RailPoint, tentative: bool) -> (f64, f64, f64) {
        let s = if tentative { &self.next } else { &self.state };
        (
            pt.interpolate(&s.u),
            pt.interpolate(&s.v),
            pt.interpolate(s.acceleration()),
        )
    }

    /// The largest |deck acceleration| over the nodes of every deck in the committed state,
    /// m/s², and where, m (`None` without a deck).
    #[must_use]
    pub fn deck_max_abs_acc(&self) -> Option<(f64, f64)> {
        let d = &self.system.dofs().decks;
        let a = self.state.acceleration();
        d.nodes
            .iter()
            .filter_map(|n| n.w.map(|w| (a[w].abs(), n.x_m + self.origin_m())))
            .fold(None, |best: Option<(f64, f64)>, (v, x)| match best {
                Some((b, _)) if b >= v => best,
                _ => Some((v, x)),
            })
    }

    /// Makes the last finished step the committed state.
    pub fn commit(&mut self) {
        if self.pending {
            std::mem::swap(&mut self.state, &mut self.next);
            if let Some(l) = &mut self.lateral {
                l.commit();
            }
            self.pending = false;
        }
    }

    /// The 3-D track's lateral–torsional half (`None` on a vertical track).
    #[must_use]
    pub fn lateral(&self) -> Option<&LateralPart> {
        self.lateral.as_ref()
    }

    /// The rail's lateral and roll motion at `x_m` (on the line) in the committed state
    /// (`tentative`: the last finished one); zero on a vertical track.
    ///
    /// # Errors
    /// [`TrackError::OffTrack`] (also outside a moving window).
    pub fn lateral_at(&self, x_m: f64, tentative: bool) -> Result<LateralValues, TrackError> {
        let xl = x_m - self.origin_m();
        match &self.lateral {
            None => {
                self.system.locate(xl).map_err(|e| self.on_line(e))?;
                Ok(LateralValues::default())
            }
            Some(l) => l.at(xl, tentative).map_err(|e| self.on_line(e)),
        }
    }

    /// Probe `i`'s lateral and roll motion (NaN outside the moving window or for a probe that
    /// does not exist; zero on a vertical track).
    #[must_use]
    pub fn lateral_probe(&self, i: usize, tentative: bool) -> LateralValues {
        match self.probes.get(i) {
            Some(Some(p)) => self
                .lateral_at(p.x_m, tentative)
                .unwrap_or_else(|_| LateralValues::nan()),
            _ => LateralValues::nan(),
        }
    }

    /// Probe `i`'s values in the committed state (`tentative`: in the last finished one); NaN
    /// for a probe outside the moving window.
    #[must_use]
    pub fn probe_values(&self, i: usize, tentative: bool) -> ProbeValues {
        let s = if tentative { &self.next } else { &self.state };
        match self.probes.get(i) {
            Some(Some(p)) => p.values(s),
            Some(None) => ProbeValues {
                x_m: self.probe_x_m[i],
                ..ProbeValues::nan()
            },
            None => ProbeValues::nan(),
        }
    }

    /// Rail displacement, velocity and acceleration at `x_m` (on the line) in the committed
    /// state (`tentative`: the last finished one).
    ///
    /// # Errors
    /// [`TrackError::OffTrack`] (also outside a moving window).
    pub fn rail_at(&self, x_m: f64, tentative: bool) -> Result<(f64, f64, f64), TrackError> {
        let x = x_m - self.origin_m();
        let pt = self.system.locate(x).map_err(|e| self.on_line(e))?;
        let (u, v, a) = self.motion_at(&pt, tentative);
        let s = if tentative { &self.next } else { &self.state };
        let b = self.bubble.deflection_under(x, &s.load_x_m, &s.load_n);
        Ok((u + b, v, a))
    }

    /// Locates the wheels' end-of-step positions (line) and reads the rail under them.
    ///
    /// # Errors
    /// A position off the modelled stretch.
    pub fn locate_ends(&mut self, x_end: &[f64]) -> Result<(), TrackError> {
        self.fill_local(x_end);
        self.x_end.clear();
        for j in 0..self.local_x.len() {
            match self.system.locate(self.local_x[j]) {
                Ok(p) => self.x_end.push(p),
                Err(e) => return Err(self.on_line(e)),
            }
        }
        let (s, bubble) = (&self.state, &self.bubble);
        for (j, pt) in self.x_end.iter().enumerate() {
            self.rail_disp[j] = pt.interpolate(&s.u)
                + bubble.deflection_under(self.local_x[j], &s.load_x_m, &s.load_n);
        }
        Ok(())
    }
}

/// The track of this process: one rail, or two rails on shared rigid sleepers.
///
/// ## Two rails (`track.rails = 2`)
/// Both rails are identical and the sleeper is symmetric about the track's centre line, so the
/// two-rail track splits exactly into two independent one-rail tracks: the **symmetric** part
/// `s = (w₀ + w₁)/2` rests on sleepers of half the sleeper mass (heave `z`), the
/// **antisymmetric** part `a = (w₀ − w₁)/2` on sleepers of mass `2 I_φ / b²` whose displacement is
/// the rail seat's `φ b/2` from the roll `φ` (`b` = `track.rail_spacing_m`, `I_φ` =
/// `track.sleeper.roll_inertia_kg_m2`); pads and ballast are those of one rail seat in both. A
/// force `Q` on rail `r` loads the symmetric part with `Q/2` and the antisymmetric one with
/// `σ_r Q/2` (`σ₀ = +1`, `σ₁ = −1`), and the rail under a wheel is `w = s + σ_r a`: the
/// compliance under the wheels is `H_ij = (H^s_ij + σ_i σ_j H^a_ij)/2`. Every state, probe and
/// force is combined the same way. Each part is a [`ModalTrack`] (its own factorization, the
/// same moving window).
#[derive(Debug, Clone)]
pub struct LocalTrack {
    /// One rail: the track; two rails: the symmetric and the antisymmetric part.
    modes: Vec<ModalTrack>,
    /// Rail of each wheel (0 or 1).
    rails: Vec<u8>,
    /// Half the rail spacing, m (two rails).
    half_gauge_m: f64,
    w_free: Vec<f64>,
    h: Vec<f64>,
    rail_disp: Vec<f64>,
    q_mode: Vec<f64>,
    /// 3-D track, after `begin`: the free responses at the wheels' lateral points on their
    /// rails, `[surface₀ … surfaceₙ₋₁, roll₀ … rollₙ₋₁]`.
    lat_free: Vec<f64>,
    /// The compliance between them, row-major `2n × 2n`.
    lat_g: Vec<f64>,
    /// Scratch: a part's lateral loads.
    lat_f: Vec<f64>,
    /// 3-D track, after `begin`: the collocation-velocity offsets of the points of `lat_free`.
    lat_r: Vec<f64>,
}

/// `σ_r`: +1 on rail 0, −1 on rail 1.
fn sign(rail: u8) -> f64 {
    if rail == 0 {
        1.0
    } else {
        -1.0
    }
}

impl LocalTrack {
    /// Assembles the track (one rail, or the two parts of a two-rail track), factorizes its step
    /// for `integrator` and `dt_s`, with room for `max_wheels` wheels and probes at `probes_x_m`
    /// (on the line, rail 0); the state is at rest. Every wheel is on rail 0 until
    /// [`Self::set_rails`].
    ///
    /// # Errors
    /// A probe off the line, or a singular effective stiffness.
    pub fn new(
        track: &Track,
        integrator: &dyn Integrator,
        dt_s: f64,
        max_wheels: usize,
        probes_x_m: &[f64],
    ) -> Result<Self, TrackError> {
        let modes = if track.rails == 2 {
            let (sym, anti) = two_rail_parts(track);
            vec![
                ModalTrack::new_part(
                    &sym,
                    integrator,
                    dt_s,
                    max_wheels,
                    probes_x_m,
                    SleeperLateral::Free,
                )?,
                ModalTrack::new_part(
                    &anti,
                    integrator,
                    dt_s,
                    max_wheels,
                    probes_x_m,
                    SleeperLateral::Held,
                )?,
            ]
        } else {
            vec![ModalTrack::new(
                track, integrator, dt_s, max_wheels, probes_x_m,
            )?]
        };
        Ok(Self {
            modes,
            rails: Vec::with_capacity(max_wheels),
            half_gauge_m: 0.5 * track.rail_spacing_m,
            w_free: vec![0.0; max_wheels],
            h: vec![0.0; max_wheels * max_wheels],
            rail_disp: vec![0.0; max_wheels],
            q_mode: vec![0.0; max_wheels],
            lat_free: vec![0.0; 2 * max_wheels],
            lat_g: vec![0.0; 4 * max_wheels * max_wheels],
            lat_f: vec![0.0; 2 * max_wheels],
            lat_r: vec![0.0; 2 * max_wheels],
        })
    }

    /// Whether the track is 3-D (`track.model = "3d"`: the rails bend laterally and twist).
    #[must_use]
    pub fn is_3d(&self) -> bool {
        self.modes[0].lateral().is_some()
    }

    /// The factor of part `k`'s load and response for a wheel on `rail`: 1 for one rail;
    /// two rails: ½ and ½ σ_r for the loads, 1 and σ_r for the responses (`load`).
    fn part_factor(&self, k: usize, rail: u8, load: bool) -> f64 {
        if self.modes.len() == 1 {
            return 1.0;
        }
        let g = if k == 0 { 1.0 } else { sign(rail) };
        if load {
            0.5 * g
        } else {
            g
        }
    }

    /// Number of rails (1 or 2).
    #[must_use]
    pub fn n_rails(&self) -> usize {
        self.modes.len()
    }

    /// Sets the rail of every wheel (0 or 1; one-rail tracks take 0 only). Wheels beyond
    /// `rails.len()` are on rail 0.
    ///
    /// # Errors
    /// A rail index the track does not have ([`TrackError::Rail`]).
    pub fn set_rails(&mut self, rails: &[u8]) -> Result<(), TrackError> {
        if let Some((j, &r)) = rails
            .iter()
            .enumerate()
            .find(|(_, &r)| r as usize >= self.modes.len())
        {
            return Err(TrackError::Rail {
                wheel: j,
                rail: r,
                rails: self.modes.len(),
            });
        }
        self.rails.clear();
        self.rails.extend_from_slice(rails);
        Ok(())
    }

    /// The rail of wheel `j`.
    #[must_use]
    pub fn rail_of(&self, j: usize) -> u8 {
        self.rails.get(j).copied().unwrap_or(0)
    }

    /// Length of the line, m.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.modes[0].length_m()
    }

    /// The line's parameters (as the scenario gives them).
    #[must_use]
    pub fn line(&self) -> &Track {
        self.modes[0].line()
    }

    /// Where the modelled stretch starts on the line, m.
    #[must_use]
    pub fn origin_m(&self) -> f64 {
        self.modes[0].origin_m()
    }

    /// The parts: one for a one-rail track, the symmetric and the antisymmetric one for two.
    #[must_use]
    pub fn parts(&self) -> &[ModalTrack] {
        &self.modes
    }

    /// The assembled track of the first part (for one rail: the track).
    #[must_use]
    pub fn system(&self) -> &TrackSystem {
        self.modes[0].system()
    }

    /// DOFs modelled (of both parts for two rails).
    #[must_use]
    pub fn n_dof(&self) -> usize {
        self.modes.iter().map(|m| m.system().n_dof()).sum()
    }

    /// The integrator constants.
    #[must_use]
    pub fn coefficients(&self) -> &crate::integrate::StepCoefficients {
        self.modes[0].stepper().coefficients()
    }

    fn joined(&self, f: impl Fn(&ModalTrack) -> &TrackState) -> TrackState {
        if self.modes.len() == 1 {
            return f(&self.modes[0]).clone();
        }
        let (a, b) = (f(&self.modes[0]), f(&self.modes[1]));
        let cat = |x: &[f64], y: &[f64]| [x, y].concat();
        TrackState {
            u: cat(&a.u, &b.u),
            v: cat(&a.v, &b.v),
            a: cat(&a.a, &b.a),
            acc: if a.acc.is_empty() && b.acc.is_empty() {
                Vec::new()
            } else {
                cat(a.acceleration(), b.acceleration())
            },
            load_x_m: cat(&a.load_x_m, &b.load_x_m),
            load_n: cat(&a.load_n, &b.load_n),
            support_n: cat(&a.support_n, &b.support_n),
            origin_sleepers: a.origin_sleepers,
        }
    }

    /// The committed state (two rails: the symmetric part's vectors, then the antisymmetric
    /// part's).
    #[must_use]
    pub fn state(&self) -> TrackState {
        self.joined(ModalTrack::state)
    }

    /// The state [`Self::reset`] returns to (as [`Self::state`]).
    #[must_use]
    pub fn initial_state(&self) -> TrackState {
        self.joined(ModalTrack::initial_state)
    }

    fn split(&self, s: &TrackState) -> Result<Vec<TrackState>, TrackError> {
        if self.modes.len() == 1 {
            return Ok(vec![s.clone()]);
        }
        let n0 = self.modes[0].system().n_dof();
        let n = self.n_dof();
        if s.u.len() != n
            || s.v.len() != n
            || s.a.len() != n
            || !(s.acc.is_empty() || s.acc.len() == n)
        {
            return Err(TrackError::StateSize {
                got: s.u.len(),
                expected: n,
            });
        }
        let half = |v: &[f64], first: bool| {
            let k = v.len() / 2;
            if first {
                v[..k].to_vec()
            } else {
                v[k..].to_vec()
            }
        };
        let part = |lo: usize, hi: usize, first: bool| TrackState {
            u: s.u[lo..hi].to_vec(),
            v: s.v[lo..hi].to_vec(),
            a: s.a[lo..hi].to_vec(),
            acc: if s.acc.is_empty() {
                Vec::new()
            } else {
                s.acc[lo..hi].to_vec()
            },
            load_x_m: half(&s.load_x_m, first),
            load_n: half(&s.load_n, first),
            support_n: half(&s.support_n, first),
            origin_sleepers: s.origin_sleepers,
        };
        Ok(vec![part(0, n0, true), part(n0, n, false)])
    }

    /// Replaces the committed and initial state (e.g. from a checkpoint).
    ///
    /// # Errors
    /// A state of another size or beyond the line; nothing changes then.
    pub fn set_states(&mut self, state: TrackState, initial: TrackState) -> Result<(), TrackError> {
        self.copy_states_from(&state, &initial)
    }

    /// Copies `state` and `initial` (as [`Self::state`] gives them) in.
    ///
    /// # Errors
    /// As [`Self::set_states`].
    pub fn copy_states_from(
        &mut self,
        state: &TrackState,
        initial: &TrackState,
    ) -> Result<(), TrackError> {
        if self.modes.len() == 1 {
            return self.modes[0].copy_states_from(state, initial);
        }
        let (s, i) = (self.split(state)?, self.split(initial)?);
        // Every part checked before any changes: nothing changes on an error.
        for (k, m) in self.modes.iter().enumerate() {
            m.check_states(&s[k], &i[k])?;
        }
        for (k, m) in self.modes.iter_mut().enumerate() {
            m.copy_states_from(&s[k], &i[k])?;
        }
        Ok(())
    }

    /// Whether `state`, `initial` (the whole track's, as [`Self::state`] gives them) and the
    /// lateral states `lateral` fit this track: what [`Self::copy_states_from`] and
    /// [`Self::copy_lateral_states_from`] would take.
    ///
    /// # Errors
    /// As those.
    pub fn check_states(
        &self,
        state: &TrackState,
        initial: &TrackState,
        lateral: &[(LateralState, LateralState)],
    ) -> Result<(), TrackError> {
        if self.modes.len() == 1 {
            self.modes[0].check_states(state, initial)?;
        } else {
            let (s, i) = (self.split(state)?, self.split(initial)?);
            for (k, m) in self.modes.iter().enumerate() {
                m.check_states(&s[k], &i[k])?;
            }
        }
        let parts: Vec<&LateralPart> = self.modes.iter().filter_map(ModalTrack::lateral).collect();
        if lateral.len() != parts.len() {
            return Err(TrackError::StateSize {
                got: lateral.len(),
                expected: parts.len(),
            });
        }
        for (p, (s, i)) in parts.iter().zip(lateral) {
            p.check_states(s, i)?;
        }
        Ok(())
    }

    /// The lateral–torsional states of a 3-D track (committed, initial) per part; empty on a
    /// vertical track.
    #[must_use]
    pub fn lateral_states(&self) -> Vec<(LateralState, LateralState)> {
        self.modes
            .iter()
            .filter_map(ModalTrack::lateral)
            .map(|l| (l.state().clone(), l.initial_state().clone()))
            .collect()
    }

    /// Copies lateral–torsional states (as [`Self::lateral_states`] gave them) in.
    ///
    /// # Errors
    /// Another number of parts or states of another size; nothing changes then.
    pub fn copy_lateral_states_from(
        &mut self,
        states: &[(LateralState, LateralState)],
    ) -> Result<(), TrackError> {
        let parts = self.modes.iter().filter(|m| m.lateral.is_some()).count();
        if states.len() != parts {
            return Err(TrackError::StateSize {
                got: states.len(),
                expected: parts,
            });
        }
        // Every part checked before any changes: nothing changes on an error.
        for (m, (s, i)) in self.modes.iter().zip(states) {
            if let Some(l) = &m.lateral {
                l.check_states(s, i)?;
            }
        }
        for (m, (s, i)) in self.modes.iter_mut().zip(states) {
            if let Some(l) = &mut m.lateral {
                l.copy_states_from(s, i)?;
            }
        }
        Ok(())
    }

    /// Back to the initial state.
    pub fn reset(&mut self) {
        for m in &mut self.modes {
            m.reset();
        }
    }

    /// The probe positions on the line, m.
    #[must_use]
    pub fn probe_x_m(&self) -> &[f64] {
        self.modes[0].probe_x_m()
    }

    /// Replaces the probes (on the line).
    ///
    /// # Errors
    /// A probe off the line; nothing changes then.
    pub fn set_probes(&mut self, probes_x_m: &[f64]) -> Result<(), TrackError> {
        let before = self.modes.clone();
        for m in &mut self.modes {
            if let Err(e) = m.set_probes(probes_x_m) {
                self.modes = before;
                return Err(e);
            }
        }
        Ok(())
    }

    /// Static equilibrium under point loads `(x_m, P_n)` on the rails of the wheels (load `j`
    /// on the rail of wheel `j`) becomes the committed and the initial state.
    ///
    /// # Errors
    /// A load off the track or a singular stiffness; nothing changes then.
    pub fn set_static(&mut self, loads: &[(f64, f64)]) -> Result<(), TrackError> {
        self.set_static_3d(loads, &[], &[])
    }

    /// As [`Self::set_static`], on a 3-D track with the wheels' lateral forces `lateral_n` (N)
    /// and contact offsets `offsets_m` (m; both one per load, or empty for zero).
    ///
    /// # Errors
    /// As [`Self::set_static`], and lateral loads on a vertical track.
    pub fn set_static_3d(
        &mut self,
        loads: &[(f64, f64)],
        lateral_n: &[f64],
        offsets_m: &[f64],
    ) -> Result<(), TrackError> {
        let h = self.line().rail.head_height_m;
        let lateral_of = |k: usize| -> Vec<LateralLoad> {
            let loaded = lateral_n.iter().chain(offsets_m).any(|&v| v != 0.0);
            if !loaded {
                return Vec::new();
            }
            loads
                .iter()
                .enumerate()
                .map(|(j, &(x, p))| {
                    let f = self.part_factor(k, self.rail_of(j), true);
                    let y = lateral_n.get(j).copied().unwrap_or(0.0);
                    let e = offsets_m.get(j).copied().unwrap_or(0.0);
                    let l = LateralLoad::of_wheel(x, p, y, e, h);
                    LateralLoad {
                        x_m: x,
                        lateral_n: f * l.lateral_n,
                        moment_n_m: f * l.moment_n_m,
                    }
                })
                .collect()
        };
        let lateral: Vec<Vec<LateralLoad>> = (0..self.modes.len()).map(lateral_of).collect();
        if self.modes.len() == 1 {
            return self.modes[0].set_static_3d(loads, &lateral[0]);
        }
        let before = self.modes.clone();
        for k in 0..2 {
            let part: Vec<(f64, f64)> = loads
                .iter()
                .enumerate()
                .map(|(j, &(x, p))| {
                    let f = if k == 0 {
                        0.5
                    } else {
                        0.5 * sign(self.rail_of(j))
                    };
                    (x, f * p)
                })
                .collect();
            if let Err(e) = self.modes[k].set_static_3d(&part, &lateral[k]) {
                self.modes = before;
                return Err(e);
            }
        }
        Ok(())
    }

    /// First half of a step with wheels at `x_c` (collocation positions on the line, on their
    /// rails): afterwards [`Self::w_free`] and [`Self::compliance`] hold `w = w_free + H Q`.
    ///
    /// # Errors
    /// A wheel off the track or too many wheels.
    pub fn begin(&mut self, x_c: &[f64]) -> Result<(), TrackError> {
        for m in &mut self.modes {
            m.begin(x_c)?;
        }
        if self.modes.len() == 2 {
            let n = x_c.len();
            let (s, a) = (&self.modes[0], &self.modes[1]);
            let (ws, wa) = (s.w_free(), a.w_free());
            let (hs, ha) = (s.compliance(), a.compliance());
            for i in 0..n {
                let si = sign(self.rail_of(i));
                self.w_free[i] = ws[i] + si * wa[i];
                for j in 0..n {
                    let sj = sign(self.rail_of(j));
                    self.h[i * n + j] = 0.5 * (hs[i * n + j] + si * sj * ha[i * n + j]);
                }
            }
        }
        if self.is_3d() {
            self.combine_lateral(x_c.len());
        }
        Ok(())
    }

    /// The lateral free responses and compliance of the wheels on their rails from the parts'.
    fn combine_lateral(&mut self, n: usize) {
        let m = 2 * n;
        let part = |k: usize| {
            self.modes[k]
                .lateral()
                .map_or((&[][..], &[][..], &[][..]), |l| {
                    (l.free(), l.compliance(), l.velocity_offsets())
                })
        };
        if self.modes.len() == 1 {
            let (f, g, r) = part(0);
            self.lat_free[..m].copy_from_slice(f);
            self.lat_g[..m * m].copy_from_slice(g);
            self.lat_r[..m].copy_from_slice(r);
            return;
        }
        let ((fs, gs, rs), (fa, ga, ra)) = (part(0), part(1));
        let rails = &self.rails;
        let sg = |i: usize| sign(rails.get(i % n).copied().unwrap_or(0));
        for i in 0..m {
            let si = sg(i);
            self.lat_free[i] = fs[i] + si * fa[i];
            self.lat_r[i] = rs[i] + si * ra[i];
            for j in 0..m {
                self.lat_g[i * m + j] = 0.5 * (gs[i * m + j] + si * sg(j) * ga[i * m + j]);
            }
        }
    }

    /// 3-D track, after [`Self::begin`]: the responses without loads at each wheel's lateral
    /// points on its rail, `[surface₀ … surfaceₙ₋₁, roll₀ … rollₙ₋₁]` (the running surface's
    /// lateral displacement `v + h φ`, m, then the roll `φ`, rad); empty on a vertical track.
    #[must_use]
    pub fn lateral_free(&self) -> &[f64] {
        if !self.is_3d() {
            return &[];
        }
        &self.lat_free[..2 * self.w_free().len()]
    }

    /// 3-D track, after [`Self::begin`]: at the points of [`Self::lateral_free`], `r` of the
    /// collocation velocity `u̇_c = c_C u_c − r` (m/s, rad/s); empty on a vertical track.
    #[must_use]
    pub fn lateral_velocity_offsets(&self) -> &[f64] {
        if !self.is_3d() {
            return &[];
        }
        &self.lat_r[..2 * self.w_free().len()]
    }

    /// 3-D track, after [`Self::begin`]: the compliance between the points of
    /// [`Self::lateral_free`] for lateral forces on the running surface (N) and moments about
    /// the rails' axes (N·m), row-major `2n × 2n`; empty on a vertical track.
    #[must_use]
    pub fn lateral_compliance(&self) -> &[f64] {
        if !self.is_3d() {
            return &[];
        }
        let m = 2 * self.w_free().len();
        &self.lat_g[..m * m]
    }

    /// Laws of the hanging sleepers' supports (one-rail tracks only).
    #[must_use]
    pub fn support_laws(&self) -> &[crate::contact::ContactLaw] {
        self.modes[0].support_laws()
    }

    /// Forces of the hanging sleepers' supports in the committed state, N (one-rail tracks
    /// only).
    #[must_use]
    pub fn support_forces_n(&self) -> &[f64] {
        &self.modes[0].state().support_n
    }

    /// Rail displacement under each wheel without contact forces, m (after [`Self::begin`]).
    #[must_use]
    pub fn w_free(&self) -> &[f64] {
        if self.modes.len() == 1 {
            return self.modes[0].w_free();
        }
        &self.w_free[..self.modes[0].w_free().len().min(self.w_free.len())]
    }

    /// Rail compliance under the wheels, row-major `m × m`, m/N (after [`Self::begin`]).
    #[must_use]
    pub fn compliance(&self) -> &[f64] {
        if self.modes.len() == 1 {
            return self.modes[0].compliance();
        }
        let n = self.w_free().len();
        &self.h[..n * n]
    }

    /// Second half of a step: the contact forces `q_n` (N, on the wheels' rails) give the
    /// state at `t + Δt`; committed by [`Self::commit`].
    pub fn finish(&mut self, q_n: &[f64]) {
        self.finish_3d(q_n, &[], &[]);
    }

    /// As [`Self::finish`], on a 3-D track with the wheels' lateral forces `y_n` (N, on the
    /// running surface, towards rail 1) and contact offsets `e_m` (m; one per wheel, or empty
    /// for zero): each wheel loads its rail with `Y` and the moment `e Q` (its lateral point
    /// carries `h Y`).
    pub fn finish_3d(&mut self, q_n: &[f64], y_n: &[f64], e_m: &[f64]) {
        let n = q_n.len();
        let three_d = self.is_3d();
        for k in 0..self.modes.len() {
            if self.modes.len() == 2 {
                for j in 0..n {
                    self.q_mode[j] = self.part_factor(k, self.rail_of(j), true) * q_n[j];
                }
            }
            let mut nl = 0;
            if three_d {
                nl = n.min(self.lat_f.len() / 2);
                for j in 0..nl {
                    let f = self.part_factor(k, self.rail_of(j), true);
                    self.lat_f[j] = f * y_n.get(j).copied().unwrap_or(0.0);
                    self.lat_f[nl + j] = f * e_m.get(j).copied().unwrap_or(0.0) * q_n[j];
                }
            }
            let q = if self.modes.len() == 2 {
                &self.q_mode[..n]
            } else {
                q_n
            };
            self.modes[k].finish_3d(q, &self.lat_f[..2 * nl]);
        }
    }

    /// A whole step of moving loads: `p_n` (N) at `x_c` (collocation positions on the line) on
    /// every rail (two rails: the same load on both, so the antisymmetric part stays at rest);
    /// a load off the track does nothing. Commit with [`Self::commit`].
    pub fn step_loads(&mut self, x_c: &[f64], p_n: &[f64]) {
        // Two rails: Q on each rail loads the symmetric part with Q/2 + Q/2.
        self.modes[0].step_loads(x_c, p_n);
    }

    /// Static equilibrium under moving loads `(x_m, P_n)` on every rail (loads off the track
    /// skipped) becomes the committed and the initial state.
    ///
    /// # Errors
    /// A singular stiffness.
    pub fn set_static_loads(&mut self, loads: &[(f64, f64)]) -> Result<(), TrackError> {
        let len = self.length_m();
        let on: Vec<(f64, f64)> = loads
            .iter()
            .copied()
            .filter(|(x, _)| (0.0..=len).contains(x))
            .collect();
        self.modes[0].set_static(&on)?;
        if let Some(anti) = self.modes.get_mut(1) {
            anti.set_static(&[])?;
        }
        Ok(())
    }

    /// The deck under `x_m` (displacement, velocity, acceleration; `None` off the decks): a
    /// vertical deck moves with the symmetric part of a two-rail track only.
    #[must_use]
    pub fn deck_at(&self, x_m: f64, tentative: bool) -> Option<(f64, f64, f64)> {
        self.modes[0].deck_at(x_m, tentative)
    }

    /// The structure under probe `i` (deck, slab or ground): the symmetric part's (a deck or a
    /// slab moves with it only).
    #[must_use]
    pub fn structure_probe(&self, i: usize, tentative: bool) -> StructureValues {
        self.modes[0].structure_probe(i, tentative)
    }

    /// Whether the track has a deck or a slab.
    #[must_use]
    pub fn has_structure(&self) -> bool {
        self.modes[0].has_structure()
    }

    /// Whether each sleeper rests on a bridge deck (the decks are in the symmetric part).
    #[must_use]
    pub fn sleepers_on_deck(&self) -> Vec<bool> {
        self.modes[0].sleepers_on_deck()
    }

    /// The supports of every sleeper of each part ([`ModalTrack::sleeper_supports`]); `None`
    /// with a moving window.
    #[must_use]
    pub fn sleeper_supports(&self) -> Option<Vec<Vec<SleeperSupports>>> {
        self.modes
            .iter()
            .map(ModalTrack::sleeper_supports)
            .collect()
    }

    /// The pad and ballast force at every sleeper under rail `rail` in the committed state
    /// (N; a two-rail track's sum of its parts), with `supports` of [`Self::sleeper_supports`] and
    /// `scratch` of the same length as `pad` for the second part.
    pub fn support_forces_on(
        &self,
        supports: &[Vec<SleeperSupports>],
        rail: u8,
        pad: &mut [f64],
        ballast: &mut [f64],
        scratch: &mut [f64],
    ) {
        self.modes[0].support_forces(&supports[0], pad, ballast);
        if let (Some(anti), Some(p)) = (self.modes.get(1), supports.get(1)) {
            let sg = sign(rail);
            let n = scratch.len() / 2;
            let (sp, sb) = scratch.split_at_mut(n);
            anti.support_forces(p, sp, sb);
            for (a, b) in pad.iter_mut().zip(sp.iter()) {
                *a += sg * b;
            }
            for (a, b) in ballast.iter_mut().zip(sb.iter()) {
                *a += sg * b;
            }
        }
    }

    /// The largest |deck acceleration| over every deck's nodes and its position (m/s², m).
    #[must_use]
    pub fn deck_max_abs_acc(&self) -> Option<(f64, f64)> {
        self.modes[0].deck_max_abs_acc()
    }

    /// Makes the last finished step the committed state.
    pub fn commit(&mut self) {
        for m in &mut self.modes {
            m.commit();
        }
    }

    /// Probe `i`'s values on rail 0 in the committed state (`tentative`: the last finished).
    #[must_use]
    pub fn probe_values(&self, i: usize, tentative: bool) -> ProbeValues {
        self.probe_values_on(i, 0, tentative)
    }

    /// Probe `i`'s values on rail `rail`: the rail there, the sleeper's displacement under that
    /// rail's seat (heave ± roll × half the rail spacing) and that seat's pad and ballast forces.
    #[must_use]
    pub fn probe_values_on(&self, i: usize, rail: u8, tentative: bool) -> ProbeValues {
        let p = self.modes[0].probe_values(i, tentative);
        if self.modes.len() == 1 {
            return p;
        }
        let a = self.modes[1].probe_values(i, tentative);
        let sg = sign(rail);
        ProbeValues {
            x_m: p.x_m,
            rail_disp_m: p.rail_disp_m + sg * a.rail_disp_m,
            rail_vel_m_s: p.rail_vel_m_s + sg * a.rail_vel_m_s,
            rail_acc_m_s2: p.rail_acc_m_s2 + sg * a.rail_acc_m_s2,
            sleeper_disp_m: p.sleeper_disp_m + sg * a.sleeper_disp_m,
            sleeper_vel_m_s: p.sleeper_vel_m_s + sg * a.sleeper_vel_m_s,
            sleeper_acc_m_s2: p.sleeper_acc_m_s2 + sg * a.sleeper_acc_m_s2,
            pad_force_n: p.pad_force_n + sg * a.pad_force_n,
            ballast_force_n: p.ballast_force_n + sg * a.ballast_force_n,
            rail_moment_n_m: p.rail_moment_n_m + sg * a.rail_moment_n_m,
        }
    }

    /// Roll of the sleeper nearest probe `i`, rad (0 for one rail).
    #[must_use]
    pub fn probe_roll_rad(&self, i: usize, tentative: bool) -> f64 {
        if self.modes.len() == 1 {
            return 0.0;
        }
        self.modes[1].probe_values(i, tentative).sleeper_disp_m / self.half_gauge_m
    }

    /// Rail displacement, velocity and acceleration at `x_m` on rail `rail` (on the line).
    ///
    /// # Errors
    /// [`TrackError::OffTrack`].
    pub fn rail_at_on(
        &self,
        x_m: f64,
        rail: u8,
        tentative: bool,
    ) -> Result<(f64, f64, f64), TrackError> {
        let s = self.modes[0].rail_at(x_m, tentative)?;
        if self.modes.len() == 1 {
            return Ok(s);
        }
        let a = self.modes[1].rail_at(x_m, tentative)?;
        let g = sign(rail);
        Ok((s.0 + g * a.0, s.1 + g * a.1, s.2 + g * a.2))
    }

    /// The lateral and roll motion of rail `rail` at `x_m` (on the line), in the committed state
    /// (`tentative`: the last finished one); zero on a vertical track.
    ///
    /// # Errors
    /// [`TrackError::OffTrack`].
    pub fn lateral_at_on(
        &self,
        x_m: f64,
        rail: u8,
        tentative: bool,
    ) -> Result<LateralValues, TrackError> {
        let s = self.modes[0].lateral_at(x_m, tentative)?;
        if self.modes.len() == 1 {
            return Ok(s);
        }
        let a = self.modes[1].lateral_at(x_m, tentative)?;
        Ok(s.plus(sign(rail), a))
    }

    /// Probe `i`'s lateral and roll motion on rail `rail` (NaN outside a moving window).
    #[must_use]
    pub fn lateral_probe_on(&self, i: usize, rail: u8, tentative: bool) -> LateralValues {
        let s = self.modes[0].lateral_probe(i, tentative);
        if self.modes.len() == 1 {
            return s;
        }
        s.plus(sign(rail), self.modes[1].lateral_probe(i, tentative))
    }

    /// As [`Self::rail_at_on`] on rail 0.
    ///
    /// # Errors
    /// [`TrackError::OffTrack`].
    pub fn rail_at(&self, x_m: f64, tentative: bool) -> Result<(f64, f64, f64), TrackError> {
        self.rail_at_on(x_m, 0, tentative)
    }

    /// Locates the wheels at their end-of-step positions `x_end` (m) and takes the rail
    /// displacement under each ([`Self::end_disp`]).
    ///
    /// # Errors
    /// A position off the track.
    pub fn locate_ends(&mut self, x_end: &[f64]) -> Result<(), TrackError> {
        for m in &mut self.modes {
            m.locate_ends(x_end)?;
        }
        if self.modes.len() == 2 {
            for j in 0..x_end.len() {
                let g = sign(self.rail_of(j));
                self.rail_disp[j] = self.modes[0].rail_disp()[j] + g * self.modes[1].rail_disp()[j];
            }
        }
        Ok(())
    }

    /// Rail displacement under each wheel at the positions of the last
    /// [`Self::locate_ends`], m.
    #[must_use]
    pub fn end_disp(&self) -> &[f64] {
        if self.modes.len() == 1 {
            return self.modes[0].rail_disp();
        }
        &self.rail_disp[..self.modes[0].rail_disp().len()]
    }
}

/// The symmetric and the antisymmetric one-rail tracks of a two-rail `track`.
#[must_use]
pub fn two_rail_parts(track: &Track) -> (Track, Track) {
    let b = track.rail_spacing_m;
    let m = track.sleeper.mass_kg;
    let i = track.sleeper.roll_inertia();
    let mut sym = Track {
        rails: 1,
        ..track.clone()
    };
    let mut anti = sym.clone();
    // A vertical deck moves with the symmetric part only: the antisymmetric part's ballast rests
    // on the ground (half the deck per rail in the symmetric part, `track::deck`).
    anti.bridges.clear();
    sym.sleeper.mass_kg = 0.5 * m;
    anti.sleeper.mass_kg = 2.0 * i / (b * b);
    for (zs, za) in sym.zones.iter_mut().zip(anti.zones.iter_mut()) {
        if let Some(mz) = zs.sleeper_mass_kg {
            // A zone's sleepers scale their roll inertia with their mass.
            zs.sleeper_mass_kg = Some(0.5 * mz);
            za.sleeper_mass_kg = Some(2.0 * i * (mz / m) / (b * b));
        }
    }
    (sym, anti)
}
