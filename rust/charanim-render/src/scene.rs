//! Synthetic scenes with known content, shared by the tests and the benchmarks: a
//! patterned texture and a deformed, textured grid mesh.

use crate::Image;

/// A deterministic `width x height` RGBA texture: colour gradients, a checkerboard and,
/// when `translucent`, an alpha ramp (else alpha 255).
pub fn pattern_texture(width: u32, height: u32, translucent: bool) -> Image {
    let mut rgba = Vec::with_capacity(width as usize * height as usize * 4);
    for y in 0..height {
        for x in 0..width {
            let checker = ((x / 8 + y / 8) % 2) as u8;
            let r = (x * 255 / width.max(2).saturating_sub(1).max(1)) as u8;
            let g = (y * 255 / height.max(2).saturating_sub(1).max(1)) as u8;
            let b = if checker == 1 { 230 } else { 40 };
            let a = if translucent {
                (40 + (x + 3 * y) % 216) as u8
            } else {
                255
            };
            rgba.extend_from_slice(&[r, g, b, a]);
        }
    }
    Image {
        width,
        height,
        rgba,
    }
}

/// A grid mesh of `nx x ny` quads (two triangles each) over a texture of
/// `tex_width x tex_height` texels, placed into the output rectangle `rect = [x0, y0, x1, y1]`
/// and bent by a wave of `amplitude` pixels.
#[derive(Debug, Clone)]
pub struct GridMesh {
    /// Vertex positions in output pixels.
    pub positions: Vec<[f32; 2]>,
    /// Texture coordinates in texture pixels.
    pub uvs: Vec<[f32; 2]>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// A depth per triangle (a smooth function of position, with ties).
    pub depth: Vec<f32>,
}

impl GridMesh {
    /// Build the grid; see the type's docs.
    pub fn new(
        nx: u32,
        ny: u32,
        tex_width: u32,
        tex_height: u32,
        rect: [f32; 4],
        amplitude: f32,
        phase: f32,
    ) -> Self {
        let mut positions = Vec::new();
        let mut uvs = Vec::new();
        for j in 0..=ny {
            for i in 0..=nx {
                let (s, t) = (i as f32 / nx as f32, j as f32 / ny as f32);
                let x = rect[0] + s * (rect[2] - rect[0]);
                let y = rect[1] + t * (rect[3] - rect[1]);
                let dx = amplitude * (6.0 * t + phase).sin();
                let dy = 0.5 * amplitude * (5.0 * s + 2.0 * phase).cos();
                positions.push([x + dx, y + dy]);
                uvs.push([-0.5 + s * tex_width as f32, -0.5 + t * tex_height as f32]);
            }
        }
        let mut triangles = Vec::new();
        let mut depth = Vec::new();
        let row = nx + 1;
        for j in 0..ny {
            for i in 0..nx {
                let a = j * row + i;
                let (b, c, d) = (a + 1, a + row, a + row + 1);
                triangles.push([a, b, d]);
                triangles.push([a, d, c]);
                let key = ((i as f32 * 0.7).sin() * 4.0).round();
                depth.push(key);
                depth.push(key);
            }
        }
        Self {
            positions,
            uvs,
            triangles,
            depth,
        }
    }
}
