//! charanim's headless renderer: the layered, textured 2D triangle meshes of a character
//! (Hornung, Dekkers & Kobbelt 2007, Sec. 5, "Animation") drawn into RGBA video frames.
//!
//! Three backends share one set of conventions: [`gpu`] draws with wgpu (any adapter;
//! Mesa's lavapipe where there is no GPU), [`fast`] is a fixed-point CPU rasteriser for
//! machines without a GPU, and [`cpu`] is the reference rasteriser, written out plainly in
//! floating point: the oracle the other two are tested against (wgpu within 2/255 per
//! channel, the fast one within 1/255 with the same coverage). [`Renderer`] picks one.
//!
//! # Conventions
//! - **Pixel centres at integers.** Output positions are in output pixels, x right, y down,
//!   and the centre of the top-left pixel is `(0, 0)`; the image covers
//!   `[-0.5, W - 0.5] x [-0.5, H - 0.5]`. Texture coordinates are in texture pixels with the
//!   same rule, so a vertex at `(x, y)` with uv `(x, y)` maps the texture 1:1.
//! - **Coverage.** A pixel is drawn by a triangle when its centre lies inside the triangle;
//!   centres exactly on an edge follow the top-left rule (a centre on a top or left edge is
//!   inside), so triangles sharing an edge draw each pixel once. Vertex positions are snapped
//!   to 1/256 pixel first, as Vulkan rasterisers do (`subPixelPrecisionBits = 8`).
//! - **Sampling.** uv is interpolated linearly at the pixel centre and the texture is
//!   sampled bilinearly with clamp-to-edge, without mipmaps.
//! - **Blending.** Textures arrive with straight alpha (as read from a PNG) and are
//!   premultiplied once, `c * a / 255` rounded. Fragments are composited with premultiplied
//!   "over", `dst = src + dst * (1 - src_alpha)`, into an 8-bit premultiplied frame, rounded to
//!   nearest after every triangle (as an `Rgba8Unorm` render target does).
//! - **Order.** Layers are drawn in the order given (back to front). Within a layer,
//!   triangles are drawn in index order, or, when a per-triangle depth is given, from the
//!   largest depth (farthest) to the smallest, ties in index order (a stable sort).
//! - **Background.** A colour or an image of the output size is laid down first;
//!   [`Background::Transparent`] leaves it out, so output alpha is coverage.
//! - **Output.** Frames come back as `H * W * 4` bytes, row-major RGBA with **straight**
//!   alpha (premultiplied colour divided by alpha, rounded; fully transparent pixels are
//!   `(0, 0, 0, 0)`). Over an opaque background alpha is 255 and nothing is divided.

#![warn(missing_docs)]

pub mod cpu;
pub mod fast;
pub mod gpu;
pub mod scene;
pub mod yuv;

pub use charanim_core::{CoreError, Result};

/// Vertex positions are limited to this many pixels from the origin, so that the
/// fixed-point edge functions of the rasteriser cannot overflow.
pub const MAX_COORDINATE: f32 = 1_048_576.0;

/// The largest output or texture side accepted, in pixels (16K; wgpu adapters may allow less).
pub const MAX_SIDE: u32 = 16_384;

/// Sub-pixel precision of the rasteriser: positions are snapped to `1 / SUBPIXEL` pixel.
pub const SUBPIXEL: i64 = 256;

/// An RGBA8 picture with straight (not premultiplied) alpha, row-major, 4 bytes a pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `height * width * 4` bytes, RGBA.
    pub rgba: Vec<u8>,
}

impl Image {
    /// Wrap `rgba` (`height * width * 4` bytes), checking its size; `what` names it in errors.
    pub fn new(width: u32, height: u32, rgba: Vec<u8>, what: &str) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(CoreError::InvalidInput(format!(
                "{what} must not be empty, got {width}x{height} pixels"
            )));
        }
        let want = width as usize * height as usize * 4;
        if rgba.len() != want {
            return Err(CoreError::InvalidInput(format!(
                "{what} holds {} bytes but {width}x{height} RGBA needs {want}",
                rgba.len()
            )));
        }
        Ok(Self {
            width,
            height,
            rgba,
        })
    }

    /// The same picture with premultiplied alpha (`c * a / 255`, rounded to nearest).
    pub fn premultiplied(&self) -> Vec<u8> {
        premultiply(&self.rgba)
    }
}

/// What lies under the first layer.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Background {
    /// Nothing: the frame starts fully transparent and its alpha is the layers' coverage.
    #[default]
    Transparent,
    /// A uniform straight-alpha RGBA colour.
    Color([u8; 4]),
    /// A straight-alpha picture of exactly the output size.
    Image(Image),
}

/// One layer of one frame: a triangle mesh textured with one of the renderer's textures.
#[derive(Debug, Clone, Copy)]
pub struct Layer<'a> {
    /// Index of the texture (as passed to [`Renderer::new`]) this layer samples.
    pub texture: usize,
    /// `#V` vertex positions in output pixels (pixel centres at integers).
    pub positions: &'a [[f32; 2]],
    /// `#V` texture coordinates in texture pixels (texel centres at integers).
    pub uvs: &'a [[f32; 2]],
    /// `#T` triangles, indices into the vertices.
    pub triangles: &'a [[u32; 3]],
    /// Optional `#T` depth keys: larger is farther and is drawn first.
    pub depth: Option<&'a [f32]>,
}

/// Everything that changes from one frame to the next: the layers, back to front.
#[derive(Debug, Clone, Default)]
pub struct Frame<'a> {
    /// Drawn in this order, the first one at the back.
    pub layers: Vec<Layer<'a>>,
}

/// Which backend to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// wgpu on a hardware adapter; the fast CPU rasteriser when the only adapter is a
    /// software one (it draws these meshes faster than lavapipe does) or there is none.
    #[default]
    Auto,
    /// wgpu only (on whatever adapter, lavapipe included); an error when there is none.
    Gpu,
    /// The fast CPU rasteriser ([`fast`]).
    Cpu,
    /// The CPU reference rasteriser ([`cpu`]): slow, plain, the oracle.
    Reference,
}

/// A frame renderer bound to one output size and one set of textures: build it once,
/// then call [`Renderer::render`] per frame. Textures (and on the GPU, the pipeline, the
/// render target and the read-back buffer) are created once; per frame only the vertex
/// and index data change.
pub struct Renderer {
    inner: Inner,
    fallback_reason: Option<String>,
    /// The software adapter [`Backend::Auto`] passed over for the fast CPU rasteriser.
    passed_over: Option<String>,
}

enum Inner {
    Gpu(Box<gpu::GpuRenderer>),
    Fast(fast::FastRenderer),
    Reference(cpu::CpuRenderer),
}

impl Renderer {
    /// A renderer of `width x height` frames over `background`, sampling `textures`.
    /// With [`Backend::Auto`] a hardware adapter draws with wgpu; a software adapter or none
    /// gives the fast CPU rasteriser, and [`Renderer::fallback_reason`] says why when there
    /// was no adapter at all.
    pub fn new(
        width: u32,
        height: u32,
        textures: Vec<Image>,
        background: Background,
        backend: Backend,
    ) -> Result<Self> {
        check_setup(width, height, &textures, &background)?;
        let fast = |textures, background| -> Result<Inner> {
            Ok(Inner::Fast(fast::FastRenderer::new(
                width, height, textures, background,
            )?))
        };
        let (inner, fallback_reason, passed_over) = match backend {
            Backend::Cpu => (fast(textures, background)?, None, None),
            Backend::Reference => (
                Inner::Reference(cpu::CpuRenderer::new(width, height, textures, background)?),
                None,
                None,
            ),
            Backend::Gpu => {
                let g = gpu::GpuRenderer::new(width, height, &textures, &background)?;
                (Inner::Gpu(Box::new(g)), None, None)
            }
            Backend::Auto => match gpu::request_adapter() {
                Ok(adapter) if adapter.get_info().device_type == wgpu::DeviceType::Cpu => {
                    let name = adapter.get_info().name;
                    (fast(textures, background)?, None, Some(name))
                }
                Ok(adapter) => {
                    let g = gpu::GpuRenderer::on_adapter(
                        adapter,
                        width,
                        height,
                        &textures,
                        &background,
                    );
                    match g {
                        Ok(g) => (Inner::Gpu(Box::new(g)), None, None),
                        Err(e) => (fast(textures, background)?, Some(e.to_string()), None),
                    }
                }
                Err(e) => (fast(textures, background)?, Some(e.to_string()), None),
            },
        };
        Ok(Self {
            inner,
            fallback_reason,
            passed_over,
        })
    }

    /// Draw one frame; returns `height * width * 4` bytes of straight-alpha RGBA.
    pub fn render(&mut self, frame: &Frame<'_>) -> Result<Vec<u8>> {
        match &mut self.inner {
            Inner::Gpu(g) => g.render(frame),
            Inner::Fast(f) => f.render(frame),
            Inner::Reference(c) => c.render(frame),
        }
    }

    /// Draw one frame as yuv420p (BT.709 limited range, see [`yuv`]) into `out`: what the
    /// video encoders take, without the RGBA frame ever leaving the renderer. Needs an even
    /// width and height; pixels that are not opaque are taken as composited over black.
    pub fn render_yuv420p(&mut self, frame: &Frame<'_>, out: &mut Vec<u8>) -> Result<()> {
        match &mut self.inner {
            Inner::Gpu(g) => g.render_yuv420p(frame, out),
            Inner::Fast(f) => f.render_yuv420p(frame, out),
            Inner::Reference(c) => c.render_yuv420p(frame, out),
        }
    }

    /// The backend in use: [`Backend::Gpu`], [`Backend::Cpu`] or [`Backend::Reference`].
    pub fn backend(&self) -> Backend {
        match self.inner {
            Inner::Gpu(_) => Backend::Gpu,
            Inner::Fast(_) => Backend::Cpu,
            Inner::Reference(_) => Backend::Reference,
        }
    }

    /// A one-line description of the device drawing the frames.
    pub fn adapter_info(&self) -> String {
        match &self.inner {
            Inner::Gpu(g) => g.adapter_info(),
            Inner::Fast(_) => match &self.passed_over {
                Some(name) => format!(
                    "charanim CPU rasteriser (the only adapter, {name}, draws in software and \
                     slower; backend \"gpu\" uses it anyway)"
                ),
                None => "charanim CPU rasteriser".to_string(),
            },
            Inner::Reference(_) => "charanim CPU reference rasteriser".to_string(),
        }
    }

    /// Why [`Backend::Auto`] fell back to the CPU for want of an adapter, if it did.
    pub fn fallback_reason(&self) -> Option<&str> {
        self.fallback_reason.as_deref()
    }

    /// Output width in pixels.
    pub fn width(&self) -> u32 {
        match &self.inner {
            Inner::Gpu(g) => g.width(),
            Inner::Fast(f) => f.width(),
            Inner::Reference(c) => c.width(),
        }
    }

    /// Output height in pixels.
    pub fn height(&self) -> u32 {
        match &self.inner {
            Inner::Gpu(g) => g.height(),
            Inner::Fast(f) => f.height(),
            Inner::Reference(c) => c.height(),
        }
    }
}

/// Check the output size, the textures and the background.
pub(crate) fn check_setup(
    width: u32,
    height: u32,
    textures: &[Image],
    background: &Background,
) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(CoreError::InvalidInput(format!(
            "the output size must be positive, got {width}x{height}"
        )));
    }
    if width > MAX_SIDE || height > MAX_SIDE {
        return Err(CoreError::InvalidInput(format!(
            "the output size {width}x{height} exceeds {MAX_SIDE} pixels a side"
        )));
    }
    for (i, t) in textures.iter().enumerate() {
        if t.width > MAX_SIDE || t.height > MAX_SIDE {
            return Err(CoreError::InvalidInput(format!(
                "texture {i} is {}x{} pixels, more than {MAX_SIDE} a side",
                t.width, t.height
            )));
        }
        if t.width == 0 || t.height == 0 {
            return Err(CoreError::InvalidInput(format!(
                "texture {i} must not be empty, got {}x{} pixels",
                t.width, t.height
            )));
        }
        if t.rgba.len() != t.width as usize * t.height as usize * 4 {
            return Err(CoreError::InvalidInput(format!(
                "texture {i} holds {} bytes but {}x{} RGBA needs {}",
                t.rgba.len(),
                t.width,
                t.height,
                t.width as usize * t.height as usize * 4
            )));
        }
    }
    if let Background::Image(img) = background {
        if img.width != width || img.height != height {
            return Err(CoreError::InvalidInput(format!(
                "the background is {}x{} pixels but the output is {width}x{height}",
                img.width, img.height
            )));
        }
        if img.rgba.len() != width as usize * height as usize * 4 {
            return Err(CoreError::InvalidInput(format!(
                "the background holds {} bytes but {width}x{height} RGBA needs {}",
                img.rgba.len(),
                width as usize * height as usize * 4
            )));
        }
    }
    Ok(())
}

/// Check one frame against the renderer's texture count: indices in range, finite
/// coordinates, matching lengths.
pub(crate) fn check_frame(frame: &Frame<'_>, n_textures: usize) -> Result<()> {
    for (l, layer) in frame.layers.iter().enumerate() {
        let bad = |msg: String| Err(CoreError::InvalidInput(format!("layer {l}: {msg}")));
        if layer.texture >= n_textures {
            return bad(format!(
                "texture index {} is out of range for {n_textures} textures",
                layer.texture
            ));
        }
        let n = layer.positions.len();
        if layer.uvs.len() != n {
            return bad(format!(
                "{} uvs for {n} positions; give one uv per vertex",
                layer.uvs.len()
            ));
        }
        if let Some(v) = layer
            .positions
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORDINATE))
        {
            return bad(format!(
                "position {v} is {:?}; positions must be finite and within ±{MAX_COORDINATE}",
                layer.positions[v]
            ));
        }
        if let Some(v) = layer
            .uvs
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORDINATE))
        {
            return bad(format!(
                "uv {v} is {:?}; uvs must be finite and within ±{MAX_COORDINATE}",
                layer.uvs[v]
            ));
        }
        if let Some(t) = layer
            .triangles
            .iter()
            .position(|t| t.iter().any(|&i| i as usize >= n))
        {
            return bad(format!(
                "triangle {t} is {:?}, an index out of range for {n} vertices",
                layer.triangles[t]
            ));
        }
        if let Some(depth) = layer.depth {
            if depth.len() != layer.triangles.len() {
                return bad(format!(
                    "{} depth values for {} triangles; give one per triangle",
                    depth.len(),
                    layer.triangles.len()
                ));
            }
            if let Some(t) = depth.iter().position(|d| !d.is_finite()) {
                return bad(format!("depth of triangle {t} is {}, not finite", depth[t]));
            }
        }
    }
    Ok(())
}

/// The even-aligned block of a `width x height` frame holding every pixel within a pixel of
/// the layers' vertices (see [`yuv::Rect::around`]), or `None` when nothing is drawn.
pub(crate) fn covered_block(frame: &Frame<'_>, width: u32, height: u32) -> Option<yuv::Rect> {
    let mut min = [f32::INFINITY; 2];
    let mut max = [f32::NEG_INFINITY; 2];
    for layer in frame.layers.iter().filter(|l| !l.triangles.is_empty()) {
        for p in layer.positions {
            for k in 0..2 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
    }
    if !(min[0] <= max[0] && min[1] <= max[1]) {
        return None;
    }
    yuv::Rect::around(min, max, width, height)
}

/// A xorshift64 generator for the unit tests' random inputs (deterministic, no dependency).
#[cfg(test)]
pub(crate) fn xorshift(mut seed: u64) -> impl FnMut() -> u64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    }
}

/// The order in which a layer's triangles are drawn: far to near by depth (stable), or
/// index order without depth.
pub fn draw_order(n_triangles: usize, depth: Option<&[f32]>) -> Vec<u32> {
    let mut order: Vec<u32> = (0..n_triangles as u32).collect();
    if let Some(depth) = depth {
        // Descending depth; `sort_by` is stable, so equal depths keep index order.
        order.sort_by(|&a, &b| depth[b as usize].total_cmp(&depth[a as usize]));
    }
    order
}

/// Premultiply straight-alpha RGBA8: `c * a / 255`, rounded to nearest.
pub fn premultiply(rgba: &[u8]) -> Vec<u8> {
    let mut out = rgba.to_vec();
    for px in out.chunks_exact_mut(4) {
        let a = px[3] as u32;
        for c in &mut px[..3] {
            *c = ((*c as u32 * a + 127) / 255) as u8;
        }
    }
    out
}

/// Turn premultiplied RGBA8 back into straight alpha in place: `c * 255 / a`, rounded
/// and clamped; fully transparent pixels become `(0, 0, 0, 0)`.
pub fn unpremultiply_in_place(rgba: &mut [u8]) {
    for px in rgba.chunks_exact_mut(4) {
        let a = px[3] as u32;
        match a {
            255 => {}
            0 => px[..3].fill(0),
            _ => {
                for c in &mut px[..3] {
                    *c = ((*c as u32 * 255 + a / 2) / a).min(255) as u8;
                }
            }
        }
    }
}

/// The premultiplied `width x height` RGBA frame every CPU frame starts from.
pub(crate) fn premultiplied_background(
    width: u32,
    height: u32,
    background: &Background,
) -> Vec<u8> {
    let n = width as usize * height as usize;
    match background {
        Background::Transparent => vec![0; 4 * n],
        Background::Color(c) => premultiplied_color(*c).repeat(n),
        Background::Image(img) => img.premultiplied(),
    }
}

/// A straight-alpha colour premultiplied, as the backends clear to it.
pub(crate) fn premultiplied_color(c: [u8; 4]) -> [u8; 4] {
    let p = premultiply(&c);
    [p[0], p[1], p[2], p[3]]
}
