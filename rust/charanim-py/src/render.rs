//! Binding of `charanim_render::Renderer` as `charanim._core.Renderer`: numpy in, numpy
//! out; device set-up and frames run with the GIL released on owned copies of the inputs.
//! The public API and its validation live in `python/charanim/render.py`.

use std::sync::Mutex;

use charanim_core::CoreError;
use charanim_render::{Backend, Background, Frame, Image, Layer, Renderer};
use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray2, PyArray3, PyReadonlyArray, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::guard;

/// The array's values in C order, checking its shape against `want` (`None`: any length).
fn owned<T: numpy::Element + Copy, D: numpy::ndarray::Dimension>(
    a: &PyReadonlyArray<'_, T, D>,
    name: &str,
    want: &[Option<usize>],
    shape: &str,
) -> Result<Vec<T>, CoreError> {
    let s = a.shape();
    if s.len() != want.len() || s.iter().zip(want).any(|(n, w)| w.is_some_and(|w| w != *n)) {
        return Err(CoreError::InvalidInput(format!(
            "{name} must have shape {shape}, got {s:?}"
        )));
    }
    Ok(match a.as_slice() {
        Ok(v) => v.to_vec(),
        Err(_) => a.as_array().iter().copied().collect(),
    })
}

fn image(a: &PyReadonlyArray3<'_, u8>, name: &str) -> Result<Image, CoreError> {
    let rgba = owned(a, name, &[None, None, Some(4)], "(H, W, 4)")?;
    let s = a.shape();
    let side = |n: usize| {
        u32::try_from(n).map_err(|_| CoreError::InvalidInput(format!("{name} is too large")))
    };
    Image::new(side(s[1])?, side(s[0])?, rgba, name)
}

/// One layer's inputs, owned, as the Python side hands them over.
struct OwnedLayer {
    texture: usize,
    positions: Vec<[f32; 2]>,
    uvs: Vec<[f32; 2]>,
    triangles: Vec<[u32; 3]>,
    depth: Option<Vec<f32>>,
}

type LayerArgs<'py> = (
    usize,
    PyReadonlyArray2<'py, f32>,
    PyReadonlyArray2<'py, f32>,
    PyReadonlyArray2<'py, u32>,
    Option<PyReadonlyArray1<'py, f32>>,
);

fn owned_layer(i: usize, l: &LayerArgs<'_>) -> Result<OwnedLayer, CoreError> {
    let pairs = |v: Vec<f32>| v.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let name = |what: &str| format!("layers[{i}].{what}");
    Ok(OwnedLayer {
        texture: l.0,
        positions: pairs(owned(&l.1, &name("positions"), &[None, Some(2)], "(V, 2)")?),
        uvs: pairs(owned(&l.2, &name("uvs"), &[None, Some(2)], "(V, 2)")?),
        triangles: owned(&l.3, &name("triangles"), &[None, Some(3)], "(T, 3)")?
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
        depth: l
            .4
            .as_ref()
            .map(|d| owned(d, &name("depth"), &[None], "(T,)"))
            .transpose()?,
    })
}

/// A frame renderer bound to one output size and set of textures (see `charanim.render`).
#[pyclass(frozen, name = "Renderer", module = "charanim._core")]
pub struct PyRenderer {
    inner: Mutex<Renderer>,
    width: u32,
    height: u32,
    backend: &'static str,
    adapter_info: String,
    fallback_reason: Option<String>,
}

impl PyRenderer {
    /// Copy the layers out of Python, then run `f` on the renderer with the GIL released.
    fn draw<T: Send>(
        &self,
        py: Python<'_>,
        layers: &[LayerArgs<'_>],
        f: impl FnOnce(&mut Renderer, &Frame<'_>) -> Result<T, CoreError> + Send,
    ) -> PyResult<T> {
        let owned: Vec<OwnedLayer> = guard(py, || {
            layers
                .iter()
                .enumerate()
                .map(|(i, l)| owned_layer(i, l))
                .collect()
        })?;
        guard(py, || {
            py.detach(|| {
                let frame = Frame {
                    layers: owned
                        .iter()
                        .map(|l| Layer {
                            texture: l.texture,
                            positions: &l.positions,
                            uvs: &l.uvs,
                            triangles: &l.triangles,
                            depth: l.depth.as_deref(),
                        })
                        .collect(),
                };
                let mut renderer = self.inner.lock().map_err(|_| {
                    CoreError::Numerical(
                        "the renderer panicked in an earlier frame; make a new one".into(),
                    )
                })?;
                f(&mut renderer, &frame)
            })
        })
    }
}

#[pymethods]
impl PyRenderer {
    #[new]
    #[pyo3(signature = (width, height, textures, background_color=None, background_image=None, backend="auto"))]
    fn new(
        py: Python<'_>,
        width: u32,
        height: u32,
        textures: Vec<PyReadonlyArray3<'_, u8>>,
        background_color: Option<[u8; 4]>,
        background_image: Option<PyReadonlyArray3<'_, u8>>,
        backend: &str,
    ) -> PyResult<Self> {
        let textures: Result<Vec<Image>, CoreError> = textures
            .iter()
            .enumerate()
            .map(|(i, t)| image(t, &format!("textures[{i}]")))
            .collect();
        let background = match (background_color, background_image) {
            (Some(_), Some(_)) => Err(CoreError::InvalidInput(
                "give a background colour or a background image, not both".into(),
            )),
            (Some(c), None) => Ok(Background::Color(c)),
            (None, Some(img)) => image(&img, "background").map(Background::Image),
            (None, None) => Ok(Background::Transparent),
        };
        let backend = match backend {
            "auto" => Ok(Backend::Auto),
            "gpu" => Ok(Backend::Gpu),
            "cpu" => Ok(Backend::Cpu),
            "reference" => Ok(Backend::Reference),
            other => Err(CoreError::InvalidInput(format!(
                "backend must be 'auto', 'gpu', 'cpu' or 'reference', got {other:?}"
            ))),
        };
        let renderer = guard(py, || {
            let (textures, background, backend) = (textures?, background?, backend?);
            py.detach(|| Renderer::new(width, height, textures, background, backend))
        })?;
        Ok(Self {
            width,
            height,
            backend: match renderer.backend() {
                Backend::Gpu => "gpu",
                Backend::Reference => "reference",
                Backend::Cpu | Backend::Auto => "cpu",
            },
            adapter_info: renderer.adapter_info(),
            fallback_reason: renderer.fallback_reason().map(str::to_string),
            inner: Mutex::new(renderer),
        })
    }

    /// Draw one frame: `layers` are `(texture, positions, uvs, triangles, depth)` tuples,
    /// back to front; returns an `(H, W, 4)` uint8 straight-alpha RGBA array.
    fn render<'py>(
        &self,
        py: Python<'py>,
        layers: Vec<LayerArgs<'py>>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let pixels = self.draw(py, &layers, |r, frame| r.render(frame))?;
        let (w, h) = (self.width as usize, self.height as usize);
        let arr = guard(py, || {
            Array3::from_shape_vec((h, w, 4), pixels)
                .map_err(|e| CoreError::Numerical(e.to_string()))
        })?;
        Ok(arr.into_pyarray(py))
    }

    /// Draw one frame like `render`, returned as yuv420p (BT.709 limited range): a
    /// `(3 H / 2, W)` uint8 array, luma rows then the Cb and Cr planes. Needs an even size.
    fn render_yuv420p<'py>(
        &self,
        py: Python<'py>,
        layers: Vec<LayerArgs<'py>>,
    ) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let planes = self.draw(py, &layers, |r, frame| {
            let mut out = Vec::new();
            r.render_yuv420p(frame, &mut out)?;
            Ok(out)
        })?;
        let (w, h) = (self.width as usize, self.height as usize);
        let arr = guard(py, || {
            Array2::from_shape_vec((h * 3 / 2, w), planes)
                .map_err(|e| CoreError::Numerical(e.to_string()))
        })?;
        Ok(arr.into_pyarray(py))
    }

    /// `"gpu"`, `"cpu"` (the fast CPU rasteriser) or `"reference"`.
    #[getter]
    fn backend(&self) -> &'static str {
        self.backend
    }

    /// The device drawing the frames, in one line.
    #[getter]
    fn adapter_info(&self) -> &str {
        &self.adapter_info
    }

    /// Why `backend="auto"` fell back to the CPU, or `None`.
    #[getter]
    fn fallback_reason(&self) -> Option<&str> {
        self.fallback_reason.as_deref()
    }

    /// Output width in pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.width
    }

    /// Output height in pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.height
    }
}
