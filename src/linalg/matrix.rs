//! Symmetric band matrices: storage, assembly and products.

use thiserror::Error;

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
