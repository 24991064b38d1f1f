//! Per-frame render time of a ~2k-triangle mesh textured with a 512² texture at 720p and
//! 1080p, wgpu (whatever adapter: lavapipe where there is no GPU), the fast CPU rasteriser
//! and the reference one, and the RGBA -> yuv420p conversion the video path uses against a
//! plain copy of the frame (the floor any conversion pays). `cargo bench -p charanim-render`.

use std::time::Duration;

use charanim_render::scene::{pattern_texture, GridMesh};
use charanim_render::yuv::rgba_to_yuv420p;
use charanim_render::{Backend, Background, Frame, Layer, Renderer};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("render_frame");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for (w, h) in [(1280u32, 720u32), (1920, 1080)] {
        // A 32x32 grid (2048 triangles) filling most of the frame, bent a little.
        let mesh = GridMesh::new(
            32,
            32,
            512,
            512,
            [
                0.2 * w as f32,
                0.05 * h as f32,
                0.8 * w as f32,
                0.95 * h as f32,
            ],
            0.03 * h as f32,
            0.5,
        );
        let frame = Frame {
            layers: vec![Layer {
                texture: 0,
                positions: &mesh.positions,
                uvs: &mesh.uvs,
                triangles: &mesh.triangles,
                depth: Some(&mesh.depth),
            }],
        };
        for backend in [Backend::Gpu, Backend::Cpu, Backend::Reference] {
            let made = Renderer::new(
                w,
                h,
                vec![pattern_texture(512, 512, true)],
                Background::Color([30, 30, 30, 255]),
                backend,
            );
            let mut renderer = match made {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("skipping {backend:?}: {e}");
                    continue;
                }
            };
            let id = BenchmarkId::new(format!("{backend:?}"), format!("{w}x{h}"));
            group.bench_function(id, |b| b.iter(|| renderer.render(&frame).unwrap()));
            let id = BenchmarkId::new(format!("{backend:?} yuv420p"), format!("{w}x{h}"));
            let mut planes = Vec::new();
            group.bench_function(id, |b| {
                b.iter(|| renderer.render_yuv420p(&frame, &mut planes).unwrap())
            });
        }
    }
    group.finish();
}

fn bench_yuv(c: &mut Criterion) {
    let mut group = c.benchmark_group("yuv420p");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    for (w, h) in [(508u32, 602u32), (1920, 1080)] {
        let rgba = pattern_texture(w, h, false).rgba;
        let mut out = Vec::new();
        let id = BenchmarkId::new("convert", format!("{w}x{h}"));
        group.bench_function(id, |b| {
            b.iter(|| rgba_to_yuv420p(&rgba, w, h, w as usize * 4, &mut out).unwrap())
        });
        let mut copy = vec![0u8; rgba.len()];
        let id = BenchmarkId::new("copy the RGBA frame", format!("{w}x{h}"));
        group.bench_function(id, |b| b.iter(|| copy.copy_from_slice(&rgba)));
    }
    group.finish();
}

criterion_group!(benches, bench, bench_yuv);
criterion_main!(benches);
