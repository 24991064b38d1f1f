//! Binding of `charanim_core::deform::Deformer` (Igarashi et al. 2005; Hornung et al.
//! 2007 §6–§7) as `charanim._core.Deformer`: numpy in, numpy out, the solves run with
//! the GIL released on owned copies of the inputs. The public API and its validation
//! live in `python/charanim/deform.py`.

use charanim_core::deform::{
    checked_indices, Deformer, HandleConstraint, UntangleOptions, Untangler,
};
use charanim_core::CoreError;
use numpy::ndarray::{ArrayD, Dimension, IxDyn};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyReadonlyArray, PyReadonlyArray1,
    PyReadonlyArray2, PyReadonlyArray3, PyReadonlyArray4, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::guard;

/// The array's values in logical (C) order, checking that its trailing axes are `tail`.
fn flat<T: numpy::Element + Copy, D: Dimension>(
    a: &PyReadonlyArray<'_, T, D>,
    name: &str,
    shape: &str,
    tail: &[usize],
) -> Result<Vec<T>, CoreError> {
    let s = a.shape();
    if s.len() < tail.len() || s[s.len() - tail.len()..] != *tail {
        return Err(CoreError::InvalidInput(format!(
            "{name} must have shape {shape}, got {s:?}"
        )));
    }
    Ok(match a.as_slice() {
        Ok(v) => v.to_vec(),
        Err(_) => a.as_array().iter().copied().collect(),
    })
}

fn points(v: &[f64]) -> Vec<[f64; 2]> {
    v.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
}

fn triangles(v: &[f64]) -> Vec<[[f64; 2]; 3]> {
    v.chunks_exact(6)
        .map(|c| [[c[0], c[1]], [c[2], c[3]], [c[4], c[5]]])
        .collect()
}

/// `(T, 3)` signed triangle indices (flat) as `usize` triples, naming a negative one.
fn triangle_indices(values: &[i64]) -> Result<Vec<[usize; 3]>, CoreError> {
    Ok(checked_indices(values, "triangles", 3)?
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect())
}

fn to_numpy<'py>(
    py: Python<'py>,
    out: Vec<[f64; 2]>,
    lead: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let mut shape = lead.to_vec();
    shape.push(2);
    let arr = ArrayD::from_shape_vec(IxDyn(&shape), out.into_flattened())
        .map_err(|e| crate::errors::to_py(py, CoreError::Numerical(e.to_string())))?;
    Ok(arr.into_pyarray(py))
}

/// The prefactored ARAP / ASAP deformer (see `charanim.Deformer`).
#[pyclass(frozen, name = "Deformer", module = "charanim._core")]
pub struct PyDeformer {
    inner: Deformer,
}

#[pymethods]
impl PyDeformer {
    #[new]
    #[pyo3(signature = (rest_vertices, triangles, handle_indices, handle_weight=None))]
    fn new(
        py: Python<'_>,
        rest_vertices: PyReadonlyArray2<'_, f64>,
        triangles: PyReadonlyArray2<'_, i64>,
        handle_indices: PyReadonlyArray1<'_, i64>,
        handle_weight: Option<f64>,
    ) -> PyResult<Self> {
        let rest = flat(&rest_vertices, "rest_vertices", "(V, 2)", &[2]);
        let tris = flat(&triangles, "triangles", "(T, 3)", &[3]);
        let handles = flat(&handle_indices, "handle_indices", "(H,)", &[]);
        let constraint = match handle_weight {
            None => HandleConstraint::Hard,
            Some(weight) => HandleConstraint::Soft { weight },
        };
        let inner = guard(py, || {
            let rest = points(&rest?);
            let tris = triangle_indices(&tris?)?;
            let handles = checked_indices(&handles?, "handle_indices", 1)?;
            py.detach(|| Deformer::new(&rest, &tris, &handles, constraint))
        })?;
        Ok(Self { inner })
    }

    /// `(V, 2)` deformed vertices for one frame: ARAP, or ASAP given `(T, 3, 2)` targets.
    #[pyo3(signature = (handle_positions, target_triangles=None))]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        handle_positions: PyReadonlyArray2<'py, f64>,
        target_triangles: Option<PyReadonlyArray3<'py, f64>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = flat(&handle_positions, "handle_positions", "(H, 2)", &[2]);
        let tg = target_triangles
            .map(|t| flat(&t, "target_triangles", "(T, 3, 2)", &[3, 2]))
            .transpose();
        let out = guard(py, || {
            let (q, tg) = (points(&q?), tg?.map(|t| triangles(&t)));
            py.detach(|| match &tg {
                None => self.inner.solve(&q),
                Some(t) => self.inner.solve_targets(&q, t),
            })
        })?;
        to_numpy(py, out, &[self.inner.n_vertices()])
    }

    /// `(F, V, 2)` deformed vertices for `(F, H, 2)` handle positions (and `(F, T, 3, 2)`
    /// targets for ASAP).
    #[pyo3(signature = (handle_positions, targets=None))]
    fn solve_many<'py>(
        &self,
        py: Python<'py>,
        handle_positions: PyReadonlyArray3<'py, f64>,
        targets: Option<PyReadonlyArray4<'py, f64>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = flat(&handle_positions, "handle_positions", "(F, H, 2)", &[2]);
        let tg = targets
            .map(|t| flat(&t, "targets", "(F, T, 3, 2)", &[3, 2]))
            .transpose();
        let frames = handle_positions.shape()[0];
        let out = guard(py, || {
            let (q, tg) = (points(&q?), tg?.map(|t| triangles(&t)));
            py.detach(|| self.inner.solve_many(&q, tg.as_deref()))
        })?;
        to_numpy(py, out, &[frames, self.inner.n_vertices()])
    }

    /// `(V, 2)` intermediate shape `I` of step 1 for `(H, 2)` handle positions.
    fn intermediate<'py>(
        &self,
        py: Python<'py>,
        handle_positions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = flat(&handle_positions, "handle_positions", "(H, 2)", &[2]);
        let out = guard(py, || {
            let q = points(&q?);
            py.detach(|| self.inner.intermediate(&q))
        })?;
        to_numpy(py, out, &[self.inner.n_vertices()])
    }

    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.n_vertices()
    }

    #[getter]
    fn n_triangles(&self) -> usize {
        self.inner.n_triangles()
    }

    #[getter]
    fn handle_indices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let h: Vec<i64> = self
            .inner
            .handle_indices()
            .iter()
            .map(|&i| i as i64)
            .collect();
        h.into_pyarray(py)
    }

    #[getter]
    fn handle_weight(&self) -> Option<f64> {
        match self.inner.constraint() {
            HandleConstraint::Hard => None,
            HandleConstraint::Soft { weight } => Some(weight),
        }
    }
}

/// Fold repair of deformed frames (see `charanim.deform.Untangler`).
#[pyclass(frozen, name = "Untangler", module = "charanim._core")]
pub struct PyUntangler {
    inner: Untangler,
}

#[pymethods]
impl PyUntangler {
    #[new]
    #[pyo3(signature = (rest_vertices, triangles, fixed, trigger=1e-3, margin=0.05, max_sweeps=60))]
    fn new(
        py: Python<'_>,
        rest_vertices: PyReadonlyArray2<'_, f64>,
        triangles: PyReadonlyArray2<'_, i64>,
        fixed: PyReadonlyArray1<'_, i64>,
        trigger: f64,
        margin: f64,
        max_sweeps: usize,
    ) -> PyResult<Self> {
        let rest = flat(&rest_vertices, "rest_vertices", "(V, 2)", &[2]);
        let tris = flat(&triangles, "triangles", "(T, 3)", &[3]);
        let fixed = flat(&fixed, "fixed", "(H,)", &[]);
        let opts = UntangleOptions {
            trigger,
            margin,
            max_sweeps,
        };
        let inner = guard(py, || {
            let rest = points(&rest?);
            let tris = triangle_indices(&tris?)?;
            let fixed = checked_indices(&fixed?, "fixed", 1)?;
            py.detach(|| Untangler::new(&rest, &tris, &fixed, opts))
        })?;
        Ok(Self { inner })
    }

    /// Repair `(F, V, 2)` frames; returns the repaired frames and `(F, 4)` int64 stats
    /// per frame: folded before, folded after, vertex moves, sweeps.
    #[allow(clippy::type_complexity)]
    fn apply_many<'py>(
        &self,
        py: Python<'py>,
        vertices: PyReadonlyArray3<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArray2<i64>>)> {
        let v = flat(&vertices, "vertices", "(F, V, 2)", &[2]);
        let frames = vertices.shape()[0];
        let n = self.inner.n_vertices();
        if vertices.shape()[1] != n {
            return Err(crate::errors::to_py(
                py,
                CoreError::InvalidInput(format!(
                    "vertices must have shape (F, {n}, 2), got {:?}",
                    vertices.shape()
                )),
            ));
        }
        let (out, stats) = guard(py, || {
            let mut v = points(&v?);
            let stats = py.detach(|| self.inner.apply_many(&mut v))?;
            Ok((v, stats))
        })?;
        let rows: Vec<Vec<i64>> = stats
            .iter()
            .map(|s| {
                [s.folded, s.remaining, s.moves, s.sweeps]
                    .map(|x| x as i64)
                    .to_vec()
            })
            .collect();
        let table = PyArray2::from_vec2(py, &rows)
            .map_err(|e| crate::errors::to_py(py, CoreError::Numerical(e.to_string())))?;
        Ok((to_numpy(py, out, &[frames, n])?, table))
    }

    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.n_vertices()
    }
}
