//! A fold-free re-placement of a small region of a 2D triangle mesh: the untangling energy
//! of Garanzha, Garanin, Kaporin, Kudryavtseva, Protais, Ray & Sokolov, "Foldover-free
//! maps in 50 lines of code" (ACM TOG 40(4), 2021), minimised by L-BFGS over the region's
//! free vertices, each held in a box, while the regularisation `eps` shrinks.
//!
//! For each triangle's Jacobian `J` against its rest shape (`det J` taken with the rest
//! orientation, less a small `shift`),
//!
//! ```text
//! f(J) = (|J|_F^2 + lambda (det J^2 + 1)) / chi(det J, eps),  chi(d, eps) = (d + sqrt(eps^2 + d^2)) / 2
//! ```
//!
//! a finite energy as `eps -> 0` needs every `det J > shift`, and among such maps the
//! energy prefers the least distorted (`lambda = 0`: the shape term alone, blind to scale,
//! so a region the frame has shrunk is not blown back up to its rest size).
//!
//! The box `|x - c| < r` (per axis) is kept by the change of variables `x = c + r tanh z`:
//! L-BFGS runs unconstrained in `z`, and no iterate can leave the box.
//!
//! [`super::Untangler`] calls this on the few folds its local moves leave, where the
//! folded vertices' neighbours are folded too and no single vertex has room to move.

/// The triangles, rest shapes and boxes of one region; variables are its free vertices.
pub(crate) struct RegionProblem {
    /// Mesh vertex of each variable.
    pub vars: Vec<usize>,
    /// Box centre and half-widths per variable.
    centre: Vec<[f64; 2]>,
    half: Vec<[f64; 2]>,
    /// Per triangle touching the region: each corner's variable, or its mesh vertex when
    /// it is not one (held where it is).
    corners: Vec<[Corner; 3]>,
    /// Inverse of each triangle's rest edge matrix `[p1 - p0 | p2 - p0]` (rows).
    inv: Vec<[[f64; 2]; 2]>,
    /// +1 or −1: the rest orientation.
    sign: Vec<f64>,
    /// Rest area over the region's mean rest area.
    weight: Vec<f64>,
    lambda: f64,
    /// The barrier sits at `det J = shift`; folds are counted at `det J <= trigger`.
    shift: f64,
    trigger: f64,
}

#[derive(Clone, Copy)]
enum Corner {
    Var(usize),
    Held(usize),
}

/// `chi(d, eps)` without cancellation for `d < 0`, and its derivative in `d`.
#[inline]
fn chi(d: f64, eps: f64) -> (f64, f64) {
    let s = eps.hypot(d);
    let c = if d >= 0.0 {
        0.5 * (d + s)
    } else {
        0.5 * eps * eps / (s - d)
    };
    (c, 0.5 * (1.0 + d / s))
}

/// What one region solve returns.
pub(crate) struct RegionResult {
    /// Positions of [`RegionProblem::vars`], in order.
    pub positions: Vec<[f64; 2]>,
    /// Triangles of the region with `det J <= trigger` at those positions.
    pub folded: usize,
}

impl RegionProblem {
    /// * `vars` — the free vertices to place; `boxes` — `(lo, hi)` per variable, `lo <= hi`.
    /// * `tris` — every triangle with a corner in `vars` (`triangles[t]` for `t` in `tris`).
    /// * `rest` — rest positions (orientation and undistorted shape of each triangle).
    /// * `var_of` — the variable of a mesh vertex, `None` for one held in place.
    /// * `lambda` — weight of the area term; `trigger` — a triangle counts as folded at
    ///   `det J <= trigger` (the barrier sits at twice that).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        vars: Vec<usize>,
        boxes: &[([f64; 2], [f64; 2])],
        tris: &[usize],
        triangles: &[[usize; 3]],
        rest: &[[f64; 2]],
        var_of: &dyn Fn(usize) -> Option<usize>,
        lambda: f64,
        trigger: f64,
    ) -> Self {
        let mut corners = Vec::with_capacity(tris.len());
        let mut inv = Vec::with_capacity(tris.len());
        let mut sign = Vec::with_capacity(tris.len());
        let mut weight = Vec::with_capacity(tris.len());
        for &t in tris {
            let [a, b, c] = triangles[t];
            corners.push([a, b, c].map(|v| var_of(v).map_or(Corner::Held(v), Corner::Var)));
            let e1 = [rest[b][0] - rest[a][0], rest[b][1] - rest[a][1]];
            let e2 = [rest[c][0] - rest[a][0], rest[c][1] - rest[a][1]];
            // Edge matrix E = [[e1x, e2x], [e1y, e2y]].
            let det = e1[0] * e2[1] - e2[0] * e1[1];
            inv.push([[e2[1] / det, -e2[0] / det], [-e1[1] / det, e1[0] / det]]);
            sign.push(det.signum());
            weight.push(det.abs());
        }
        let mean = weight.iter().sum::<f64>() / weight.len().max(1) as f64;
        for w in &mut weight {
            *w /= mean.max(1e-300);
        }
        Self {
            centre: boxes.iter().map(|(lo, hi)| mid(*lo, *hi)).collect(),
            half: boxes
                .iter()
                .map(|(lo, hi)| [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])])
                .collect(),
            vars,
            corners,
            inv,
            sign,
            weight,
            lambda,
            shift: 2.0 * trigger,
            trigger,
        }
    }

    fn positions(&self, z: &[f64]) -> Vec<[f64; 2]> {
        (0..self.vars.len())
            .map(|i| {
                let (c, r) = (self.centre[i], self.half[i]);
                [
                    c[0] + r[0] * z[2 * i].tanh(),
                    c[1] + r[1] * z[2 * i + 1].tanh(),
                ]
            })
            .collect()
    }

    /// `z` of a start point, pulled 1% inside the box (where `tanh` is not yet flat).
    fn unmap(&self, x: &[[f64; 2]]) -> Vec<f64> {
        let mut z = Vec::with_capacity(2 * x.len());
        for (i, p) in x.iter().enumerate() {
            for (k, &pk) in p.iter().enumerate() {
                let r = self.half[i][k];
                let u = if r > 0.0 {
                    ((pk - self.centre[i][k]) / r).clamp(-0.99, 0.99)
                } else {
                    0.0
                };
                z.push(u.atanh());
            }
        }
        z
    }

    fn corner(&self, c: Corner, x: &[[f64; 2]], verts: &[[f64; 2]]) -> [f64; 2] {
        match c {
            Corner::Var(i) => x[i],
            Corner::Held(v) => verts[v],
        }
    }

    /// `J` and its oriented determinant for triangle `t`.
    fn jacobian(&self, t: usize, x: &[[f64; 2]], verts: &[[f64; 2]]) -> ([[f64; 2]; 2], f64) {
        let [a, b, c] = self.corners[t].map(|k| self.corner(k, x, verts));
        let d = [[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]];
        let m = self.inv[t];
        let j = [
            [
                d[0][0] * m[0][0] + d[0][1] * m[1][0],
                d[0][0] * m[0][1] + d[0][1] * m[1][1],
            ],
            [
                d[1][0] * m[0][0] + d[1][1] * m[1][0],
                d[1][0] * m[0][1] + d[1][1] * m[1][1],
            ],
        ];
        let det = self.sign[t] * (j[0][0] * j[1][1] - j[0][1] * j[1][0]);
        (j, det)
    }

    /// Energy and its gradient in `z`, and the least `det J - shift`.
    fn energy(&self, z: &[f64], verts: &[[f64; 2]], eps: f64, grad: &mut [f64]) -> (f64, f64) {
        let x = self.positions(z);
        let mut gx = vec![[0.0f64; 2]; x.len()];
        let (mut e, mut dmin) = (0.0, f64::INFINITY);
        for t in 0..self.corners.len() {
            let (j, det) = self.jacobian(t, &x, verts);
            let d = det - self.shift;
            dmin = dmin.min(d);
            let (c, dc) = chi(d, eps);
            let frob =
                j[0][0] * j[0][0] + j[0][1] * j[0][1] + j[1][0] * j[1][0] + j[1][1] * j[1][1];
            let a = frob + self.lambda * (det * det + 1.0);
            let w = self.weight[t];
            e += w * a / c;
            // d det / d J = sign · cofactor(J).
            let s = self.sign[t];
            let cof = [[s * j[1][1], -s * j[1][0]], [-s * j[0][1], s * j[0][0]]];
            let coef = 2.0 * self.lambda * det / c - a * dc / (c * c);
            let mut gj = [[0.0; 2]; 2];
            for r in 0..2 {
                for k in 0..2 {
                    gj[r][k] = w * (2.0 * j[r][k] / c + coef * cof[r][k]);
                }
            }
            // dE/dD = dE/dJ · invᵀ; columns go to corners 1 and 2, minus both to corner 0.
            let m = self.inv[t];
            let mut gd = [[0.0; 2]; 2];
            for r in 0..2 {
                for k in 0..2 {
                    gd[r][k] = gj[r][0] * m[k][0] + gj[r][1] * m[k][1];
                }
            }
            let g1 = [gd[0][0], gd[1][0]];
            let g2 = [gd[0][1], gd[1][1]];
            let g0 = [-g1[0] - g2[0], -g1[1] - g2[1]];
            for (corner, g) in self.corners[t].iter().zip([g0, g1, g2]) {
                if let Corner::Var(i) = *corner {
                    gx[i][0] += g[0];
                    gx[i][1] += g[1];
                }
            }
        }
        for (i, g) in gx.iter().enumerate() {
            for k in 0..2 {
                let th = z[2 * i + k].tanh();
                grad[2 * i + k] = g[k] * self.half[i][k] * (1.0 - th * th);
            }
        }
        (e, dmin)
    }

    /// Triangles with `det J <= trigger` at the positions `x`.
    fn count_folded(&self, x: &[[f64; 2]], verts: &[[f64; 2]]) -> usize {
        (0..self.corners.len())
            .filter(|&t| self.jacobian(t, x, verts).1 <= self.trigger)
            .count()
    }

    /// Minimise from `start` (positions of the variables; `verts` holds every other
    /// vertex). Returns the iterate with the fewest folds seen at the end of a round (the
    /// later on a tie); stops early when the folds have not become fewer for a while, or
    /// when `work` (triangle evaluations of the energy, counted down) runs out.
    pub fn solve(&self, start: &[[f64; 2]], verts: &[[f64; 2]], work: &mut usize) -> RegionResult {
        const ROUNDS: usize = 30;
        const ITERS: usize = 200;
        // Garanzha et al.'s least rate of decrease of eps per round.
        const SIGMA: f64 = 0.1;
        // Give up after this many rounds without one fold fewer: a start that cannot make
        // it stays at 1-2 folds for all its rounds; of those that did on the bundled
        // characters, the slowest spent 10 rounds at one fold (the skier's dance, frame
        // 416).
        const STALL: usize = 12;
        let n = 2 * self.vars.len();
        let mut z = self.unmap(start);
        let mut g = vec![0.0; n];
        let (mut e_prev, mut dmin) = self.energy(&z, verts, 1.0, &mut g);
        // Start eps where the worst fold has a finite, well-scaled energy (Garanzha et al.
        // §3), as `charanim.shapes.foldfree` does.
        let mut eps = 2.0 * (1e-6 + 1e-3 * (-dmin).max(0.0)).sqrt();
        let x = self.positions(&z);
        let mut best = RegionResult {
            folded: self.count_folded(&x, verts),
            positions: x,
        };
        let mut stalled = 0;
        let cost = self.corners.len().max(1);
        let left = std::cell::Cell::new(*work);
        for _ in 0..ROUNDS {
            if (best.folded == 0 && dmin > 0.0 && eps <= 1e-10) || stalled >= STALL {
                break;
            }
            if left.get() < cost {
                break;
            }
            let spend = |q: &[f64], g: &mut [f64]| {
                let l = left.get().checked_sub(cost)?;
                left.set(l);
                Some(self.energy(q, verts, eps, g).0)
            };
            lbfgs(spend, &mut z, ITERS);
            let (e, d) = self.energy(&z, verts, eps, &mut g);
            dmin = d;
            let x = self.positions(&z);
            let folded = self.count_folded(&x, verts);
            stalled = if folded < best.folded || folded == 0 {
                0
            } else {
                stalled + 1
            };
            if folded <= best.folded {
                best = RegionResult {
                    positions: x,
                    folded,
                };
            }
            let sigma = if e.is_finite() && e_prev > 0.0 {
                (1.0 - e / e_prev).max(SIGMA)
            } else {
                SIGMA
            };
            let mu = (1.0 - sigma) * chi(dmin, eps).0;
            eps = if dmin < mu {
                2.0 * (mu * (mu - dmin)).sqrt()
            } else {
                1e-10
            };
            e_prev = e;
            if dmin > 0.0 && sigma <= SIGMA + 1e-12 {
                break;
            }
        }
        *work = left.get();
        best
    }
}

fn mid(lo: [f64; 2], hi: [f64; 2]) -> [f64; 2] {
    [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])]
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// L-BFGS (memory 8) with a backtracking Armijo line search, at most `iters` steps, in
/// place. `f(x, grad)` returns the value and writes the gradient, or `None` to stop (`x`
/// keeps the last accepted step); a non-finite value makes the step shorter.
fn lbfgs(mut f: impl FnMut(&[f64], &mut [f64]) -> Option<f64>, x: &mut [f64], iters: usize) {
    const M: usize = 8;
    let n = x.len();
    let mut g = vec![0.0; n];
    let Some(mut fx) = f(x, &mut g) else {
        return;
    };
    if !fx.is_finite() {
        return;
    }
    let mut s_hist: Vec<Vec<f64>> = Vec::new();
    let mut y_hist: Vec<Vec<f64>> = Vec::new();
    let mut d = vec![0.0; n];
    let mut xn = vec![0.0; n];
    let mut gn = vec![0.0; n];
    let mut alpha_hist = [0.0; M];
    for it in 0..iters {
        let gnorm = dot(&g, &g).sqrt();
        if gnorm <= 1e-12 * (1.0 + fx.abs()) {
            break;
        }
        // Two-loop recursion: d = −H g.
        d.copy_from_slice(&g);
        let k = s_hist.len();
        for i in (0..k).rev() {
            let rho = 1.0 / dot(&y_hist[i], &s_hist[i]);
            alpha_hist[i] = rho * dot(&s_hist[i], &d);
            for (dj, yj) in d.iter_mut().zip(&y_hist[i]) {
                *dj -= alpha_hist[i] * yj;
            }
        }
        let gamma = if k > 0 {
            dot(&s_hist[k - 1], &y_hist[k - 1]) / dot(&y_hist[k - 1], &y_hist[k - 1])
        } else {
            1.0 / gnorm
        };
        for dj in d.iter_mut() {
            *dj *= gamma;
        }
        for i in 0..k {
            let rho = 1.0 / dot(&y_hist[i], &s_hist[i]);
            let beta = rho * dot(&y_hist[i], &d);
            for (dj, sj) in d.iter_mut().zip(&s_hist[i]) {
                *dj += (alpha_hist[i] - beta) * sj;
            }
        }
        for dj in d.iter_mut() {
            *dj = -*dj;
        }
        let mut slope = dot(&g, &d);
        if slope >= 0.0 {
            // Not a descent direction: restart from steepest descent.
            s_hist.clear();
            y_hist.clear();
            for (dj, gj) in d.iter_mut().zip(&g) {
                *dj = -gj / gnorm;
            }
            slope = -gnorm;
        }
        let mut step = 1.0;
        let mut accepted = false;
        for _ in 0..40 {
            for j in 0..n {
                xn[j] = x[j] + step * d[j];
            }
            let Some(fxn) = f(&xn, &mut gn) else {
                return;
            };
            if fxn.is_finite() && fxn <= fx + 1e-4 * step * slope {
                accepted = true;
                let s: Vec<f64> = (0..n).map(|j| xn[j] - x[j]).collect();
                let y: Vec<f64> = (0..n).map(|j| gn[j] - g[j]).collect();
                let sy = dot(&s, &y);
                x.copy_from_slice(&xn);
                g.copy_from_slice(&gn);
                let df = fx - fxn;
                fx = fxn;
                if sy > 1e-16 * dot(&y, &y).max(1e-300) {
                    if s_hist.len() == M {
                        s_hist.remove(0);
                        y_hist.remove(0);
                    }
                    s_hist.push(s);
                    y_hist.push(y);
                }
                if df <= 1e-12 * (1.0 + fx.abs()) && it > 0 {
                    return;
                }
                break;
            }
            step *= 0.5;
        }
        if !accepted {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_energy_gradient_matches_finite_differences() {
        // Two triangles sharing an edge, one free vertex folded over it.
        let rest = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.2, 1.1]];
        let triangles = vec![[0, 1, 2], [1, 3, 2]];
        let verts = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.3, 0.2]];
        let boxes = [([-2.0, -2.0], [2.0, 2.0]), ([-2.0, -2.0], [2.0, 2.0])];
        let var_of = |v: usize| match v {
            0 => Some(0),
            3 => Some(1),
            _ => None,
        };
        for lambda in [0.0, 1.0] {
            let p = RegionProblem::new(
                vec![0, 3],
                &boxes,
                &[0, 1],
                &triangles,
                &rest,
                &var_of,
                lambda,
                1e-3,
            );
            let z = p.unmap(&[[0.1, -0.05], [0.3, 0.2]]);
            let mut g = vec![0.0; 4];
            let (e, _) = p.energy(&z, &verts, 0.05, &mut g);
            for k in 0..4 {
                let h = 1e-6;
                let mut zp = z.clone();
                zp[k] += h;
                let mut zm = z.clone();
                zm[k] -= h;
                let mut scratch = vec![0.0; 4];
                let ep = p.energy(&zp, &verts, 0.05, &mut scratch).0;
                let em = p.energy(&zm, &verts, 0.05, &mut scratch).0;
                let fd = (ep - em) / (2.0 * h);
                assert!(
                    (fd - g[k]).abs() <= 1e-5 * (1.0 + e.abs()),
                    "lambda {lambda}, component {k}: {fd} vs {}",
                    g[k]
                );
            }
        }
    }

    #[test]
    fn a_mirrored_interior_is_unfolded_inside_its_boxes() {
        // A 4 x 4 grid of unit squares, the boundary held; the 3 x 3 interior mirrored
        // about x = 2 (every triangle touching it turned over) and squeezed to a third.
        let k = 4;
        let id = |i: usize, j: usize| j * (k + 1) + i;
        let mut rest = Vec::new();
        for j in 0..=k {
            for i in 0..=k {
                rest.push([i as f64, j as f64]);
            }
        }
        let mut triangles = Vec::new();
        for j in 0..k {
            for i in 0..k {
                triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let vars: Vec<usize> = (1..k).flat_map(|j| (1..k).map(move |i| id(i, j))).collect();
        let mut verts = rest.clone();
        for &v in &vars {
            let p = rest[v];
            verts[v] = [2.0 - (p[0] - 2.0) / 3.0, 2.0 + (p[1] - 2.0) / 3.0];
        }
        let index = |v: usize| vars.iter().position(|&u| u == v);
        let tris: Vec<usize> = (0..triangles.len())
            .filter(|&t| triangles[t].iter().any(|&v| index(v).is_some()))
            .collect();
        let boxes: Vec<([f64; 2], [f64; 2])> = vars
            .iter()
            .map(|&v| {
                let p = verts[v];
                ([p[0] - 1.2, p[1] - 1.2], [p[0] + 1.2, p[1] + 1.2])
            })
            .collect();
        let start: Vec<[f64; 2]> = vars.iter().map(|&v| verts[v]).collect();
        let p = RegionProblem::new(
            vars.clone(),
            &boxes,
            &tris,
            &triangles,
            &rest,
            &index,
            0.0,
            1e-3,
        );
        let before = p.count_folded(&start, &verts);
        assert!(before >= 8, "{before}");
        let mut work = usize::MAX;
        let result = p.solve(&start, &verts, &mut work);
        assert_eq!(result.folded, 0);
        // Out of work, it returns where it started.
        let mut none = 0;
        let stuck = p.solve(&start, &verts, &mut none);
        assert_eq!((stuck.folded, none), (before, 0));
        assert_eq!(stuck.positions, p.positions(&p.unmap(&start)));
        // Checked again by hand: every triangle keeps its rest orientation, and every
        // vertex stayed strictly inside its box.
        let mut out = verts.clone();
        for (&v, q) in vars.iter().zip(&result.positions) {
            out[v] = *q;
        }
        for t in &triangles {
            let [a, b, c] = t.map(|v| out[v]);
            let area2 = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
            assert!(area2 > 1e-3, "triangle {t:?}: {area2}");
        }
        for (q, (lo, hi)) in result.positions.iter().zip(&boxes) {
            assert!((0..2).all(|i| lo[i] < q[i] && q[i] < hi[i]), "{q:?}");
        }
    }

    #[test]
    fn chi_has_no_cancellation_far_below_zero() {
        let (c, _) = chi(-1e6, 1e-4);
        assert!(c > 0.0 && (c - 1e-8 / 4e6).abs() < 1e-20, "{c}");
    }

    #[test]
    fn lbfgs_finds_a_quadratics_minimum() {
        let mut x = vec![3.0, -2.0];
        lbfgs(
            |q, g| {
                g[0] = 2.0 * (q[0] - 1.0);
                g[1] = 20.0 * (q[1] + 0.5);
                Some((q[0] - 1.0).powi(2) + 10.0 * (q[1] + 0.5).powi(2))
            },
            &mut x,
            100,
        );
        assert!(
            (x[0] - 1.0).abs() < 1e-6 && (x[1] + 0.5).abs() < 1e-6,
            "{x:?}"
        );
    }
}
