//! The prefactored ARAP / ASAP deformer of Hornung, Dekkers & Kobbelt (2007), §6–§7,
//! after the two-step "as-rigid-as-possible shape manipulation" of Igarashi, Moscovich
//! & Hughes (SIGGRAPH 2005).
//!
//! A frame goes `rest → I → F → D` (paper Fig. 4):
//!
//! 1. **Intermediate shape `I`** (Igarashi 2005 §4.1, step 1). Every rest triangle
//!    `(v0, v1, v2)` expresses each of its corners in the frame of the opposite edge,
//!    `v2 = v0 + x·(v1 − v0) + y·R90(v1 − v0)`; the similarity-invariant energy
//!    `Σ ‖v2 − v2ᵈᵉˢⁱʳᵉᵈ‖²` over all triangles and corners is minimised subject to the
//!    handle positions. It couples the x and y coordinates: one sparse SPD system with
//!    the free vertices' coordinates interleaved (`x₀, y₀, x₁, y₁, …`).
//! 2. **Fitted triangles `F`** (Igarashi 2005 §4.2, step 2a; paper §7 eq. 4). Each
//!    source triangle is fitted to its triangle in `I` by rotation and translation only,
//!    with Horn's closed-form 2D rotation `ψ = atan2(Σ p̃ᵢ × qᵢ, Σ p̃ᵢ · qᵢ)` (`p̃` the
//!    centred source triangle, no SVD). ARAP fits the rest triangles; ASAP (§7) fits
//!    caller-given per-frame target triangles `f'`, keeping their size and shape.
//! 3. **Deformed shape `D`** (Igarashi 2005 §4.2, step 2b). The fitted triangles are
//!    glued together by least squares on every triangle edge,
//!    `Σ ‖(vᵢ − vⱼ) − (fᵢ − fⱼ)‖²`: a graph Laplacian, solved for x and y as two
//!    right-hand sides of one sparse SPD system.
//!
//! Both systems depend only on the rest mesh and the handle set, so [`Deformer::new`]
//! assembles and factors them once (sparse Cholesky with AMD ordering); a frame is
//! back-substitutions plus per-triangle work.
//!
//! **Handles.** By default handles are hard constraints: they are eliminated from both
//! systems (the unknowns are the non-handle vertices, and the handle columns move to the
//! right-hand side through a stored coupling block). With
//! [`HandleConstraint::Soft`] every vertex is an unknown and each handle adds
//! `w‖v − h‖²` to both energies (the factorisation includes it).
//!
//! **Unreferenced vertices** (used by no triangle) carry no energy; they are not
//! unknowns and are returned at their rest position, or at their handle's position if
//! they are handles. They do not count towards constraining any part of the mesh.
//!
//! **Well-posedness.** A similarity is fixed by two points, so step 1 needs each part of
//! the mesh that moves as one similarity to be pinned by two constrained vertices.
//! Triangles sharing an edge form such a part; parts that meet only at a vertex inherit
//! that vertex once it is pinned. [`Deformer::new`] checks this combinatorially before
//! factoring and names a vertex of the first part left free.
//!
//! Arrays are flat and row-major, as numpy lays them out: a point is `[f64; 2]`, a
//! triangle `[usize; 3]` of vertex indices (either orientation) and a target triangle
//! `[[f64; 2]; 3]` in the triangle's vertex order.

mod foldfree;
mod precompute;
mod solve;
pub(crate) mod sparse;
mod untangle;

use crate::error::{CoreError, Result};
use faer::c64;
use sparse::{Coupling, SpdFactor};
pub use untangle::{UntangleOptions, UntangleStats, Untangler};

/// How handle vertices constrain the deformation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum HandleConstraint {
    /// Handles are met exactly and eliminated from the linear systems.
    #[default]
    Hard,
    /// Handles are unknowns pulled towards their positions by `weight · ‖v − h‖²`,
    /// added to both energies (whose other terms are dimensionless per unit length²).
    Soft {
        /// Positive, finite weight `w`.
        weight: f64,
    },
}

/// Marks "no unknown" in the index maps.
const NONE: usize = usize::MAX;

/// The prefactored two-step ARAP / ASAP deformer (Igarashi et al. 2005; Hornung et al.
/// 2007 §6–§7). Build once per rest mesh and handle set, then call [`Deformer::solve`]
/// (ARAP) or [`Deformer::solve_targets`] (ASAP) per frame. Immutable after construction,
/// hence `Send + Sync`.
#[derive(Debug, Clone)]
pub struct Deformer {
    rest: Vec<[f64; 2]>,
    triangles: Vec<[usize; 3]>,
    handles: Vec<usize>,
    constraint: HandleConstraint,
    /// Per triangle, the unknown index of each corner (`NONE` for a hard handle).
    tri_unknowns: Vec<[usize; 3]>,
    /// Unknown index → vertex index.
    unknown_vertex: Vec<usize>,
    /// Soft handles only: the unknown index of each handle.
    handle_unknown: Vec<usize>,
    /// Unreferenced vertices that are handles: (vertex, handle index).
    loose_handles: Vec<(usize, usize)>,
    /// Rest triangles centred on their centroids (the ARAP fitting source).
    rest_centred: Vec<[[f64; 2]; 3]>,
    /// Step 1: the complex Hermitian similarity system, and its coupling to the complex
    /// hard-handle positions.
    step1: SpdFactor<c64>,
    step1_coupling: Coupling<c64>,
    /// Step 2: the edge Laplacian, and its coupling to the hard handles (one coordinate).
    step2: SpdFactor<f64>,
    step2_coupling: Coupling<f64>,
}

impl Deformer {
    /// Validate the rest mesh and the handles, assemble both energies and factor them.
    ///
    /// * `rest` — `(V, 2)` rest vertex positions, finite.
    /// * `triangles` — `(T, 3)` vertex indices, each `< V`, no repeated corner; no rest
    ///   triangle may be degenerate (zero area, or area below `1e-12` of its longest
    ///   edge squared, or longest edge below `1e-9` of the mesh's bounding-box diagonal).
    /// * `handles` — `(H,)` distinct vertex indices, `H ≥ 2`.
    ///
    /// Errors: [`CoreError::InvalidInput`] for malformed arrays, [`CoreError::Geometry`]
    /// for a degenerate rest triangle (naming it) and [`CoreError::Numerical`] where the
    /// handles leave part of the mesh free to rotate or scale (naming its size and a
    /// vertex in it) or a factorisation fails.
    pub fn new(
        rest: &[[f64; 2]],
        triangles: &[[usize; 3]],
        handles: &[usize],
        constraint: HandleConstraint,
    ) -> Result<Self> {
        precompute::build(rest, triangles, handles, constraint)
    }

    /// The number of vertices `V`.
    pub fn n_vertices(&self) -> usize {
        self.rest.len()
    }

    /// The number of triangles `T`.
    pub fn n_triangles(&self) -> usize {
        self.triangles.len()
    }

    /// The handle vertex indices, in the order handle positions are given.
    pub fn handle_indices(&self) -> &[usize] {
        &self.handles
    }

    /// Hard or soft handles, as built.
    pub fn constraint(&self) -> HandleConstraint {
        self.constraint
    }

    /// The rest vertex positions.
    pub fn rest_vertices(&self) -> &[[f64; 2]] {
        &self.rest
    }

    /// The triangles.
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }

    /// The sizes of the two factored systems: (step 1 complex unknowns, step 2 unknowns);
    /// both are the number of free vertices.
    pub fn system_sizes(&self) -> (usize, usize) {
        (self.step1.dim(), self.step2.dim())
    }

    /// ARAP (paper §6): deform for one frame of `(H, 2)` handle positions, fitting the
    /// rest triangles. Returns the `(V, 2)` deformed vertices `D`.
    pub fn solve(&self, handle_positions: &[[f64; 2]]) -> Result<Vec<[f64; 2]>> {
        let mut out = vec![[0.0; 2]; self.rest.len()];
        self.solve_into(handle_positions, None, &mut out)?;
        Ok(out)
    }

    /// ASAP (paper §7): deform for one frame, fitting the `(T, 3, 2)` per-frame target
    /// triangles `f'` (each rotated and translated onto `I`, keeping its size and shape).
    pub fn solve_targets(
        &self,
        handle_positions: &[[f64; 2]],
        targets: &[[[f64; 2]; 3]],
    ) -> Result<Vec<[f64; 2]>> {
        let mut out = vec![[0.0; 2]; self.rest.len()];
        self.solve_into(handle_positions, Some(targets), &mut out)?;
        Ok(out)
    }

    /// One frame into a caller-provided `(V, 2)` buffer: ARAP with `targets = None`,
    /// ASAP with `Some((T, 3, 2))`.
    pub fn solve_into(
        &self,
        handle_positions: &[[f64; 2]],
        targets: Option<&[[[f64; 2]; 3]]>,
        out: &mut [[f64; 2]],
    ) -> Result<()> {
        self.check_frame(handle_positions, targets, None)?;
        if out.len() != self.rest.len() {
            return Err(CoreError::InvalidInput(format!(
                "the output buffer holds {} points, expected {} (one per vertex)",
                out.len(),
                self.rest.len()
            )));
        }
        let mut ws = solve::Workspace::new(self);
        self.frame(&mut ws, handle_positions, targets, out);
        Ok(())
    }

    /// Many frames at once: `handle_positions` is `(F, H, 2)` flattened to `F·H` points,
    /// `targets` (ASAP) `(F, T, 3, 2)` flattened to `F·T` triangles; returns `(F, V, 2)`
    /// flattened to `F·V` points. Frame `f` equals `solve*` on frame `f`'s inputs.
    pub fn solve_many(
        &self,
        handle_positions: &[[f64; 2]],
        targets: Option<&[[[f64; 2]; 3]]>,
    ) -> Result<Vec<[f64; 2]>> {
        let h = self.handles.len();
        let (t, v) = (self.triangles.len(), self.rest.len());
        if handle_positions.len() % h != 0 {
            return Err(CoreError::InvalidInput(format!(
                "handle_positions holds {} points, not a whole number of frames of {h} handles",
                handle_positions.len()
            )));
        }
        let frames = handle_positions.len() / h;
        if let Some(tg) = targets {
            if tg.len() != frames * t {
                return Err(CoreError::InvalidInput(format!(
                    "targets hold {} triangles, expected {frames} frames × {t} triangles",
                    tg.len()
                )));
            }
        }
        for f in 0..frames {
            let tg = targets.map(|tg| &tg[f * t..(f + 1) * t]);
            self.check_frame(&handle_positions[f * h..(f + 1) * h], tg, Some(f))?;
        }
        let mut out = vec![[0.0; 2]; frames * v];
        let mut ws = solve::Workspace::new(self);
        for (f, frame_out) in out.chunks_exact_mut(v).enumerate() {
            let tg = targets.map(|tg| &tg[f * t..(f + 1) * t]);
            self.frame(
                &mut ws,
                &handle_positions[f * h..(f + 1) * h],
                tg,
                frame_out,
            );
        }
        Ok(out)
    }

    /// Step 1 only: the intermediate shape `I` for `(H, 2)` handle positions (paper
    /// Fig. 4 (b)); unreferenced vertices at rest (or at their handle).
    pub fn intermediate(&self, handle_positions: &[[f64; 2]]) -> Result<Vec<[f64; 2]>> {
        self.check_frame(handle_positions, None, None)?;
        let mut ws = solve::Workspace::new(self);
        self.step1_solve(&mut ws, handle_positions);
        Ok(ws.inter)
    }

    /// Validate one frame's inputs; `frame` numbers it within a batch.
    fn check_frame(
        &self,
        handle_positions: &[[f64; 2]],
        targets: Option<&[[[f64; 2]; 3]]>,
        frame: Option<usize>,
    ) -> Result<()> {
        let at = |what: &str, i: usize| match frame {
            Some(f) => format!("{what} of frame {f}: point {i}"),
            None => format!("{what} {i}"),
        };
        if handle_positions.len() != self.handles.len() {
            return Err(CoreError::InvalidInput(format!(
                "handle_positions holds {} points, expected {} (one per handle)",
                handle_positions.len(),
                self.handles.len()
            )));
        }
        if let Some(i) = handle_positions
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(CoreError::InvalidInput(format!(
                "{} is not finite (NaN or infinity)",
                at("handle_positions", i)
            )));
        }
        if let Some(tg) = targets {
            if tg.len() != self.triangles.len() {
                return Err(CoreError::InvalidInput(format!(
                    "target_triangles holds {} triangles, expected {} (one per triangle)",
                    tg.len(),
                    self.triangles.len()
                )));
            }
            if let Some(i) = tg
                .iter()
                .position(|t| !t.iter().flatten().all(|c| c.is_finite()))
            {
                return Err(CoreError::InvalidInput(format!(
                    "{} is not finite (NaN or infinity)",
                    at("target_triangles", i)
                )));
            }
        }
        Ok(())
    }
}

/// Convert signed indices (as numpy hands them over, `width` per row) into `usize`,
/// naming `what` and the offending row for a negative value. Upper bounds are checked by
/// the consumer ([`Deformer::new`]).
pub fn checked_indices(values: &[i64], what: &str, width: usize) -> Result<Vec<usize>> {
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            usize::try_from(v).map_err(|_| {
                CoreError::InvalidInput(match width {
                    0 | 1 => format!("{what} {i} is negative ({v})"),
                    _ => format!("{what} {} holds a negative index ({v})", i / width),
                })
            })
        })
        .collect()
}
