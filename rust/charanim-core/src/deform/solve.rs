//! The per-frame work of [`Deformer`]: step 1 (a back-substitution for `I`), step 2a
//! (a closed-form rotation per triangle, Horn 1987 as in paper §7 eq. 4) and step 2b
//! (a back-substitution with two right-hand sides for `D`).

use faer::c64;

use super::precompute::{centred, EDGES};
use super::{Deformer, HandleConstraint, NONE};

/// Scratch buffers for one frame, reused across the frames of a batch.
pub(super) struct Workspace {
    rhs1: Vec<c64>,
    rhs2: Vec<f64>,
    /// The intermediate shape `I`, one point per vertex (unreferenced ones at rest).
    pub(super) inter: Vec<[f64; 2]>,
}

impl Workspace {
    pub(super) fn new(d: &Deformer) -> Self {
        Self {
            rhs1: vec![c64::new(0.0, 0.0); d.step1.dim()],
            rhs2: vec![0.0; 2 * d.step2.dim()],
            inter: d.rest.clone(),
        }
    }
}

impl Deformer {
    fn soft_weight(&self) -> Option<f64> {
        match self.constraint {
            HandleConstraint::Hard => None,
            HandleConstraint::Soft { weight } => Some(weight),
        }
    }

    /// Place the handles (hard, or unreferenced soft ones) into `out`.
    fn place_handles(&self, q: &[[f64; 2]], out: &mut [[f64; 2]]) {
        if self.soft_weight().is_none() {
            for (h, &v) in self.handles.iter().enumerate() {
                out[v] = q[h];
            }
        } else {
            for &(v, h) in &self.loose_handles {
                out[v] = q[h];
            }
        }
    }

    /// Step 1: `ws.inter` ← the intermediate shape `I` for handle positions `q`.
    pub(super) fn step1_solve(&self, ws: &mut Workspace, q: &[[f64; 2]]) {
        let rhs = &mut ws.rhs1;
        rhs.fill(c64::new(0.0, 0.0));
        match self.soft_weight() {
            None => self
                .step1_coupling
                .sub_mul(|h| c64::new(q[h][0], q[h][1]), rhs),
            Some(w) => {
                for (h, &u) in self.handle_unknown.iter().enumerate() {
                    if u != NONE {
                        rhs[u] += c64::new(w * q[h][0], w * q[h][1]);
                    }
                }
            }
        }
        self.step1.solve_in_place(rhs, 1);
        for (u, &v) in self.unknown_vertex.iter().enumerate() {
            ws.inter[v] = [rhs[u].re, rhs[u].im];
        }
        self.place_handles(q, &mut ws.inter);
    }

    /// Steps 1, 2a and 2b for one frame, inputs already validated.
    pub(super) fn frame(
        &self,
        ws: &mut Workspace,
        q: &[[f64; 2]],
        targets: Option<&[[[f64; 2]; 3]]>,
        out: &mut [[f64; 2]],
    ) {
        self.step1_solve(ws, q);

        let n = self.step2.dim();
        ws.rhs2.fill(0.0);
        let (bx, by) = ws.rhs2.split_at_mut(n);
        for (t, tri) in self.triangles.iter().enumerate() {
            // Step 2a: rotate the centred source triangle p̃ onto I's triangle. Σ p̃ᵢ = 0,
            // so I need not be centred; the fitted translation cancels in the edge
            // differences step 2b uses.
            let p = match targets {
                None => self.rest_centred[t],
                Some(tg) => centred(tg[t]),
            };
            let (mut dot, mut cross) = (0.0, 0.0);
            for k in 0..3 {
                let qk = ws.inter[tri[k]];
                dot += p[k][0] * qk[0] + p[k][1] * qk[1];
                cross += p[k][0] * qk[1] - p[k][1] * qk[0];
            }
            let norm = dot.hypot(cross);
            let (c, s) = if norm > 0.0 {
                (dot / norm, cross / norm)
            } else {
                (1.0, 0.0)
            };
            // Step 2b right-hand side: Σ over edges of ±R (p̃ᵢ − p̃ⱼ).
            let un = self.tri_unknowns[t];
            for (i, j) in EDGES {
                let e = [p[i][0] - p[j][0], p[i][1] - p[j][1]];
                let d = [c * e[0] - s * e[1], s * e[0] + c * e[1]];
                if un[i] != NONE {
                    bx[un[i]] += d[0];
                    by[un[i]] += d[1];
                }
                if un[j] != NONE {
                    bx[un[j]] -= d[0];
                    by[un[j]] -= d[1];
                }
            }
        }
        match self.soft_weight() {
            None => {
                self.step2_coupling.sub_mul(|h| q[h][0], bx);
                self.step2_coupling.sub_mul(|h| q[h][1], by);
            }
            Some(w) => {
                for (h, &u) in self.handle_unknown.iter().enumerate() {
                    if u != NONE {
                        bx[u] += w * q[h][0];
                        by[u] += w * q[h][1];
                    }
                }
            }
        }
        self.step2.solve_in_place(&mut ws.rhs2, 2);

        out.copy_from_slice(&self.rest);
        let (x, y) = ws.rhs2.split_at(n);
        for (u, &v) in self.unknown_vertex.iter().enumerate() {
            out[v] = [x[u], y[u]];
        }
        self.place_handles(q, out);
    }
}
