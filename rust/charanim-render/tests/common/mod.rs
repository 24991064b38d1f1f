//! Helpers shared by the integration tests.
#![allow(dead_code)]

use charanim_render::scene::{pattern_texture, GridMesh};
use charanim_render::{Background, Frame, Image, Layer};

/// A `w x h` texture of one straight-alpha colour.
pub fn solid(w: u32, h: u32, rgba: [u8; 4]) -> Image {
    Image::new(w, h, rgba.repeat((w * h) as usize), "solid").unwrap()
}

/// A layer over `texture` with no depth.
pub fn layer<'a>(
    texture: usize,
    positions: &'a [[f32; 2]],
    uvs: &'a [[f32; 2]],
    triangles: &'a [[u32; 3]],
) -> Layer<'a> {
    Layer {
        texture,
        positions,
        uvs,
        triangles,
        depth: None,
    }
}

/// The pixel at column `x`, row `y` of a `width`-wide RGBA frame.
pub fn px(frame: &[u8], width: u32, x: u32, y: u32) -> [u8; 4] {
    let i = ((y * width + x) * 4) as usize;
    [frame[i], frame[i + 1], frame[i + 2], frame[i + 3]]
}

/// The corners of the output rectangle `[-0.5, w - 0.5] x [-0.5, h - 0.5]` as two triangles.
pub fn full_quad(w: u32, h: u32) -> (Vec<[f32; 2]>, Vec<[u32; 3]>) {
    let (x1, y1) = (w as f32 - 0.5, h as f32 - 0.5);
    (
        vec![[-0.5, -0.5], [x1, -0.5], [x1, y1], [-0.5, y1]],
        vec![[0, 1, 2], [0, 2, 3]],
    )
}

/// Three frames of two deformed grid layers (the first with per-triangle depth over a 64²
/// texture, the second over a 50x70 one) and the first texture again in front, without
/// depth, in a 320x240 frame: the meshes, for [`layered_frames`].
pub fn layered_grids() -> Vec<(GridMesh, GridMesh)> {
    (0..3)
        .map(|k| {
            let phase = k as f32 * 0.9;
            (
                GridMesh::new(12, 10, 64, 64, [20.0, 10.0, 290.0, 220.0], 14.0, phase),
                GridMesh::new(7, 9, 50, 70, [90.3, 40.7, 200.1, 235.2], 25.0, -phase),
            )
        })
        .collect()
}

/// The frames of [`layered_grids`].
pub fn layered_frames(meshes: &[(GridMesh, GridMesh)]) -> Vec<Frame<'_>> {
    meshes
        .iter()
        .map(|(a, b)| Frame {
            layers: vec![
                Layer {
                    depth: Some(&a.depth),
                    ..layer(0, &a.positions, &a.uvs, &a.triangles)
                },
                Layer {
                    depth: Some(&b.depth),
                    ..layer(1, &b.positions, &b.uvs, &b.triangles)
                },
                // The first texture again, in front, without depth.
                layer(0, &b.positions, &b.uvs, &b.triangles),
            ],
        })
        .collect()
}

/// 600 random triangles over a 256x192 frame (sub-pixel vertices, both windings, slivers,
/// overlaps and off-screen parts), uvs within a 64² texture, depths in ten ties.
pub struct Soup {
    /// Three vertices per triangle.
    pub positions: Vec<[f32; 2]>,
    /// Their texture coordinates.
    pub uvs: Vec<[f32; 2]>,
    /// `[3t, 3t + 1, 3t + 2]`.
    pub triangles: Vec<[u32; 3]>,
    /// One per triangle.
    pub depth: Vec<f32>,
}

impl Soup {
    /// The soup (always the same one).
    pub fn new() -> Self {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f32 / (1u64 << 53) as f32
        };
        let n = 600;
        let mut positions = Vec::with_capacity(3 * n);
        let mut uvs = Vec::with_capacity(3 * n);
        for _ in 0..n {
            let (cx, cy) = (next() * 300.0 - 20.0, next() * 230.0 - 20.0);
            let size = 2.0 + next() * 40.0;
            for _ in 0..3 {
                positions.push([cx + (next() - 0.5) * size, cy + (next() - 0.5) * size]);
                uvs.push([next() * 63.0, next() * 63.0]);
            }
        }
        let triangles = (0..n as u32)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect();
        let depth = (0..n).map(|_| (next() * 10.0).floor()).collect();
        Self {
            positions,
            uvs,
            triangles,
            depth,
        }
    }

    /// One frame of it, on texture 0.
    pub fn frame(&self) -> Frame<'_> {
        Frame {
            layers: vec![Layer {
                depth: Some(&self.depth),
                ..layer(0, &self.positions, &self.uvs, &self.triangles)
            }],
        }
    }
}

/// A 330x240 sequence that moves a grid, takes it partly and then wholly off the frame,
/// brings it back and draws nothing at all once: each frame's positions (`None`: no
/// triangles), for [`sequence_frames`].
pub fn moving_grid() -> (GridMesh, Vec<Option<Vec<[f32; 2]>>>) {
    let shifts: [Option<(f32, f32)>; 8] = [
        Some((0.0, 0.0)),
        Some((60.0, 25.0)),
        Some((-200.0, 0.0)), // partly off the left edge
        Some((900.0, 0.0)),  // entirely off the frame
        Some((10.5, -100.0)),
        None, // no triangles at all
        Some((-5.0, 3.0)),
        Some((0.0, 0.0)),
    ];
    let mesh = GridMesh::new(12, 10, 64, 64, [20.0, 10.0, 300.0, 220.0], 14.0, 0.7);
    let moved = shifts
        .iter()
        .map(|s| {
            s.map(|(dx, dy)| {
                mesh.positions
                    .iter()
                    .map(|p| [p[0] + dx, p[1] + dy])
                    .collect()
            })
        })
        .collect();
    (mesh, moved)
}

/// The frames of [`moving_grid`], on texture 0.
pub fn sequence_frames<'a>(
    mesh: &'a GridMesh,
    moved: &'a [Option<Vec<[f32; 2]>>],
) -> Vec<Frame<'a>> {
    moved
        .iter()
        .map(|pos| Frame {
            layers: match pos {
                Some(pos) => vec![layer(0, pos, &mesh.uvs, &mesh.triangles)],
                None => vec![layer(0, &[], &[], &[])],
            },
        })
        .collect()
}

/// A one-frame scene that both backend comparisons draw: the output size, the textures, the
/// background and one grid mesh a layer (layer `k` samples texture `k`).
pub struct Scene {
    /// Names the scene in messages.
    pub name: String,
    /// Output width in pixels.
    pub width: u32,
    /// Output height in pixels.
    pub height: u32,
    /// One per mesh.
    pub textures: Vec<Image>,
    /// Laid down first.
    pub background: Background,
    /// Drawn in order, without depth.
    pub meshes: Vec<GridMesh>,
}

impl Scene {
    /// Its frame.
    pub fn frame(&self) -> Frame<'_> {
        Frame {
            layers: self
                .meshes
                .iter()
                .enumerate()
                .map(|(k, m)| layer(k, &m.positions, &m.uvs, &m.triangles))
                .collect(),
        }
    }
}

/// One deformed grid (partly off the left edge) over each kind of background: none, an
/// opaque colour, a translucent colour and a picture, in a 97x61 frame.
pub fn background_scenes() -> Vec<Scene> {
    let (width, height) = (97, 61);
    [
        Background::Transparent,
        Background::Color([200, 100, 50, 255]),
        Background::Color([200, 100, 50, 90]),
        Background::Image(pattern_texture(width, height, true)),
    ]
    .into_iter()
    .map(|background| Scene {
        name: format!("{background:?}").chars().take(20).collect(),
        width,
        height,
        textures: vec![pattern_texture(32, 32, true)],
        background,
        meshes: vec![GridMesh::new(
            6,
            5,
            32,
            32,
            [-10.0, 5.5, 90.0, 70.0],
            6.0,
            0.4,
        )],
    })
    .collect()
}

/// A 4x3 texture blown up over a 200x150 frame (bilinear weights everywhere) and a 512x512
/// one shrunk; with `clamped`, also uvs far outside a third texture, negative ones included
/// (clamp-to-edge).
pub fn scaled_scene(clamped: bool) -> Scene {
    let mut meshes = vec![
        GridMesh::new(3, 3, 4, 3, [0.0, 0.0, 199.0, 149.0], 0.0, 0.0),
        GridMesh::new(3, 3, 512, 512, [30.0, 20.0, 90.0, 80.0], 2.0, 0.0),
    ];
    let mut textures = vec![
        pattern_texture(4, 3, false),
        pattern_texture(512, 512, true),
    ];
    if clamped {
        let mut outside = GridMesh::new(4, 4, 16, 16, [100.0, 60.0, 190.0, 140.0], 3.0, 0.5);
        for uv in &mut outside.uvs {
            *uv = [uv[0] * 3.0 - 20.0, uv[1] * 2.5 - 13.7];
        }
        meshes.push(outside);
        textures.push(pattern_texture(16, 16, true));
    }
    Scene {
        name: "scaled".into(),
        width: 200,
        height: 150,
        textures,
        background: Background::Transparent,
        meshes,
    }
}

/// The textures of [`layered_grids`] (64² and 50x70) and its background.
pub fn layered_setup() -> (Vec<Image>, Background) {
    (
        vec![
            pattern_texture(64, 64, true),
            pattern_texture(50, 70, false),
        ],
        Background::Color([20, 40, 60, 255]),
    )
}
