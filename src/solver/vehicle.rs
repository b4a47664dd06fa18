//! The built-in 2-DOF vehicle (seed Eqs. 10–11), integrated with the same scheme as the track.
//!
//! ```text
//! m_s z̈_s + c_s (ż_s − ż_u) + k_s (z_s − z_u) = m_s g
//! m_u z̈_u + c_s (ż_u − ż_s) + k_s (z_u − z_s) = m_u g − Q
//! ```
//!
//! Within a step the wheel displacement at the collocation time is affine in the contact force:
//! `z_u = z_free − h Q`, with `h` the (u, u) entry of `K̂_v⁻¹`.

use serde::{Deserialize, Serialize};

use super::integrator::StepCoefficients;
use crate::model::{Vehicle2Dof, GRAVITY_M_S2};

/// State of the 2-DOF vehicle: `[sprung, unsprung]` displacement (m), velocity, acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// Displacements `z_s, z_u`, m (downward positive, from the unloaded reference).
    pub u: [f64; 2],
    /// Velocities, m/s.
    pub v: [f64; 2],
    /// Accelerations, m/s².
    pub a: [f64; 2],
}

/// Step machinery of the 2-DOF vehicle.
#[derive(Debug, Clone)]
pub struct VehicleStepper {
    params: Vehicle2Dof,
    coeffs: StepCoefficients,
    khat_inv: [[f64; 2]; 2],
    free: [f64; 2],
}

impl VehicleStepper {
    /// Prepares `K̂_v⁻¹` for the step constants.
    #[must_use]
    pub fn new(params: &Vehicle2Dof, coeffs: StepCoefficients) -> Self {
        let (ms, mu) = (params.sprung_mass_kg, params.unsprung_mass_kg);
        let (k, c) = (
            params.suspension_stiffness_n_m,
            params.suspension_damping_ns_m,
        );
        let kd = k + coeffs.k_damp * c;
        let khat = [
            [kd + coeffs.k_mass * ms, -kd],
            [-kd, kd + coeffs.k_mass * mu],
        ];
        let det = khat[0][0] * khat[1][1] - khat[0][1] * khat[1][0];
        let khat_inv = [
            [khat[1][1] / det, -khat[0][1] / det],
            [-khat[1][0] / det, khat[0][0] / det],
        ];
        Self {
            params: params.clone(),
            coeffs,
            khat_inv,
            free: [0.0; 2],
        }
    }

    /// Static equilibrium on a contact whose wheel sits at `z_u` (m): the sprung mass hangs
    /// `m_s g / k_s` lower.
    #[must_use]
    pub fn static_state(&self, z_u: f64) -> VehicleState {
        let p = &self.params;
        VehicleState {
            u: [
                z_u + p.sprung_mass_kg * GRAVITY_M_S2 / p.suspension_stiffness_n_m,
                z_u,
            ],
            v: [0.0; 2],
            a: [0.0; 2],
        }
    }

    /// Contact-free wheel displacement at the collocation time and its compliance `h` (m, m/N).
    pub fn begin(&mut self, s: &VehicleState) -> (f64, f64) {
        let p = &self.params;
        let c = &self.coeffs;
        let (ms, mu) = (p.sprung_mass_kg, p.unsprung_mass_kg);
        let cs = p.suspension_damping_ns_m;
        let (p0, q0) = c.history(s.u[0], s.v[0], s.a[0]);
        let (p1, q1) = c.history(s.u[1], s.v[1], s.a[1]);
        // R + M p + C q, with C = cs [[1, −1], [−1, 1]].
        let r0 = ms * GRAVITY_M_S2 + ms * p0 + cs * (q0 - q1);
        let r1 = mu * GRAVITY_M_S2 + mu * p1 + cs * (q1 - q0);
        self.free = [
            self.khat_inv[0][0] * r0 + self.khat_inv[0][1] * r1,
            self.khat_inv[1][0] * r0 + self.khat_inv[1][1] * r1,
        ];
        (self.free[1], self.khat_inv[1][1])
    }

    /// Applies the contact force `q_n` (N, upward on the wheel) and returns the state at `t + Δt`.
    #[must_use]
    pub fn finish(&self, s: &VehicleState, q_n: f64) -> VehicleState {
        let uc = [
            self.free[0] - self.khat_inv[0][1] * q_n,
            self.free[1] - self.khat_inv[1][1] * q_n,
        ];
        let mut out = *s;
        for i in 0..2 {
            let (u, v, a) = self.coeffs.update(s.u[i], s.v[i], s.a[i], uc[i]);
            out.u[i] = u;
            out.v[i] = v;
            out.a[i] = a;
        }
        out
    }
}
