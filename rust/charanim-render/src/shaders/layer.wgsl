// One textured layer: positions in output pixels (pixel centres at integers, y down),
// uvs in texture pixels (texel centres at integers). The texture holds premultiplied
// RGBA; the pipeline blends with premultiplied "over".

struct Params {
    // Output size in pixels.
    out_size: vec2<f32>,
    // Texture size in texels.
    tex_size: vec2<f32>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var layer_texture: texture_2d<f32>;
@group(0) @binding(2) var layer_sampler: sampler;

struct VertexOutput {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
}

@vertex
fn vs_main(@location(0) position: vec2<f32>, @location(1) uv: vec2<f32>) -> VertexOutput {
    // Pixel centre (0, 0) is framebuffer coordinate (0.5, 0.5); NDC has y up.
    let fb = position + vec2<f32>(0.5, 0.5);
    let ndc = vec2<f32>(
        fb.x / params.out_size.x * 2.0 - 1.0,
        1.0 - fb.y / params.out_size.y * 2.0,
    );
    var out: VertexOutput;
    out.clip = vec4<f32>(ndc, 0.0, 1.0);
    // Texel centre (0, 0) is normalised coordinate 0.5 / size.
    out.uv = (uv + vec2<f32>(0.5, 0.5)) / params.tex_size;
    return out;
}

@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    // No mipmaps: sample level 0 explicitly (no derivatives needed).
    return textureSampleLevel(layer_texture, layer_sampler, in.uv, 0.0);
}
