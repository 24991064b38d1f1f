//! `Renderer::render_yuv420p` on every backend: the planes are exactly the RGBA frame
//! converted by `yuv::rgba_to_yuv420p` (so the GPU path reads its padded read-back rows
//! correctly), and odd sizes are refused with an error naming the problem.

mod common;

use charanim_render::scene::{pattern_texture, GridMesh};
use charanim_render::yuv::{rgba_to_yuv420p, yuv420p_len};
use charanim_render::{Backend, Background, Frame, Layer, Renderer};
use common::{layer, moving_grid, sequence_frames};

fn renderers(w: u32, h: u32) -> Vec<Renderer> {
    let bg = Background::Image(pattern_texture(w, h, false));
    let textures = vec![pattern_texture(64, 64, true)];
    let mut out: Vec<Renderer> = [Backend::Cpu, Backend::Reference]
        .into_iter()
        .map(|b| Renderer::new(w, h, textures.clone(), bg.clone(), b).unwrap())
        .collect();
    match Renderer::new(w, h, textures, bg, Backend::Gpu) {
        Ok(g) => out.push(g),
        Err(e) if e.to_string().contains("no wgpu adapter") => eprintln!("SKIPPED gpu: {e}"),
        Err(e) => panic!("{e}"),
    }
    out
}

#[test]
fn planes_are_the_rendered_frame_converted() {
    // 330 wide: a row of 1320 bytes, padded to 1536 in the GPU read-back.
    let (w, h) = (330, 240);
    let mesh = GridMesh::new(12, 10, 64, 64, [20.0, 10.0, 300.0, 220.0], 14.0, 0.7);
    let frame = Frame {
        layers: vec![Layer {
            depth: Some(&mesh.depth),
            ..layer(0, &mesh.positions, &mesh.uvs, &mesh.triangles)
        }],
    };
    for mut r in renderers(w, h) {
        let rgba = r.render(&frame).unwrap();
        assert!(
            rgba.chunks_exact(4).all(|p| p[3] == 255),
            "opaque background"
        );
        let mut want = Vec::new();
        rgba_to_yuv420p(&rgba, w, h, w as usize * 4, &mut want).unwrap();
        let mut got = vec![7u8; 3]; // stale contents are replaced
        r.render_yuv420p(&frame, &mut got).unwrap();
        assert_eq!(got.len(), yuv420p_len(w, h));
        assert!(
            got == want,
            "{:?}: planes differ from the converted RGBA frame",
            r.backend()
        );
    }
}

#[test]
fn odd_sizes_are_refused() {
    for mut r in renderers(31, 20) {
        let err = r
            .render_yuv420p(&Frame::default(), &mut Vec::new())
            .unwrap_err();
        assert!(err.to_string().contains("even"), "{err}");
    }
}

#[test]
fn a_sequence_of_frames_matches_whole_frame_conversion() {
    // Over a background picture the GPU and fast CPU paths convert only the block the layers cover
    // (and restores the last one's): every frame must still equal the whole frame
    // converted, as the mesh moves, leaves the frame, comes back and vanishes. The planes
    // come from one renderer that draws nothing else; the RGBA frames from another.
    let (w, h) = (330, 240);
    let (mesh, moved) = moving_grid();
    let frames = sequence_frames(&mesh, &moved);
    for (mut planes_r, mut rgba_r) in renderers(w, h).into_iter().zip(renderers(w, h)) {
        let mut got = Vec::new();
        for (k, frame) in frames.iter().enumerate() {
            planes_r.render_yuv420p(frame, &mut got).unwrap();
            let rgba = rgba_r.render(frame).unwrap();
            let mut want = Vec::new();
            rgba_to_yuv420p(&rgba, w, h, w as usize * 4, &mut want).unwrap();
            assert!(
                got == want,
                "{:?}, frame {k}: planes differ",
                planes_r.backend()
            );
        }
    }
}
