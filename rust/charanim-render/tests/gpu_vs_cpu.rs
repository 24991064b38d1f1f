//! The wgpu backend against the CPU oracle: the same scenes drawn both ways agree within
//! 2/255 per channel, except for a tiny fraction of pixels along edges where the two
//! rasterisers may snap a vertex differently.
//!
//! Skipped (with a message) only when no wgpu adapter exists; with Mesa's lavapipe
//! installed (`mesa-vulkan-drivers`, as CI does) these run.

mod common;

use charanim_render::cpu::CpuRenderer;
use charanim_render::gpu::GpuRenderer;
use charanim_render::scene::pattern_texture;
use charanim_render::{Background, Frame, Image};
use common::{
    background_scenes, full_quad, layer, layered_frames, layered_grids, layered_setup,
    scaled_scene, solid, Scene, Soup,
};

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

/// [`agree`] on a scene's frame.
fn agree_scene(s: &Scene) {
    let (textures, bg) = (s.textures.clone(), s.background.clone());
    agree(&s.name, s.width, s.height, textures, bg, &[s.frame()]);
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
    let (textures, bg) = layered_setup();
    let meshes = layered_grids();
    agree("layers", 320, 240, textures, bg, &layered_frames(&meshes));
}

#[test]
fn backgrounds_agree() {
    background_scenes().iter().for_each(agree_scene);
}

#[test]
fn magnified_and_minified_textures_agree() {
    agree_scene(&scaled_scene(false));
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
