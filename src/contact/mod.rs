//! Wheel–rail contact: the contact laws and the implicit solution of the coupled step.
//!
//! Penetration `δ = z_w − w_r(x_w) − r(x_w)` (downward positive; `r` is the irregularity, e.g.
//! the depth of a wheel flat). Within one implicit step both the rail under the wheels and the
//! wheels themselves respond affinely to the contact forces (`docs/ARCHITECTURE.md`, "The
//! compliance method"):
//! `w = w_free + H Q` and `z = z_free − V Q`, so
//!
//! ```text
//! δ = d − A Q,   d = z_free − w_free − r,   A = H + V
//! Q_j = f_j(δ_j)
//! ```
//!
//! which [`ContactSolver::solve`] solves by safeguarded Newton in the `m` unknowns `Q`.

pub mod creep;

use thiserror::Error;

use crate::scenario::model::{Contact, ContactModel};

/// A unilateral contact law `Q = f(δ)`, zero for `δ ≤ 0` (loss of contact).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum ContactLaw {
    /// `Q = k δ` for `δ > 0` (the seed's linearized Hertz spring).
    Linear {
        /// Stiffness `k`, N/m.
        stiffness_n_m: f64,
    },
    /// `Q = (δ/G)^{3/2}` for `δ > 0` (Hertz).
    Hertz {
        /// `G` of `δ = G Q^{2/3}`, m/N^{2/3}.
        g: f64,
    },
    /// A unilateral ballast support under a hanging sleeper, in terms of the sleeper
    /// displacement `z = δ` at the collocation time: `Q = max(0, k (z − g) + c v(z))` for
    /// `z > g`, else 0, with the collocation velocity `v(z) = rate z − offset` of the step
    /// (affine in `z` within one implicit step). The damper engages over the first
    /// [`SUPPORT_RAMP_M`] of contact, which makes the law continuous at first contact (the
    /// sleeper meeting the ballast with a velocity would otherwise make it jump).
    Support {
        /// Ballast stiffness `k`, N/m.
        stiffness_n_m: f64,
        /// Ballast damping `c`, N·s/m.
        damping_ns_m: f64,
        /// Gap `g`, m.
        gap_m: f64,
        /// `∂v/∂z` of the step, 1/s.
        rate_per_s: f64,
        /// `v(0)` with the sign reversed, m/s.
        offset_m_s: f64,
    },
    /// The lift-off of a settled sleeper whose ballast spring–damper is in the track's matrices
    /// (bilateral): the upward force that keeps the ballast from pulling, in terms of the
    /// sleeper displacement `z = δ` at the collocation time, `Q = max(0, k (g − z) − c v(z))`
    /// with `g = s − W / k_b` (the settlement less the preload's compression) and the
    /// collocation velocity `v(z) = rate z − offset`. With it the ballast's force over its
    /// preload is `max(k (z − s) + c ż, −W)`: the ballast carries `max(0, W + k (z − s) + c ż)`
    /// and never pulls ([`crate::scenario::model::Support::ballast_force_n`]).
    LiftOff {
        /// Ballast stiffness `k`, N/m.
        stiffness_n_m: f64,
        /// Ballast damping `c`, N·s/m.
        damping_ns_m: f64,
        /// `g`, m (the sleeper position below which it has lifted off the ballast).
        gap_m: f64,
        /// `∂v/∂z` of the step, 1/s.
        rate_per_s: f64,
        /// `v(0)` with the sign reversed, m/s.
        offset_m_s: f64,
    },
    /// The ballast of a settled sleeper that hangs over its settled ballast at rest, outside
    /// the track's matrices: `Q = max(0, k (z − g) + c v(z))` upward, with `g` and `v` as in
    /// [`Self::LiftOff`] (the same ballast law, the other way round: the track's state at rest
    /// decides which form a sleeper takes, so that its support is open at rest).
    Rest {
        /// Ballast stiffness `k`, N/m.
        stiffness_n_m: f64,
        /// Ballast damping `c`, N·s/m.
        damping_ns_m: f64,
        /// `g`, m (the sleeper position below which it has lifted off the ballast).
        gap_m: f64,
        /// `∂v/∂z` of the step, 1/s.
        rate_per_s: f64,
        /// `v(0)` with the sign reversed, m/s.
        offset_m_s: f64,
    },
}

/// Penetration over which the damper of a unilateral support engages, m (1 nm: its effect on
/// the force is below 1e-5 of a typical support force).
pub const SUPPORT_RAMP_M: f64 = 1e-9;

impl ContactLaw {
    /// The law a scenario's `[contact]` table selects.
    #[must_use]
    pub fn from_params(c: &Contact) -> Self {
        match c.model {
            ContactModel::Linear => Self::Linear {
                stiffness_n_m: c.linear_stiffness_n_m,
            },
            ContactModel::Hertz => Self::Hertz { g: c.hertz_g },
        }
    }

    /// Contact force `f(δ)`, N, for penetration `δ`, m.
    #[inline]
    #[must_use]
    pub fn force(&self, delta_m: f64) -> f64 {
        match *self {
            _ if delta_m <= 0.0 && self.zero_without_penetration() => 0.0,
            Self::Linear { stiffness_n_m } => stiffness_n_m * delta_m,
            Self::Hertz { g } => {
                let r = delta_m / g;
                r * r.sqrt()
            }
            Self::Support { .. } | Self::LiftOff { .. } | Self::Rest { .. } => {
                self.force_and_slope(delta_m).0
            }
        }
    }

    /// Whether the law is 0 for `δ ≤ 0` (the wheels' laws and a hanging sleeper's support,
    /// whose gap is positive; not the settled sleepers', whose `δ` is the sleeper's position).
    fn zero_without_penetration(&self) -> bool {
        !matches!(self, Self::LiftOff { .. } | Self::Rest { .. })
    }

    /// `f(δ)` and `df/dδ` (N, N/m).
    #[inline]
    #[must_use]
    pub fn force_and_slope(&self, delta_m: f64) -> (f64, f64) {
        match *self {
            _ if delta_m <= 0.0 && self.zero_without_penetration() => (0.0, 0.0),
            Self::Linear { stiffness_n_m } => (stiffness_n_m * delta_m, stiffness_n_m),
            Self::Hertz { g } => {
                let r = delta_m / g;
                let s = r.sqrt();
                (r * s, 1.5 * s / g)
            }
            Self::Support {
                stiffness_n_m: k,
                damping_ns_m: c,
                gap_m,
                rate_per_s,
                offset_m_s,
            } => {
                let pen = delta_m - gap_m;
                if pen <= 0.0 {
                    return (0.0, 0.0);
                }
                let v = rate_per_s * delta_m - offset_m_s;
                let (ramp, dramp) = if pen < SUPPORT_RAMP_M {
                    (pen / SUPPORT_RAMP_M, 1.0 / SUPPORT_RAMP_M)
                } else {
                    (1.0, 0.0)
                };
                let f = k * pen + c * v * ramp;
                if f <= 0.0 {
                    (0.0, 0.0)
                } else {
                    (f, k + c * (rate_per_s * ramp + v * dramp))
                }
            }
            // The settled sleepers' two forms of one law: ±(k (z − g) + c v(z)), cut at 0.
            Self::LiftOff {
                stiffness_n_m,
                damping_ns_m,
                gap_m,
                rate_per_s,
                offset_m_s,
            }
            | Self::Rest {
                stiffness_n_m,
                damping_ns_m,
                gap_m,
                rate_per_s,
                offset_m_s,
            } => {
                let sign = if matches!(self, Self::LiftOff { .. }) {
                    -1.0
                } else {
                    1.0
                };
                let (k, c) = (stiffness_n_m, damping_ns_m);
                let f = sign * (k * (delta_m - gap_m) + c * (rate_per_s * delta_m - offset_m_s));
                if f > 0.0 {
                    (f, sign * (k + c * rate_per_s))
                } else {
                    (0.0, 0.0)
                }
            }
        }
    }

    /// Static penetration `f⁻¹(Q)` under a compressive force `Q ≥ 0`, m.
    #[must_use]
    pub fn penetration(&self, q_n: f64) -> f64 {
        if q_n <= 0.0 {
            return 0.0;
        }
        match *self {
            Self::Linear { stiffness_n_m } => q_n / stiffness_n_m,
            Self::Hertz { g } => g * q_n.powf(2.0 / 3.0),
            Self::Support {
                stiffness_n_m,
                gap_m,
                ..
            } => gap_m + q_n / stiffness_n_m,
            Self::LiftOff {
                stiffness_n_m,
                gap_m,
                ..
            } => gap_m - q_n / stiffness_n_m,
            Self::Rest {
                stiffness_n_m,
                gap_m,
                ..
            } => gap_m + q_n / stiffness_n_m,
        }
    }
}

/// Hertz constant after Zhai: `G = 4.57·10⁻⁸ R^{−0.149}` m/N^{2/3} for a wheel of radius `R` (m).
#[must_use]
pub fn zhai_hertz_g(wheel_radius_m: f64) -> f64 {
    4.57e-8 * wheel_radius_m.powf(-0.149)
}

/// The contact solve did not converge.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("contact Newton did not converge in {iterations} iterations (residual {residual_n:e} N)")]
pub struct ContactNotConverged {
    /// Iterations spent.
    pub iterations: usize,
    /// Largest residual `|Q − f(δ)|` left, N.
    pub residual_n: f64,
}

/// Newton solver for `Q = f(d − A Q)` with preallocated scratch (no allocation per solve).
#[derive(Debug, Clone)]
pub struct ContactSolver {
    max_wheels: usize,
    jac: Vec<f64>,
    rhs: Vec<f64>,
    delta: Vec<f64>,
    trial: Vec<f64>,
    d: Vec<f64>,
    rhs_reduced: Vec<f64>,
    active: Vec<usize>,
    nz: Vec<usize>,
    /// Iteration limit.
    pub max_iterations: usize,
}

impl ContactSolver {
    /// Scratch for up to `max_wheels` wheels.
    #[must_use]
    pub fn new(max_wheels: usize) -> Self {
        Self {
            max_wheels,
            jac: vec![0.0; max_wheels * max_wheels],
            rhs: vec![0.0; max_wheels],
            delta: vec![0.0; max_wheels],
            trial: vec![0.0; max_wheels],
            d: vec![0.0; max_wheels],
            rhs_reduced: vec![0.0; max_wheels],
            active: Vec::with_capacity(max_wheels),
            nz: Vec::with_capacity(max_wheels),
            max_iterations: 60,
        }
    }

    /// Solves `Q_j = f_j(d_j − Σ_k A_jk Q_k)` for `Q` (N); `q` holds the starting guess on entry
    /// and the solution on return. `a` is row-major `m × m` (m/N), `d` in m.
    ///
    /// Convergence: `|ΔQ_j| ≤ 1e-13·max(|Q|) + 1e-9 N`. The residual function is monotone for
    /// one wheel, and the iterates are kept in `Q ≥ 0` (every solution satisfies it, since
    /// `f ≥ 0`), with step halving when the residual grows.
    ///
    /// # Errors
    /// [`ContactNotConverged`] after `max_iterations`.
    ///
    /// # Panics
    /// If `d.len()` exceeds the capacity or the slices disagree in length.
    pub fn solve(
        &mut self,
        laws: &[ContactLaw],
        d: &[f64],
        a: &[f64],
        q: &mut [f64],
    ) -> Result<usize, ContactNotConverged> {
        let m = d.len();
        assert!(a.len() == m * m);
        self.solve_operator(laws, d, Operator { h: a, v: &[], k: 0 }, q)
    }

    fn solve_operator(
        &mut self,
        laws: &[ContactLaw],
        d: &[f64],
        a: Operator<'_>,
        q: &mut [f64],
    ) -> Result<usize, ContactNotConverged> {
        let m = d.len();
        assert!(m <= self.max_wheels && q.len() == m && laws.len() == m);
        if m == 0 {
            return Ok(0);
        }
        for qj in q.iter_mut() {
            if !(qj.is_finite() && *qj > 0.0) {
                *qj = 0.0;
            }
        }
        let mut res = residual(laws, d, &a, q, &mut self.delta[..m], &mut self.nz);
        for it in 1..=self.max_iterations {
            // Newton on F(Q) = Q − f(d − A Q): Jacobian J = I + diag(f'(δ)) A.
            self.newton_step(laws, &a, q);
            let scale = q.iter().fold(0.0_f64, |s, v| s.max(v.abs()));
            let step = self.rhs[..m].iter().fold(0.0_f64, |s, v| s.max(v.abs()));
            // Damped update projected onto Q ≥ 0; halve the step while the residual grows.
            let mut lambda = 1.0;
            for _ in 0..40 {
                for i in 0..m {
                    self.trial[i] = (q[i] + lambda * self.rhs[i]).max(0.0);
                }
                let r = residual(
                    laws,
                    d,
                    &a,
                    &self.trial[..m],
                    &mut self.delta[..m],
                    &mut self.nz,
                );
                if r <= res || lambda < 1e-9 {
                    res = r;
                    break;
                }
                lambda *= 0.5;
            }
            q.copy_from_slice(&self.trial[..m]);
            if step * lambda <= 1e-13 * scale + 1e-9 {
                return Ok(it);
            }
        }
        Err(ContactNotConverged {
            iterations: self.max_iterations,
            residual_n: res,
        })
    }

    /// The Newton step: `ΔQ` of `J ΔQ = f − Q` into `rhs`, with `δ` in `delta`. A point whose law is
    /// flat there (`f' = 0`, so `f = 0`: a wheel off the rail, an open support) has the row
    /// `ΔQ_i = −Q_i` of the identity; with such points the step is solved on the others only,
    /// their columns moved to the right-hand side (a track with many supports, most of them
    /// open, solves a small system).
    fn newton_step(&mut self, laws: &[ContactLaw], a: &Operator<'_>, q: &[f64]) {
        let m = q.len();
        let mut flat = 0;
        for i in 0..m {
            let (f, slope) = laws[i].force_and_slope(self.delta[i]);
            self.rhs[i] = f - q[i];
            self.trial[i] = slope;
            if slope == 0.0 {
                flat += 1;
            }
        }
        if flat == 0 || flat == m {
            for i in 0..m {
                let slope = self.trial[i];
                for k in 0..m {
                    self.jac[i * m + k] = slope * a.at(i, k, m) + if i == k { 1.0 } else { 0.0 };
                }
            }
            solve_dense(&mut self.jac[..m * m], &mut self.rhs[..m], m);
            return;
        }
        // The reduced system over the points with f' ≠ 0.
        self.active.clear();
        self.active.extend((0..m).filter(|&i| self.trial[i] != 0.0));
        let r = self.active.len();
        for ri in 0..r {
            let i = self.active[ri];
            let slope = self.trial[i];
            // ΔQ_k = −Q_k on the flat points: their terms slope·a_ik·ΔQ_k to the right.
            let mut b = self.rhs[i];
            for k in 0..m {
                if self.trial[k] == 0.0 && q[k] != 0.0 {
                    b += slope * a.at(i, k, m) * q[k];
                }
            }
            self.rhs_reduced[ri] = b;
            for rk in 0..r {
                let k = self.active[rk];
                self.jac[ri * r + rk] = slope * a.at(i, k, m) + if i == k { 1.0 } else { 0.0 };
            }
        }
        solve_dense(&mut self.jac[..r * r], &mut self.rhs_reduced[..r], r);
        for i in 0..m {
            if self.trial[i] == 0.0 {
                self.rhs[i] = -q[i];
            }
        }
        for ri in 0..r {
            self.rhs[self.active[ri]] = self.rhs_reduced[ri];
        }
    }

    /// The compliance method in one call: with the rail `w = w_free + H Q` and the wheels
    /// `z = z_free − V Q` (`v = None`: wheels with prescribed displacement, `V = 0`), solves
    /// `Q_j = f_j(d_j − Σ_k A_jk Q_k)` with `d = z_free − w_free − r` and `A = H + V`.
    /// All slices have the `m` points of `z_free`; `h` is row-major `m × m`, and `v` row-major
    /// `k × k` over the first `k ≤ m` points (`k² = v.len()`: the wheels; the points after
    /// them, a track's supports, have no vehicle compliance).
    ///
    /// # Errors
    /// [`ContactNotConverged`].
    ///
    /// # Panics
    /// If the slices disagree in length or exceed the capacity.
    #[allow(clippy::too_many_arguments)]
    pub fn solve_compliance(
        &mut self,
        laws: &[ContactLaw],
        z_free: &[f64],
        w_free: &[f64],
        r: &[f64],
        h: &[f64],
        v: Option<&[f64]>,
        q: &mut [f64],
    ) -> Result<usize, ContactNotConverged> {
        let m = z_free.len();
        assert!(m <= self.max_wheels && w_free.len() == m && r.len() == m && h.len() == m * m);
        let v = v.unwrap_or(&[]);
        let k = (v.len() as f64).sqrt().round() as usize;
        assert!(k * k == v.len() && k <= m);
        let mut d = std::mem::take(&mut self.d);
        for j in 0..m {
            d[j] = z_free[j] - w_free[j] - r[j];
        }
        let out = self.solve_operator(laws, &d[..m], Operator { h, v, k }, q);
        self.d = d;
        out
    }

    /// Penetrations `δ` of the last solution, m.
    #[must_use]
    pub fn penetrations(&self, m: usize) -> &[f64] {
        &self.delta[..m]
    }
}

/// Writes `δ = d − A Q` and returns `max_j |Q_j − f_j(δ_j)|`, N. `nz` is scratch for the
/// indices of the non-zero forces (most supports of a settled track carry none).
fn residual(
    laws: &[ContactLaw],
    d: &[f64],
    a: &Operator<'_>,
    q: &[f64],
    delta: &mut [f64],
    nz: &mut Vec<usize>,
) -> f64 {
    let m = d.len();
    nz.clear();
    nz.extend((0..m).filter(|&k| q[k] != 0.0));
    let mut worst = 0.0_f64;
    for i in 0..m {
        let mut di = d[i];
        for &k in nz.iter() {
            di -= a.at(i, k, m) * q[k];
        }
        delta[i] = di;
        worst = worst.max((q[i] - laws[i].force(di)).abs());
    }
    worst
}

/// The operator `A = H + V` of a contact solve: `H` row-major `m × m`, and `V` row-major
/// `k × k` over the first `k` points (nothing elsewhere).
#[derive(Clone, Copy)]
struct Operator<'a> {
    h: &'a [f64],
    v: &'a [f64],
    k: usize,
}

impl Operator<'_> {
    /// `A_ik` of an `m`-point solve.
    #[inline]
    fn at(&self, i: usize, k: usize, m: usize) -> f64 {
        let h = self.h[i * m + k];
        if i < self.k && k < self.k {
            h + self.v[i * self.k + k]
        } else {
            h
        }
    }
}

/// Gaussian elimination with partial pivoting on a small dense row-major system, in place
/// (`b` becomes the solution).
fn solve_dense(a: &mut [f64], b: &mut [f64], m: usize) {
    for col in 0..m {
        let mut piv = col;
        for r in col + 1..m {
            if a[r * m + col].abs() > a[piv * m + col].abs() {
                piv = r;
            }
        }
        if piv != col {
            for k in 0..m {
                a.swap(col * m + k, piv * m + k);
            }
            b.swap(col, piv);
        }
        let d = a[col * m + col];
        for r in col + 1..m {
            let f = a[r * m + col] / d;
            if f != 0.0 {
                for k in col..m {
                    a[r * m + k] -= f * a[col * m + k];
                }
                b[r] -= f * b[col];
            }
        }
    }
    for col in (0..m).rev() {
        let mut s = b[col];
        for k in col + 1..m {
            s -= a[col * m + k] * b[k];
        }
        b[col] = s / a[col * m + col];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_law_single_wheel_has_closed_form() {
        // Q = k (d − A Q)  ⇒  Q = k d / (1 + k A)
        let law = ContactLaw::Linear { stiffness_n_m: 1e9 };
        let (d, a) = (1e-4, 2e-9);
        let mut q = [0.0];
        ContactSolver::new(1)
            .solve(&[law], &[d], &[a], &mut q)
            .unwrap();
        let exact = 1e9 * d / (1.0 + 1e9 * a);
        assert!((q[0] - exact).abs() <= 1e-9 * exact, "{} vs {exact}", q[0]);
    }

    #[test]
    fn separated_wheel_carries_no_force() {
        let law = ContactLaw::Hertz { g: 5e-8 };
        let mut q = [1234.0];
        ContactSolver::new(1)
            .solve(&[law], &[-1e-5], &[1e-9], &mut q)
            .unwrap();
        assert_eq!(q[0], 0.0);
    }

    #[test]
    fn hertz_two_wheels_satisfy_the_law() {
        let g = 5.1339e-8;
        let laws = [ContactLaw::Hertz { g }; 2];
        let d = [1.2e-4, 0.9e-4];
        let a = [3e-9, 1e-9, 1e-9, 3e-9];
        let mut q = [0.0; 2];
        ContactSolver::new(2).solve(&laws, &d, &a, &mut q).unwrap();
        for i in 0..2 {
            let delta = d[i] - a[2 * i] * q[0] - a[2 * i + 1] * q[1];
            let f = (delta / g).powf(1.5);
            assert!((q[i] - f).abs() < 1e-6, "{} vs {f}", q[i]);
        }
    }
}
