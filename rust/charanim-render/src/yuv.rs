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
    out.clear();
    out.resize(yuv420p_len(width, height), 0);
    let whole = Rect::whole(width, height);
    convert_block(rgba, stride, out, width, height, whole)
}

/// A block of a frame, `[x0, x1) x [y0, y1)` pixels, on even coordinates (so that it
/// covers whole 2x2 chroma blocks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// One past the last column.
    pub x1: u32,
    /// One past the last row.
    pub y1: u32,
}

impl Rect {
    /// The whole `width x height` frame.
    pub fn whole(width: u32, height: u32) -> Self {
        Self {
            x0: 0,
            y0: 0,
            x1: width,
            y1: height,
        }
    }

    /// The even-aligned block of a `width x height` frame (both even) that holds every
    /// pixel whose centre lies within one pixel of `[min, max]`, or `None` if that misses
    /// the frame.
    pub fn around(min: [f32; 2], max: [f32; 2], width: u32, height: u32) -> Option<Self> {
        let lo = |v: f32| ((v.floor() as i64 - 1).max(0) as u32) & !1;
        let hi = |v: f32, n: u32| (((v.ceil() as i64 + 2).clamp(0, n as i64) as u32) + 1) & !1;
        let r = Self {
            x0: lo(min[0]),
            y0: lo(min[1]),
            x1: hi(max[0], width).min(width),
            y1: hi(max[1], height).min(height),
        };
        (r.x0 < r.x1 && r.y0 < r.y1).then_some(r)
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.y1 - self.y0
    }
}

fn check_block(planes: &[u8], width: u32, height: u32, block: Rect) -> Result<()> {
    check_yuv420p_size(width, height)?;
    let even = [block.x0, block.y0, block.x1, block.y1]
        .iter()
        .all(|v| v.is_multiple_of(2));
    if !even
        || block.x1 > width
        || block.y1 > height
        || block.x0 >= block.x1
        || block.y0 >= block.y1
    {
        return Err(CoreError::InvalidInput(format!(
            "{block:?} is not an even-aligned block of a {width}x{height} frame"
        )));
    }
    if planes.len() != yuv420p_len(width, height) {
        return Err(CoreError::InvalidInput(format!(
            "{} bytes are not a {width}x{height} yuv420p frame",
            planes.len()
        )));
    }
    Ok(())
}

/// Convert `block.width() x block.height()` premultiplied RGBA8 pixels (rows of `stride`
/// bytes) into the `block` of `planes`, a whole `width x height` yuv420p frame; the rest of
/// `planes` is left as it is.
pub fn convert_block(
    rgba: &[u8],
    stride: usize,
    planes: &mut [u8],
    width: u32,
    height: u32,
    block: Rect,
) -> Result<()> {
    check_block(planes, width, height, block)?;
    let mut rows = split_rows(planes, width, height, &[0, height as usize])?;
    rows[0].convert(rgba, stride, block)
}

/// Rows `[first, first + n)` (`first` and `n` even) of a yuv420p frame's three planes,
/// borrowed apart from the other rows (see [`split_rows`]), so that bands of a frame can be
/// converted by different threads.
pub struct PlaneRows<'a> {
    first: usize,
    rows: usize,
    width: usize,
    height: usize,
    luma: &'a mut [u8],
    cb: &'a mut [u8],
    cr: &'a mut [u8],
}

/// Split a `width x height` yuv420p frame's `planes` into bands of rows at `cuts`
/// (`[0, ..., height]`, increasing, even).
pub fn split_rows<'a>(
    planes: &'a mut [u8],
    width: u32,
    height: u32,
    cuts: &[usize],
) -> Result<Vec<PlaneRows<'a>>> {
    check_yuv420p_size(width, height)?;
    let (w, h) = (width as usize, height as usize);
    let even = cuts.iter().all(|c| c % 2 == 0);
    let increasing = cuts.windows(2).all(|p| p[0] < p[1]);
    if planes.len() != yuv420p_len(width, height)
        || !even
        || !increasing
        || cuts.first() != Some(&0)
        || cuts.last() != Some(&h)
    {
        return Err(CoreError::InvalidInput(format!(
            "cannot cut a {width}x{height} yuv420p frame of {} bytes at rows {cuts:?}",
            planes.len()
        )));
    }
    let (mut luma, chroma) = planes.split_at_mut(w * h);
    let (mut cb, mut cr) = chroma.split_at_mut(w * h / 4);
    let mut bands = Vec::with_capacity(cuts.len() - 1);
    for pair in cuts.windows(2) {
        let rows = pair[1] - pair[0];
        let (l, rest_l) = luma.split_at_mut(rows * w);
        let (b, rest_b) = cb.split_at_mut(rows / 2 * (w / 2));
        let (r, rest_r) = cr.split_at_mut(rows / 2 * (w / 2));
        (luma, cb, cr) = (rest_l, rest_b, rest_r);
        bands.push(PlaneRows {
            first: pair[0],
            rows,
            width: w,
            height: h,
            luma: l,
            cb: b,
            cr: r,
        });
    }
    Ok(bands)
}

impl PlaneRows<'_> {
    /// The rows of `block` within this band, or `None`.
    pub fn clip(&self, block: Rect) -> Option<Rect> {
        let (y0, y1) = (
            (block.y0 as usize).max(self.first),
            (block.y1 as usize).min(self.first + self.rows),
        );
        (y0 < y1).then_some(Rect {
            y0: y0 as u32,
            y1: y1 as u32,
            ..block
        })
    }

    fn check(&self, block: Rect) -> Result<()> {
        let inside = block.y0 as usize >= self.first
            && block.y1 as usize <= self.first + self.rows
            && block.x1 as usize <= self.width;
        let even = [block.x0, block.y0, block.x1, block.y1]
            .iter()
            .all(|v| v.is_multiple_of(2));
        if !inside || !even || block.x0 >= block.x1 || block.y0 >= block.y1 {
            return Err(CoreError::InvalidInput(format!(
                "{block:?} is not an even-aligned block of rows {}..{} of a {}-pixel-wide frame",
                self.first,
                self.first + self.rows,
                self.width
            )));
        }
        Ok(())
    }

    /// Convert `block.width() x block.height()` premultiplied RGBA8 pixels (rows of
    /// `stride` bytes, from the block's top-left pixel) into `block`, which must lie in
    /// these rows.
    pub fn convert(&mut self, rgba: &[u8], stride: usize, block: Rect) -> Result<()> {
        self.check(block)?;
        let (bw, bh) = (block.width() as usize, block.height() as usize);
        if stride < bw * 4 || rgba.len() < stride * (bh - 1) + bw * 4 {
            return Err(CoreError::InvalidInput(format!(
                "{} bytes with a row stride of {stride} cannot hold {bw}x{bh} RGBA pixels",
                rgba.len()
            )));
        }
        let w = self.width;
        let (x0, y0) = (block.x0 as usize, block.y0 as usize - self.first);
        let cw = w / 2;
        let y_offset = (16 << SHIFT) + (1i32 << (SHIFT - 1));
        let c_offset = (128 << C_SHIFT) + (1 << (C_SHIFT - 1));
        for y in 0..bh {
            let src = &rgba[y * stride..][..bw * 4];
            let dst = &mut self.luma[(y0 + y) * w + x0..][..bw];
            luma_row(src, dst, y_offset);
        }
        for by in 0..bh / 2 {
            let top = &rgba[2 * by * stride..][..bw * 4];
            let bottom = &rgba[(2 * by + 1) * stride..][..bw * 4];
            let at = (y0 / 2 + by) * cw + x0 / 2;
            let cb_row = &mut self.cb[at..][..bw / 2];
            let cr_row = &mut self.cr[at..][..bw / 2];
            chroma_row(top, bottom, cb_row, cr_row, c_offset);
        }
        Ok(())
    }

    /// Copy `block` (in these rows) from `from`, a whole yuv420p frame of the same size.
    pub fn copy_from(&mut self, from: &[u8], block: Rect) -> Result<()> {
        self.check(block)?;
        let (w, h) = (self.width, self.height);
        if from.len() != w * h * 3 / 2 {
            return Err(CoreError::InvalidInput(format!(
                "{} bytes are not a {w}x{h} yuv420p frame",
                from.len()
            )));
        }
        let (x0, bw) = (block.x0 as usize, block.width() as usize);
        for y in block.y0 as usize..block.y1 as usize {
            let at = (y - self.first) * w + x0;
            self.luma[at..at + bw].copy_from_slice(&from[y * w + x0..][..bw]);
        }
        let cw = w / 2;
        for (plane, to) in [&mut *self.cb, &mut *self.cr].into_iter().enumerate() {
            let base = w * h + plane * (w * h / 4);
            for y in block.y0 as usize / 2..block.y1 as usize / 2 {
                let at = (y - self.first / 2) * cw + x0 / 2;
                to[at..at + bw / 2].copy_from_slice(&from[base + y * cw + x0 / 2..][..bw / 2]);
            }
        }
        Ok(())
    }
}

const C_SHIFT: u32 = SHIFT + 2;

/// One row of 2x2 blocks: `top` and `bottom` pixel rows (premultiplied RGBA), one `Cb, Cr`
/// pair per block from its channel sums.
#[inline]
fn chroma_scalar(top: &[u8], bottom: &[u8], cb: &mut [u8], cr: &mut [u8], offset: i32) {
    let blocks = top.chunks_exact(8).zip(bottom.chunks_exact(8));
    for ((t, b), (u, v)) in blocks.zip(cb.iter_mut().zip(cr.iter_mut())) {
        let sum = |k: usize| t[k] as i32 + t[k + 4] as i32 + b[k] as i32 + b[k + 4] as i32;
        let (sr, sg, sb) = (sum(0), sum(1), sum(2));
        *u = ((UR * sr + UG * sg + UB * sb + offset) >> C_SHIFT) as u8;
        *v = ((VR * sr + VG * sg + VB * sb + offset) >> C_SHIFT) as u8;
    }
}

/// [`chroma_scalar`] four blocks at a time in SSE2 with the same integer arithmetic: the
/// blocks' channel sums in `i16` lanes, one multiply-add each for `(r, g)` and `(b, a)`
/// against `(UR, UG)`, `(UB, 0)` (and the `V` weights), the pairs added across lanes.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
fn chroma_row(top: &[u8], bottom: &[u8], cb: &mut [u8], cr: &mut [u8], offset: i32) {
    use safe_arch::*;
    let z = zeroed_m128i();
    let pairs = |a: i32, b: i32| set_splat_i32_m128i((b << 16) | (a & 0xffff));
    let (u_rg, u_ba) = (pairs(UR, UG), pairs(UB, 0));
    let (v_rg, v_ba) = (pairs(VR, VG), pairs(VB, 0));
    let off = set_splat_i32_m128i(offset);
    // Two blocks (4 pixels of each row) -> [r, g, b, a] sums of each, as i16 lanes.
    let sums = |t: &[u8], b: &[u8]| {
        let t = load_unaligned_m128i(t.try_into().expect("16 bytes"));
        let b = load_unaligned_m128i(b.try_into().expect("16 bytes"));
        let lo = add_i16_m128i(unpack_low_i8_m128i(t, z), unpack_low_i8_m128i(b, z));
        let hi = add_i16_m128i(unpack_high_i8_m128i(t, z), unpack_high_i8_m128i(b, z));
        // lo = [p0, p1], hi = [p2, p3] (vertical sums): add the pixels of each block.
        add_i16_m128i(unpack_low_i64_m128i(lo, hi), unpack_high_i64_m128i(lo, hi))
    };
    // Four blocks' sums -> their four values, `(w_rg r + w_ba b ...) >> C_SHIFT`.
    let value = |s01: m128i, s23: m128i, rg: m128i, ba: m128i| {
        // [r g | b a] per block: (r, g) pairs and (b, a) pairs are alternate i32 lanes.
        let m01 = cast_to_m128_from_m128i(mul_i16_horizontal_add_m128i(s01, blend(rg, ba)));
        let m23 = cast_to_m128_from_m128i(mul_i16_horizontal_add_m128i(s23, blend(rg, ba)));
        let even = cast_to_m128i_from_m128(shuffle_abi_f32_all_m128::<0b10_00_10_00>(m01, m23));
        let odd = cast_to_m128i_from_m128(shuffle_abi_f32_all_m128::<0b11_01_11_01>(m01, m23));
        shr_imm_i32_m128i::<{ C_SHIFT as i32 }>(add_i32_m128i(add_i32_m128i(even, odd), off))
    };
    let n = cb.len().min(cr.len()) / 4 * 4;
    let groups = top.chunks_exact(32).zip(bottom.chunks_exact(32));
    let outs = cb[..n].chunks_exact_mut(4).zip(cr[..n].chunks_exact_mut(4));
    for ((t, b), (u, v)) in groups.zip(outs) {
        let (s01, s23) = (sums(&t[..16], &b[..16]), sums(&t[16..], &b[16..]));
        let uv = pack_i32_to_i16_m128i(value(s01, s23, u_rg, u_ba), value(s01, s23, v_rg, v_ba));
        let bytes = get_i64_from_m128i_s(pack_i16_to_u8_m128i(uv, uv)).to_le_bytes();
        u.copy_from_slice(&bytes[..4]);
        v.copy_from_slice(&bytes[4..]);
    }
    chroma_scalar(
        &top[n * 8..],
        &bottom[n * 8..],
        &mut cb[n..],
        &mut cr[n..],
        offset,
    );
}

/// `[rg, ba, rg, ba]` as i32 lanes: the weights of one block's `[r g | b a]` lanes, twice.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[inline(always)]
fn blend(rg: safe_arch::m128i, ba: safe_arch::m128i) -> safe_arch::m128i {
    use safe_arch::*;
    // Both are splats: interleave their low lanes.
    let x = unpack_low_i32_m128i(rg, ba);
    unpack_low_i64_m128i(x, x)
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
use chroma_scalar as chroma_row;

/// The luma of one row of premultiplied RGBA pixels: `Y = (YR r + YG g + YB b + offset) >> SHIFT`.
#[inline]
fn luma_scalar(src: &[u8], dst: &mut [u8], offset: i32) {
    for (d, p) in dst.iter_mut().zip(src.chunks_exact(4)) {
        let px = u32::from_le_bytes([p[0], p[1], p[2], p[3]]) as i32;
        let (r, g, b) = (px & 0xff, (px >> 8) & 0xff, (px >> 16) & 0xff);
        *d = ((YR * r + YG * g + YB * b + offset) >> SHIFT) as u8;
    }
}

/// [`luma_scalar`] eight pixels at a time in SSE2, with the same integer arithmetic (so the
/// same bytes): per pixel one multiply-add of `(r, b)` with `(YR, YB)` and one of `(g, a)`
/// with `(YG - 2^16, 0)` (`YG` does not fit an `i16`), plus `g << 16`.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
fn luma_row(src: &[u8], dst: &mut [u8], offset: i32) {
    use safe_arch::*;
    let mask = set_splat_i32_m128i(0x00ff_00ff);
    let rb_weights = set_splat_i32_m128i((YB << 16) | YR);
    // The low half is YG's 16 bits, read as i16: YG - 2^16.
    let ga_weights = set_splat_i32_m128i(YG & 0xffff);
    let g_high = set_splat_i32_m128i(0x00ff_0000);
    let off = set_splat_i32_m128i(offset);
    let four = |chunk: &[u8]| {
        let px = load_unaligned_m128i(chunk.try_into().expect("16 bytes"));
        let rb = mul_i16_horizontal_add_m128i(bitand_m128i(px, mask), rb_weights);
        let ga = bitand_m128i(shr_imm_u32_m128i::<8>(px), mask);
        let g = add_i32_m128i(
            mul_i16_horizontal_add_m128i(ga, ga_weights),
            bitand_m128i(shl_imm_u32_m128i::<8>(px), g_high),
        );
        shr_imm_i32_m128i::<{ SHIFT as i32 }>(add_i32_m128i(add_i32_m128i(rb, g), off))
    };
    let n = dst.len() / 8 * 8;
    for (d, s) in dst[..n].chunks_exact_mut(8).zip(src.chunks_exact(32)) {
        let y = pack_i32_to_i16_m128i(four(&s[..16]), four(&s[16..]));
        let bytes = get_i64_from_m128i_s(pack_i16_to_u8_m128i(y, y)).to_le_bytes();
        d.copy_from_slice(&bytes);
    }
    luma_scalar(&src[n * 4..], &mut dst[n..], offset);
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
use luma_scalar as luma_row;

/// Copy the `block` of one `width x height` yuv420p frame into another.
pub fn copy_block(from: &[u8], to: &mut [u8], width: u32, height: u32, block: Rect) -> Result<()> {
    check_block(from, width, height, block)?;
    check_block(to, width, height, block)?;
    let mut rows = split_rows(to, width, height, &[0, height as usize])?;
    rows[0].copy_from(from, block)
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
        let mut rng = crate::xorshift(0x2545_f491_4f6c_dd1d);
        let mut next = move || (rng() >> 24) as u8;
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
    fn luma_rows_are_the_scalar_formula_byte_for_byte() {
        // Every length up to a few SIMD widths (the tails), random pixels and the extremes.
        let mut rng = crate::xorshift(0x2545_f491_4f6c_dd1d);
        let mut next = move || rng() as u8;
        let offset = (16 << SHIFT) + (1i32 << (SHIFT - 1));
        for n in 0..40 {
            let mut src: Vec<u8> = (0..4 * n).map(|_| next()).collect();
            if n > 2 {
                src[..4].fill(255);
                src[4..8].fill(0);
            }
            let (mut a, mut b) = (vec![0u8; n], vec![1u8; n]);
            luma_row(&src, &mut a, offset);
            luma_scalar(&src, &mut b, offset);
            assert_eq!(a, b, "{n} pixels");
        }
    }

    #[test]
    fn chroma_rows_are_the_scalar_formula_byte_for_byte() {
        let mut rng = crate::xorshift(0x9e37_79b9_7f4a_7c15);
        let mut next = move || rng() as u8;
        let offset = (128 << C_SHIFT) + (1 << (C_SHIFT - 1));
        for blocks in 0..24 {
            let mut top: Vec<u8> = (0..8 * blocks).map(|_| next()).collect();
            let bottom: Vec<u8> = (0..8 * blocks).map(|_| next()).collect();
            if blocks > 1 {
                top[..8].fill(255);
                top[8..16].fill(0);
            }
            let (mut a, mut b) = (
                (vec![0u8; blocks], vec![0u8; blocks]),
                (vec![1u8; blocks], vec![1u8; blocks]),
            );
            chroma_row(&top, &bottom, &mut a.0, &mut a.1, offset);
            chroma_scalar(&top, &bottom, &mut b.0, &mut b.1, offset);
            assert_eq!(a, b, "{blocks} blocks");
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

    #[test]
    fn a_block_converts_like_the_whole_frame_and_copies_back() {
        let (w, h) = (10u32, 6u32);
        let rgba: Vec<u8> = (0..w * h * 4).map(|i| (i * 37 % 251) as u8).collect();
        let mut whole = Vec::new();
        rgba_to_yuv420p(&rgba, w, h, w as usize * 4, &mut whole).unwrap();
        let block = Rect {
            x0: 2,
            y0: 2,
            x1: 8,
            y1: 6,
        };
        // The block's pixels as their own rows, with a stride of 7 pixels.
        let stride = 28;
        let mut sub = vec![0u8; stride * 4];
        for y in 0..4 {
            let from = ((2 + y) * w as usize + 2) * 4;
            sub[y * stride..y * stride + 24].copy_from_slice(&rgba[from..from + 24]);
        }
        let mut planes = vec![9u8; yuv420p_len(w, h)];
        convert_block(&sub, stride, &mut planes, w, h, block).unwrap();
        let mut back = vec![9u8; yuv420p_len(w, h)];
        copy_block(&whole, &mut back, w, h, block).unwrap();
        assert_eq!(
            planes, back,
            "the block converted alone equals the whole frame's block"
        );
        assert!(planes.contains(&9), "outside the block nothing is written");
        let odd = Rect { x0: 1, ..block };
        assert!(convert_block(&sub, stride, &mut planes, w, h, odd).is_err());
        assert!(copy_block(&whole, &mut back[1..], w, h, block).is_err());
    }

    #[test]
    fn around_pads_aligns_and_clips() {
        let r = Rect::around([10.3, 5.0], [20.2, 7.9], 40, 30).unwrap();
        assert_eq!(
            r,
            Rect {
                x0: 8,
                y0: 4,
                x1: 24,
                y1: 10
            }
        );
        let r = Rect::around([-50.0, -3.0], [3.0, 100.0], 40, 30).unwrap();
        assert_eq!(
            r,
            Rect {
                x0: 0,
                y0: 0,
                x1: 6,
                y1: 30
            }
        );
        assert_eq!(Rect::around([45.0, 0.0], [60.0, 10.0], 40, 30), None);
        assert_eq!(Rect::around([-9.0, 0.0], [-4.0, 10.0], 40, 30), None);
    }
}
