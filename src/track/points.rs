//! The load points of an implicit step, shared by both track systems (the vertical
//! [`super::TrackStepper`] and the lateral–torsional [`super::lateral::LateralStepper`]).
//!
//! With `K̂ = L Lᵀ` and a point's generalized load vector `g_j` (its DOFs and weights), the
//! step's collocation displacement is `u_c = L⁻ᵀ (z + Σ_j y_j f_j)` with `z = L⁻¹ r̂` and
//! `y_j = L⁻¹ g_j`, so the response along point `i` is `free_i + Σ_j G_ij f_j`:
//! `free_i = y_i · z` and `G_ij = y_i · y_j`. Each `y_j` is solved from its first DOF on and
//! kept only until it has decayed below [`COMPLIANCE_TAIL_TOL`]; a point that is the twin of an
//! earlier one (the other wheel of a wheelset: the same DOFs, the same or opposite weights)
//! takes that one's solve exactly.

use crate::linalg::banded::BandCholesky;
use crate::linalg::kernels::Kernels;

/// Relative size below which the decaying tail of `L⁻¹ N(x)` is dropped (round-off level: the
/// neglected contributions to `H` and `w_free` are below 1e-18 of the retained ones).
pub const COMPLIANCE_TAIL_TOL: f64 = 1e-18;

/// A generalized load point: `N` DOFs and their weights.
pub(crate) trait GeneralizedPoint<const N: usize> {
    /// Its DOFs.
    fn point_dofs(&self) -> &[usize; N];
    /// Their weights.
    fn point_weights(&self) -> &[f64; N];
}

impl GeneralizedPoint<4> for super::fem::RailPoint {
    fn point_dofs(&self) -> &[usize; 4] {
        &self.dofs
    }
    fn point_weights(&self) -> &[f64; 4] {
        &self.weights
    }
}

/// The solves `y_j`, their extents, the free responses and the compliance of up to
/// `max_points` points of a system of `n` DOFs (sized once).
#[derive(Debug, Clone)]
pub(crate) struct PointSolves {
    n: usize,
    y: Vec<f64>,
    extent: Vec<(usize, usize)>,
    free: Vec<f64>,
    g: Vec<f64>,
    m: usize,
    /// The last `fixed` points of every solve are the same fixed points (the hanging and
    /// settled sleepers' supports): their solves and their compliance among themselves depend
    /// on the factor only, and are kept from the first solve with `m` points on.
    fixed: usize,
    /// The `m` of the solve that computed the fixed points' solves (0: none yet).
    cached_m: usize,
}

impl PointSolves {
    pub(crate) fn new(n: usize, max_points: usize) -> Self {
        Self {
            n,
            y: vec![0.0; n * max_points],
            extent: Vec::with_capacity(max_points),
            free: vec![0.0; max_points],
            g: vec![0.0; max_points * max_points],
            m: 0,
            fixed: 0,
            cached_m: 0,
        }
    }

    /// Declares the last `fixed` points of every later solve to be the same fixed points, with
    /// the same factor (their solves are then computed once).
    pub(crate) fn set_fixed(&mut self, fixed: usize) {
        self.fixed = fixed;
        self.cached_m = 0;
    }

    /// Solves the points against `factor` with the swept right-hand side `z = L⁻¹ r̂`: their
    /// `y_j`, free responses and compliance.
    pub(crate) fn solve<const N: usize, P: GeneralizedPoint<N>>(
        &mut self,
        factor: &BandCholesky,
        kernels: &Kernels,
        z: &[f64],
        points: &[P],
    ) {
        let n = self.n;
        let m = points.len();
        self.m = m;
        // Points from `keep` on are the fixed ones, solved by an earlier call with `m` points.
        let keep = if self.fixed > 0 && self.fixed <= m && self.cached_m == m {
            m - self.fixed
        } else {
            m
        };
        self.extent.resize(m, (0, 0));
        for (j, pt) in points.iter().enumerate().take(keep) {
            let (dofs, weights) = (pt.point_dofs(), pt.point_weights());
            let twin = points[..j].iter().enumerate().find_map(|(i, p)| {
                super::fem::twin_sign(p.point_dofs(), p.point_weights(), dofs, weights)
                    .map(|s| (i, s))
            });
            if let Some((i, sign)) = twin {
                let ext = self.extent[i];
                super::fem::copy_twin(&mut self.y, n, i, j, ext, sign);
                self.extent[j] = ext;
                continue;
            }
            let first = dofs.iter().copied().min().unwrap_or(0);
            let rhs_end = dofs.iter().copied().max().unwrap_or(0) + 1;
            let y = &mut self.y[j * n..(j + 1) * n];
            y[first..rhs_end].fill(0.0);
            for (&d, &w) in dofs.iter().zip(weights) {
                y[d] += w;
            }
            let end = factor.forward_decaying(y, first, rhs_end, COMPLIANCE_TAIL_TOL);
            self.extent[j] = (first, end);
        }
        if self.fixed > 0 && self.fixed <= m {
            self.cached_m = m;
        }
        for j in 0..m {
            let (sj, ej) = self.extent[j];
            let yj = &self.y[j * n..(j + 1) * n];
            self.free[j] = kernels.dot(&yj[sj..ej], &z[sj..ej]);
            // Between two kept fixed points the compliance is still in `g`.
            let upto = if j >= keep { keep } else { j + 1 };
            for i in 0..upto {
                let (si, ei) = self.extent[i];
                let (lo, hi) = (si.max(sj), ei.min(ej));
                let yi = &self.y[i * n..(i + 1) * n];
                let gij = if lo < hi {
                    kernels.dot(&yi[lo..hi], &yj[lo..hi])
                } else {
                    0.0
                };
                self.g[i * m + j] = gij;
                self.g[j * m + i] = gij;
            }
        }
    }

    /// The free response along each point of the last [`Self::solve`].
    pub(crate) fn free(&self) -> &[f64] {
        &self.free[..self.m]
    }

    /// The free responses, to add a term (HHT-α's `κ u₀`).
    pub(crate) fn free_mut(&mut self) -> &mut [f64] {
        &mut self.free[..self.m]
    }

    /// The compliance between the points of the last [`Self::solve`], row-major `m × m`.
    pub(crate) fn compliance(&self) -> &[f64] {
        &self.g[..self.m * self.m]
    }

    /// Adds `v` to the compliance between points `i` and `j` of the last [`Self::solve`] (the
    /// elements' own response between two points of one element: the solves see the nodes
    /// only).
    pub(crate) fn add_compliance(&mut self, i: usize, j: usize, v: f64) {
        let m = self.m;
        if i < m && j < m {
            self.g[i * m + j] += v;
        }
    }

    /// `uc = z + Σ_j f_j y_j` over the points of the last [`Self::solve`] (missing `f_j` are
    /// zero): the right-hand side of the backward sweep.
    pub(crate) fn collocation_rhs(&self, z: &[f64], f: &[f64], uc: &mut [f64]) {
        let n = self.n;
        uc.copy_from_slice(z);
        for (j, &fj) in f.iter().enumerate().take(self.m) {
            if fj != 0.0 {
                let (s, e) = self.extent[j];
                for (u, y) in uc[s..e].iter_mut().zip(&self.y[j * n + s..j * n + e]) {
                    *u += y * fj;
                }
            }
        }
    }
}
