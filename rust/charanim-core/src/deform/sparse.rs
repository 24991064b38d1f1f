//! The two sparse building blocks of the prefactored deformer: a Hermitian positive
//! definite matrix (real symmetric for step 2, complex for step 1) factored once with
//! faer's sparse Cholesky (`LLᴴ`, fill-reducing AMD ordering), and a column-compressed
//! coupling matrix that moves the handle terms of the energies onto the right-hand side
//! each frame.

use std::ops::{Mul, SubAssign};

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use faer::traits::ComplexField;
use faer::{MatMut, Side};

use crate::error::{CoreError, Result};

/// A sparse Hermitian positive definite matrix, factored once (`A = P L Lᴴ Pᵀ` with an
/// AMD permutation `P`), so that each later solve is two sparse triangular
/// back-substitutions. `T` is `f64` or `faer::c64`.
#[derive(Debug, Clone)]
pub(crate) struct SpdFactor<T> {
    n: usize,
    // `None` for the empty system (every vertex a hard handle): nothing to solve.
    llt: Option<Llt<usize, T>>,
}

impl<T: ComplexField + Copy> SpdFactor<T> {
    /// Factor the `n × n` matrix given by `entries` (`(row, col, value)`, duplicates
    /// summed). Only the lower triangle (`row >= col`) is read, so callers may pass
    /// either the full Hermitian set or just its lower half. `what` names the system in
    /// the error raised when the matrix is not positive definite.
    pub(crate) fn new(n: usize, entries: &[(usize, usize, T)], what: &str) -> Result<Self> {
        if n == 0 {
            return Ok(Self { n, llt: None });
        }
        let lower: Vec<Triplet<usize, usize, T>> = entries
            .iter()
            .filter(|&&(r, c, _)| r >= c)
            .map(|&(row, col, val)| Triplet { row, col, val })
            .collect();
        let mat = SparseColMat::<usize, T>::try_new_from_triplets(n, n, &lower)
            .map_err(|e| CoreError::Numerical(format!("cannot assemble the {what}: {e:?}")))?;
        let symbolic = SymbolicLlt::try_new(mat.symbolic(), Side::Lower).map_err(|e| {
            CoreError::Numerical(format!(
                "symbolic factorisation of the {what} failed: {e:?}"
            ))
        })?;
        let llt = Llt::try_new_with_symbolic(symbolic, mat.as_ref(), Side::Lower).map_err(|e| {
            CoreError::Numerical(format!(
                "the {what} is not positive definite ({e:?}); the mesh or the handles leave \
                 a degree of freedom unconstrained"
            ))
        })?;
        Ok(Self { n, llt: Some(llt) })
    }

    /// The number of unknowns.
    pub(crate) fn dim(&self) -> usize {
        self.n
    }

    /// Overwrite `rhs` (column-major, `n × ncols`) with `A⁻¹ rhs`.
    pub(crate) fn solve_in_place(&self, rhs: &mut [T], ncols: usize) {
        debug_assert_eq!(rhs.len(), self.n * ncols);
        if let Some(llt) = &self.llt {
            llt.solve_in_place(MatMut::from_column_major_slice_mut(rhs, self.n, ncols));
        }
    }
}

/// A sparse `nrows × ncols` matrix stored by columns, used to apply `rhs -= C q` for the
/// handle coordinates `q` (the off-diagonal block between free unknowns and hard handles).
#[derive(Debug, Clone, Default)]
pub(crate) struct Coupling<T> {
    col_ptr: Vec<usize>,
    rows: Vec<usize>,
    vals: Vec<T>,
}

impl<T: Copy + Mul<Output = T> + SubAssign> Coupling<T> {
    /// Build from `(row, col, value)` entries; duplicates are kept (they add up on use).
    pub(crate) fn new(ncols: usize, mut entries: Vec<(usize, usize, T)>) -> Self {
        entries.sort_unstable_by_key(|&(r, c, _)| (c, r));
        let mut col_ptr = vec![0usize; ncols + 1];
        for &(_, c, _) in &entries {
            col_ptr[c + 1] += 1;
        }
        for c in 0..ncols {
            col_ptr[c + 1] += col_ptr[c];
        }
        Self {
            col_ptr,
            rows: entries.iter().map(|e| e.0).collect(),
            vals: entries.iter().map(|e| e.2).collect(),
        }
    }

    /// `out -= C q`, with `q(c)` the value of column `c`.
    pub(crate) fn sub_mul(&self, q: impl Fn(usize) -> T, out: &mut [T]) {
        for c in 0..self.col_ptr.len().saturating_sub(1) {
            let qc = q(c);
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                out[self.rows[k]] -= self.vals[k] * qc;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factor_solves_a_small_spd_system() {
        // [[4, 1], [1, 3]] x = [1, 2] -> x = [1/11, 7/11]
        let f = SpdFactor::new(
            2,
            &[(0, 0, 4.0f64), (1, 0, 1.0), (0, 1, 1.0), (1, 1, 3.0)],
            "test",
        )
        .unwrap();
        let mut rhs = [1.0, 2.0];
        f.solve_in_place(&mut rhs, 1);
        assert!((rhs[0] - 1.0 / 11.0).abs() < 1e-15 && (rhs[1] - 7.0 / 11.0).abs() < 1e-15);
    }

    #[test]
    fn complex_factor_solves_a_hermitian_system() {
        use faer::c64;
        // [[2, -i], [i, 2]] z = [1, i] -> z = [(1 - 1) / 3 ..] checked by substitution.
        let (a, b) = (c64::new(2.0, 0.0), c64::new(0.0, 1.0));
        let f = SpdFactor::new(2, &[(0, 0, a), (1, 0, b), (1, 1, a)], "test").unwrap();
        let rhs = [c64::new(1.0, 0.0), c64::new(0.0, 1.0)];
        let mut z = rhs;
        f.solve_in_place(&mut z, 1);
        let r0 = a * z[0] + b.conj() * z[1] - rhs[0];
        let r1 = b * z[0] + a * z[1] - rhs[1];
        assert!(r0.norm() < 1e-14 && r1.norm() < 1e-14, "{r0} {r1}");
    }

    #[test]
    fn indefinite_matrix_is_a_numerical_error() {
        let err = SpdFactor::new(2, &[(0, 0, 1.0f64), (1, 1, -1.0)], "test system").unwrap_err();
        assert!(matches!(err, CoreError::Numerical(m) if m.contains("test system")));
    }

    #[test]
    fn coupling_subtracts_its_product() {
        let c = Coupling::new(2, vec![(0, 1, 2.0), (1, 0, 1.0), (0, 1, 1.0)]);
        let mut out = [0.0, 0.0];
        c.sub_mul(|k| [10.0, 20.0][k], &mut out);
        assert_eq!(out, [-60.0, -10.0]);
    }
}
