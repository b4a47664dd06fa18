//! Symmetric banded matrices and their Cholesky factorization.
//!
//! The track matrices are banded with a half-bandwidth of 4 whatever the mesh density (see
//! [`crate::fem::DofMap`]), so a banded factorization costs `O(n b²)` once and every solve
//! `O(n b)`. The solves work in place on caller-owned slices: they never allocate.

use thiserror::Error;

use super::kernels::Kernels;

/// A square matrix whose non-zeros satisfy `|i − j| ≤ b` (half-bandwidth `b`).
///
/// Stored as full band rows of width `2b + 1` (entry `(i, j)` at `i·(2b+1) + (j − i + b)`), which
/// makes the matrix–vector product a contiguous dot product per row.
#[derive(Debug, Clone, PartialEq)]
pub struct BandMatrix {
    n: usize,
    b: usize,
    data: Vec<f64>,
}

/// The factorization met a non-positive pivot: the matrix is not positive definite.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error("matrix is not positive definite: pivot {pivot:e} at row {row}")]
pub struct NotPositiveDefinite {
    /// Row of the failing pivot.
    pub row: usize,
    /// Value of the pivot before the square root.
    pub pivot: f64,
}

impl BandMatrix {
    /// An `n × n` zero matrix with half-bandwidth `b`.
    #[must_use]
    pub fn zeros(n: usize, b: usize) -> Self {
        Self {
            n,
            b,
            data: vec![0.0; n * (2 * b + 1)],
        }
    }

    /// Dimension `n`.
    #[must_use]
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Half-bandwidth `b`.
    #[must_use]
    pub fn half_bandwidth(&self) -> usize {
        self.b
    }

    #[inline]
    fn index(&self, i: usize, j: usize) -> usize {
        debug_assert!(i.abs_diff(j) <= self.b, "({i}, {j}) outside the band");
        i * (2 * self.b + 1) + j + self.b - i
    }

    /// Entry `(i, j)`; zero outside the band.
    #[must_use]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        if i.abs_diff(j) > self.b || i >= self.n || j >= self.n {
            0.0
        } else {
            self.data[self.index(i, j)]
        }
    }

    /// Adds `value` to entry `(i, j)`.
    ///
    /// # Panics
    /// If `(i, j)` lies outside the band (a programming error in the assembly).
    pub fn add(&mut self, i: usize, j: usize, value: f64) {
        assert!(
            i.abs_diff(j) <= self.b && i < self.n && j < self.n,
            "entry ({i}, {j}) outside the band of half-width {}",
            self.b
        );
        let k = self.index(i, j);
        self.data[k] += value;
    }

    /// `a·A + b·B` for two matrices of the same shape.
    ///
    /// # Panics
    /// If the shapes differ.
    #[must_use]
    pub fn combine(a: f64, ma: &Self, b: f64, mb: &Self) -> Self {
        assert!(ma.n == mb.n && ma.b == mb.b, "shape mismatch");
        Self {
            n: ma.n,
            b: ma.b,
            data: ma
                .data
                .iter()
                .zip(&mb.data)
                .map(|(x, y)| a * x + b * y)
                .collect(),
        }
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.n) {
            *yi = self.row_dot(i, x);
        }
    }

    /// One row of `A x`.
    #[inline]
    pub fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let w = 2 * self.b + 1;
        let row = &self.data[i * w..(i + 1) * w];
        let lo = i.saturating_sub(self.b);
        let hi = (i + self.b + 1).min(self.n);
        let off = lo + self.b - i;
        row[off..off + (hi - lo)]
            .iter()
            .zip(&x[lo..hi])
            .map(|(a, b)| a * b)
            .sum()
    }
}

/// Cholesky factor `A = L Lᵀ` of a symmetric positive definite band matrix.
///
/// Stored for the sweeps as scaled rows, so that each row of a sweep is one multiply by
/// `1/L_ii` and `b` multiply–adds: `ls[i·b + k] = L[i][i−b+k] / L[i][i]` (forward) and
/// `us[i·b + k] = L[i+1+k][i] / L[i][i]` (backward), zero outside the matrix.
#[derive(Debug, Clone)]
pub struct BandCholesky {
    n: usize,
    b: usize,
    ls: Vec<f64>,
    us: Vec<f64>,
    inv_diag: Vec<f64>,
    kernels: Kernels,
}

impl BandCholesky {
    /// Factorizes `a` (only its lower band is read).
    ///
    /// # Errors
    /// [`NotPositiveDefinite`] if a pivot is not positive.
    pub fn factor(a: &BandMatrix) -> Result<Self, NotPositiveDefinite> {
        let (n, b) = (a.n, a.b);
        let w = b + 1;
        // Plain lower band first: lower[i·(b+1) + (j − i + b)] = L[i][j].
        let mut lower = vec![0.0; n * w];
        let mut inv_diag = vec![0.0; n];
        for i in 0..n {
            let lo = i.saturating_sub(b);
            for j in lo..=i {
                let mut s = a.get(i, j);
                let klo = lo.max(j.saturating_sub(b));
                for k in klo..j {
                    s -= lower[i * w + k + b - i] * lower[j * w + k + b - j];
                }
                if i == j {
                    if s <= 0.0 || !s.is_finite() {
                        return Err(NotPositiveDefinite { row: i, pivot: s });
                    }
                    let d = s.sqrt();
                    lower[i * w + b] = d;
                    inv_diag[i] = 1.0 / d;
                } else {
                    lower[i * w + j + b - i] = s * inv_diag[j];
                }
            }
        }
        let l = |i: usize, j: usize| lower[i * w + j + b - i];
        let mut ls = vec![0.0; n * b];
        let mut us = vec![0.0; n * b];
        for i in 0..n {
            for k in 0..b {
                if i + k >= b {
                    ls[i * b + k] = l(i, i + k - b) * inv_diag[i];
                }
                if i + 1 + k < n {
                    us[i * b + k] = l(i + 1 + k, i) * inv_diag[i];
                }
            }
        }
        Ok(Self {
            n,
            b,
            ls,
            us,
            inv_diag,
            kernels: Kernels::detect(),
        })
    }

    /// Dimension `n`.
    #[must_use]
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Solves `L y = r` in place for rows `start..n`, assuming `r[..start]` is zero (so is `y`;
    /// those entries are not read).
    pub fn forward_from(&self, y: &mut [f64], start: usize) {
        self.kernels
            .forward(self.b, &self.ls, &self.inv_diag, &mut y[..self.n], start);
    }

    /// Solves `L y = r` in place.
    pub fn forward(&self, y: &mut [f64]) {
        self.forward_from(y, 0);
    }

    /// Forward sweep for a right-hand side that is non-zero only in `start..rhs_end` (entries
    /// from `rhs_end` on are not read). Stops once `2b` consecutive rows are below
    /// `rel_tol · max|y|`: the solution decays away from the load, and the neglected tail is
    /// below `rel_tol` relative. Returns the end of the computed extent: `y[start..end]` is the
    /// solution, everything beyond counts as zero.
    pub fn forward_decaying(
        &self,
        y: &mut [f64],
        start: usize,
        rhs_end: usize,
        rel_tol: f64,
    ) -> usize {
        let (n, b) = (self.n, self.b);
        let mut peak = 0.0_f64;
        let mut quiet = 0;
        for i in start..n {
            let r = if i < rhs_end { y[i] } else { 0.0 };
            let mut s = r * self.inv_diag[i];
            for k in 0..b {
                if i + k >= b + start {
                    s -= self.ls[i * b + k] * y[i + k - b];
                }
            }
            y[i] = s;
            peak = peak.max(s.abs());
            if i >= rhs_end && s.abs() <= rel_tol * peak {
                quiet += 1;
                if quiet >= 2 * b {
                    return i + 1;
                }
            } else {
                quiet = 0;
            }
        }
        n
    }

    /// Solves `Lᵀ x = y` in place.
    pub fn backward(&self, x: &mut [f64]) {
        self.kernels
            .backward(self.b, &self.us, &self.inv_diag, &mut x[..self.n]);
    }

    /// Solves `A x = r` in place.
    pub fn solve(&self, x: &mut [f64]) {
        self.forward(x);
        self.backward(x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random-ish SPD band matrix: diagonally dominant with a fixed pattern.
    fn sample(n: usize, b: usize) -> BandMatrix {
        let mut a = BandMatrix::zeros(n, b);
        for i in 0..n {
            for j in i.saturating_sub(b)..i {
                let v = ((i * 7 + j * 13) % 11) as f64 / 11.0 - 0.5;
                a.add(i, j, v);
                a.add(j, i, v);
            }
            a.add(i, i, 2.0 * b as f64 + 1.0 + (i % 3) as f64);
        }
        a
    }

    #[test]
    fn cholesky_solve_recovers_a_known_vector() {
        let (n, b) = (37, 4);
        let a = sample(n, b);
        let x_true: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() + 0.1).collect();
        let mut r = vec![0.0; n];
        a.mul_vec(&x_true, &mut r);
        let f = BandCholesky::factor(&a).unwrap();
        f.solve(&mut r);
        for (x, t) in r.iter().zip(&x_true) {
            assert!((x - t).abs() < 1e-12, "{x} vs {t}");
        }
    }

    #[test]
    fn partial_forward_matches_full_forward_for_sparse_rhs() {
        let (n, b) = (25, 3);
        let f = BandCholesky::factor(&sample(n, b)).unwrap();
        let mut full = vec![0.0; n];
        full[10] = 1.0;
        full[12] = -0.5;
        let mut part = full.clone();
        part[..10].fill(f64::NAN); // not read
        f.forward(&mut full);
        f.forward_from(&mut part, 10);
        assert_eq!(full[10..], part[10..]);
        let mut dec = vec![f64::NAN; n];
        dec[10] = 1.0;
        dec[11] = 0.0;
        dec[12] = -0.5;
        let end = f.forward_decaying(&mut dec, 10, 13, 0.0);
        assert_eq!(end, n);
        assert_eq!(full[10..], dec[10..]);
    }

    #[test]
    fn indefinite_matrix_is_reported() {
        let mut a = BandMatrix::zeros(3, 1);
        a.add(0, 0, 1.0);
        a.add(1, 1, -1.0);
        a.add(2, 2, 1.0);
        let e = BandCholesky::factor(&a).unwrap_err();
        assert_eq!(e.row, 1);
    }
}
