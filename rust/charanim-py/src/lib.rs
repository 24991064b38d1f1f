//! `charanim._core`: thin PyO3 bindings over `charanim-core`. Each binding converts,
//! calls the core, converts back; no algorithm lives here. Errors are mapped in
//! [`errors`], one Python exception per core variant.

use pyo3::prelude::*;

mod deform;
#[allow(dead_code)] // used by the kernels' bindings
mod errors;
mod render;
mod triangulate;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", charanim_core::VERSION)?;
    m.add_class::<deform::PyDeformer>()?;
    m.add_class::<deform::PyUntangler>()?;
    m.add_function(wrap_pyfunction!(triangulate::triangulate, m)?)?;
    m.add_function(wrap_pyfunction!(triangulate::triangulate_layers, m)?)?;
    m.add_function(wrap_pyfunction!(triangulate::mesh_vertex_layers, m)?)?;
    m.add_class::<render::PyRenderer>()?;
    Ok(())
}
