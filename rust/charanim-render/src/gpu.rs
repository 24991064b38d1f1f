//! The wgpu backend: the layers drawn as indexed triangle lists into an `Rgba8Unorm`
//! render target with premultiplied "over" blending, then copied into a mappable buffer
//! and read back. Works on any adapter wgpu finds; where there is no GPU, Mesa's lavapipe
//! (software Vulkan) serves.
//!
//! Everything that does not change per frame is made once in [`GpuRenderer::new`]: the
//! device, the pipeline, one texture + bind group per layer texture, the render target,
//! the background and the read-back buffer. Per frame only the vertex and index buffers
//! are written (and regrown when a frame needs more room).

use std::sync::mpsc;

use crate::yuv::{check_yuv420p_size, convert_block, copy_block, rgba_to_yuv420p, Rect};
use crate::{
    check_frame, check_setup, covered_block, draw_order, premultiplied_color,
    unpremultiply_in_place, Background, CoreError, Frame, Image, Result,
};

const TARGET_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// One vertex as the shader reads it: position (output pixels) then uv (texture pixels).
type Vertex = [f32; 4];

fn gpu_error(what: impl std::fmt::Display) -> CoreError {
    CoreError::Numerical(format!("GPU renderer: {what}"))
}

/// The wgpu backend of [`crate::Renderer`].
pub struct GpuRenderer {
    width: u32,
    height: u32,
    info: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::RenderPipeline,
    /// One bind group (params, texture, sampler) per layer texture.
    bind_groups: Vec<wgpu::BindGroup>,
    target: wgpu::Texture,
    target_view: wgpu::TextureView,
    /// Premultiplied background picture, copied into the target at the start of a frame.
    background: Option<wgpu::Texture>,
    /// Premultiplied clear colour when there is no background picture.
    clear: wgpu::Color,
    readback: wgpu::Buffer,
    padded_row: u32,
    vertices: Option<wgpu::Buffer>,
    indices: Option<wgpu::Buffer>,
    /// Per-frame staging, kept to reuse their allocations.
    vertex_data: Vec<Vertex>,
    index_data: Vec<u32>,
    /// The premultiplied background picture (empty without one), for its yuv420p planes.
    background_rgba: Vec<u8>,
    /// The yuv420p frames so far (over a background picture), made by the first.
    planes: Option<Planes>,
}

/// Find an adapter: a GPU if there is one, else whatever the primary backends offer
/// (lavapipe on Vulkan), else OpenGL (e.g. Mesa's llvmpipe through EGL). `WGPU_BACKEND`
/// (e.g. `vulkan`, `gl`) restricts the search.
pub(crate) fn request_adapter() -> Result<wgpu::Adapter> {
    let wanted = wgpu::Backends::from_env();
    let tries = match wanted {
        Some(b) => vec![b],
        None => vec![wgpu::Backends::PRIMARY, wgpu::Backends::GL],
    };
    let mut failures = Vec::new();
    for backends in tries {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends;
        desc.flags = wgpu::InstanceFlags::from_build_config().with_env();
        let instance = wgpu::Instance::new(desc);
        let options = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        };
        match pollster::block_on(instance.request_adapter(&options)) {
            Ok(adapter) => return Ok(adapter),
            Err(e) => failures.push(format!("{backends:?}: {e}")),
        }
    }
    Err(gpu_error(format!(
        "no wgpu adapter could be had ({}); on Debian, `apt-get install mesa-vulkan-drivers` \
         provides a software one",
        failures.join("; ")
    )))
}

impl GpuRenderer {
    /// A wgpu renderer of `width x height` frames; see [`crate::Renderer::new`].
    pub fn new(
        width: u32,
        height: u32,
        textures: &[Image],
        background: &Background,
    ) -> Result<Self> {
        check_setup(width, height, textures, background)?;
        Self::on_adapter(request_adapter()?, width, height, textures, background)
    }

    /// A wgpu renderer on `adapter` (see [`GpuRenderer::new`]); the caller has checked the
    /// setup with `check_setup`.
    pub(crate) fn on_adapter(
        adapter: wgpu::Adapter,
        width: u32,
        height: u32,
        textures: &[Image],
        background: &Background,
    ) -> Result<Self> {
        // A device with the adapter's own size limits (a headless renderer may be asked for
        // frames or textures beyond WebGPU's defaults).
        let info = adapter.get_info();
        let limits = wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits());
        let max_side = limits.max_texture_dimension_2d;
        let too_big = |w: u32, h: u32| w > max_side || h > max_side;
        if too_big(width, height) {
            return Err(gpu_error(format!(
                "the output {width}x{height} exceeds the adapter's {max_side} pixel limit"
            )));
        }
        if let Some((i, t)) = textures
            .iter()
            .enumerate()
            .find(|(_, t)| too_big(t.width, t.height))
        {
            return Err(gpu_error(format!(
                "texture {i} ({}x{}) exceeds the adapter's {max_side} pixel limit",
                t.width, t.height
            )));
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("charanim-render"),
            required_features: wgpu::Features::empty(),
            required_limits: limits,
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(gpu_error)?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);

        // The pipeline: one vertex buffer of (x, y, u, v), premultiplied "over" blending,
        // no culling (deformed triangles may flip) and no depth buffer (order is by sorting).
        let shader = device.create_shader_module(wgpu::include_wgsl!("shaders/layer.wgsl"));
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("layer"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("layer"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("layer"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2],
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: TARGET_FORMAT,
                    blend: Some(wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });

        // Bilinear, clamp-to-edge, no mipmaps.
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("bilinear clamp"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            address_mode_w: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Nearest,
            ..Default::default()
        });

        // Upload each texture once, premultiplied, with its own params and bind group.
        let bind_groups = textures
            .iter()
            .map(|t| {
                let texture = upload(&device, &queue, t, wgpu::TextureUsages::TEXTURE_BINDING);
                let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
                let params: [f32; 4] =
                    [width as f32, height as f32, t.width as f32, t.height as f32];
                let uniform = device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("layer params"),
                    size: std::mem::size_of_val(&params) as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                queue.write_buffer(&uniform, 0, bytemuck::cast_slice(&params));
                device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("layer"),
                    layout: &bind_group_layout,
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: uniform.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: wgpu::BindingResource::TextureView(&view),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: wgpu::BindingResource::Sampler(&sampler),
                        },
                    ],
                })
            })
            .collect();

        // The render target, the background and the read-back buffer, whose rows are
        // padded to wgpu's 256-byte copy alignment.
        let target = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("frame"),
            size: extent(width, height),
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: TARGET_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let target_view = target.create_view(&wgpu::TextureViewDescriptor::default());
        let (background_texture, clear) = match background {
            Background::Image(img) => (
                Some(upload(&device, &queue, img, wgpu::TextureUsages::COPY_SRC)),
                wgpu::Color::TRANSPARENT,
            ),
            Background::Color(c) => {
                let p = premultiplied_color(*c).map(|v| v as f64 / 255.0);
                (
                    None,
                    wgpu::Color {
                        r: p[0],
                        g: p[1],
                        b: p[2],
                        a: p[3],
                    },
                )
            }
            Background::Transparent => (None, wgpu::Color::TRANSPARENT),
        };
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let padded_row = (width * 4).div_ceil(align) * align;
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read-back"),
            size: padded_row as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });

        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(gpu_error(e));
        }
        Ok(Self {
            width,
            height,
            info,
            device,
            queue,
            pipeline,
            bind_groups,
            target,
            target_view,
            background: background_texture,
            clear,
            readback,
            padded_row,
            vertices: None,
            indices: None,
            vertex_data: Vec::new(),
            index_data: Vec::new(),
            background_rgba: match background {
                Background::Image(img) => img.premultiplied(),
                _ => Vec::new(),
            },
            planes: None,
        })
    }

    /// Output width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Output height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The adapter in one line, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu, llvmpipe)`.
    pub fn adapter_info(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({:?}, {:?}, {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
        .replace(" )", ")")
    }

    /// The adapter wgpu gave.
    pub fn info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// Draw one frame; returns `height * width * 4` bytes of straight-alpha RGBA.
    pub fn render(&mut self, frame: &Frame<'_>) -> Result<Vec<u8>> {
        let mut out = self.render_premultiplied(frame)?;
        unpremultiply_in_place(&mut out);
        Ok(out)
    }

    /// Draw one frame and return it with premultiplied alpha, as the render target holds it.
    pub fn render_premultiplied(&mut self, frame: &Frame<'_>) -> Result<Vec<u8>> {
        let stride = self.draw(frame, None)? as usize;
        let row = self.width as usize * 4;
        let n = row * self.height as usize;
        let mut out = Vec::with_capacity(n);
        self.read_back(|mapped, _| {
            for r in mapped.chunks(stride) {
                out.extend_from_slice(&r[..row]);
            }
            Ok(())
        })?;
        out.truncate(n);
        Ok(out)
    }

    /// Draw one frame into the render target and queue the copy of `block` (the whole frame
    /// when `None`) into the read-back buffer, rows padded to 256 bytes; returns the padded
    /// row length. With a block and a background picture only the block's background is
    /// laid down: the rest of the target is left stale and must not be read.
    fn draw(&mut self, frame: &Frame<'_>, block: Option<Rect>) -> Result<u32> {
        check_frame(frame, self.bind_groups.len())?;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);

        // Gather every layer's vertices into one buffer and its triangles, sorted far to
        // near, into one index buffer; each layer is a range drawn with a base vertex.
        self.vertex_data.clear();
        self.index_data.clear();
        let mut draws = Vec::with_capacity(frame.layers.len());
        for layer in &frame.layers {
            let base = self.vertex_data.len() as i32;
            let first = self.index_data.len() as u32;
            self.vertex_data.extend(
                layer
                    .positions
                    .iter()
                    .zip(layer.uvs)
                    .map(|(p, t)| [p[0], p[1], t[0], t[1]]),
            );
            for t in draw_order(layer.triangles.len(), layer.depth) {
                self.index_data
                    .extend_from_slice(&layer.triangles[t as usize]);
            }
            let last = self.index_data.len() as u32;
            if last > first {
                draws.push((layer.texture, base, first..last));
            }
        }
        if !draws.is_empty() {
            let vbytes: &[u8] = bytemuck::cast_slice(&self.vertex_data);
            let ibytes: &[u8] = bytemuck::cast_slice(&self.index_data);
            let vb = ensure_buffer(
                &self.device,
                &mut self.vertices,
                vbytes.len(),
                wgpu::BufferUsages::VERTEX,
            );
            self.queue.write_buffer(vb, 0, vbytes);
            let ib = ensure_buffer(
                &self.device,
                &mut self.indices,
                ibytes.len(),
                wgpu::BufferUsages::INDEX,
            );
            self.queue.write_buffer(ib, 0, ibytes);
        }

        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });

        // Lay down the background: copy the picture in, or clear to the colour.
        let whole = Rect::whole(self.width, self.height);
        let block = block.unwrap_or(whole);
        let at = |r: &Rect| wgpu::Origin3d {
            x: r.x0,
            y: r.y0,
            z: 0,
        };
        let load = match &self.background {
            Some(bg) => {
                encoder.copy_texture_to_texture(
                    wgpu::TexelCopyTextureInfo {
                        origin: at(&block),
                        ..bg.as_image_copy()
                    },
                    wgpu::TexelCopyTextureInfo {
                        origin: at(&block),
                        ..self.target.as_image_copy()
                    },
                    extent(block.width(), block.height()),
                );
                wgpu::LoadOp::Load
            }
            None => wgpu::LoadOp::Clear(self.clear),
        };

        // Draw the layers back to front.
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("layers"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &self.target_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            if let (Some(vb), Some(ib)) = (&self.vertices, &self.indices) {
                if !draws.is_empty() {
                    pass.set_pipeline(&self.pipeline);
                    pass.set_vertex_buffer(0, vb.slice(..));
                    pass.set_index_buffer(ib.slice(..), wgpu::IndexFormat::Uint32);
                    for (texture, base, range) in draws {
                        pass.set_bind_group(0, &self.bind_groups[texture], &[]);
                        pass.draw_indexed(range, base, 0..1);
                    }
                }
            }
        }

        // Copy the block into the read-back buffer, rows padded to 256 bytes.
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let padded_row = (block.width() * 4).div_ceil(align) * align;
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                origin: at(&block),
                ..self.target.as_image_copy()
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded_row),
                    rows_per_image: Some(block.height()),
                },
            },
            extent(block.width(), block.height()),
        );
        self.queue.submit([encoder.finish()]);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(gpu_error(e));
        }
        Ok(padded_row)
    }

    /// Draw one frame and convert it to yuv420p (see [`crate::yuv`]) into `out`, straight
    /// from the read-back buffer.
    ///
    /// Over a background picture only the block the layers cover changes from frame to
    /// frame: the background's planes are converted once, and per frame only that block
    /// (with the last frame's, to put the background back) is laid down, read back and
    /// converted. The planes are the same as converting the whole frame.
    pub fn render_yuv420p(&mut self, frame: &Frame<'_>, out: &mut Vec<u8>) -> Result<()> {
        check_yuv420p_size(self.width, self.height)?;
        let (w, h) = (self.width, self.height);
        if self.background.is_none() {
            let stride = self.draw(frame, None)?;
            return self.read_back(|mapped, _| rgba_to_yuv420p(mapped, w, h, stride as usize, out));
        }
        check_frame(frame, self.bind_groups.len())?;
        let planes = match self.planes.take() {
            Some(p) => p,
            None => {
                // The first frame: the whole of it, and the background's planes.
                let mut base = Vec::new();
                rgba_to_yuv420p(&self.background_rgba, w, h, w as usize * 4, &mut base)?;
                Planes {
                    frame: base.clone(),
                    base,
                    drawn: Some(Rect::whole(w, h)),
                }
            }
        };
        let mut planes = planes;
        let covered = covered_block(frame, w, h);
        // Put the background back where the last frame drew, then draw this one's block.
        if let Some(last) = planes.drawn {
            copy_block(&planes.base, &mut planes.frame, w, h, last)?;
        }
        if let Some(block) = covered {
            let stride = self.draw(frame, Some(block))?;
            let frame_planes = &mut planes.frame;
            self.read_back(|mapped, _| {
                convert_block(mapped, stride as usize, frame_planes, w, h, block)
            })?;
        }
        planes.drawn = covered;
        out.clear();
        out.extend_from_slice(&planes.frame);
        self.planes = Some(planes);
        Ok(())
    }

    /// Map the read-back buffer (rows padded to `self.padded_row` bytes) after the last
    /// submission, hand it to `f` with its row stride, unmap.
    fn read_back<R>(&mut self, f: impl FnOnce(&[u8], usize) -> Result<R>) -> Result<R> {
        let slice = self.readback.slice(..);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(gpu_error)?;
        rx.recv()
            .map_err(|_| gpu_error("the read-back was dropped"))?
            .map_err(gpu_error)?;
        let result = {
            let mapped = slice.get_mapped_range().map_err(gpu_error)?;
            f(&mapped, self.padded_row as usize)
        };
        self.readback.unmap();
        result
    }
}

/// The yuv420p frames of a renderer over a background picture (see
/// [`GpuRenderer::render_yuv420p`]).
struct Planes {
    /// The background's planes.
    base: Vec<u8>,
    /// The last frame's planes.
    frame: Vec<u8>,
    /// The block of `frame` that differs from `base`.
    drawn: Option<Rect>,
}

fn extent(width: u32, height: u32) -> wgpu::Extent3d {
    wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    }
}

/// Upload a straight-alpha picture as a premultiplied `Rgba8Unorm` texture.
fn upload(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    img: &Image,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("layer texture"),
        size: extent(img.width, img.height),
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: TARGET_FORMAT,
        usage: usage | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    queue.write_texture(
        texture.as_image_copy(),
        &img.premultiplied(),
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(img.width * 4),
            rows_per_image: Some(img.height),
        },
        extent(img.width, img.height),
    );
    texture
}

/// The buffer in `slot`, regrown (to the next power of two) when it is smaller than `size`.
fn ensure_buffer<'a>(
    device: &wgpu::Device,
    slot: &'a mut Option<wgpu::Buffer>,
    size: usize,
    usage: wgpu::BufferUsages,
) -> &'a wgpu::Buffer {
    let size = (size as u64).max(256);
    if slot.as_ref().is_none_or(|b| b.size() < size) {
        *slot = Some(device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("per-frame geometry"),
            size: size.next_power_of_two(),
            usage: usage | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        }));
    }
    slot.as_ref().expect("just filled")
}
