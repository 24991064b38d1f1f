//! Frames as planar YUV 4:2:0 (`yuv420p`, also called I420), the pixel format H.264 and
//! VP9 encode: converting in the renderer, while the frame is still in memory the renderer
//! owns, saves the encoder's colour conversion and two copies of every RGBA frame.
//!
//! # Conventions
//! - **Matrix and range.** ITU-R BT.709, limited ("TV", "MPEG") range, 8 bits: with
//!   `R, G, B` in `[0, 255]` and `Y' = 0.2126 R + 0.7152 G + 0.0722 B`,
//!   `Y = 16 + 219 Y' / 255`, `Cb = 128 + 224 (B - Y') / (1.8556 * 255)`,
//!   `Cr = 128 + 224 (R - Y') / (1.5748 * 255)`, each rounded to nearest (fixed point with
//!   16 fractional bits: within 0.51 of the exact value).
//! - **Chroma.** One `Cb, Cr` pair per 2x2 block of pixels, from the block's mean colour
//!   (a box filter: chroma sited at the block's centre).
//! - **Alpha.** The input is premultiplied RGBA, so a pixel that is not opaque is converted
//!   as if composited over black; frames over an opaque background are unaffected.
//! - **Layout.** `W * H` luma bytes row by row, then `W/2 * H/2` Cb bytes, then as many Cr
//!   bytes: `3 W H / 2` bytes, or a `(3 H / 2, W)` array. Width and height must be even
//!   (4:2:0 video needs even sizes).

use crate::{CoreError, Result};

/// Fixed-point scale of the coefficients.
const SHIFT: u32 = 16;

const KR: f64 = 0.2126;
const KB: f64 = 0.0722;
const KG: f64 = 1.0 - KR - KB;

/// `round(x * 2^SHIFT)`.
const fn fixed(x: f64) -> i32 {
    let s = x * (1u32 << SHIFT) as f64;
    (if s < 0.0 { s - 0.5 } else { s + 0.5 }) as i32
}

const Y_SCALE: f64 = 219.0 / 255.0;
const C_SCALE: f64 = 224.0 / 255.0;
const YR: i32 = fixed(Y_SCALE * KR);
const YG: i32 = fixed(Y_SCALE * KG);
const YB: i32 = fixed(Y_SCALE * KB);
// Cb = (B - Y') / (2 (1 - KB)), Cr = (R - Y') / (2 (1 - KR)), scaled to 224 steps.
const UR: i32 = fixed(-C_SCALE * KR / (2.0 * (1.0 - KB)));
const UG: i32 = fixed(-C_SCALE * KG / (2.0 * (1.0 - KB)));
const UB: i32 = fixed(C_SCALE * 0.5);
const VR: i32 = fixed(C_SCALE * 0.5);
const VG: i32 = fixed(-C_SCALE * KG / (2.0 * (1.0 - KR)));
const VB: i32 = fixed(-C_SCALE * KB / (2.0 * (1.0 - KR)));

/// The number of bytes of a `width x height` yuv420p frame.
pub fn yuv420p_len(width: u32, height: u32) -> usize {
    width as usize * height as usize * 3 / 2
}

/// Check that a `width x height` frame can be held in 4:2:0.
pub fn check_yuv420p_size(width: u32, height: u32) -> Result<()> {
    if !width.is_multiple_of(2) || !height.is_multiple_of(2) || width == 0 || height == 0 {
        return Err(CoreError::InvalidInput(format!(
            "yuv420p frames need an even, positive width and height, got {width}x{height}"
        )));
    }
    Ok(())
}

/// Convert premultiplied RGBA8 rows to yuv420p (see the module docs).
///
/// `rgba` holds `height` rows of `stride` bytes, each starting with `width * 4` bytes of
/// pixels (a stride above `width * 4` skips row padding, e.g. a GPU read-back's); `out` is
/// cleared and filled with [`yuv420p_len`] bytes.
pub fn rgba_to_yuv420p(
    rgba: &[u8],
    width: u32,
    height: u32,
    stride: usize,
    out: &mut Vec<u8>,
) -> Result<()> {
    check_yuv420p_size(width, height)?;
    let (w, h) = (width as usize, height as usize);
    if stride < w * 4 || rgba.len() < stride * (h - 1) + w * 4 {
        return Err(CoreError::InvalidInput(format!(
            "{} bytes with a row stride of {stride} cannot hold {w}x{h} RGBA pixels",
            rgba.len()
        )));
    }
    out.clear();
    out.resize(yuv420p_len(width, height), 0);
    let (luma, chroma) = out.split_at_mut(w * h);
    let (cb, cr) = chroma.split_at_mut(w * h / 4);
    let (cw, round) = (w / 2, 1i32 << (SHIFT - 1));
    let y_offset = (16 << SHIFT) + round;
    // Chroma from the sum of four pixels: two more fractional bits.
    let (c_shift, c_offset) = (SHIFT + 2, (128 << (SHIFT + 2)) + (1 << (SHIFT + 1)));
    // Luma, row by row: a plain map over the pixels, which the compiler vectorises.
    for (y, dst) in luma.chunks_exact_mut(w).enumerate() {
        let src = &rgba[y * stride..][..w * 4];
        for (d, p) in dst.iter_mut().zip(src.chunks_exact(4)) {
            let px = u32::from_le_bytes([p[0], p[1], p[2], p[3]]) as i32;
            let (r, g, b) = (px & 0xff, (px >> 8) & 0xff, (px >> 16) & 0xff);
            *d = ((YR * r + YG * g + YB * b + y_offset) >> SHIFT) as u8;
        }
    }
    // Chroma, two rows at a time: the sums of each 2x2 block.
    let rows = cb.chunks_exact_mut(cw).zip(cr.chunks_exact_mut(cw));
    for (by, (cb_row, cr_row)) in rows.enumerate() {
        let top = &rgba[2 * by * stride..][..w * 4];
        let bottom = &rgba[(2 * by + 1) * stride..][..w * 4];
        let blocks = top.chunks_exact(8).zip(bottom.chunks_exact(8));
        for ((t, b), (u, v)) in blocks.zip(cb_row.iter_mut().zip(cr_row.iter_mut())) {
            let sum = |k: usize| t[k] as i32 + t[k + 4] as i32 + b[k] as i32 + b[k + 4] as i32;
            let (sr, sg, sb) = (sum(0), sum(1), sum(2));
            *u = ((UR * sr + UG * sg + UB * sb + c_offset) >> c_shift) as u8;
            *v = ((VR * sr + VG * sg + VB * sb + c_offset) >> c_shift) as u8;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The module's formulas in f64, rounded: the oracle.
    fn exact(r: f64, g: f64, b: f64) -> [f64; 3] {
        let y = KR * r + KG * g + KB * b;
        [
            16.0 + Y_SCALE * y,
            128.0 + C_SCALE * (b - y) / (2.0 * (1.0 - KB)),
            128.0 + C_SCALE * (r - y) / (2.0 * (1.0 - KR)),
        ]
    }

    #[test]
    fn extremes_hit_the_nominal_levels() {
        // Black, white and the primaries: the textbook BT.709 limited-range codes.
        let cases: [([u8; 3], [u8; 3]); 5] = [
            ([0, 0, 0], [16, 128, 128]),
            ([255, 255, 255], [235, 128, 128]),
            ([255, 0, 0], [63, 102, 240]),
            ([0, 255, 0], [173, 42, 26]),
            ([0, 0, 255], [32, 240, 118]),
        ];
        for (rgb, want) in cases {
            let px = [rgb[0], rgb[1], rgb[2], 255];
            let rgba: Vec<u8> = px.repeat(4);
            let mut out = Vec::new();
            rgba_to_yuv420p(&rgba, 2, 2, 8, &mut out).unwrap();
            assert_eq!(&out[..4], &[want[0]; 4], "luma of {rgb:?}");
            assert_eq!([out[4], out[5]], [want[1], want[2]], "chroma of {rgb:?}");
        }
    }

    #[test]
    fn every_grey_and_random_colours_round_to_nearest() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 24) as u8
        };
        let mut pixels: Vec<[u8; 3]> = (0..=255u8).map(|v| [v, v, v]).collect();
        pixels.extend((0..4000).map(|_| [next(), next(), next()]));
        for rgb in pixels {
            let rgba: Vec<u8> = [rgb[0], rgb[1], rgb[2], 255].repeat(4);
            let mut out = Vec::new();
            rgba_to_yuv420p(&rgba, 2, 2, 8, &mut out).unwrap();
            let e = exact(rgb[0] as f64, rgb[1] as f64, rgb[2] as f64);
            for (got, want) in [out[0], out[4], out[5]].iter().zip(e) {
                assert!(
                    (*got as f64 - want).abs() <= 0.51,
                    "{rgb:?}: got {got}, exact {want}"
                );
            }
        }
    }

    #[test]
    fn chroma_is_the_mean_of_each_block_and_padding_is_skipped() {
        // 4x2 frame, row stride with 8 bytes of padding filled with junk.
        let (w, h, stride) = (4u32, 2u32, 24usize);
        let colours = [
            [10u8, 200, 30],
            [250, 0, 90],
            [0, 0, 0],
            [0, 0, 0],
            [60, 60, 220],
            [5, 100, 7],
            [255, 255, 255],
            [255, 255, 255],
        ];
        let mut rgba = vec![0xAB; stride * h as usize];
        for (i, c) in colours.iter().enumerate() {
            let (x, y) = (i % 4, i / 4);
            rgba[y * stride + x * 4..][..4].copy_from_slice(&[c[0], c[1], c[2], 255]);
        }
        let mut out = Vec::new();
        rgba_to_yuv420p(&rgba, w, h, stride, &mut out).unwrap();
        assert_eq!(out.len(), 12);
        for block in 0..2 {
            let members = [2 * block, 2 * block + 1, 4 + 2 * block, 5 + 2 * block];
            let mean = |k: usize| members.iter().map(|&i| colours[i][k] as f64).sum::<f64>() / 4.0;
            let e = exact(mean(0), mean(1), mean(2));
            let (u, v) = (out[8 + block] as f64, out[10 + block] as f64);
            assert!(
                (u - e[1]).abs() <= 0.51,
                "Cb of block {block}: {u} vs {}",
                e[1]
            );
            assert!(
                (v - e[2]).abs() <= 0.51,
                "Cr of block {block}: {v} vs {}",
                e[2]
            );
        }
    }

    #[test]
    fn odd_sizes_and_short_buffers_are_refused() {
        let mut out = Vec::new();
        let err = rgba_to_yuv420p(&[0; 12], 3, 1, 12, &mut out).unwrap_err();
        assert!(err.to_string().contains("even"), "{err}");
        let err = rgba_to_yuv420p(&[0; 15], 2, 2, 8, &mut out).unwrap_err();
        assert!(err.to_string().contains("cannot hold"), "{err}");
    }
}
