//! The lateral wheelset of `vehicle.kind = "wheelset-lateral"` ([`crate::scenario::model::Wheelset`]):
//! lateral displacement `y` (towards rail 1) and yaw `ψ` (heading towards `+y` positive) of a
//! wheelset on conical wheels (conicity `λ`, rolling radius `r₀`, half contact distance `b`)
//! under a bogie frame running straight at the speed `V`, restrained by primary springs
//! `k_y`, `k_ψ`. Kalker's linear creep (spin neglected) with the rails' lateral motion `v_i`
//! under the wheels (rail 0 and rail 1):
//!
//! - lateral creepage of wheel `i`: `ξ_i = (ẏ − v̇_i)/V − ψ`; the wheel loads its rail with
//!   `Y_i = f₂₂ ξ_i` (the creep force on the wheel is `−Y_i`);
//! - rolling radii `r₀ ± λ (y − v_i)`: the yaw moment of the longitudinal creep forces is
//!   `M_z = −f₁₁ b (λ (2y − v₀ − v₁)/r₀ + 2 b ψ̇/V)`;
//! - `m ÿ + k_y y = −Σ Y_i`, `I ψ̈ + k_ψ ψ = M_z`.
//!
//! On rigid rails (`v_i = 0`) these are Wickens' equations; a free wheelset (`k = 0`) at low
//! speed follows Klingel's kinematic oscillation of wavelength `2π √(r₀ b / λ)`.
//!
//! The step is exact: the wheelset is integrated by the track's scheme ([`VehicleStepper`] on
//! its mass, creep damping and primary stiffness, the coupling terms as external forces), and
//! at the collocation time the wheelset's displacements are affine in its external forces,
//! the rails' lateral displacements affine in the rail forces through the 3-D track's
//! compliance, and every velocity affine in its displacement (`u̇_c = c_C u_c − r`): the rail
//! forces and the external forces solve one 4 × 4 linear system per step.

use nalgebra::{Matrix4, Vector4};

use crate::integrate::StepCoefficients;
use crate::scenario::model::Wheelset;
use crate::scenario::vehicle::{LinearVehicle, VehicleError, VehicleState, VehicleStepper};

/// The rails' lateral side of a step at the collocation time, as the 3-D track gives it
/// after `begin` (two wheels: wheel 0 on rail 0, wheel 1 on rail 1; contact offsets zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RailLateral {
    /// Lateral displacements of the running surfaces under the wheels without wheel forces, m.
    pub free: [f64; 2],
    /// Their velocities without wheel forces, m/s (with forces the velocity is
    /// `free_vel + c_C (v − free)`, `c_C` = [`StepCoefficients::k_damp`]).
    pub vel_free: [f64; 2],
    /// Lateral displacement of surface `i` per lateral force on rail `j`, row-major `2 × 2`,
    /// m/N (`H_YY`).
    pub compliance: [f64; 4],
}

/// The lateral wheelset, its step and its state.
#[derive(Debug, Clone)]
pub struct LateralWheelset {
    speed_m_s: f64,
    f11: f64,
    f22: f64,
    half_distance_m: f64,
    radius_m: f64,
    conicity: f64,
    coeffs: StepCoefficients,
    stepper: VehicleStepper,
    state: VehicleState,
    next: VehicleState,
    /// The external forces `(F_y, M_z)` of the last step (HHT-α weighs them into the next).
    forces: [f64; 2],
    /// The rail forces `Y_i` of the last step, N.
    rail_forces_n: [f64; 2],
}

impl LateralWheelset {
    /// The wheelset of `p` with the creep coefficients `creep_n = [f₁₁, f₂₂]` per wheel (N;
    /// [`super::wheelset_creep`] resolves them from a scenario) at `speed_m_s` on wheels of
    /// radius `radius_m`, contact points `half_distance_m` either side of the track's centre
    /// line, integrated with `coeffs`; at rest at `p.initial_lateral_m` with zero yaw.
    ///
    /// # Errors
    /// A speed that is not positive, or a singular step matrix.
    pub fn new(
        p: &Wheelset,
        creep_n: [f64; 2],
        speed_m_s: f64,
        radius_m: f64,
        half_distance_m: f64,
        coeffs: StepCoefficients,
    ) -> Result<Self, VehicleError> {
        let bad = |what: String| VehicleError::Shape {
            name: "lateral wheelset".into(),
            what,
        };
        if !(speed_m_s.is_finite() && speed_m_s > 0.0) {
            return Err(bad(format!(
                "speed {speed_m_s} m/s: the creep forces need a speed > 0"
            )));
        }
        let (v, b) = (speed_m_s, half_distance_m);
        let [f11, f22] = creep_n;
        let vehicle = LinearVehicle {
            name: "lateral wheelset".into(),
            dof_names: vec!["lateral".into(), "yaw".into()],
            mass: vec![p.mass_kg, 0.0, 0.0, p.yaw_inertia_kg_m2],
            damping: vec![2.0 * f22 / v, 0.0, 0.0, 2.0 * f11 * b * b / v],
            stiffness: vec![
                p.primary_lateral_stiffness_n_m,
                0.0,
                0.0,
                p.primary_yaw_stiffness_n_m_rad,
            ],
            loads_n: vec![0.0, 0.0],
            wheel_dofs: vec![0, 1],
            wheel_offsets_m: vec![0.0, 0.0],
            wheel_radius_m: radius_m,
            wheel_rails: Vec::new(),
        };
        let stepper = VehicleStepper::new(&vehicle, coeffs)?;
        let mut w = Self {
            speed_m_s,
            f11,
            f22,
            half_distance_m,
            radius_m,
            conicity: p.conicity,
            coeffs,
            stepper,
            state: VehicleState::zeros(2),
            next: VehicleState::zeros(2),
            forces: [0.0; 2],
            rail_forces_n: [0.0; 2],
        };
        // At rest at y₀ on rails at rest: the creep forces vanish but for the yaw moment of the
        // rolling-radius difference; the accelerations satisfy the equations of motion.
        let y0 = p.initial_lateral_m;
        let mz = -2.0 * w.yaw_gain() * y0;
        w.forces = [0.0, mz];
        w.state.u[0] = y0;
        w.state.a[0] = -p.primary_lateral_stiffness_n_m * y0 / p.mass_kg;
        w.state.a[1] = mz / p.yaw_inertia_kg_m2;
        Ok(w)
    }

    /// `f₁₁ b λ / r₀`, N (the yaw moment per metre of rolling-radius difference, halved).
    fn yaw_gain(&self) -> f64 {
        self.f11 * self.half_distance_m * self.conicity / self.radius_m
    }

    /// Lateral displacement `y` (m) and yaw `ψ` (rad) in the current state.
    #[must_use]
    pub fn displacement(&self) -> (f64, f64) {
        (self.state.u[0], self.state.u[1])
    }

    /// The current state (`y`, `ψ`; their rates and accelerations).
    #[must_use]
    pub fn state(&self) -> &VehicleState {
        &self.state
    }

    /// The rail forces `Y₀`, `Y₁` of the last step (N, on rails 0 and 1, towards rail 1).
    #[must_use]
    pub fn rail_forces_n(&self) -> [f64; 2] {
        self.rail_forces_n
    }

    /// First half of a step, then the rail forces of the step at the collocation time from the
    /// rails' lateral side `rail` (into [`Self::rail_forces_n`]).
    pub fn solve(&mut self, rail: &RailLateral) {
        let q_prev = [-self.forces[0], -self.forces[1]];
        self.stepper.begin_with(&self.state, &q_prev);
        let zf = self.stepper.z_free();
        let w = self.stepper.compliance();
        let c = self.coeffs.k_damp;
        let vq = self.coeffs.vq;
        let s = &self.state;
        let s0 = vq[0] * s.u[0] + vq[1] * s.v[0] + vq[2] * s.a[0];
        let (f22v, f22, yaw) = (self.f22 / self.speed_m_s, self.f22, self.yaw_gain());
        // Unknowns X = (Y₀, Y₁, F_y, M_z); the rails' surface points are 0 and 1 of `rail`.
        let g = |i: usize, j: usize| rail.compliance[i * 2 + j];
        let (a, vf) = (rail.free, rail.vel_free);
        let mut m = Matrix4::<f64>::zeros();
        let mut rhs = Vector4::<f64>::zeros();
        for i in 0..2 {
            for j in 0..2 {
                m[(i, j)] = f64::from(u8::from(i == j)) + f22v * c * g(i, j);
            }
            m[(i, 2)] = -f22v * c * w[0] + f22 * w[2];
            m[(i, 3)] = -f22v * c * w[1] + f22 * w[3];
            rhs[i] = f22v * (c * zf[0] - s0 - vf[i]) - f22 * zf[1];
        }
        for j in 0..2 {
            m[(2, j)] = -f22v * c * (g(0, j) + g(1, j));
            m[(3, j)] = -yaw * (g(0, j) + g(1, j));
        }
        m[(2, 2)] = 1.0 - 2.0 * f22 * w[2];
        m[(2, 3)] = -2.0 * f22 * w[3];
        rhs[2] = 2.0 * f22 * zf[1] + f22v * (vf[0] + vf[1]);
        m[(3, 2)] = 2.0 * yaw * w[0];
        m[(3, 3)] = 1.0 + 2.0 * yaw * w[1];
        rhs[3] = -2.0 * yaw * zf[0] + yaw * (a[0] + a[1]);
        // Regular for any physical data: the diagonal is 1 + (positive) compliance terms.
        let x = m.lu().solve(&rhs).unwrap_or_else(Vector4::zeros);
        self.rail_forces_n = [x[0], x[1]];
        self.forces = [x[2], x[3]];
    }

    /// Second half of a step: the wheelset at `t + Δt` under the forces of [`Self::solve`].
    pub fn finish(&mut self) {
        let q = [-self.forces[0], -self.forces[1]];
        self.stepper.finish(&self.state, &q, &mut self.next);
        std::mem::swap(&mut self.state, &mut self.next);
    }
}
