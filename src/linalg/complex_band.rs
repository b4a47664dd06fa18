//! Complex banded LU with partial pivoting, for the frequency-domain dynamic stiffness
//! `K − ω² M + iω C` (complex symmetric, indefinite above the first resonance: pivoting keeps
//! the elimination stable).
//!
//! Storage: row `i` holds columns `i − b … i + 2b` (the band plus the `b` super-diagonals that
//! row interchanges fill in), as LAPACK's `gbtrf` does. Factorization `O(n b²)`, solve `O(n b)`.

use nalgebra::Complex;

/// A complex number of `f64`.
pub type C64 = Complex<f64>;

/// The LU factors of a complex band matrix of half-bandwidth `b`.
#[derive(Debug, Clone)]
pub struct ComplexBandLu {
    n: usize,
    b: usize,
    w: usize,
    a: Vec<C64>,
    piv: Vec<usize>,
}

/// The matrix is singular (a zero pivot in column `column`).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("complex band matrix is singular at column {column}")]
pub struct Singular {
    /// Column of the zero pivot.
    pub column: usize,
}

impl ComplexBandLu {
    /// An `n × n` zero matrix of half-bandwidth `b`, ready to be filled with [`Self::add`].
    #[must_use]
    pub fn zeros(n: usize, b: usize) -> Self {
        let w = 3 * b + 1;
        Self {
            n,
            b,
            w,
            a: vec![C64::new(0.0, 0.0); n * w],
            piv: vec![0; n],
        }
    }

    #[inline]
    fn idx(&self, i: usize, j: usize) -> usize {
        i * self.w + j + self.b - i
    }

    /// Sets every entry to zero (to refill for another frequency).
    pub fn clear(&mut self) {
        self.a.fill(C64::new(0.0, 0.0));
    }

    /// Adds `v` to entry `(i, j)`, `|i − j| ≤ b`.
    ///
    /// # Panics
    /// Outside the band (a programming error of the caller).
    pub fn add(&mut self, i: usize, j: usize, v: C64) {
        assert!(i.abs_diff(j) <= self.b && i < self.n && j < self.n);
        let k = self.idx(i, j);
        self.a[k] += v;
    }

    /// Factorizes in place (`P A = L U`).
    ///
    /// # Errors
    /// [`Singular`] on a zero pivot.
    pub fn factor(&mut self) -> Result<(), Singular> {
        let (n, b) = (self.n, self.b);
        for k in 0..n {
            let last = (k + b).min(n - 1);
            let mut p = k;
            let mut best = self.a[self.idx(k, k)].norm();
            for i in k + 1..=last {
                let v = self.a[self.idx(i, k)].norm();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if best == 0.0 {
                return Err(Singular { column: k });
            }
            self.piv[k] = p;
            let right = (k + 2 * b).min(n - 1);
            if p != k {
                for j in k..=right {
                    let (x, y) = (self.idx(k, j), self.idx(p, j));
                    self.a.swap(x, y);
                }
            }
            let d = self.a[self.idx(k, k)];
            for i in k + 1..=last {
                let ik = self.idx(i, k);
                let l = self.a[ik] / d;
                self.a[ik] = l;
                if l != C64::new(0.0, 0.0) {
                    for j in k + 1..=right {
                        let kj = self.a[self.idx(k, j)];
                        let ij = self.idx(i, j);
                        self.a[ij] -= l * kj;
                    }
                }
            }
        }
        Ok(())
    }

    /// Solves `A x = r` in place (after [`Self::factor`]).
    pub fn solve(&self, r: &mut [C64]) {
        let (n, b) = (self.n, self.b);
        for k in 0..n {
            let p = self.piv[k];
            if p != k {
                r.swap(k, p);
            }
            let rk = r[k];
            for i in k + 1..=(k + b).min(n - 1) {
                r[i] -= self.a[self.idx(i, k)] * rk;
            }
        }
        for k in (0..n).rev() {
            let mut s = r[k];
            for j in k + 1..=(k + 2 * b).min(n - 1) {
                s -= self.a[self.idx(k, j)] * r[j];
            }
            r[k] = s / self.a[self.idx(k, k)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_pivoting_system_like_a_dense_solve() {
        // A tridiagonal-plus matrix with a zero leading diagonal entry: needs the row swap.
        let n = 7;
        let b = 2;
        let mut lu = ComplexBandLu::zeros(n, b);
        let mut dense = nalgebra::DMatrix::<C64>::zeros(n, n);
        for i in 0..n {
            for j in i.saturating_sub(b)..(i + b + 1).min(n) {
                let v = if i == j && i == 0 {
                    C64::new(0.0, 0.0)
                } else {
                    C64::new(
                        1.0 + (i * 7 + j * 3) as f64 % 5.0,
                        (i as f64 - j as f64) * 0.3,
                    )
                };
                lu.add(i, j, v);
                dense[(i, j)] = v;
            }
        }
        let rhs: Vec<C64> = (0..n).map(|i| C64::new(i as f64, 1.0)).collect();
        let mut x = rhs.clone();
        lu.factor().unwrap();
        lu.solve(&mut x);
        let reference = dense.lu().solve(&nalgebra::DVector::from_vec(rhs)).unwrap();
        for i in 0..n {
            assert!(
                (x[i] - reference[i]).norm() < 1e-12,
                "{i}: {} vs {}",
                x[i],
                reference[i]
            );
        }
    }
}
