//! Bindings of `charanim_core::triangulate` and `charanim_core::mesh` as
//! `charanim._core.triangulate`, `triangulate_layers` and `mesh_vertex_layers`: numpy in,
//! numpy out, the work done with the GIL released on owned copies. The public API and
//! its validation live in `python/charanim/mesh.py`.

use charanim_core::mesh::LayeredMesh;
use charanim_core::triangulate::{self as core, RefineOptions, Region};
use charanim_core::CoreError;
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{guard, to_py};

type Points<'py> = PyReadonlyArray2<'py, f64>;
type Indices<'py> = PyReadonlyArray2<'py, i64>;
type Ids<'py> = Bound<'py, PyArray1<i64>>;

fn shape_err(name: &str, want: &str, got: &[usize]) -> CoreError {
    CoreError::InvalidInput(format!("{name} must have shape {want}, got {got:?}"))
}

fn points(a: &Points<'_>, name: &str) -> Result<Vec<[f64; 2]>, CoreError> {
    if a.shape()[1] != 2 {
        return Err(shape_err(name, "(N, 2)", a.shape()));
    }
    Ok(a.as_array()
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1]])
        .collect())
}

fn index_rows<const K: usize>(
    a: &Indices<'_>,
    name: &str,
    want: &str,
) -> Result<Vec<[usize; K]>, CoreError> {
    if a.shape()[1] != K {
        return Err(shape_err(name, want, a.shape()));
    }
    let mut out = Vec::with_capacity(a.shape()[0]);
    for (i, r) in a.as_array().rows().into_iter().enumerate() {
        let mut row = [0usize; K];
        for k in 0..K {
            row[k] = usize::try_from(r[k]).map_err(|_| {
                CoreError::InvalidInput(format!("{name}[{i}] has a negative index {}", r[k]))
            })?;
        }
        out.push(row);
    }
    Ok(out)
}

fn region(
    outline: &[Points<'_>],
    holes: &[Points<'_>],
    pts: &Points<'_>,
    segments: &Indices<'_>,
) -> Result<Region, CoreError> {
    Ok(Region {
        outline: outline
            .iter()
            .enumerate()
            .map(|(i, r)| points(r, &format!("outline[{i}]")))
            .collect::<Result<_, _>>()?,
        holes: holes
            .iter()
            .enumerate()
            .map(|(i, r)| points(r, &format!("holes[{i}]")))
            .collect::<Result<_, _>>()?,
        points: points(pts, "points")?,
        segments: index_rows::<2>(segments, "segments", "(S, 2)")?,
    })
}

fn vertices_py<'py>(py: Python<'py>, v: Vec<[f64; 2]>) -> Bound<'py, PyArray2<f64>> {
    let n = v.len();
    Array2::from_shape_vec((n, 2), v.into_flattened())
        .expect("n rows of 2")
        .into_pyarray(py)
}

fn triangles_py<'py>(py: Python<'py>, t: &[[usize; 3]]) -> Bound<'py, PyArray2<i64>> {
    let flat: Vec<i64> = t.iter().flatten().map(|&i| i as i64).collect();
    Array2::from_shape_vec((t.len(), 3), flat)
        .expect("n rows of 3")
        .into_pyarray(py)
}

fn index_py<'py>(py: Python<'py>, v: &[usize]) -> Bound<'py, PyArray1<i64>> {
    v.iter()
        .map(|&i| i as i64)
        .collect::<Vec<_>>()
        .into_pyarray(py)
}

type TriangulateOut<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray1<i64>>,
    Vec<Bound<'py, PyArray1<i64>>>,
    bool,
);

/// Triangulate one region (see `charanim.triangulate`).
#[pyfunction]
#[pyo3(signature = (outline, holes, points, segments, min_angle_deg, max_area, max_vertices))]
#[allow(clippy::too_many_arguments)]
pub fn triangulate<'py>(
    py: Python<'py>,
    outline: Vec<Points<'py>>,
    holes: Vec<Points<'py>>,
    points: Points<'py>,
    segments: Indices<'py>,
    min_angle_deg: f64,
    max_area: Option<f64>,
    max_vertices: Option<usize>,
) -> PyResult<TriangulateOut<'py>> {
    let region = region(&outline, &holes, &points, &segments).map_err(|e| to_py(py, e))?;
    let options = RefineOptions {
        min_angle_deg,
        max_area,
        max_vertices,
    };
    let tri = guard(py, || {
        py.detach(move || core::triangulate(&region, &options))
    })?;
    Ok((
        vertices_py(py, tri.vertices),
        triangles_py(py, &tri.triangles),
        index_py(py, &tri.input_index),
        tri.segment_vertices
            .iter()
            .map(|s| index_py(py, s))
            .collect(),
        tri.refinement_complete,
    ))
}

type LayersOut<'py> = (
    (
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<i64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<i64>>,
    ),
    Vec<Bound<'py, PyArray1<i64>>>,
    Vec<Vec<Bound<'py, PyArray1<i64>>>>,
    bool,
    usize,
    bool,
);

/// Triangulate and stitch layers (see `charanim.mesh.triangulate_layers`). Each layer is
/// `(outline, holes, points, segments)`.
#[pyfunction]
#[pyo3(signature = (layers, min_angle_deg, max_area, max_vertices))]
pub fn triangulate_layers<'py>(
    py: Python<'py>,
    layers: Vec<(
        Vec<Points<'py>>,
        Vec<Points<'py>>,
        Points<'py>,
        Indices<'py>,
    )>,
    min_angle_deg: f64,
    max_area: Option<f64>,
    max_vertices: Option<usize>,
) -> PyResult<LayersOut<'py>> {
    let regions = layers
        .iter()
        .enumerate()
        .map(|(l, (o, h, p, s))| {
            region(o, h, p, s).map_err(|e| CoreError::InvalidInput(format!("layers[{l}]: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| to_py(py, e))?;
    let options = RefineOptions {
        min_angle_deg,
        max_area,
        max_vertices,
    };
    let lt = guard(py, || {
        py.detach(move || core::triangulate_layers(&regions, &options))
    })?;
    let m = &lt.mesh;
    Ok((
        (
            vertices_py(py, m.vertices().to_vec()),
            triangles_py(py, m.triangles()),
            index_py(py, m.triangle_layer()),
            index_py(py, m.vertex_layer_offsets()),
            index_py(py, m.vertex_layer_ids()),
        ),
        lt.input_index.iter().map(|v| index_py(py, v)).collect(),
        lt.segment_vertices
            .iter()
            .map(|segs| segs.iter().map(|s| index_py(py, s)).collect())
            .collect(),
        lt.refinement_complete,
        lt.rounds,
        lt.constraints_kept,
    ))
}

/// Check a layered mesh and return its per-vertex layer lists as CSR `(offsets, ids)`
/// (see `charanim.mesh.LayeredMesh`).
#[pyfunction]
pub fn mesh_vertex_layers<'py>(
    py: Python<'py>,
    vertices: Points<'py>,
    triangles: Indices<'py>,
    triangle_layer: PyReadonlyArray1<'py, i64>,
    n_layers: usize,
) -> PyResult<(Ids<'py>, Ids<'py>)> {
    let convert = || -> Result<_, CoreError> {
        let v = points(&vertices, "vertices")?;
        let t = index_rows::<3>(&triangles, "triangles", "(T, 3)")?;
        let layer = triangle_layer
            .as_array()
            .iter()
            .map(|&l| {
                usize::try_from(l).map_err(|_| {
                    CoreError::InvalidInput(format!("triangle_layer has a negative id {l}"))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok((v, t, layer))
    };
    let (v, t, layer) = convert().map_err(|e| to_py(py, e))?;
    let mesh = guard(py, || {
        py.detach(move || LayeredMesh::new(v, t, layer, n_layers))
    })?;
    Ok((
        index_py(py, mesh.vertex_layer_offsets()),
        index_py(py, mesh.vertex_layer_ids()),
    ))
}
