//! A faer sparse Cholesky of a band matrix, with its scratch allocated once, so that one solve
//! is what the benchmark measures and what the cross-check test compares with.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, MatMut, Par, Side};
use railtrack::linalg::matrix::BandMatrix;

/// Symbolic + numeric sparse Cholesky (AMD ordering) of a symmetric band matrix.
pub struct FaerCholesky {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    buffer: MemBuffer,
}

impl FaerCholesky {
    /// Factorizes `a` (lower triangle).
    pub fn new(a: &BandMatrix) -> Self {
        let (n, b) = (a.dim(), a.half_bandwidth());
        let mut t = Vec::new();
        for j in 0..n {
            for i in j..(j + b + 1).min(n) {
                let v = a.get(i, j);
                if v != 0.0 {
                    t.push(Triplet::new(i, j, v));
                }
            }
        }
        let m = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &t).unwrap();
        let symbolic = factorize_symbolic_cholesky(
            m.symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .unwrap();
        let mut values = vec![0.0; symbolic.len_val()];
        let mut buffer = MemBuffer::new(
            symbolic
                .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
                .or(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq)),
        );
        symbolic
            .factorize_numeric_llt(
                &mut values,
                m.as_ref(),
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .unwrap();
        Self {
            symbolic,
            values,
            buffer,
        }
    }

    /// Solves `A x = r` in place (no allocation).
    pub fn solve(&mut self, x: &mut [f64]) {
        let n = x.len();
        let llt = faer::sparse::linalg::cholesky::LltRef::new(&self.symbolic, &self.values);
        let rhs = MatMut::from_column_major_slice_mut(x, n, 1);
        llt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut self.buffer));
    }
}
