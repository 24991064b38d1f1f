//! The fast CPU rasteriser against the reference one: the same coverage pixel for pixel and
//! colours within 1/255 per channel, over the scenes the GPU is checked on, and over a
//! sequence of frames (the fast one puts back only the block the last frame drew).

mod common;

use charanim_render::cpu::CpuRenderer;
use charanim_render::fast::FastRenderer;
use charanim_render::scene::{pattern_texture, GridMesh};
use charanim_render::yuv::rgba_to_yuv420p;
use charanim_render::{Background, Frame, Image};
use common::{
    background_scenes, full_quad, layer, layered_frames, layered_grids, layered_setup, moving_grid,
    scaled_scene, sequence_frames, solid, Scene, Soup,
};

/// Per-channel tolerance of the premultiplied frames.
const TOLERANCE: u8 = 1;

/// The largest per-channel difference of two frames, and how many channels differ at all.
fn diff(a: &[u8], b: &[u8]) -> (u8, usize) {
    assert_eq!(a.len(), b.len());
    let max = a
        .iter()
        .zip(b)
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0);
    (max, a.iter().zip(b).filter(|(x, y)| x != y).count())
}

/// [`agree`] on a scene's frame.
fn agree_scene(s: &Scene) {
    let (textures, bg) = (s.textures.clone(), s.background.clone());
    agree(&s.name, s.width, s.height, textures, bg, &[s.frame()]);
}

/// Render `frames` in order on both, checking each against the reference.
fn agree(name: &str, w: u32, h: u32, textures: Vec<Image>, bg: Background, frames: &[Frame<'_>]) {
    let mut r = CpuRenderer::new(w, h, textures.clone(), bg.clone()).unwrap();
    let mut f = FastRenderer::new(w, h, textures, bg).unwrap();
    for (k, frame) in frames.iter().enumerate() {
        let want = r.render_premultiplied(frame).unwrap().to_vec();
        let got = f.render_premultiplied(frame).unwrap();
        let (max, differ) = diff(&got, &want);
        eprintln!(
            "{name} frame {k}: max {max}, {differ} of {} channels differ",
            got.len()
        );
        assert!(
            max <= TOLERANCE,
            "{name} frame {k}: a channel differs by {max}"
        );
        // Straight alpha as the backends return it: only faint pixels may differ more.
        let (a, b) = (f.render(frame).unwrap(), r.render(frame).unwrap());
        for (p, q) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
            if p[3].min(q[3]) >= 128 {
                let d = p
                    .iter()
                    .zip(q)
                    .map(|(x, y)| x.abs_diff(*y))
                    .max()
                    .unwrap_or(0);
                assert!(d <= 2 * TOLERANCE + 1, "{name} frame {k}: {p:?} vs {q:?}");
            }
        }
    }
}

#[test]
fn full_screen_quads_agree() {
    for (w, h) in [(64, 48), (333, 392), (1, 1)] {
        let (pos, tris) = full_quad(w, h);
        let f = Frame {
            layers: vec![layer(0, &pos, &pos, &tris)],
        };
        let tex = vec![pattern_texture(w, h, true)];
        agree("quad", w, h, tex, Background::Transparent, &[f]);
    }
}

#[test]
fn coverage_is_the_reference_one_exactly() {
    // Opaque white over nothing: alpha is 255 exactly where the reference covers a pixel.
    let (w, h) = (256, 192);
    let mesh = GridMesh::new(17, 13, 1, 1, [-7.3, 3.1, 250.6, 201.9], 9.0, 0.3);
    let f = Frame {
        layers: vec![layer(0, &mesh.positions, &mesh.uvs, &mesh.triangles)],
    };
    let tex = vec![solid(1, 1, [255, 255, 255, 255])];
    let mut r = CpuRenderer::new(w, h, tex.clone(), Background::Transparent).unwrap();
    let mut fast = FastRenderer::new(w, h, tex, Background::Transparent).unwrap();
    let want = r.render_premultiplied(&f).unwrap().to_vec();
    let got = fast.render_premultiplied(&f).unwrap();
    assert!(
        got.chunks_exact(4).any(|p| p[3] == 0),
        "the mesh leaves gaps"
    );
    assert!(got == want, "the coverage differs");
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
fn magnified_minified_and_clamped_textures_agree() {
    agree_scene(&scaled_scene(true));
}

#[test]
fn a_soup_of_random_translucent_triangles_agrees() {
    let (w, h) = (256, 192);
    let soup = Soup::new();
    let f = soup.frame();
    let tex = vec![pattern_texture(64, 64, true)];
    agree(
        "soup",
        w,
        h,
        tex,
        Background::Transparent,
        std::slice::from_ref(&f),
    );
}

#[test]
fn a_moving_sequence_agrees_frame_by_frame() {
    // The fast renderer keeps its frame and puts back only the block the last frame drew:
    // each frame must still be what the reference draws from scratch, as the mesh moves,
    // leaves the frame, comes back and vanishes, over every kind of background.
    let (w, h) = (330, 240);
    let (mesh, moved) = moving_grid();
    let frames = sequence_frames(&mesh, &moved);
    for bg in [
        Background::Transparent,
        Background::Color([10, 200, 30, 255]),
        Background::Image(pattern_texture(w, h, false)),
    ] {
        let tex = vec![pattern_texture(64, 64, true)];
        agree("sequence", w, h, tex.clone(), bg.clone(), &frames);
        // And the planes: the premultiplied frame converted, block by block or not.
        let mut fast = FastRenderer::new(w, h, tex.clone(), bg.clone()).unwrap();
        let mut other = FastRenderer::new(w, h, tex, bg.clone()).unwrap();
        let mut got = Vec::new();
        for (k, frame) in frames.iter().enumerate() {
            fast.render_yuv420p(frame, &mut got).unwrap();
            let rgba = other.render_premultiplied(frame).unwrap();
            let mut want = Vec::new();
            rgba_to_yuv420p(&rgba, w, h, w as usize * 4, &mut want).unwrap();
            assert!(got == want, "{bg:?} frame {k}: planes differ");
        }
    }
}

#[test]
fn bands_draw_what_one_thread_draws() {
    // A frame drawn in bands of rows by several threads is the one drawn by one thread, byte
    // for byte (frame and planes), for overlapping translucent layers and a moving sequence
    // (both cover some 60k pixels: two bands).
    let (mesh, moved) = moving_grid();
    let sequence = sequence_frames(&mesh, &moved);
    let meshes = layered_grids();
    let layered = layered_frames(&meshes);
    type Scene<'a> = (&'a str, u32, u32, Vec<Image>, &'a [Frame<'a>]);
    let scenes: [Scene<'_>; 2] = [
        (
            "sequence",
            330,
            240,
            vec![pattern_texture(64, 64, true)],
            &sequence,
        ),
        (
            "layers",
            320,
            240,
            vec![
                pattern_texture(64, 64, true),
                pattern_texture(50, 70, false),
            ],
            &layered,
        ),
    ];
    for (name, w, h, textures, frames) in scenes {
        let bg = Background::Image(pattern_texture(w, h, true));
        let mut one = FastRenderer::new(w, h, textures.clone(), bg.clone()).unwrap();
        one.set_threads(1);
        for threads in [2, 3, 4] {
            let mut many = FastRenderer::new(w, h, textures.clone(), bg.clone()).unwrap();
            many.set_threads(threads);
            let (mut a, mut b) = (Vec::new(), Vec::new());
            for (k, frame) in frames.iter().enumerate() {
                let want = one.render_premultiplied(frame).unwrap();
                let got = many.render_premultiplied(frame).unwrap();
                assert!(
                    got == want,
                    "{name}, {threads} threads, frame {k}: pixels differ"
                );
                one.render_yuv420p(frame, &mut a).unwrap();
                many.render_yuv420p(frame, &mut b).unwrap();
                assert!(
                    a == b,
                    "{name}, {threads} threads, frame {k}: planes differ"
                );
            }
        }
    }
}
