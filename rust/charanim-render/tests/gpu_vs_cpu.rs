//! The wgpu backend against the CPU oracle: the same scenes drawn both ways agree within
//! 2/255 per channel, except for a tiny fraction of pixels along edges where the two
//! rasterisers may snap a vertex differently.
//!
//! Skipped (with a message) only when no wgpu adapter exists; with Mesa's lavapipe
//! installed (`mesa-vulkan-drivers`, as CI does) these run.

mod common;

use charanim_render::cpu::CpuRenderer;
use charanim_render::gpu::GpuRenderer;
use charanim_render::scene::{pattern_texture, GridMesh};
use charanim_render::{Background, Frame, Image};
use common::{full_quad, layer, layered_frames, layered_grids, solid, Soup};

/// Per-channel tolerance.
const TOLERANCE: u8 = 2;
/// Largest fraction of pixels allowed to differ by more than [`TOLERANCE`].
const EDGE_FRACTION: f64 = 1e-3;

fn gpu(w: u32, h: u32, textures: &[Image], bg: &Background) -> Option<GpuRenderer> {
    match GpuRenderer::new(w, h, textures, bg) {
        Ok(g) => Some(g),
        Err(e) if e.to_string().contains("no wgpu adapter") => {
            eprintln!("SKIPPED: {e}");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// Statistics of the difference of two frames.
#[derive(Debug)]
struct Diff {
    max: u8,
    over: usize,
    pixels: usize,
}

fn diff(a: &[u8], b: &[u8]) -> Diff {
    assert_eq!(a.len(), b.len());
    let mut max = 0;
    let mut over = 0;
    for (p, q) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        let d = p
            .iter()
            .zip(q)
            .map(|(x, y)| x.abs_diff(*y))
            .max()
            .unwrap_or(0);
        max = max.max(d);
        over += usize::from(d > TOLERANCE);
    }
    Diff {
        max,
        over,
        pixels: a.len() / 4,
    }
}

/// Render `frames` both ways and check that they agree.
fn agree(name: &str, w: u32, h: u32, textures: Vec<Image>, bg: Background, frames: &[Frame<'_>]) {
    let Some(mut g) = gpu(w, h, &textures, &bg) else {
        return;
    };
    let mut c = CpuRenderer::new(w, h, textures, bg).unwrap();
    for (k, f) in frames.iter().enumerate() {
        // Compare the premultiplied frames: straight alpha would magnify a one-level
        // difference of a faint pixel's colour by 255 / alpha.
        let a = g.render_premultiplied(f).unwrap();
        let b = c.render_premultiplied(f).unwrap().to_vec();
        let d = diff(&a, &b);
        eprintln!("{name} frame {k} on {}: {d:?}", g.adapter_info());
        assert!(
            (d.over as f64) <= EDGE_FRACTION * d.pixels as f64,
            "{name} frame {k}: {} of {} pixels differ by more than {TOLERANCE} (max {})",
            d.over,
            d.pixels,
            d.max
        );
    }
}

#[test]
fn full_screen_quad_is_the_texture_on_both() {
    for (w, h) in [(64, 48), (333, 392), (1, 1)] {
        let tex = pattern_texture(w, h, true);
        let (pos, tris) = full_quad(w, h);
        let f = Frame {
            layers: vec![layer(0, &pos, &pos, &tris)],
        };
        agree("quad", w, h, vec![tex], Background::Transparent, &[f]);
    }
}

#[test]
fn deformed_layers_with_depth_agree() {
    let (w, h) = (320, 240);
    let textures = vec![
        pattern_texture(64, 64, true),
        pattern_texture(50, 70, false),
    ];
    let meshes = layered_grids();
    let frames = layered_frames(&meshes);
    agree(
        "layers",
        w,
        h,
        textures,
        Background::Color([20, 40, 60, 255]),
        &frames,
    );
}

#[test]
fn backgrounds_agree() {
    let (w, h) = (97, 61);
    let mesh = GridMesh::new(6, 5, 32, 32, [-10.0, 5.5, 90.0, 70.0], 6.0, 0.4);
    let f = Frame {
        layers: vec![layer(0, &mesh.positions, &mesh.uvs, &mesh.triangles)],
    };
    let tex = || vec![pattern_texture(32, 32, true)];
    for bg in [
        Background::Transparent,
        Background::Color([200, 100, 50, 255]),
        Background::Color([200, 100, 50, 90]),
        Background::Image(pattern_texture(w, h, true)),
    ] {
        agree(
            &format!("{bg:?}").chars().take(20).collect::<String>(),
            w,
            h,
            tex(),
            bg,
            std::slice::from_ref(&f),
        );
    }
}

#[test]
fn magnified_and_minified_textures_agree() {
    // A 4x3 texture blown up (bilinear weights everywhere) and a 512x512 one shrunk.
    let (w, h) = (200, 150);
    let big = GridMesh::new(3, 3, 4, 3, [0.0, 0.0, 199.0, 149.0], 0.0, 0.0);
    let small = GridMesh::new(3, 3, 512, 512, [30.0, 20.0, 90.0, 80.0], 2.0, 0.0);
    let f = Frame {
        layers: vec![
            layer(0, &big.positions, &big.uvs, &big.triangles),
            layer(1, &small.positions, &small.uvs, &small.triangles),
        ],
    };
    agree(
        "scaled",
        w,
        h,
        vec![
            pattern_texture(4, 3, false),
            pattern_texture(512, 512, true),
        ],
        Background::Transparent,
        &[f],
    );
}

#[test]
fn a_soup_of_random_translucent_triangles_agrees() {
    // Random sub-pixel vertices, both windings, slivers, overlaps and off-screen parts:
    // the rasterisation rules themselves are compared here.
    let (w, h) = (256, 192);
    let soup = Soup::new();
    let f = soup.frame();
    agree(
        "soup",
        w,
        h,
        vec![pattern_texture(64, 64, true)],
        Background::Transparent,
        std::slice::from_ref(&f),
    );
}

#[test]
fn shared_edges_draw_each_pixel_once_on_the_gpu() {
    // The top-left rule on the GPU: a quad split along its diagonal, alpha 128, edges
    // through pixel centres.
    let (w, h) = (32, 32);
    let tex = vec![solid(1, 1, [255, 255, 255, 128])];
    let Some(mut g) = gpu(w, h, &tex, &Background::Transparent) else {
        return;
    };
    let pos = [[10.0f32, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]];
    let uvs = [[0.0f32, 0.0]; 4];
    let tris = [[0u32, 1, 2], [0, 2, 3]];
    let out = g
        .render(&Frame {
            layers: vec![layer(0, &pos, &uvs, &tris)],
        })
        .unwrap();
    assert!(out.chunks_exact(4).all(|c| c[3] == 0 || c[3] == 128));
    assert_eq!(out.chunks_exact(4).filter(|c| c[3] == 128).count(), 100);
}
