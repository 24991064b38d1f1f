//! The CPU reference rasteriser: the renderer's conventions (see the crate docs) written
//! out plainly, used when no wgpu adapter can be had and as the oracle the GPU backend is
//! tested against.
//!
//! Per triangle: snap the vertices to 1/256 pixel, orient the triangle, then walk the rows
//! of its bounding box. On each row the span of covered pixel centres is the intersection of
//! the three edges' half-lines, found exactly with integer arithmetic (the edge functions are
//! affine in the column), so no pixel outside the triangle is visited and the top-left rule is
//! exact. Texture coordinates are affine planes evaluated incrementally along the span.

use std::ops::Range;

use crate::yuv::{check_yuv420p_size, rgba_to_yuv420p};
use crate::{
    check_frame, check_setup, draw_order, premultiplied_background, unpremultiply_in_place,
    Background, Frame, Image, Result, SUBPIXEL,
};

/// A texture with premultiplied alpha, kept as floats-to-be: bytes, row-major RGBA.
struct Texture {
    width: i64,
    height: i64,
    rgba: Vec<u8>,
}

/// The CPU backend: premultiplied textures and background made once, one frame buffer
/// reused across frames.
pub struct CpuRenderer {
    width: u32,
    height: u32,
    textures: Vec<Texture>,
    /// The premultiplied background every frame starts from.
    base: Vec<u8>,
    /// The premultiplied frame being drawn.
    frame: Vec<u8>,
}

impl CpuRenderer {
    /// A CPU renderer of `width x height` frames; see [`crate::Renderer::new`].
    pub fn new(
        width: u32,
        height: u32,
        textures: Vec<Image>,
        background: Background,
    ) -> Result<Self> {
        check_setup(width, height, &textures, &background)?;
        let base = premultiplied_background(width, height, &background);
        let textures = textures
            .iter()
            .map(|t| Texture {
                width: t.width as i64,
                height: t.height as i64,
                rgba: t.premultiplied(),
            })
            .collect();
        Ok(Self {
            width,
            height,
            textures,
            frame: base.clone(),
            base,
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

    /// Draw one frame; returns `height * width * 4` bytes of straight-alpha RGBA.
    pub fn render(&mut self, frame: &Frame<'_>) -> Result<Vec<u8>> {
        let mut out = self.render_premultiplied(frame)?.to_vec();
        unpremultiply_in_place(&mut out);
        Ok(out)
    }

    /// Draw one frame and convert it to yuv420p (see [`crate::yuv`]) into `out`.
    pub fn render_yuv420p(&mut self, frame: &Frame<'_>, out: &mut Vec<u8>) -> Result<()> {
        check_yuv420p_size(self.width, self.height)?;
        let (w, h) = (self.width, self.height);
        let rgba = self.render_premultiplied(frame)?;
        rgba_to_yuv420p(rgba, w, h, w as usize * 4, out)
    }

    /// Draw one frame and return the premultiplied frame buffer itself.
    pub fn render_premultiplied(&mut self, frame: &Frame<'_>) -> Result<&[u8]> {
        check_frame(frame, self.textures.len())?;
        self.frame.copy_from_slice(&self.base);
        let target = Target {
            width: self.width as i64,
            height: self.height as i64,
            rgba: &mut self.frame,
        };
        let mut target = target;
        for layer in &frame.layers {
            let tex = &self.textures[layer.texture];
            for t in draw_order(layer.triangles.len(), layer.depth) {
                let tri = layer.triangles[t as usize];
                let p = tri.map(|i| layer.positions[i as usize]);
                let uv = tri.map(|i| layer.uvs[i as usize]);
                draw_triangle(&mut target, tex, p, uv);
            }
        }
        Ok(&self.frame)
    }
}

/// The premultiplied frame being drawn into.
struct Target<'a> {
    width: i64,
    height: i64,
    rgba: &'a mut [u8],
}

/// A vertex in fixed point: pixel centres at multiples of [`SUBPIXEL`].
#[derive(Clone, Copy)]
struct Fixed {
    x: i64,
    y: i64,
}

fn snap(p: [f32; 2]) -> Fixed {
    // Round to nearest, ties to even, like the rasterisers' float-to-fixed conversion.
    let s = SUBPIXEL as f64;
    Fixed {
        x: (p[0] as f64 * s).round_ties_even() as i64,
        y: (p[1] as f64 * s).round_ties_even() as i64,
    }
}

/// One edge `a -> b` of a triangle oriented so that its inside is where `E >= 0`:
/// `E(p) = (b.x - a.x) (p.y - a.y) - (b.y - a.y) (p.x - a.x)`.
struct Edge {
    /// E at the first column of the current row.
    row: i64,
    /// Change of E per column (one pixel, `SUBPIXEL` units).
    step_x: i64,
    /// Change of E per row.
    step_y: i64,
    /// 0 for a top or left edge (a centre on it is inside), -1 otherwise.
    bias: i64,
}

impl Edge {
    fn new(a: Fixed, b: Fixed, x0: i64, y0: i64) -> Self {
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        // With y down and E >= 0 inside, a top edge runs in +x with dy == 0 and a left
        // edge runs upwards (dy < 0).
        let top_left = (dy == 0 && dx > 0) || dy < 0;
        Self {
            row: dx * (y0 - a.y) - dy * (x0 - a.x),
            step_x: -dy * SUBPIXEL,
            step_y: dx * SUBPIXEL,
            bias: if top_left { 0 } else { -1 },
        }
    }

    /// Narrow the column span `[lo, hi]` (offsets from the row's first column) to where
    /// `row + i * step_x + bias >= 0`.
    ///
    /// The bound `-e / s` is estimated in floating point, clamped to the span and then
    /// corrected by testing the edge function at the neighbouring columns, so the result is
    /// exact (the estimate is off by far less than a column within the span) without the
    /// two integer divisions a row per edge that the plain formula costs.
    fn clip(&self, lo: &mut i64, hi: &mut i64) {
        let e = self.row + self.bias;
        let s = self.step_x;
        let inside = |i: i64| e + i * s >= 0;
        if *lo > *hi {
            return;
        }
        if s > 0 {
            // The first i with e + i s >= 0.
            let mut i = ((-e) as f64 / s as f64) as i64;
            i = i.clamp(*lo, *hi + 1);
            while i <= *hi && !inside(i) {
                i += 1;
            }
            while i > *lo && inside(i - 1) {
                i -= 1;
            }
            *lo = i;
        } else if s < 0 {
            // The last i with e + i s >= 0.
            let mut i = (e as f64 / (-s) as f64) as i64;
            i = i.clamp(*lo - 1, *hi);
            while i >= *lo && !inside(i) {
                i -= 1;
            }
            while i < *hi && inside(i + 1) {
                i += 1;
            }
            *hi = i;
        } else if e < 0 {
            *hi = *lo - 1;
        }
    }
}

/// An affine function of the pixel position: `value = at_origin + dx * x + dy * y`.
#[derive(Clone, Copy)]
struct Plane {
    at_origin: f64,
    dx: f64,
    dy: f64,
}

impl Plane {
    fn new(p: &[[f64; 2]; 3], f: [f64; 3], det: f64) -> Self {
        let (x0, y0) = (p[0][0], p[0][1]);
        let (e1x, e1y) = (p[1][0] - x0, p[1][1] - y0);
        let (e2x, e2y) = (p[2][0] - x0, p[2][1] - y0);
        let (f1, f2) = (f[1] - f[0], f[2] - f[0]);
        let dx = (f1 * e2y - f2 * e1y) / det;
        let dy = (f2 * e1x - f1 * e2x) / det;
        Self {
            at_origin: f[0] - dx * x0 - dy * y0,
            dx,
            dy,
        }
    }

    fn at(&self, x: f64, y: f64) -> f64 {
        self.at_origin + self.dx * x + self.dy * y
    }
}

fn draw_triangle(target: &mut Target<'_>, tex: &Texture, p: [[f32; 2]; 3], uv: [[f32; 2]; 3]) {
    let width = target.width as usize;
    for_each_span(target.width, 0..target.height, p, uv, |s| {
        let (mut u, mut w) = (s.u, s.v);
        let start = (s.row * width + s.col0) * 4;
        let end = (s.row * width + s.col1) * 4;
        for dst in target.rgba[start..end].chunks_exact_mut(4) {
            let src = sample_bilinear(tex, u as f32, w as f32);
            blend_over(dst, src);
            u += s.du;
            w += s.dv;
        }
    });
}

/// One row's run of covered pixel centres, `[col0, col1)`, with the texture coordinates at
/// its first pixel and their change per column.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Span {
    /// The row.
    pub row: usize,
    /// The first covered column.
    pub col0: usize,
    /// One past the last covered column (> `col0`).
    pub col1: usize,
    /// u at the first pixel's centre, texture pixels.
    pub u: f64,
    /// v at the first pixel's centre.
    pub v: f64,
    /// Change of u per column.
    pub du: f64,
    /// Change of v per column.
    pub dv: f64,
}

/// The covered spans of one triangle in a frame `width` pixels wide, on the frame's `rows`
/// (all of them, or a band), top row first, with the conventions of the crate docs
/// (1/256-pixel snapping, pixel centres, top-left rule, uv interpolated over the unsnapped
/// vertices). Degenerate and off-frame triangles have none. The spans on any row are the
/// same whichever band it is drawn in (the edge functions are exact integers).
pub(crate) fn for_each_span(
    width: i64,
    rows: Range<i64>,
    p: [[f32; 2]; 3],
    uv: [[f32; 2]; 3],
    mut f: impl FnMut(Span),
) {
    let mut v = p.map(snap);
    let (mut p, mut uv) = (p, uv);
    let area = (v[1].x - v[0].x) * (v[2].y - v[0].y) - (v[1].y - v[0].y) * (v[2].x - v[0].x);
    if area == 0 {
        return;
    }
    if area < 0 {
        v.swap(1, 2);
        p.swap(1, 2);
        uv.swap(1, 2);
    }

    // Bounding box in pixels whose centres can be inside, clipped to the frame.
    let min_x = v.iter().map(|q| q.x).min().unwrap_or(0);
    let max_x = v.iter().map(|q| q.x).max().unwrap_or(0);
    let min_y = v.iter().map(|q| q.y).min().unwrap_or(0);
    let max_y = v.iter().map(|q| q.y).max().unwrap_or(0);
    let col0 = (min_x + SUBPIXEL - 1).div_euclid(SUBPIXEL).max(0);
    let col1 = max_x.div_euclid(SUBPIXEL).min(width - 1);
    let row0 = (min_y + SUBPIXEL - 1).div_euclid(SUBPIXEL).max(rows.start);
    let row1 = max_y.div_euclid(SUBPIXEL).min(rows.end - 1);
    if col0 > col1 || row0 > row1 {
        return;
    }

    // The three edges, each opposite one vertex, evaluated at the box's top-left centre.
    let (x0, y0) = (col0 * SUBPIXEL, row0 * SUBPIXEL);
    let mut edges = [
        Edge::new(v[1], v[2], x0, y0),
        Edge::new(v[2], v[0], x0, y0),
        Edge::new(v[0], v[1], x0, y0),
    ];

    // uv planes in pixels. Like GPUs, interpolate over the unsnapped vertices (snapping moves
    // a vertex by up to 1/512 pixel, which matters where a texture is minified); a triangle
    // that is degenerate before snapping but not after uses the snapped ones.
    let mut pf = p.map(|q| [q[0] as f64, q[1] as f64]);
    let mut det = (pf[1][0] - pf[0][0]) * (pf[2][1] - pf[0][1])
        - (pf[1][1] - pf[0][1]) * (pf[2][0] - pf[0][0]);
    if det.abs() < 1e-9 * (1.0 + pf.iter().flatten().map(|c| c.abs()).fold(0.0, f64::max)) {
        let s = SUBPIXEL as f64;
        pf = v.map(|q| [q.x as f64 / s, q.y as f64 / s]);
        det = area.abs() as f64 / (s * s);
    }
    let pu = Plane::new(&pf, uv.map(|t| t[0] as f64), det);
    let pv = Plane::new(&pf, uv.map(|t| t[1] as f64), det);

    for row in row0..=row1 {
        let (mut lo, mut hi) = (0, col1 - col0);
        for e in &edges {
            e.clip(&mut lo, &mut hi);
        }
        if lo <= hi {
            let (c_lo, c_hi) = (col0 + lo, col0 + hi);
            let y = row as f64;
            f(Span {
                row: row as usize,
                col0: c_lo as usize,
                col1: c_hi as usize + 1,
                u: pu.at(c_lo as f64, y),
                v: pv.at(c_lo as f64, y),
                du: pu.dx,
                dv: pv.dx,
            });
        }
        for e in &mut edges {
            e.row += e.step_y;
        }
    }
}

/// Bilinear sample of a premultiplied texture at texel coordinates `(u, v)` (texel centres
/// at integers), clamp-to-edge; channels in `[0, 255]`.
#[inline]
fn sample_bilinear(tex: &Texture, u: f32, v: f32) -> [f32; 4] {
    let (fu, fv) = (u.floor(), v.floor());
    let (tx, ty) = (u - fu, v - fv);
    let (iu, iv) = (fu as i64, fv as i64);
    let x0 = iu.clamp(0, tex.width - 1) as usize;
    let x1 = (iu + 1).clamp(0, tex.width - 1) as usize;
    let y0 = iv.clamp(0, tex.height - 1) as usize;
    let y1 = (iv + 1).clamp(0, tex.height - 1) as usize;
    let w = tex.width as usize;
    let px = |x: usize, y: usize| {
        let i = (y * w + x) * 4;
        &tex.rgba[i..i + 4]
    };
    let (a, b, c, d) = (px(x0, y0), px(x1, y0), px(x0, y1), px(x1, y1));
    let mut out = [0.0f32; 4];
    for k in 0..4 {
        let top = a[k] as f32 + (b[k] as f32 - a[k] as f32) * tx;
        let bottom = c[k] as f32 + (d[k] as f32 - c[k] as f32) * tx;
        out[k] = top + (bottom - top) * ty;
    }
    out
}

/// Premultiplied "over" of `src` (channels in `[0, 255]`) onto the 8-bit `dst`, rounded.
#[inline]
fn blend_over(dst: &mut [u8], src: [f32; 4]) {
    let keep = 1.0 - src[3] / 255.0;
    for k in 0..4 {
        let out = src[k] + dst[k] as f32 * keep;
        dst[k] = (out + 0.5).clamp(0.0, 255.0) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The division formula the estimate-and-correct clip replaces.
    fn clip_by_division(e: &Edge, lo: i64, hi: i64) -> (i64, i64) {
        let (v, s) = (e.row + e.bias, e.step_x);
        if s > 0 {
            (
                lo.max((-v).div_euclid(s) + i64::from((-v).rem_euclid(s) != 0)),
                hi,
            )
        } else if s < 0 {
            (lo, hi.min(v.div_euclid(-s)))
        } else if v < 0 {
            (lo, lo - 1)
        } else {
            (lo, hi)
        }
    }

    #[test]
    fn edge_clip_matches_the_division_formula() {
        // Random edges from tiny to the largest coordinates, bounds on either side of the
        // span and exactly on it.
        let mut next = crate::xorshift(0x2545_f491_4f6c_dd1d);
        for k in 0..400_000u32 {
            let scale = 1i64 << (next() % 38);
            let s = (next() % (2 * scale as u64 + 1)) as i64 - scale;
            let (lo, hi) = ((next() % 40) as i64, (next() % 3000) as i64);
            let row = match k % 3 {
                // The bound exactly on a column.
                0 => -s * ((next() % 4000) as i64 - 500),
                1 => (next() >> 4) as i64 - (1i64 << 59),
                _ => (next() % (1 << 20)) as i64 * s.signum() - (1 << 19) * s.signum(),
            };
            let e = Edge {
                row,
                step_x: s,
                step_y: 0,
                bias: -((k % 2) as i64),
            };
            let (mut a, mut b) = (lo, hi);
            e.clip(&mut a, &mut b);
            let (c, d) = clip_by_division(&e, lo, hi);
            // Empty spans may come out with different bounds; non-empty ones must agree.
            assert_eq!(a > b, c > d, "{row} {s} [{lo}, {hi}]");
            if c <= d {
                assert_eq!((a, b), (c, d), "{row} {s} [{lo}, {hi}]");
            }
        }
    }

    #[test]
    fn edge_clip_is_exact() {
        // E(i) = 5 - 2 i >= 0  ->  i <= 2
        let e = Edge {
            row: 5,
            step_x: -2,
            step_y: 0,
            bias: 0,
        };
        let (mut lo, mut hi) = (0, 10);
        e.clip(&mut lo, &mut hi);
        assert_eq!((lo, hi), (0, 2));
        // E(i) = -5 + 2 i > 0 (bias -1)  ->  i >= 3
        let e = Edge {
            row: -5,
            step_x: 2,
            step_y: 0,
            bias: -1,
        };
        let (mut lo, mut hi) = (0, 10);
        e.clip(&mut lo, &mut hi);
        assert_eq!((lo, hi), (3, 10));
        // E(i) = -4 + 2 i > 0  ->  i >= 3 (i = 2 lies on the edge, not top-left)
        let e = Edge {
            row: -4,
            step_x: 2,
            step_y: 0,
            bias: -1,
        };
        let (mut lo, mut hi) = (0, 10);
        e.clip(&mut lo, &mut hi);
        assert_eq!((lo, hi), (3, 10));
    }
}
