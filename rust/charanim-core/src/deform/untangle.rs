//! Fold repair ("untangling") of a deformed triangle mesh by local vertex moves, after
//! Freitag & Plassmann, "Local optimization-based simplicial mesh untangling and
//! improvement" (IJNME 2000).
//!
//! Neither ARAP nor ASAP keeps triangles from turning over: where hard handles crowd
//! (an arm's crease, a shoulder seen edge-on, a knee bent double) the least-squares
//! solution folds some triangles, which the renderer then draws twice. A triangle is
//! *folded* when its signed area, taken with the orientation it has in the rest mesh, is
//! at most `trigger` times its rest area.
//!
//! Each sweep moves the free vertices of the folded triangles, one at a time
//! (Gauss–Seidel), and each move looks only at the vertex's own triangles. Every such
//! triangle's signed area is linear in the vertex position `p`, so "positive with a
//! margin" is a half-plane `gᵢ · p ≥ hᵢ` (the margin is `margin` times the rest area):
//!
//! 1. **Least move.** The nearest point to the vertex's current position inside all its
//!    half-planes, a tiny quadratic programme solved exactly by enumerating its possible
//!    active sets (none, one line, two lines). Such a move unfolds every triangle of the
//!    vertex and folds none, so these moves alone never make things worse.
//! 2. **Most room.** When the half-planes have no common point (the vertex's neighbours
//!    have collapsed its star), the free vertices of a ring around it go, one at a time,
//!    to the point that maximises the smallest signed distance to their triangles'
//!    opposite edges (the Chebyshev centre of the star's kernel, a 3-variable linear
//!    programme solved by enumerating its vertices), if that gives them more room; the
//!    ring is the stuck vertices and their neighbours.
//!
//! Every move stays in the moved vertex's neighbours' bounding box (a little widened),
//! inside the frame's bounding box, and within half its longest rest edge (scaled with
//! the frame, per axis) of where the deformer put it; rings are one edge wide: folds are
//! mended locally, or left and counted, never traded for spikes or flaps sticking out
//! of the outline.
//!
//! 3. **Region solve.** Where a whole star has collapsed onto its handles (a shoulder
//!    when the arm points at the camera), every vertex of a folded triangle has folded
//!    neighbours and the moves above get stuck. The folds the sweeps leave, with two
//!    rings of free vertices around them, are then re-placed jointly, one connected
//!    region at a time, by the foldover-free energy of Garanzha et al. 2021
//!    ([`super::foldfree`]), each vertex held inside the frame's bounding box and
//!    within 0.85 of its longest rest edge (scaled, per axis) of where the
//!    deformer put it. A region's result is kept only if it leaves fewer folds; frames
//!    the sweeps mend never get here.
//!
//! Fixed vertices (the handles) never move; triangles that are folded with all three
//! corners fixed cannot be repaired and are counted in [`UntangleStats::remaining`].
//! Vertices away from folded triangles are untouched, bit for bit.

use super::foldfree::RegionProblem;
use crate::error::{CoreError, Result};

/// Tuning of [`Untangler`]; the defaults suit the character meshes of charanim.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UntangleOptions {
    /// A triangle counts as folded when its oriented area is at most this fraction of its
    /// rest area (default `1e-3`: nearly flat counts as folded).
    pub trigger: f64,
    /// The oriented area a least move gives back to each triangle of the moved vertex, as
    /// a fraction of its rest area (default `0.05`). Must exceed `trigger`.
    pub margin: f64,
    /// Upper bound on the sweeps per frame (default 60).
    pub max_sweeps: usize,
}

impl Default for UntangleOptions {
    fn default() -> Self {
        Self {
            trigger: 1e-3,
            margin: 0.05,
            max_sweeps: 60,
        }
    }
}

/// What [`Untangler::apply`] did to one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UntangleStats {
    /// Folded triangles found before repair.
    pub folded: usize,
    /// Folded triangles left after repair (0 unless the sweeps ran out or a folded
    /// triangle has three fixed corners).
    pub remaining: usize,
    /// Vertex moves made.
    pub moves: usize,
    /// Sweeps run.
    pub sweeps: usize,
}

/// Fold repair for one rest mesh and set of fixed vertices; build once, apply per frame.
#[derive(Debug, Clone)]
pub struct Untangler {
    rest: Vec<[f64; 2]>,
    triangles: Vec<[usize; 3]>,
    /// +1 or −1: the sign of each rest triangle's signed area.
    orient: Vec<f64>,
    /// |rest area| · 2 of each triangle.
    rest_area2: Vec<f64>,
    fixed: Vec<bool>,
    /// Vertex → incident triangles (CSR).
    vt_start: Vec<usize>,
    vt: Vec<usize>,
    /// Vertex → neighbouring vertices (CSR).
    vv_start: Vec<usize>,
    vv: Vec<usize>,
    /// Longest rest edge at each vertex.
    rest_reach: Vec<f64>,
    opts: UntangleOptions,
}

#[inline]
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

#[inline]
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline]
fn area2(p: [[f64; 2]; 3]) -> f64 {
    cross(sub(p[1], p[0]), sub(p[2], p[0]))
}

/// The widest ring (in edges around the stuck vertices) that is spread out (see
/// [`BUDGET`]).
const MAX_RING: usize = 1;

/// How far a vertex may move from where the deformer put it (per axis), in units of its
/// longest rest edge scaled with the frame: folds are mended locally or not at all. With
/// 1.5 (and rings of two) the repair left 0-16 folded triangle-frames per clip instead of
/// 1-700, but on side views it pushed shoulder flaps out of the outline where an arm's
/// seam triangles fold behind the trunk (the fidelity benchmark's jump from the side:
/// silhouette IoU 0.842 raw, 0.785 repaired; 0.5 and rings of one: 0.840).
const BUDGET: f64 = 0.5;

/// Sweeps in a row that may leave no fewer folds than the best so far before the local
/// moves give up on a frame (what is left goes to the region solve). A front drawing
/// turned sideways (ad_char1's zombie walk without `keep_heading`: 22k folded
/// triangle-frames) spent all 60 sweeps, 6.5 ms a frame, to leave 17k; with 12, 2.5 ms
/// for 17.4k. With 8 the skier photo's dance kept 6 folded triangle-frames (the region
/// solve gets other starts); 12 and 16 leave none.
const PATIENCE: usize = 12;

/// The fallback's region: the free corners of the folds the local moves left, and this
/// many rings of neighbours around them.
const REGION_RINGS: usize = 2;

/// How far the fallback may move a vertex from where the deformer put it, in the units of
/// [`BUDGET`]. With 0.5 it left one fold each on the skier photo's zombie walk (frame 91,
/// its left shoulder) and dance (frame 416, its left hip: the free vertices pile up
/// against their boxes around two handles 0.6 px apart); 0.6 one in the dance (frame
/// 23), 0.75 none, but only just: with the poses scaled by 1 +- 1e-12 (rounding noise)
/// 0.75 and 48-vertex regions left 1-18 folded triangle-frames over the bundled
/// characters and clips, 0.85 with 56 none (`tests/animate/test_folds.py`).
const REGION_BUDGET: f64 = 0.85;

/// The fallback's work per frame, in triangle evaluations of its energy (roughly 0.1 ms
/// per thousand): on the bundled characters' stuck frames (`keep_heading`) it used at
/// most 0.51 million. Where a front drawing turns sideways and whole limbs fold, it
/// would otherwise spend up to half a second a frame, mostly on regions it cannot mend.
const REGION_WORK: usize = 1_000_000;

/// The largest connected region (free vertices) the fallback takes on: those the sweeps
/// leave on the bundled characters with `keep_heading` have 18-47, and up to 56 where
/// rounding noise moves a frame (see [`REGION_BUDGET`]); the folds of a front drawing
/// turned sideways (its arms across its body) make regions of 60-200, which it mended in
/// 1 of 8 tries at 60 ms each (with 96 that case takes 22 ms a frame instead of 2.8; with
/// 56 the same 2.8).
const MAX_PIECE: usize = 56;

fn det3(m: [[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Cramer's rule for a 3 × 3 system; `None` when it is (nearly) singular.
fn solve3(m: [[f64; 3]; 3], rhs: [f64; 3]) -> Option<[f64; 3]> {
    let d = det3(m);
    if d.abs() < 1e-12 {
        return None;
    }
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let mut mc = m;
        for r in 0..3 {
            mc[r][c] = rhs[r];
        }
        *o = det3(mc) / d;
    }
    Some(out)
}

/// A half-plane `g · p ≥ h`.
#[derive(Debug, Clone, Copy)]
struct Half {
    g: [f64; 2],
    h: f64,
}

/// The four half-planes of the box `|p − c| ≤ r` (per axis).
fn box_halves(c: [f64; 2], r: [f64; 2]) -> [Half; 4] {
    [
        Half {
            g: [1.0, 0.0],
            h: c[0] - r[0],
        },
        Half {
            g: [-1.0, 0.0],
            h: -(c[0] + r[0]),
        },
        Half {
            g: [0.0, 1.0],
            h: c[1] - r[1],
        },
        Half {
            g: [0.0, -1.0],
            h: -(c[1] + r[1]),
        },
    ]
}

impl Half {
    #[inline]
    fn slack(&self, p: [f64; 2]) -> f64 {
        self.g[0] * p[0] + self.g[1] * p[1] - self.h
    }
}

impl Untangler {
    /// Validate and index the rest mesh.
    ///
    /// * `rest` — `(V, 2)` rest positions (they fix each triangle's orientation), finite.
    /// * `triangles` — `(T, 3)` vertex indices `< V`; no rest triangle may have zero area.
    /// * `fixed` — vertex indices that never move (the hard handles), each `< V`.
    pub fn new(
        rest: &[[f64; 2]],
        triangles: &[[usize; 3]],
        fixed: &[usize],
        opts: UntangleOptions,
    ) -> Result<Self> {
        let n = rest.len();
        if !(opts.trigger.is_finite()
            && opts.margin.is_finite()
            && opts.trigger >= 0.0
            && opts.margin > opts.trigger)
        {
            return Err(CoreError::InvalidInput(format!(
                "untangle options need 0 <= trigger < margin, got trigger {} and margin {}",
                opts.trigger, opts.margin
            )));
        }
        if let Some(i) = rest.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(CoreError::InvalidInput(format!(
                "rest vertex {i} is not finite (NaN or infinity)"
            )));
        }
        let mut orient = Vec::with_capacity(triangles.len());
        let mut rest_area2 = Vec::with_capacity(triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&v) = tri.iter().find(|&&v| v >= n) {
                return Err(CoreError::InvalidInput(format!(
                    "triangle {t} refers to vertex {v}, but there are {n} vertices"
                )));
            }
            let a = area2([rest[tri[0]], rest[tri[1]], rest[tri[2]]]);
            if a == 0.0 || !a.is_finite() {
                return Err(CoreError::Geometry(format!(
                    "rest triangle {t} has zero area: its orientation is undefined"
                )));
            }
            orient.push(a.signum());
            rest_area2.push(a.abs());
        }
        let mut is_fixed = vec![false; n];
        for &v in fixed {
            if v >= n {
                return Err(CoreError::InvalidInput(format!(
                    "fixed vertex {v} is out of range ({n} vertices)"
                )));
            }
            is_fixed[v] = true;
        }
        // Vertex → triangles.
        let mut count = vec![0usize; n + 1];
        for tri in triangles {
            for &v in tri {
                count[v + 1] += 1;
            }
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let vt_start = count.clone();
        let mut fill = count;
        let mut vt = vec![0usize; vt_start[n]];
        for (t, tri) in triangles.iter().enumerate() {
            for &v in tri {
                vt[fill[v]] = t;
                fill[v] += 1;
            }
        }
        // Vertex → neighbours (deduplicated).
        let mut vv_start = Vec::with_capacity(n + 1);
        let mut vv = Vec::new();
        vv_start.push(0);
        let mut seen: Vec<usize> = Vec::new();
        for v in 0..n {
            seen.clear();
            for &t in &vt[vt_start[v]..vt_start[v + 1]] {
                for &u in &triangles[t] {
                    if u != v && !seen.contains(&u) {
                        seen.push(u);
                    }
                }
            }
            vv.extend_from_slice(&seen);
            vv_start.push(vv.len());
        }
        let rest_reach = (0..n)
            .map(|v| {
                vv[vv_start[v]..vv_start[v + 1]]
                    .iter()
                    .map(|&u| {
                        let d = sub(rest[u], rest[v]);
                        d[0].hypot(d[1])
                    })
                    .fold(0.0, f64::max)
            })
            .collect();
        Ok(Self {
            rest: rest.to_vec(),
            triangles: triangles.to_vec(),
            orient,
            rest_area2,
            fixed: is_fixed,
            vt_start,
            vt,
            vv_start,
            vv,
            rest_reach,
            opts,
        })
    }

    /// The number of vertices the untangler was built for.
    pub fn n_vertices(&self) -> usize {
        self.fixed.len()
    }

    /// Oriented area (×2) of triangle `t` against its rest area (×2): 1 at rest, ≤ 0
    /// folded.
    #[inline]
    fn ratio(&self, verts: &[[f64; 2]], t: usize) -> f64 {
        let [a, b, c] = self.triangles[t];
        self.orient[t] * area2([verts[a], verts[b], verts[c]]) / self.rest_area2[t]
    }

    fn folded(&self, verts: &[[f64; 2]]) -> Vec<usize> {
        (0..self.triangles.len())
            .filter(|&t| self.ratio(verts, t) <= self.opts.trigger)
            .collect()
    }

    /// The half-planes keeping vertex `v`'s triangles oriented with area ≥ `margin` of
    /// their rest area, given the other vertices.
    fn halves(&self, verts: &[[f64; 2]], v: usize, margin: f64, out: &mut Vec<Half>) {
        out.clear();
        for &t in &self.vt[self.vt_start[v]..self.vt_start[v + 1]] {
            let tri = self.triangles[t];
            let k = tri.iter().position(|&u| u == v).unwrap_or(0);
            let (a, b) = (verts[tri[(k + 1) % 3]], verts[tri[(k + 2) % 3]]);
            // Oriented area ×2 of (p, a, b) = (b − a) × (p − a) = n · p − n · a, with
            // n = (−(b − a)_y, (b − a)_x).
            let d = sub(b, a);
            let o = self.orient[t];
            let g = [-d[1] * o, d[0] * o];
            out.push(Half {
                g,
                h: g[0] * a[0] + g[1] * a[1] + margin * self.rest_area2[t],
            });
        }
    }

    /// The point nearest `p0` inside every half-plane, if they have a common point.
    fn least_move(halves: &[Half], p0: [f64; 2]) -> Option<[f64; 2]> {
        const EPS: f64 = 1e-12;
        let scale = halves
            .iter()
            .map(|h| h.g[0].abs() + h.g[1].abs())
            .fold(0.0, f64::max)
            .max(1e-300);
        let feasible = |p: [f64; 2]| {
            halves
                .iter()
                .all(|h| h.slack(p) >= -EPS * scale * (1.0 + p[0].abs() + p[1].abs()))
        };
        if feasible(p0) {
            return Some(p0);
        }
        let mut best: Option<([f64; 2], f64)> = None;
        let mut consider = |p: [f64; 2]| {
            if p.iter().all(|c| c.is_finite()) && feasible(p) {
                let d = (p[0] - p0[0]).powi(2) + (p[1] - p0[1]).powi(2);
                if best.is_none_or(|(_, bd)| d < bd) {
                    best = Some((p, d));
                }
            }
        };
        for h in halves {
            let gg = h.g[0] * h.g[0] + h.g[1] * h.g[1];
            let s = h.slack(p0);
            if s < 0.0 && gg > 0.0 {
                consider([p0[0] - s / gg * h.g[0], p0[1] - s / gg * h.g[1]]);
            }
        }
        for i in 0..halves.len() {
            for j in i + 1..halves.len() {
                let (a, b) = (halves[i], halves[j]);
                let det = cross(a.g, b.g);
                if det.abs() <= 1e-14 * scale * scale {
                    continue;
                }
                consider([
                    (a.h * b.g[1] - b.h * a.g[1]) / det,
                    (a.g[0] * b.h - b.g[0] * a.h) / det,
                ]);
            }
        }
        best.map(|(p, _)| p)
    }

    /// The point of the box `|p − c| ≤ r` (per axis) that maximises the smallest signed
    /// distance to the half-planes' lines (their Chebyshev centre when they have a common
    /// interior): a 3-variable linear programme, solved by trying its vertices.
    fn most_room(halves: &[Half], c: [f64; 2], r: [f64; 2]) -> Option<[f64; 2]> {
        // Rows `g·p − w t ≥ h`: the triangles' lines normalised (|g| = 1) with w = 1, the
        // box's hard (w = 0), so the box holds even when the kernel is empty (t < 0).
        let mut rows: Vec<(Half, f64)> = halves
            .iter()
            .filter_map(|h| {
                let n = h.g[0].hypot(h.g[1]);
                (n > 0.0).then(|| {
                    (
                        Half {
                            g: [h.g[0] / n, h.g[1] / n],
                            h: h.h / n,
                        },
                        1.0,
                    )
                })
            })
            .collect();
        rows.extend(box_halves(c, r).map(|h| (h, 0.0)));
        let mut best: Option<([f64; 2], f64)> = None;
        let m = rows.len();
        for i in 0..m {
            for j in i + 1..m {
                for k in j + 1..m {
                    // g·p − w t = h on the three rows (unknowns p.x, p.y, t).
                    let tri = [rows[i], rows[j], rows[k]];
                    let a = tri.map(|(h, w)| [h.g[0], h.g[1], -w]);
                    let rhs = tri.map(|(h, _)| h.h);
                    let Some([px, py, t]) = solve3(a, rhs) else {
                        continue;
                    };
                    let p = [px, py];
                    if !(p[0].is_finite() && p[1].is_finite() && t.is_finite()) {
                        continue;
                    }
                    let tol = 1e-9 * (1.0 + t.abs() + r[0] + r[1]);
                    if rows.iter().all(|(h, w)| h.slack(p) - w * t >= -tol)
                        && best.is_none_or(|(_, bt)| t > bt)
                    {
                        best = Some((p, t));
                    }
                }
            }
        }
        best.map(|(p, _)| p)
    }

    /// The triangles around vertex `v`.
    fn incident(&self, v: usize) -> impl Iterator<Item = usize> + '_ {
        self.vt[self.vt_start[v]..self.vt_start[v + 1]]
            .iter()
            .copied()
    }

    /// The box a move of `v` must stay in, as `(centre, half-widths)`: its neighbours'
    /// bounding box widened by a quarter of its diagonal (a star's kernel lies in its
    /// neighbours' hull; a boundary vertex's is unbounded), cut to the frame's bounding
    /// box `frame` (`[min, max]`) and to `budget` of the vertex's longest rest edge
    /// around its position `origin` before repair.
    fn bounds(
        &self,
        verts: &[[f64; 2]],
        v: usize,
        frame: &[[f64; 2]; 2],
        origin: &[[f64; 2]],
        budget: f64,
    ) -> ([f64; 2], [f64; 2]) {
        let mut lo = verts[v];
        let mut hi = verts[v];
        for &u in &self.vv[self.vv_start[v]..self.vv_start[v + 1]] {
            for k in 0..2 {
                lo[k] = lo[k].min(verts[u][k]);
                hi[k] = hi[k].max(verts[u][k]);
            }
        }
        let reach = budget * self.rest_reach[v];
        let frame = [
            [
                frame[0][0].max(origin[v][0] - reach),
                frame[0][1].max(origin[v][1] - reach),
            ],
            [
                frame[1][0].min(origin[v][0] + reach),
                frame[1][1].min(origin[v][1] + reach),
            ],
        ];
        let pad = 0.25 * (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
        for k in 0..2 {
            // Never beyond the frame's own bounding box: a crowded region spreads out
            // inside the figure, it does not run away.
            lo[k] = (lo[k] - pad).max(frame[0][k]);
            hi[k] = (hi[k] + pad).min(frame[1][k]);
            if lo[k] > hi[k] {
                let m = verts[v][k].clamp(frame[0][k], frame[1][k]);
                (lo[k], hi[k]) = (m, m);
            }
        }
        (
            [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])],
            [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])],
        )
    }

    /// Repair the folds of one frame in place. `verts` must hold `V` finite points.
    pub fn apply(&self, verts: &mut [[f64; 2]]) -> Result<UntangleStats> {
        let n = self.fixed.len();
        if verts.len() != n {
            return Err(CoreError::InvalidInput(format!(
                "the frame holds {} points, expected {n} (one per vertex)",
                verts.len()
            )));
        }
        if let Some(i) = verts.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(CoreError::InvalidInput(format!(
                "vertex {i} is not finite (NaN or infinity)"
            )));
        }
        let mut stats = UntangleStats::default();
        let mut folded = self.folded(verts);
        // The frame's scale against the rest mesh (square root of the area ratio) sizes
        // the move budget.
        let (mut area, mut rest_area) = (0.0, 0.0);
        for (t, tri) in self.triangles.iter().enumerate() {
            area += (self.orient[t] * area2([verts[tri[0]], verts[tri[1]], verts[tri[2]]])).abs();
            rest_area += self.rest_area2[t];
        }
        let scale = (area / rest_area.max(1e-300)).sqrt().max(1e-3);
        let budget = BUDGET * scale;
        let origin = verts.to_vec();
        let mut frame = [[f64::INFINITY; 2], [f64::NEG_INFINITY; 2]];
        for p in verts.iter() {
            for k in 0..2 {
                frame[0][k] = frame[0][k].min(p[k]);
                frame[1][k] = frame[1][k].max(p[k]);
            }
        }
        stats.folded = folded.len();
        let mut halves = Vec::new();
        let mut stuck_ring: Vec<usize> = Vec::new(); // vertices to spread out next sweep
        let mut mark = vec![0usize; n]; // sweep stamp: 1 + sweep when queued
        let mut ring = 0usize;
        let (mut fewest, mut since_fewest) = (folded.len(), 0usize);
        while !folded.is_empty() && stats.sweeps < self.opts.max_sweeps {
            stats.sweeps += 1;
            let stamp = stats.sweeps;
            // The free corners of folded triangles, most folds first (the vertex that
            // caused a fold is usually in all of them; moving it first spares the others).
            let mut queue: Vec<(usize, usize)> = Vec::new();
            for &t in &folded {
                for &v in &self.triangles[t] {
                    if self.fixed[v] {
                        continue;
                    }
                    if mark[v] != stamp {
                        mark[v] = stamp;
                        queue.push((v, 0));
                    }
                }
            }
            for q in queue.iter_mut() {
                q.1 = self
                    .incident(q.0)
                    .filter(|&t| self.ratio(verts, t) <= self.opts.trigger)
                    .count();
            }
            queue.sort_by_key(|&(v, c)| (std::cmp::Reverse(c), v));
            // Spread-out pass over the widened ring of stuck vertices.
            let mut spread: Vec<usize> = Vec::new();
            if !stuck_ring.is_empty() {
                let mut frontier = std::mem::take(&mut stuck_ring);
                let mut inring = vec![false; n];
                for &v in &frontier {
                    inring[v] = true;
                }
                let mut all = frontier.clone();
                for _ in 0..ring {
                    let mut next = Vec::new();
                    for &v in &frontier {
                        for &u in &self.vv[self.vv_start[v]..self.vv_start[v + 1]] {
                            if !inring[u] {
                                inring[u] = true;
                                next.push(u);
                            }
                        }
                    }
                    all.extend_from_slice(&next);
                    frontier = next;
                }
                spread = all.into_iter().filter(|&v| !self.fixed[v]).collect();
            }
            for &v in &spread {
                self.halves(verts, v, 0.0, &mut halves);
                let (c, r) = self.bounds(verts, v, &frame, &origin, budget);
                if let Some(p) = Self::most_room(&halves, c, r) {
                    let room = |q: [f64; 2]| {
                        halves
                            .iter()
                            .map(|h| h.slack(q) / h.g[0].hypot(h.g[1]).max(1e-300))
                            .fold(f64::INFINITY, f64::min)
                    };
                    if room(p) > room(verts[v]) {
                        verts[v] = p;
                        stats.moves += 1;
                    }
                }
            }
            let mut stuck = Vec::new();
            for &(v, _) in &queue {
                if self
                    .incident(v)
                    .all(|t| self.ratio(verts, t) > self.opts.trigger)
                {
                    continue; // an earlier move already unfolded it
                }
                let (c, r) = self.bounds(verts, v, &frame, &origin, budget);
                let boxed = box_halves(c, r);
                self.halves(verts, v, self.opts.margin, &mut halves);
                halves.extend(boxed);
                let p = Self::least_move(&halves, verts[v]).or_else(|| {
                    // No room for the margin: settle for less.
                    let m = 0.5 * (self.opts.trigger + self.opts.margin);
                    self.halves(verts, v, m, &mut halves);
                    halves.extend(boxed);
                    Self::least_move(&halves, verts[v])
                });
                match p {
                    Some(p) => {
                        if p != verts[v] {
                            verts[v] = p;
                            stats.moves += 1;
                        }
                    }
                    None => stuck.push(v),
                }
            }
            folded = self.folded(verts);
            if !stuck.is_empty() {
                ring = (ring + 1).min(MAX_RING);
                stuck_ring = stuck;
            }
            if folded.len() < fewest {
                (fewest, since_fewest) = (folded.len(), 0);
            } else {
                since_fewest += 1;
                if since_fewest >= PATIENCE {
                    break; // stuck: what is left goes to the region solve
                }
            }
        }
        if !folded.is_empty() {
            let mut work = REGION_WORK;
            let budget = REGION_BUDGET * scale;
            stats.moves += self.repair_regions(&mut work, verts, &folded, &origin, &frame, budget);
            folded = self.folded(verts);
        }
        stats.remaining = folded.len();
        Ok(stats)
    }

    /// The fallback for folds the local moves leave (a star whose neighbours are folded
    /// too has no room for any one vertex): each connected region of free vertices around
    /// them (of at most [`MAX_PIECE`], while `work` lasts; see [`REGION_WORK`]) is
    /// re-placed jointly by the foldover-free energy of [`RegionProblem`], within
    /// `budget` of each vertex's longest rest edge (per axis) of where the deformer put it
    /// and inside the frame's bounding box. A region's new positions are kept only when
    /// they leave fewer of its triangles folded. Returns the number of vertices moved.
    fn repair_regions(
        &self,
        work: &mut usize,
        verts: &mut [[f64; 2]],
        folded: &[usize],
        origin: &[[f64; 2]],
        frame: &[[f64; 2]; 2],
        budget: f64,
    ) -> usize {
        let n = self.fixed.len();
        let neighbours = |v: usize| &self.vv[self.vv_start[v]..self.vv_start[v + 1]];
        // The region: free corners of the folds and the free vertices of the rings around
        // them (rings are counted through handles too).
        let mut seen = vec![false; n];
        let mut frontier: Vec<usize> = Vec::new();
        for &t in folded {
            for &v in &self.triangles[t] {
                if !seen[v] && !self.fixed[v] {
                    seen[v] = true;
                    frontier.push(v);
                }
            }
        }
        if frontier.is_empty() {
            return 0;
        }
        let mut all = frontier.clone();
        for _ in 0..REGION_RINGS {
            let mut next = Vec::new();
            for &v in &frontier {
                for &u in neighbours(v) {
                    if !seen[u] {
                        seen[u] = true;
                        next.push(u);
                    }
                }
            }
            all.extend_from_slice(&next);
            frontier = next;
        }
        let mut in_region = vec![false; n];
        for &v in &all {
            in_region[v] = !self.fixed[v];
        }
        // Connected pieces, solved one by one.
        let mut var = vec![usize::MAX; n];
        let mut moved = 0;
        for &root in &all {
            if !in_region[root] || var[root] != usize::MAX {
                continue;
            }
            let mut piece = vec![root];
            var[root] = 0;
            let mut k = 0;
            while k < piece.len() {
                let v = piece[k];
                k += 1;
                for &u in neighbours(v) {
                    if in_region[u] && var[u] == usize::MAX {
                        var[u] = piece.len();
                        piece.push(u);
                    }
                }
            }
            if piece.len() <= MAX_PIECE {
                moved += self.repair_piece(work, verts, &piece, &var, origin, frame, budget);
            }
        }
        moved
    }

    /// [`Untangler::repair_regions`] on one connected piece (`var[v]` is `v`'s index in
    /// `piece`). Tries a few starts and area weights, keeps the best.
    #[allow(clippy::too_many_arguments)]
    fn repair_piece(
        &self,
        work: &mut usize,
        verts: &mut [[f64; 2]],
        piece: &[usize],
        var: &[usize],
        origin: &[[f64; 2]],
        frame: &[[f64; 2]; 2],
        budget: f64,
    ) -> usize {
        let mut tris: Vec<usize> = piece.iter().flat_map(|&v| self.incident(v)).collect();
        tris.sort_unstable();
        tris.dedup();
        let count = |p: &[[f64; 2]]| {
            tris.iter()
                .filter(|&&t| self.ratio(p, t) <= self.opts.trigger)
                .count()
        };
        let mut best = count(verts);
        if best == 0 {
            return 0;
        }
        let boxes: Vec<([f64; 2], [f64; 2])> = piece
            .iter()
            .map(|&v| {
                let reach = budget * self.rest_reach[v];
                let o = origin[v];
                let lo = [
                    (o[0] - reach).max(frame[0][0]),
                    (o[1] - reach).max(frame[0][1]),
                ];
                let hi = [
                    (o[0] + reach).min(frame[1][0]),
                    (o[1] + reach).min(frame[1][1]),
                ];
                (lo, [hi[0].max(lo[0]), hi[1].max(lo[1])])
            })
            .collect();
        let var_of =
            |v: usize| (var[v] != usize::MAX && piece.get(var[v]) == Some(&v)).then_some(var[v]);
        let current: Vec<[f64; 2]> = piece.iter().map(|&v| verts[v]).collect();
        let deformed: Vec<[f64; 2]> = piece.iter().map(|&v| origin[v]).collect();
        let mut chosen: Option<Vec<[f64; 2]>> = None;
        // From the local moves' result with the shape term alone first (it leaves a
        // shrunken region small, and the outline smooth); then from the deformer's own
        // positions (the local moves may have pushed vertices against their boxes) and from
        // the local result with the area term too, which mends more but pushes outline
        // vertices out. On the bundled characters' 30 stuck regions the first start
        // mended 25, the second the other 5 but one, the third that one.
        for (start, lambda) in [
            (&current, 0.0),
            (&deformed, 1.0),
            (&current, 1.0),
            (&deformed, 0.0),
        ] {
            let problem = RegionProblem::new(
                piece.to_vec(),
                &boxes,
                &tris,
                &self.triangles,
                &self.rest,
                &var_of,
                lambda,
                self.opts.trigger,
            );
            let result = problem.solve(start, verts, work);
            // Counted again on the mesh, as the sweeps count.
            let mut trial = verts.to_vec();
            for (&v, p) in piece.iter().zip(&result.positions) {
                trial[v] = *p;
            }
            let left = count(&trial);
            if left < best {
                best = left;
                chosen = Some(result.positions);
                if left == 0 {
                    break;
                }
            }
        }
        let Some(positions) = chosen else {
            return 0;
        };
        let mut moved = 0;
        for (&v, p) in piece.iter().zip(positions) {
            if verts[v] != p {
                verts[v] = p;
                moved += 1;
            }
        }
        moved
    }

    /// [`Untangler::apply`] on `F` frames of `V` points each, flattened.
    pub fn apply_many(&self, verts: &mut [[f64; 2]]) -> Result<Vec<UntangleStats>> {
        let n = self.fixed.len();
        if n == 0 || verts.len() % n != 0 {
            return Err(CoreError::InvalidInput(format!(
                "the frames hold {} points, not a whole number of frames of {n} vertices",
                verts.len()
            )));
        }
        verts.chunks_exact_mut(n).map(|f| self.apply(f)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `k × k` grid of unit squares, two triangles each, counter-clockwise.
    fn grid(k: usize) -> (Vec<[f64; 2]>, Vec<[usize; 3]>, Vec<usize>) {
        let mut v = Vec::new();
        for j in 0..=k {
            for i in 0..=k {
                v.push([i as f64, j as f64]);
            }
        }
        let id = |i: usize, j: usize| j * (k + 1) + i;
        let mut t = Vec::new();
        for j in 0..k {
            for i in 0..k {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let boundary = (0..v.len())
            .filter(|&n| {
                let (i, j) = (n % (k + 1), n / (k + 1));
                i == 0 || j == 0 || i == k || j == k
            })
            .collect();
        (v, t, boundary)
    }

    fn min_ratio(u: &Untangler, v: &[[f64; 2]]) -> f64 {
        (0..u.triangles.len())
            .map(|t| u.ratio(v, t))
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn a_fold_free_frame_is_left_bit_for_bit() {
        let (rest, tris, fixed) = grid(4);
        let u = Untangler::new(&rest, &tris, &fixed, UntangleOptions::default()).unwrap();
        let mut v: Vec<[f64; 2]> = rest
            .iter()
            .map(|p| [p[0] * 1.7 + 0.3 * p[1], p[1]])
            .collect();
        let before = v.clone();
        let s = u.apply(&mut v).unwrap();
        assert_eq!(s, UntangleStats::default());
        assert_eq!(v, before);
    }

    #[test]
    fn one_vertex_pushed_across_its_neighbours_comes_back() {
        let (rest, tris, fixed) = grid(4);
        let u = Untangler::new(&rest, &tris, &fixed, UntangleOptions::default()).unwrap();
        let mut v = rest.clone();
        let c = 2 * 5 + 2; // the centre vertex (2, 2)
        v[c] = [3.6, 2.4]; // beyond its right neighbour: folds triangles
        assert!(min_ratio(&u, &v) < 0.0);
        let s = u.apply(&mut v).unwrap();
        assert!(s.folded > 0 && s.remaining == 0, "{s:?}");
        assert!(min_ratio(&u, &v) > 1e-3);
        // Only the pushed vertex had to move.
        for (i, (a, b)) in v.iter().zip(&rest).enumerate() {
            if i != c {
                assert_eq!(a, b, "vertex {i} moved");
            }
        }
    }

    #[test]
    fn a_crushed_interior_is_spread_out_with_the_boundary_fixed() {
        // Fold the whole interior of a 6 × 6 grid onto one corner: every interior vertex
        // is stuck at first; the spread-out steps must untangle it (Tutte would).
        let (rest, tris, fixed) = grid(6);
        let u = Untangler::new(&rest, &tris, &fixed, UntangleOptions::default()).unwrap();
        let mut v = rest.clone();
        let is_fixed: Vec<bool> = (0..v.len()).map(|i| fixed.contains(&i)).collect();
        for (i, p) in v.iter_mut().enumerate() {
            if !is_fixed[i] {
                *p = [5.9 - 0.01 * (i % 7) as f64, 5.9 - 0.013 * (i / 7) as f64];
            }
        }
        assert!(min_ratio(&u, &v) < 0.0);
        let s = u.apply(&mut v).unwrap();
        assert_eq!(s.remaining, 0, "{s:?}");
        assert!(min_ratio(&u, &v) > 1e-3);
        for &i in &fixed {
            assert_eq!(v[i], rest[i]);
        }
    }

    #[test]
    fn a_fold_between_fixed_vertices_only_is_reported_not_hidden() {
        let rest = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let tris = vec![[0, 1, 2]];
        let u = Untangler::new(&rest, &tris, &[0, 1, 2], UntangleOptions::default()).unwrap();
        let mut v = vec![[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]];
        let s = u.apply(&mut v).unwrap();
        assert_eq!((s.folded, s.remaining), (1, 1));
    }

    #[test]
    fn bad_input_is_named() {
        let (rest, tris, _) = grid(2);
        let err = Untangler::new(&rest, &tris, &[99], UntangleOptions::default()).unwrap_err();
        assert!(err.to_string().contains("fixed vertex 99"));
        let flat = vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        let err = Untangler::new(&flat, &[[0, 1, 2]], &[], UntangleOptions::default());
        assert!(matches!(err, Err(CoreError::Geometry(_))));
        let u = Untangler::new(&rest, &tris, &[], UntangleOptions::default()).unwrap();
        let mut v = rest.clone();
        v[3] = [f64::NAN, 0.0];
        assert!(u
            .apply(&mut v)
            .unwrap_err()
            .to_string()
            .contains("vertex 3"));
        assert!(u.apply(&mut v[..2]).is_err());
        let bad = UntangleOptions {
            margin: 0.0,
            ..Default::default()
        };
        assert!(Untangler::new(&rest, &tris, &[], bad).is_err());
    }
}
