//! The CPU reference rasteriser against answers known in closed form.

mod common;

use charanim_render::cpu::CpuRenderer;
use charanim_render::scene::pattern_texture;
use charanim_render::{premultiply, unpremultiply_in_place, Background, CoreError, Frame, Layer};
use common::{full_quad, layer, px, solid};

fn frame(layers: Vec<Layer<'_>>) -> Frame<'_> {
    Frame { layers }
}

#[test]
fn full_screen_quad_reproduces_an_opaque_texture_exactly() {
    for (w, h) in [(64, 48), (333, 392), (1, 1), (7, 1)] {
        let tex = pattern_texture(w, h, false);
        let (pos, tris) = full_quad(w, h);
        let mut r = CpuRenderer::new(w, h, vec![tex.clone()], Background::Transparent).unwrap();
        let out = r.render(&frame(vec![layer(0, &pos, &pos, &tris)])).unwrap();
        assert_eq!(out, tex.rgba, "{w}x{h}");
    }
}

#[test]
fn full_screen_quad_round_trips_a_translucent_texture_through_premultiplication() {
    let (w, h) = (40, 30);
    let tex = pattern_texture(w, h, true);
    let (pos, tris) = full_quad(w, h);
    let mut r = CpuRenderer::new(w, h, vec![tex.clone()], Background::Transparent).unwrap();
    let out = r.render(&frame(vec![layer(0, &pos, &pos, &tris)])).unwrap();
    let mut want = premultiply(&tex.rgba);
    unpremultiply_in_place(&mut want);
    assert_eq!(out, want);
}

#[test]
fn coverage_of_a_triangle_is_its_area_within_the_edge_pixels() {
    let (w, h) = (200, 150);
    let tris = [[0u32, 1, 2]];
    let uvs = [[0.0f32, 0.0]; 3];
    let cases: [[[f32; 2]; 3]; 4] = [
        [[10.3, 12.7], [180.1, 40.2], [60.6, 140.9]],
        [[100.0, 5.0], [195.5, 145.5], [3.25, 120.75]],
        [[20.0, 20.0], [20.0, 120.0], [150.0, 20.0]],
        [[0.1, 0.1], [0.9, 90.2], [1.7, 0.4]], // a sliver
    ];
    for p in cases {
        let mut r =
            CpuRenderer::new(w, h, vec![solid(1, 1, [255; 4])], Background::Transparent).unwrap();
        let out = r.render(&frame(vec![layer(0, &p, &uvs, &tris)])).unwrap();
        let covered = out.chunks_exact(4).filter(|c| c[3] == 255).count() as f64;
        assert!(out.chunks_exact(4).all(|c| c[3] == 0 || c[3] == 255));
        let area = 0.5
            * ((p[1][0] - p[0][0]) * (p[2][1] - p[0][1])
                - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]))
                .abs() as f64;
        let d = |a: [f32; 2], b: [f32; 2]| ((a[0] - b[0]).hypot(a[1] - b[1])) as f64;
        let perimeter = d(p[0], p[1]) + d(p[1], p[2]) + d(p[2], p[0]);
        // Every pixel whose centre is inside is covered: the count differs from the area
        // by at most the pixels the boundary passes through.
        assert!(
            (covered - area).abs() <= perimeter + 3.0,
            "covered {covered} vs area {area} (perimeter {perimeter})"
        );
    }
}

#[test]
fn triangles_sharing_edges_draw_each_pixel_once() {
    // A fan of 12 triangles around a point, in both windings, at awkward positions
    // (edges through pixel centres included): with alpha 128, a pixel drawn twice
    // would have alpha > 128.
    let (w, h) = (64, 64);
    let mut pos = vec![[31.0f32, 32.0]];
    for k in 0..12 {
        let a = k as f32 * std::f32::consts::TAU / 12.0;
        pos.push([31.0 + 28.0 * a.cos(), 32.0 + 28.0 * a.sin()]);
    }
    // Axis-aligned spokes through pixel centres.
    pos[1] = [59.0, 32.0];
    pos[4] = [31.0, 60.0];
    let tris: Vec<[u32; 3]> = (0..12u32)
        .map(|k| {
            let (a, b) = (1 + k, 1 + (k + 1) % 12);
            if k % 2 == 0 {
                [0, a, b]
            } else {
                [0, b, a]
            }
        })
        .collect();
    let uvs = vec![[0.0f32, 0.0]; pos.len()];
    let mut r = CpuRenderer::new(
        w,
        h,
        vec![solid(1, 1, [255, 255, 255, 128])],
        Background::Transparent,
    )
    .unwrap();
    let out = r.render(&frame(vec![layer(0, &pos, &uvs, &tris)])).unwrap();
    assert!(out.chunks_exact(4).all(|c| c[3] == 0 || c[3] == 128));
    // The centre itself is covered exactly once.
    assert_eq!(px(&out, w, 31, 32)[3], 128);

    // Two halves of an axis-aligned square whose edges run through pixel centres.
    let pos = [[10.0f32, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]];
    let uvs = [[0.0f32, 0.0]; 4];
    let tris = [[0u32, 1, 2], [0, 2, 3]];
    let out = r.render(&frame(vec![layer(0, &pos, &uvs, &tris)])).unwrap();
    let covered = out.chunks_exact(4).filter(|c| c[3] == 128).count();
    assert!(out.chunks_exact(4).all(|c| c[3] == 0 || c[3] == 128));
    // Top-left rule: rows 10..20 and columns 10..20 (the top and left edges are in,
    // the bottom and right ones out).
    assert_eq!(covered, 100);
    assert_eq!(px(&out, w, 10, 10)[3], 128);
    assert_eq!(px(&out, w, 19, 19)[3], 128);
    assert_eq!(px(&out, w, 20, 15)[3], 0);
    assert_eq!(px(&out, w, 15, 20)[3], 0);
}

#[test]
fn two_translucent_triangles_blend_with_the_exact_over_result() {
    let (w, h) = (32, 32);
    let red = [250u8, 10, 0, 100];
    let blue = [0u8, 20, 240, 150];
    let white = [255u8, 255, 255, 255];
    let pos = [[2.0f32, 2.0], [30.0, 2.0], [2.0, 30.0]];
    let uvs = [[0.0f32, 0.0]; 3];
    let tris = [[0u32, 1, 2]];
    let mut r = CpuRenderer::new(
        w,
        h,
        vec![solid(1, 1, red), solid(1, 1, blue)],
        Background::Color(white),
    )
    .unwrap();
    let out = r
        .render(&frame(vec![
            layer(0, &pos, &uvs, &tris),
            layer(1, &pos, &uvs, &tris),
        ]))
        .unwrap();
    // premultiplied "over", 8-bit rounding after each triangle, computed independently.
    let pm = |c: [u8; 4]| {
        let a = c[3] as f64;
        [
            c[0] as f64 * a / 255.0,
            c[1] as f64 * a / 255.0,
            c[2] as f64 * a / 255.0,
            a,
        ]
    };
    let over = |s: [f64; 4], d: [f64; 4]| {
        let mut o = [0.0; 4];
        for k in 0..4 {
            let pre = if k == 3 { s[3] } else { s[k].round() };
            o[k] = (pre + d[k] * (1.0 - s[3] / 255.0)).round();
        }
        o
    };
    let mut want = over(pm(red), white.map(|v| v as f64));
    want = over(pm(blue), want);
    let got = px(&out, w, 10, 10);
    assert_eq!(want, [104.0, 77.0, 205.0, 255.0], "worked by hand");
    assert_eq!(got, want.map(|v| v as u8), "blue over red over white");
    // Outside the triangle the background is untouched.
    assert_eq!(px(&out, w, 31, 31), white);
}

#[test]
fn depth_orders_triangles_far_to_near_and_ties_keep_index_order() {
    let (w, h) = (16, 16);
    // Two triangles over the same pixels, told apart by the texel they sample from a
    // 2x1 texture: triangle 0 samples red texel 0, triangle 1 green texel 1.
    let tex =
        charanim_render::Image::new(2, 1, vec![255, 0, 0, 255, 0, 255, 0, 255], "tex").unwrap();
    let corners = [[0.0f32, 0.0], [15.0, 0.0], [0.0, 15.0]];
    let pos_ab = [corners, corners].concat();
    let uv_ab = [[[0.0f32, 0.0]; 3], [[1.0, 0.0]; 3]].concat();
    let tris = [[0u32, 1, 2], [3, 4, 5]];
    let mut r = CpuRenderer::new(w, h, vec![tex], Background::Color([0, 0, 0, 255])).unwrap();
    let draw = |r: &mut CpuRenderer, depth: Option<&[f32]>| {
        let l = Layer {
            texture: 0,
            positions: &pos_ab,
            uvs: &uv_ab,
            triangles: &tris,
            depth,
        };
        px(&r.render(&Frame { layers: vec![l] }).unwrap(), w, 3, 3)
    };
    let red = [255, 0, 0, 255];
    let green = [0, 255, 0, 255];
    assert_eq!(draw(&mut r, None), green, "index order: the last is on top");
    assert_eq!(draw(&mut r, Some(&[1.0, 2.0])), red, "triangle 0 is nearer");
    assert_eq!(
        draw(&mut r, Some(&[2.0, 1.0])),
        green,
        "triangle 1 is nearer"
    );
    assert_eq!(
        draw(&mut r, Some(&[5.0, 5.0])),
        green,
        "ties keep index order"
    );
}

#[test]
fn layers_are_drawn_back_to_front_over_a_background_picture() {
    let (w, h) = (9, 5);
    let bg = pattern_texture(w, h, false);
    let pos = [[1.0f32, 1.0], [7.0, 1.0], [1.0, 4.0]];
    let uvs = [[0.0f32, 0.0]; 3];
    let tris = [[0u32, 1, 2]];
    let mut r = CpuRenderer::new(
        w,
        h,
        vec![solid(1, 1, [255, 0, 0, 255]), solid(1, 1, [0, 0, 255, 255])],
        Background::Image(bg.clone()),
    )
    .unwrap();
    let out = r
        .render(&frame(vec![
            layer(1, &pos, &uvs, &tris),
            layer(0, &pos, &uvs, &tris),
        ]))
        .unwrap();
    assert_eq!(px(&out, w, 2, 2), [255, 0, 0, 255]);
    assert_eq!(px(&out, w, 8, 4), px(&bg.rgba, w, 8, 4));
    // A frame without layers is the background.
    assert_eq!(r.render(&Frame::default()).unwrap(), bg.rgba);
}

#[test]
fn bilinear_sampling_interpolates_between_texels_and_clamps_at_the_edges() {
    // A 2x1 texture black | white stretched over 5 pixels: uv runs -1 .. 2 across the
    // pixel centres 0..4 (clamped outside 0..1), so the middle pixel is half way.
    let tex =
        charanim_render::Image::new(2, 1, vec![0, 0, 0, 255, 255, 255, 255, 255], "t").unwrap();
    let (w, h) = (5, 1);
    let pos = [[-0.5f32, -0.5], [4.5, -0.5], [4.5, 0.5], [-0.5, 0.5]];
    let uvs = [[-1.5f32, 0.0], [2.5, 0.0], [2.5, 0.0], [-1.5, 0.0]];
    let tris = [[0u32, 1, 2], [0, 2, 3]];
    let mut r = CpuRenderer::new(w, h, vec![tex], Background::Transparent).unwrap();
    let out = r.render(&frame(vec![layer(0, &pos, &uvs, &tris)])).unwrap();
    let grey: Vec<u8> = (0..5).map(|x| px(&out, w, x, 0)[0]).collect();
    // u at the centres: -1.1, -0.3, 0.5, 1.3, 2.1
    assert_eq!(grey, vec![0, 0, 128, 255, 255]);
}

#[test]
fn odd_sizes_render() {
    for (w, h) in [(333, 392), (1, 1), (1, 7), (257, 3)] {
        let tex = pattern_texture(17, 13, true);
        let mesh = charanim_render::scene::GridMesh::new(
            5,
            4,
            17,
            13,
            [-3.0, -2.0, w as f32 + 2.0, h as f32 + 1.0],
            1.5,
            0.3,
        );
        let mut r = CpuRenderer::new(w, h, vec![tex], Background::Color([9, 8, 7, 255])).unwrap();
        let out = r
            .render(&frame(vec![layer(
                0,
                &mesh.positions,
                &mesh.uvs,
                &mesh.triangles,
            )]))
            .unwrap();
        assert_eq!(out.len(), (w * h * 4) as usize);
        assert!(out.chunks_exact(4).all(|c| c[3] == 255));
    }
}

fn invalid(msg: &str) -> impl Fn(CoreError) -> bool + '_ {
    move |e| matches!(&e, CoreError::InvalidInput(m) if m.contains(msg)) || panic!("{e:?}")
}

#[test]
fn invalid_input_is_an_error_naming_it() {
    let tex = || vec![solid(2, 2, [1, 2, 3, 4])];
    let bad = invalid;
    assert!(CpuRenderer::new(0, 5, tex(), Background::Transparent)
        .map(|_| ())
        .is_err_and(bad("output size must be positive")));
    assert!(CpuRenderer::new(
        4,
        4,
        vec![solid(1, 1, [0; 4]).clone()],
        Background::Transparent
    )
    .is_ok());
    assert!(CpuRenderer::new(20_000, 5, tex(), Background::Transparent)
        .map(|_| ())
        .is_err_and(bad("the output size 20000x5 exceeds 16384 pixels a side")));
    let mut empty = solid(1, 1, [0; 4]);
    empty.width = 0;
    assert!(CpuRenderer::new(4, 4, vec![empty], Background::Transparent)
        .map(|_| ())
        .is_err_and(bad("texture 0 must not be empty")));
    assert!(
        CpuRenderer::new(4, 4, tex(), Background::Image(solid(3, 4, [0; 4])))
            .map(|_| ())
            .is_err_and(bad("background is 3x4 pixels but the output is 4x4"))
    );

    let mut r = CpuRenderer::new(8, 8, tex(), Background::Transparent).unwrap();
    let pos = [[0.0f32, 0.0], [5.0, 0.0], [0.0, 5.0]];
    let uvs = [[0.0f32, 0.0]; 3];
    let tris = [[0u32, 1, 2]];
    let mut run = |l: Layer<'_>| r.render(&Frame { layers: vec![l] }).map(|_| ());
    let ok = layer(0, &pos, &uvs, &tris);
    assert!(run(ok).is_ok());
    assert!(
        run(Layer { texture: 1, ..ok }).is_err_and(bad("layer 0: texture index 1 is out of range"))
    );
    assert!(run(Layer {
        triangles: &[[0, 1, 3]],
        ..ok
    })
    .is_err_and(bad(
        "triangle 0 is [0, 1, 3], an index out of range for 3 vertices"
    )));
    let nan = [[0.0f32, 0.0], [f32::NAN, 0.0], [0.0, 5.0]];
    assert!(run(Layer {
        positions: &nan,
        ..ok
    })
    .is_err_and(bad("position 1 is [NaN, 0.0]")));
    let huge = [[0.0f32, 0.0], [0.0, 0.0], [0.0, 1e9]];
    assert!(run(Layer {
        positions: &huge,
        ..ok
    })
    .is_err_and(bad("positions must be finite and within")));
    assert!(run(Layer { uvs: &nan, ..ok }).is_err_and(bad("uv 1 is [NaN, 0.0]")));
    assert!(run(Layer {
        uvs: &uvs[..2],
        ..ok
    })
    .is_err_and(bad("2 uvs for 3 positions")));
    assert!(run(Layer {
        depth: Some(&[1.0, 2.0]),
        ..ok
    })
    .is_err_and(bad("2 depth values for 1 triangles")));
    assert!(run(Layer {
        depth: Some(&[f32::INFINITY]),
        ..ok
    })
    .is_err_and(bad("depth of triangle 0 is inf")));
}

#[test]
fn degenerate_and_offscreen_triangles_draw_nothing() {
    let mut r =
        CpuRenderer::new(8, 8, vec![solid(1, 1, [255; 4])], Background::Transparent).unwrap();
    let pos = [
        [1.0f32, 1.0],
        [4.0, 4.0],
        [7.0, 7.0],
        [-100.0, -100.0],
        [-50.0, -100.0],
        [-100.0, -20.0],
    ];
    let uvs = [[0.0f32, 0.0]; 6];
    let tris = [[0u32, 1, 2], [3, 4, 5]];
    let out = r.render(&frame(vec![layer(0, &pos, &uvs, &tris)])).unwrap();
    assert!(out.iter().all(|&v| v == 0));
}
