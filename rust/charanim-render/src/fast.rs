//! The fast CPU backend: the reference rasteriser's coverage ([`crate::cpu`], the same spans
//! pixel for pixel) shaded in fixed point, for machines without a GPU.
//!
//! Where [`crate::cpu`] writes the conventions out plainly in floating point, this one is
//! built for speed and agrees with it within 1/255 per channel (tested): texture
//! coordinates step along a span in 32.32 fixed point, bilinear weights have 12 bits (GPUs
//! have 8), and on x86-64 one pixel's four channels are filtered side by side in SSE2
//! (two multiply-adds of interleaved texel pairs) and blended "over" the frame with one
//! rounding, as the reference does; elsewhere the same integer arithmetic runs channel by
//! channel. Opaque samples replace the frame's pixel without a blend (transparent ones
//! leave it as it is, exactly, so they take no test of their own). A frame is drawn in
//! bands of rows, one thread each, that convert their own rows to yuv420p too. Between
//! frames only the block the last frame drew is put back from the background, and for
//! yuv420p only the block this frame covers is converted (the background's planes are
//! made once), so a frame costs about what its layers cover.

use std::ops::Range;

use crate::cpu::{for_each_span, Span};
use crate::yuv::{check_yuv420p_size, rgba_to_yuv420p, split_rows, PlaneRows, Rect};
use crate::{
    check_frame, check_setup, covered_block, draw_order, premultiplied_background,
    unpremultiply_in_place, Background, CoreError, Frame, Image, Result,
};

/// Bits of the bilinear weights.
const WEIGHT_BITS: u32 = 12;
const ONE: u32 = 1 << WEIGHT_BITS;
/// Fractional bits of texture coordinates along a span.
const UV_BITS: u32 = 32;
/// A fully opaque sample, 255 with [`WEIGHT_BITS`] fractional bits.
const OPAQUE: u32 = 255 << WEIGHT_BITS;

/// A premultiplied texture, one `u32` a texel (RGBA bytes in memory order).
struct Texture {
    width: i64,
    height: i64,
    texels: Vec<u32>,
}

/// The fast CPU backend: premultiplied textures and background made once, one frame
/// buffer kept between frames and put back only where the last frame drew.
pub struct FastRenderer {
    width: u32,
    height: u32,
    textures: Vec<Texture>,
    /// The premultiplied background every frame starts from.
    base: Vec<u32>,
    /// Whether every pixel of `base` is opaque (then frames are too: nothing to divide).
    opaque: bool,
    /// The premultiplied frame being drawn.
    frame: Vec<u32>,
    /// The block of `frame` that may differ from `base`.
    dirty: Option<Rect>,
    /// yuv420p planes of `base` and of the last frame, once asked for.
    planes: Option<(Vec<u8>, Vec<u8>)>,
    /// The block of the last frame's planes that may differ from the background's.
    planes_dirty: Option<Rect>,
    /// Most threads a frame is drawn with (bands of rows).
    threads: usize,
}

/// Most bands a frame is cut into.
pub const MAX_THREADS: usize = 4;
/// Covered pixels per band: a smaller block is drawn with fewer threads. Bands buy wall
/// time, not CPU: starting and joining a thread costs some 0.1 ms of CPU (kernel time,
/// measured on ad_char1's frames), what drawing ~20k pixels does, and two bands of a
/// 508x602 frame took ~10 % more CPU than one thread for 0.65x its wall time.
const BAND_PIXELS: usize = 32 * 1024;

fn pack(rgba: &[u8]) -> Vec<u32> {
    rgba.chunks_exact(4)
        .map(|p| u32::from_le_bytes([p[0], p[1], p[2], p[3]]))
        .collect()
}

fn unpack(px: &[u32]) -> Vec<u8> {
    if cfg!(target_endian = "little") {
        bytemuck::cast_slice(px).to_vec()
    } else {
        px.iter().flat_map(|p| p.to_le_bytes()).collect()
    }
}

impl FastRenderer {
    /// A fast CPU renderer of `width x height` frames; see [`crate::Renderer::new`].
    pub fn new(
        width: u32,
        height: u32,
        textures: Vec<Image>,
        background: Background,
    ) -> Result<Self> {
        check_setup(width, height, &textures, &background)?;
        let base = pack(&premultiplied_background(width, height, &background));
        let opaque = base.iter().all(|p| p >> 24 == 255);
        let textures = textures
            .iter()
            .map(|t| Texture {
                width: t.width as i64,
                height: t.height as i64,
                texels: pack(&t.premultiplied()),
            })
            .collect();
        Ok(Self {
            width,
            height,
            textures,
            frame: base.clone(),
            base,
            opaque,
            dirty: None,
            planes: None,
            planes_dirty: None,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get().min(MAX_THREADS)),
        })
    }

    /// Output width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Output height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Draw frames with at most `threads` threads (at least 1; the default is the machine's
    /// cores, at most [`MAX_THREADS`]). The pixels do not depend on it.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.clamp(1, MAX_THREADS);
    }

    /// Draw one frame; returns `height * width * 4` bytes of straight-alpha RGBA.
    pub fn render(&mut self, frame: &Frame<'_>) -> Result<Vec<u8>> {
        self.draw(frame, false)?;
        let mut out = unpack(&self.frame);
        if !self.opaque {
            unpremultiply_in_place(&mut out);
        }
        Ok(out)
    }

    /// Draw one frame and return it premultiplied, `height * width * 4` bytes of RGBA.
    pub fn render_premultiplied(&mut self, frame: &Frame<'_>) -> Result<Vec<u8>> {
        self.draw(frame, false)?;
        Ok(unpack(&self.frame))
    }

    /// Draw one frame and convert it to yuv420p (see [`crate::yuv`]) into `out`; only the
    /// block the layers cover is converted, the rest is the background's planes.
    pub fn render_yuv420p(&mut self, frame: &Frame<'_>, out: &mut Vec<u8>) -> Result<()> {
        check_yuv420p_size(self.width, self.height)?;
        if self.planes.is_none() {
            let (w, h) = (self.width, self.height);
            let mut base = Vec::new();
            rgba_to_yuv420p(&unpack(&self.base), w, h, w as usize * 4, &mut base)?;
            self.planes = Some((base.clone(), base));
            self.planes_dirty = None;
        }
        let covered = self.draw(frame, true)?;
        self.planes_dirty = covered;
        out.clear();
        out.extend_from_slice(self.planes.as_ref().map_or(&[][..], |p| &p.1));
        Ok(())
    }

    /// Draw one frame into `self.frame` (premultiplied), and with `yuv` into the planes too
    /// (`self.planes`, made by the caller); returns the even-aligned block that may differ
    /// from the background.
    ///
    /// A frame that covers enough pixels is drawn in bands of rows, one thread each (up to
    /// [`FastRenderer::threads`]): every band walks all triangles in draw order but shades
    /// only its own rows, so the pixels are the same as drawn by one thread; each band then
    /// converts its own rows to yuv420p while they are still in its core's cache.
    fn draw(&mut self, frame: &Frame<'_>, yuv: bool) -> Result<Option<Rect>> {
        check_frame(frame, self.textures.len())?;
        let (w, h) = (self.width as usize, self.height as usize);
        let last = self.dirty.take();
        // Even-aligned, so that it also serves as the yuv420p block.
        let covered = covered_block(frame, self.width, self.height);
        self.dirty = covered;
        let orders: Vec<Vec<u32>> = frame
            .layers
            .iter()
            .map(|l| draw_order(l.triangles.len(), l.depth))
            .collect();
        let cuts = band_cuts(covered, h, self.threads);
        let (textures, base) = (&self.textures, &self.base);
        let planes_last = self.planes_dirty;
        let (base_planes, mut plane_bands): (&[u8], Vec<Option<PlaneRows<'_>>>) =
            match (yuv, &mut self.planes) {
                (true, Some((base_planes, planes))) => {
                    let bands = split_rows(planes, self.width, self.height, &cuts)?;
                    (base_planes, bands.into_iter().map(Some).collect())
                }
                _ => (&[], (1..cuts.len()).map(|_| None).collect()),
            };
        let draw_band = |rows: Range<usize>, px: &mut [u32], planes: Option<PlaneRows<'_>>| {
            if let Some(last) = last {
                let (x0, x1) = (last.x0 as usize, last.x1 as usize);
                for row in rows.start.max(last.y0 as usize)..rows.end.min(last.y1 as usize) {
                    let at = (row - rows.start) * w;
                    px[at + x0..at + x1].copy_from_slice(&base[row * w + x0..row * w + x1]);
                }
            }
            if covered.is_some() {
                let band = rows.start as i64..rows.end as i64;
                for (layer, order) in frame.layers.iter().zip(&orders) {
                    let tex = &textures[layer.texture];
                    for &t in order {
                        let tri = layer.triangles[t as usize];
                        let p = tri.map(|i| layer.positions[i as usize]);
                        let uv = tri.map(|i| layer.uvs[i as usize]);
                        for_each_span(w as i64, band.clone(), p, uv, |s| {
                            shade_span(px, rows.start, w, tex, s);
                        });
                    }
                }
            }
            let Some(mut planes) = planes else {
                return Ok(());
            };
            if let Some(block) = planes_last.and_then(|b| planes.clip(b)) {
                planes.copy_from(base_planes, block)?;
            }
            if let Some(block) = covered.and_then(|b| planes.clip(b)) {
                #[cfg(target_endian = "little")]
                let rgba: &[u8] = bytemuck::cast_slice(px);
                #[cfg(not(target_endian = "little"))]
                let rgba = &unpack(px);
                // The block's pixels start at its top-left corner, in rows of the band.
                let first = ((block.y0 as usize - rows.start) * w + block.x0 as usize) * 4;
                planes.convert(&rgba[first..], w * 4, block)?;
            }
            Ok(())
        };
        let mut bands = Vec::with_capacity(cuts.len() - 1);
        let mut rest = self.frame.as_mut_slice();
        for (pair, planes) in cuts.windows(2).zip(plane_bands.drain(..)) {
            let (band, tail) = rest.split_at_mut((pair[1] - pair[0]) * w);
            bands.push((pair[0]..pair[1], band, planes));
            rest = tail;
        }
        let (rows, px, planes) = bands.remove(0);
        std::thread::scope(|scope| {
            let others: Vec<_> = bands
                .into_iter()
                .map(|(rows, px, planes)| scope.spawn(|| draw_band(rows, px, planes)))
                .collect();
            draw_band(rows, px, planes)?;
            others.into_iter().try_for_each(|t| {
                t.join().unwrap_or_else(|_| {
                    Err(CoreError::Numerical("a drawing thread panicked".into()))
                })
            })
        })?;
        Ok(covered)
    }
}

/// The rows at which a frame is cut into bands, `[0, ..., height]`: the `covered` block's
/// rows in up to `threads` equal parts of about [`BAND_PIXELS`] pixels or more (at even
/// rows), the rows above and below going to the first and last band.
fn band_cuts(covered: Option<Rect>, height: usize, threads: usize) -> Vec<usize> {
    let mut cuts = vec![0];
    if let Some(b) = covered {
        let area = b.width() as usize * b.height() as usize;
        let n = threads.min(area.div_ceil(BAND_PIXELS)).max(1);
        let (y0, rows) = (b.y0 as usize, b.height() as usize);
        let inner = |&c: &usize| c > y0 && c < (y0 + rows).min(height);
        cuts.extend((1..n).map(|k| (y0 + k * rows / n) & !1).filter(inner));
        cuts.dedup();
    }
    cuts.push(height);
    cuts
}

/// The four channels of a texel or pixel, `[r, g, b, a]`.
#[inline(always)]
fn channels(p: u32) -> [u32; 4] {
    [p & 0xff, (p >> 8) & 0xff, (p >> 16) & 0xff, p >> 24]
}

/// One bilinear sample of the premultiplied texels `a b / c d` with 12-bit weights `fx, fy`,
/// composited over `dst`: the plain integer version, for targets without SSE2 (and the
/// oracle of the SSE2 one).
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse2"), allow(dead_code))]
#[inline(always)]
fn shade_scalar(dst: u32, [a, b, c, d]: [u32; 4], fx: u32, fy: u32) -> u32 {
    let (ca, cb, cc, cd) = (channels(a), channels(b), channels(c), channels(d));
    let mut src = [0u32; 4];
    for k in 0..4 {
        let top = ca[k] * (ONE - fx) + cb[k] * fx;
        let bottom = cc[k] * (ONE - fx) + cd[k] * fx;
        // <= 255 * 2^24 < 2^32; back to 12 fractional bits, rounded.
        src[k] = (top * (ONE - fy) + bottom * fy + (1 << (WEIGHT_BITS - 1))) >> WEIGHT_BITS;
    }
    // out = src + dst (1 - alpha / 255), in units of 1 / (255 * 2^12), rounded once; for an
    // opaque sample dst drops out.
    let keep = OPAQUE - src[3].min(OPAQUE);
    let old = channels(dst);
    let mut out = 0;
    for k in 0..4 {
        let num = src[k] * 255 + old[k] * keep + OPAQUE / 2;
        out |= (num / OPAQUE).min(255) << (8 * k);
    }
    out
}

/// The same as [`shade_scalar`] in SSE2 (every x86-64 has it), the four channels side by
/// side: the horizontal weights with one multiply-add of interleaved texel pairs, the
/// vertical ones with another (the rows kept to 7 fractional bits in between), the "over"
/// blend in `f32`, rounded half up as the reference rounds.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[inline(always)]
fn shade_sse2(dst: u32, t: [u32; 4], fx: u32, fy: u32) -> u32 {
    use safe_arch::*;
    let z = zeroed_m128i();
    let lane = |x: u32| set_i32_m128i_s(x as i32);
    // [a.r, b.r, a.g, b.g, a.b, b.b, a.a, b.a] as i16, and the same for c, d.
    let pair = |x: u32, y: u32| unpack_low_i8_m128i(unpack_low_i8_m128i(lane(x), lane(y)), z);
    let weights = |w: u32| set_splat_i32_m128i(((w << 16) | (ONE - w)) as i32);
    let wx = weights(fx);
    // Rows: <= 255 * 2^12, cut to 7 fractional bits to fit i16 (<= 32640).
    let top = shr_imm_i32_m128i::<5>(mul_i16_horizontal_add_m128i(pair(t[0], t[1]), wx));
    let bottom = shr_imm_i32_m128i::<5>(mul_i16_horizontal_add_m128i(pair(t[2], t[3]), wx));
    let rows = unpack_low_i16_m128i(
        pack_i32_to_i16_m128i(top, z),
        pack_i32_to_i16_m128i(bottom, z),
    );
    // The sample, channels in [0, 255] * 2^19.
    let sample = mul_i16_horizontal_add_m128i(rows, weights(fy));
    let to_u8 = |x: m128i| {
        let x = pack_i32_to_i16_m128i(x, z);
        get_i32_from_m128i_s(pack_i16_to_u8_m128i(x, z)) as u32
    };
    if get_i32_from_m128i_s(shuffle_ai_f32_all_m128i::<0xFF>(sample)) == 255 << 19 {
        // Opaque: the frame's pixel drops out; round half up.
        return to_u8(shr_imm_i32_m128i::<19>(add_i32_m128i(
            sample,
            set_splat_i32_m128i(1 << 18),
        )));
    }
    let src = mul_m128(
        convert_to_m128_from_i32_m128i(sample),
        set_splat_m128(1.0 / (1u32 << 19) as f32),
    );
    let alpha = shuffle_abi_f32_all_m128::<0xFF>(src, src);
    let keep = sub_m128(
        set_splat_m128(1.0),
        mul_m128(alpha, set_splat_m128(1.0 / 255.0)),
    );
    let old = unpack_low_i16_m128i(unpack_low_i8_m128i(lane(dst), z), z);
    let out = add_m128(
        add_m128(src, mul_m128(convert_to_m128_from_i32_m128i(old), keep)),
        set_splat_m128(0.5),
    );
    // Truncating x + 1/2 (x >= 0) rounds half up; the packs saturate to [0, 255].
    to_u8(truncate_m128_to_m128i(out))
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
use shade_sse2 as shade;

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
use shade_scalar as shade;

/// Shade one span: bilinear samples in fixed point composited "over" the frame;
/// `band` holds the frame's rows from `first_row` on.
#[inline]
fn shade_span(band: &mut [u32], first_row: usize, width: usize, tex: &Texture, s: Span) {
    let scale = (1u64 << UV_BITS) as f64;
    // The reference samples at f32 texture coordinates; the 32.32 steps (truncated, which
    // needs no libm call) stay within 2^-20 texel of them over any span a frame can hold.
    let mut u = ((s.u as f32) as f64 * scale) as i64;
    let mut v = ((s.v as f32) as f64 * scale) as i64;
    let (du, dv) = ((s.du * scale) as i64, (s.dv * scale) as i64);
    let (tw, th) = (tex.width, tex.height);
    let stride = tw as usize;
    let at = (s.row - first_row) * width;
    let row = &mut band[at + s.col0..at + s.col1];
    let n = row.len() as i64;
    // Where every sample's four texels lie inside the texture (u and v are affine along the
    // span, so checking both ends suffices), no clamping is needed.
    // (Saturating: a sliver's gradient can be huge; it then takes the clamped path.)
    let end = |a: i64, d: i64| a.saturating_add(d.saturating_mul(n - 1));
    let (u_end, v_end) = (end(u, du), end(v, dv));
    let inside = |a: i64, b: i64, size: i64| {
        let (lo, hi) = (a.min(b) >> UV_BITS, a.max(b) >> UV_BITS);
        lo >= 0 && hi + 1 < size
    };
    let weights = |u: i64, v: i64| {
        let w = |t: i64| ((t >> (UV_BITS - WEIGHT_BITS)) as u32) & (ONE - 1);
        (w(u), w(v))
    };
    if inside(u, u_end, tw) && inside(v, v_end, th) {
        for dst in row {
            let at = (v >> UV_BITS) as usize * stride + (u >> UV_BITS) as usize;
            let (fx, fy) = weights(u, v);
            u += du;
            v += dv;
            let q = &tex.texels[at..at + stride + 2];
            // No test for transparent texels: they blend to the frame's pixel unchanged, and
            // the branch, mispredicted where a span crosses a silhouette, cost more (7 %).
            *dst = shade(*dst, [q[0], q[1], q[stride], q[stride + 1]], fx, fy);
        }
    } else {
        for dst in row {
            let (iu, iv) = (u >> UV_BITS, v >> UV_BITS);
            let (fx, fy) = weights(u, v);
            // Wrapping: clamping keeps any coordinate's texels inside the texture.
            u = u.wrapping_add(du);
            v = v.wrapping_add(dv);
            let x0 = iu.clamp(0, tw - 1) as usize;
            let x1 = (iu + 1).clamp(0, tw - 1) as usize;
            let y0 = iv.clamp(0, th - 1) as usize * stride;
            let y1 = (iv + 1).clamp(0, th - 1) as usize * stride;
            let t = [
                tex.texels[y0 + x0],
                tex.texels[y0 + x1],
                tex.texels[y1 + x0],
                tex.texels[y1 + x1],
            ];
            *dst = shade(*dst, t, fx, fy);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The SSE2 kernel against the scalar one: random texels (premultiplied, so no
    /// channel above its alpha), weights and frame pixels, within one level.
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    #[test]
    fn sse2_shading_is_the_scalar_one_within_a_level() {
        let mut next = crate::xorshift(0x9e37_79b9_7f4a_7c15);
        let texel = |next: &mut dyn FnMut() -> u64| {
            let r = next();
            let a = match r % 4 {
                0 => 0,
                1 => 255,
                _ => (r >> 8) as u32 & 0xff,
            };
            let c = |k: u32| ((r >> (16 + 8 * k)) as u32 & 0xff).min(a);
            c(0) | c(1) << 8 | c(2) << 16 | a << 24
        };
        let mut worst = 0;
        for _ in 0..200_000 {
            let t = [
                texel(&mut next),
                texel(&mut next),
                texel(&mut next),
                texel(&mut next),
            ];
            let dst = texel(&mut next);
            let r = next();
            let (fx, fy) = ((r as u32) & (ONE - 1), ((r >> 32) as u32) & (ONE - 1));
            let (a, b) = (shade_sse2(dst, t, fx, fy), shade_scalar(dst, t, fx, fy));
            for k in 0..4 {
                let d = ((a >> (8 * k)) & 0xff).abs_diff((b >> (8 * k)) & 0xff);
                worst = worst.max(d);
            }
        }
        assert!(worst <= 1, "channels differ by {worst}");
    }

    #[test]
    fn bands_cut_the_covered_rows_evenly_at_even_rows() {
        let block = |x0, y0, x1, y1| Some(Rect { x0, y0, x1, y1 });
        // 400 x 300 = 120k pixels: four bands of 75 rows, cut at even rows.
        assert_eq!(
            band_cuts(block(0, 100, 400, 400), 480, 4),
            [0, 174, 250, 324, 480]
        );
        assert_eq!(band_cuts(block(0, 100, 400, 400), 480, 2), [0, 250, 480]);
        // 200 x 300 = 60k pixels: two bands.
        assert_eq!(band_cuts(block(0, 100, 200, 400), 480, 4), [0, 250, 480]);
        // Small blocks and one thread: one band; nothing covered: one band.
        assert_eq!(band_cuts(block(0, 0, 100, 100), 480, 4), [0, 480]);
        assert_eq!(band_cuts(block(0, 100, 400, 400), 480, 1), [0, 480]);
        assert_eq!(band_cuts(None, 480, 4), [0, 480]);
        // A block of two rows cannot be cut.
        assert_eq!(band_cuts(block(0, 10, 20000, 12), 480, 4), [0, 480]);
    }

    /// A transparent sample leaves the frame's pixel exactly as it is, in both kernels (the
    /// span loop has no test of its own for transparent texels).
    #[test]
    fn transparent_texels_leave_the_frame_as_it_is() {
        let mut next = crate::xorshift(0x51_7cc1_b727_220a);
        for _ in 0..100_000 {
            let dst = next() as u32;
            let r = next();
            let (fx, fy) = ((r as u32) & (ONE - 1), ((r >> 32) as u32) & (ONE - 1));
            assert_eq!(shade_scalar(dst, [0; 4], fx, fy), dst);
            #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
            assert_eq!(shade_sse2(dst, [0; 4], fx, fy), dst);
        }
    }
}
