//! Helpers shared by the integration tests.
#![allow(dead_code)]

use charanim_render::{Image, Layer};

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
