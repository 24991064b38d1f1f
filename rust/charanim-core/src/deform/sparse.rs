//! The two sparse building blocks of the prefactored deformer: a symmetric positive
//! definite matrix factored once with faer's sparse Cholesky (`LLᵀ`, fill-reducing AMD
//! ordering) and a column-compressed coupling matrix that moves the handle terms of the
//! energies onto the right-hand side each frame.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use faer::{MatMut, Side};

use crate::error::{CoreError, Result};

/// A sparse SPD matrix, factored once (`A = P Lᵀ L Pᵀ` with an AMD permutation `P`), so
/// that each later solve is two sparse triangular back-substitutions.
#[derive(Debug, Clone)]
pub(crate) struct SpdFactor {
    n: usize,
    // `None` for the empty system (every vertex a hard handle): nothing to solve.
    llt: Option<Llt<usize, f64>>,
}

impl SpdFactor {
    /// Factor the `n × n` matrix given by `entries` (`(row, col, value)`, duplicates
    /// summed). Only the lower triangle (`row >= col`) is read, so callers may pass
    /// either the full symmetric set or just its lower half. `what` names the system in
    /// the error raised when the matrix is not positive definite.
    pub(crate) fn new(n: usize, entries: &[(usize, usize, f64)], what: &str) -> Result<Self> {
        if n == 0 {
            return Ok(Self { n, llt: None });
        }
        let lower: Vec<Triplet<usize, usize, f64>> = entries
            .iter()
            .filter(|&&(r, c, _)| r >= c)
            .map(|&(row, col, val)| Triplet { row, col, val })
            .collect();
        let mat = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &lower)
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
    pub(crate) fn solve_in_place(&self, rhs: &mut [f64], ncols: usize) {
        debug_assert_eq!(rhs.len(), self.n * ncols);
        if let Some(llt) = &self.llt {
            llt.solve_in_place(MatMut::from_column_major_slice_mut(rhs, self.n, ncols));
        }
    }
}

/// A sparse `nrows × ncols` matrix stored by columns, used to apply `rhs -= C q` for the
/// handle coordinates `q` (the off-diagonal block between free unknowns and hard handles).
#[derive(Debug, Clone, Default)]
pub(crate) struct Coupling {
    col_ptr: Vec<usize>,
    rows: Vec<usize>,
    vals: Vec<f64>,
}

impl Coupling {
    /// Build from `(row, col, value)` entries; duplicates are kept (they add up on use).
    pub(crate) fn new(ncols: usize, mut entries: Vec<(usize, usize, f64)>) -> Self {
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

    /// `out -= C q`, reading `q[c * stride + offset]` for column `c`.
    pub(crate) fn sub_mul(&self, q: &[f64], stride: usize, offset: usize, out: &mut [f64]) {
        for c in 0..self.col_ptr.len().saturating_sub(1) {
            let qc = q[c * stride + offset];
            if qc == 0.0 {
                continue;
            }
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
            &[(0, 0, 4.0), (1, 0, 1.0), (0, 1, 1.0), (1, 1, 3.0)],
            "test",
        )
        .unwrap();
        let mut rhs = [1.0, 2.0];
        f.solve_in_place(&mut rhs, 1);
        assert!((rhs[0] - 1.0 / 11.0).abs() < 1e-15 && (rhs[1] - 7.0 / 11.0).abs() < 1e-15);
    }

    #[test]
    fn indefinite_matrix_is_a_numerical_error() {
        let err = SpdFactor::new(2, &[(0, 0, 1.0), (1, 1, -1.0)], "test system").unwrap_err();
        assert!(matches!(err, CoreError::Numerical(m) if m.contains("test system")));
    }

    #[test]
    fn coupling_subtracts_its_product() {
        let c = Coupling::new(2, vec![(0, 1, 2.0), (1, 0, 1.0), (0, 1, 1.0)]);
        let mut out = [0.0, 0.0];
        c.sub_mul(&[10.0, 0.0, 20.0, 0.0], 2, 0, &mut out);
        assert_eq!(out, [-60.0, -10.0]);
    }
}
