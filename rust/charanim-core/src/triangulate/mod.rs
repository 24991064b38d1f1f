//! Constrained Delaunay triangulation of shape-template regions with quality refinement
//! (paper §6: "each layer of a template consists of a triangulated set of vertices
//! representing the shape boundary and skeleton joints"; "we place additional constraint
//! vertices along each skeleton bone, and refine the template triangulation accordingly").
//!
//! A [`Region`] is one or more outline polygons with holes, interior (Steiner) points and
//! constraint segments between those points (the bones, split at the extra constraint
//! vertices). [`triangulate`] checks it (see `validate`: bad input is an error, never a
//! panic), builds spade's `ConstrainedDelaunayTriangulation`, refines it (Ruppert/Chew via
//! spade's `refine`: minimum angle, maximum area, vertex cap) and keeps the triangles
//! inside the outline and outside the holes. With constraint segments, spade refines its
//! whole working triangulation, which then also holds the corners of a frame around the
//! region (see `frame`), so that the refinement's density follows the input alone.
//!
//! # Conventions
//! * **Vertex order.** The output starts with the input points, deduplicated, in input
//!   order: outline rings, then holes, then `points`; vertices added by refinement follow.
//!   [`Triangulation::input_index`] maps every input point to its output vertex (they are
//!   `0..N` unless a ring repeated a point, see `validate`).
//! * **Orientation.** Every output triangle `[a, b, c]` has positive signed area
//!   `(b - a) × (c - a) > 0` in the coordinates given: counter-clockwise with y up, hence
//!   clockwise *on screen* for image coordinates with y down.
//! * **Constraints.** Refinement may split boundary edges and segments; each input segment
//!   stays a chain of mesh edges, returned in [`Triangulation::segment_vertices`].
//! * **Angle bound.** Input angles smaller than `min_angle_deg` (sharp outline corners,
//!   bones meeting at an acute angle) cannot be improved; triangles there may stay sharper.

mod layers;
mod predicates;
#[cfg(test)]
mod tests;
mod validate;

use std::collections::HashMap;

use spade::handles::FixedVertexHandle;
use spade::{
    AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation as _,
};

use crate::error::{CoreError, Result};
pub use layers::{triangulate_layers, LayeredTriangulation};

/// One region to triangulate: a template layer.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Region {
    /// Outer boundaries: one or more simple polygons, disjoint, not nested; any orientation;
    /// implicitly closed (a repeated closing point is dropped).
    pub outline: Vec<Vec<[f64; 2]>>,
    /// Holes: simple polygons, each inside one outline polygon, disjoint from everything.
    pub holes: Vec<Vec<[f64; 2]>>,
    /// Interior points (joints, extra bone vertices, Steiner points), strictly inside.
    pub points: Vec<[f64; 2]>,
    /// Constraint segments as pairs of indices into `points`; they may share end points
    /// but must not cross or touch otherwise.
    pub segments: Vec<[usize; 2]>,
}

/// Quality targets of the refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineOptions {
    /// Smallest angle to aim for, in degrees (0 disables; at most 35; ≤ 30 recommended).
    pub min_angle_deg: f64,
    /// Largest allowed triangle area, if any.
    pub max_area: Option<f64>,
    /// Hard cap on the number of vertices of spade's working triangulation, which also
    /// covers the region's convex hull (and, with segments, a frame around it), so the
    /// output never has more. `None`: spade's default of eleven times the input size.
    pub max_vertices: Option<usize>,
}

impl Default for RefineOptions {
    fn default() -> Self {
        Self {
            min_angle_deg: 20.0,
            max_area: None,
            max_vertices: None,
        }
    }
}

/// A triangulated region.
#[derive(Debug, Clone, PartialEq)]
pub struct Triangulation {
    /// Vertex positions; the input points come first (see the module docs).
    pub vertices: Vec<[f64; 2]>,
    /// Triangles with positive signed area, all inside the region.
    pub triangles: Vec<[usize; 3]>,
    /// Output vertex of every input point: outline rings, holes, then `points`, as given.
    pub input_index: Vec<usize>,
    /// For every input segment, the output vertices along it from its first end point to
    /// its second (refinement may have split it).
    pub segment_vertices: Vec<Vec<usize>>,
    /// `false` when refinement stopped at the vertex cap before meeting the quality targets.
    pub refinement_complete: bool,
}

/// Triangulate and refine one region. See the module docs for the conventions.
///
/// # Errors
/// [`CoreError::InvalidInput`] for non-finite coordinates, bad indices and options;
/// [`CoreError::Geometry`] for degenerate or intersecting outlines, holes outside,
/// points outside or on the boundary, crossing segments; both name the input.
pub fn triangulate(region: &Region, options: &RefineOptions) -> Result<Triangulation> {
    validate::check_options(options)?;
    let prep = validate::prepare(region)?;
    Ok(run(&prep, options, false)?.tri)
}

/// What `run` returns: the triangulation plus, for every constraint edge of the prepared
/// input (ring edges, then segments), its chain of output vertices.
pub(crate) struct Raw {
    pub tri: Triangulation,
    pub edge_chains: Vec<Vec<usize>>,
    pub n_inputs: usize,
}

type Cdt = ConstrainedDelaunayTriangulation<Point2<f64>>;

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Triangulate a checked region. `keep_constraints` forbids refinement to split any
/// constraint edge (used to make shared layer boundaries agree, see `layers`).
pub(crate) fn run(
    prep: &validate::Prepared,
    options: &RefineOptions,
    keep_constraints: bool,
) -> Result<Raw> {
    let n_in = prep.pts.len();
    if let Some(cap) = options.max_vertices {
        if cap < n_in {
            return Err(CoreError::InvalidInput(format!(
                "max_vertices = {cap} is below the number of input points ({n_in})"
            )));
        }
    }
    let mut verts: Vec<Point2<f64>> = prep.pts.iter().map(|p| Point2::new(p[0], p[1])).collect();
    let edges = prep.edges.clone();
    let has_segments = prep.edges.len() > prep.n_ring_edges;
    if has_segments {
        // See `frame`: with bones the working triangulation's outer faces are refined too.
        verts.extend(frame(&prep.pts).map(|p| Point2::new(p[0], p[1])));
    }
    let n_work = verts.len();

    // Spade is called behind catch_unwind: the checks above should leave it nothing to panic
    // about, but a residual panic must become an error, not an abort across FFI.
    let outcome = std::panic::catch_unwind(move || {
        let mut conflicts = 0usize;
        let mut cdt = Cdt::try_bulk_load_cdt(verts, edges, |_| conflicts += 1)
            .map_err(|e| CoreError::Geometry(format!("spade rejected the input: {e:?}")))?;
        if conflicts > 0 {
            return Err(CoreError::Geometry(format!(
                "{conflicts} constraint edge(s) intersect others (found by spade)"
            )));
        }
        let mut params = RefinementParameters::<f64>::new()
            .with_angle_limit(AngleLimit::from_deg(options.min_angle_deg))
            // Spade's inside/outside peeling counts every constraint crossing, which
            // interior bones would confuse; with bones the whole hull is refined instead.
            .exclude_outer_faces(!has_segments);
        if let Some(a) = options.max_area {
            params = params.with_max_allowed_area(a);
        }
        if let Some(cap) = options.max_vertices {
            params = params.with_max_additional_vertices(cap.saturating_sub(n_work));
        }
        if keep_constraints {
            params = params.keep_constraint_edges();
        }
        let result = cdt.refine(params);
        Ok((cdt, result.refinement_complete))
    });
    let (cdt, complete) = match outcome {
        Ok(r) => r?,
        Err(payload) => {
            return Err(CoreError::Numerical(format!(
                "triangulation failed inside spade: {}",
                panic_message(payload.as_ref())
            )))
        }
    };
    if cdt.num_vertices() < n_work {
        return Err(CoreError::Numerical(
            "spade merged distinct input points".into(),
        ));
    }
    extract(prep, &cdt, complete)
}

/// The four corners of a rectangle around `pts`, a tenth of their bounding box's diagonal
/// beyond it on every side.
///
/// Spade refines its whole working triangulation unless told to exclude the outer faces,
/// and its peeling of the outer faces counts every constraint crossing, which interior
/// bones confuse; so with bones everything inside the convex hull is refined. The hull's
/// edges are then fixed edges of the refinement although they are no part of the input,
/// and where one passes a hair's breadth from an outline vertex (a flat sole along the
/// edge from heel to toe) the sliver between them is a feature of that size: Ruppert's
/// refinement resolves it, splitting the outline edge again and again and leaving
/// triangles of a thousandth of a square pixel inside. With the frame's corners in the
/// triangulation the hull is the frame, no closer to any input point than the margin, so
/// the refinement's density follows the input alone; the frame and the faces outside the
/// outline are dropped afterwards (see `extract`).
fn frame(pts: &[[f64; 2]]) -> [[f64; 2]; 4] {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in pts {
        for i in 0..2 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    let m = 0.1 * (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
    // Spade refuses coordinates too close to zero (and the input's are fine).
    let c = |x: f64| {
        if x.abs() < spade::MIN_ALLOWED_VALUE {
            0.0
        } else {
            x
        }
    };
    let (x0, y0, x1, y1) = (c(lo[0] - m), c(lo[1] - m), c(hi[0] + m), c(hi[1] + m));
    [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

/// Walk the constraint graph from `from` through refinement vertices (index >= n_in,
/// which lie on exactly one constraint) to `to`.
fn constraint_chain(
    adj: &HashMap<usize, Vec<usize>>,
    n_in: usize,
    from: usize,
    to: usize,
) -> Option<Vec<usize>> {
    for &first in adj.get(&from)? {
        let mut chain = vec![from];
        let (mut prev, mut cur) = (from, first);
        while cur >= n_in {
            chain.push(cur);
            let next = adj.get(&cur)?.iter().copied().find(|&n| n != prev)?;
            prev = cur;
            cur = next;
        }
        if cur == to {
            chain.push(to);
            return Some(chain);
        }
    }
    None
}

fn extract(prep: &validate::Prepared, cdt: &Cdt, complete: bool) -> Result<Raw> {
    let n_in = prep.pts.len();
    let nv = cdt.num_vertices();
    // Constraint graph, then the chain of every input constraint edge.
    let mut adj: HashMap<usize, Vec<usize>> = HashMap::new();
    for e in cdt.undirected_edges() {
        if e.is_constraint_edge() {
            let [a, b] = e.vertices().map(|v| v.fix().index());
            adj.entry(a).or_default().push(b);
            adj.entry(b).or_default().push(a);
        }
    }
    let mut chains = Vec::with_capacity(prep.edges.len());
    for &[a, b] in &prep.edges {
        let chain = constraint_chain(&adj, n_in, a, b).ok_or_else(|| {
            CoreError::Numerical(format!("internal error: constraint edge {a}-{b} was lost"))
        })?;
        chains.push(chain);
    }
    // Inside = odd number of boundary crossings from the outer face. Only sub-edges of ring
    // edges count, so dangling bones inside do not flip the parity.
    let mut boundary: std::collections::HashSet<(usize, usize)> = Default::default();
    for chain in &chains[..prep.n_ring_edges] {
        for w in chain.windows(2) {
            boundary.insert((w[0].min(w[1]), w[0].max(w[1])));
        }
    }
    // Seed the faces along the convex hull, then flood across inner edges.
    let is_boundary = |a: usize, b: usize| boundary.contains(&(a.min(b), a.max(b)));
    let mut parity: Vec<Option<bool>> = vec![None; cdt.num_all_faces()];
    let mut stack = Vec::new();
    for h in cdt.convex_hull() {
        for side in [h, h.rev()] {
            if let Some(f) = side.face().as_inner() {
                let [a, b] = [side.from().fix().index(), side.to().fix().index()];
                if parity[f.fix().index()].is_none() {
                    parity[f.fix().index()] = Some(is_boundary(a, b));
                    stack.push(f.fix());
                }
            }
        }
    }
    while let Some(f) = stack.pop() {
        let p = parity[f.index()].unwrap_or(false);
        for e in cdt.face(f).adjacent_edges() {
            if let Some(other) = e.rev().face().as_inner() {
                if parity[other.fix().index()].is_some() {
                    continue;
                }
                let [a, b] = [e.from().fix().index(), e.to().fix().index()];
                parity[other.fix().index()] = Some(p ^ is_boundary(a, b));
                stack.push(other.fix());
            }
        }
    }
    // Keep inside faces; number used refinement vertices after the inputs.
    let mut new_index = vec![usize::MAX; nv];
    for (v, slot) in new_index.iter_mut().enumerate().take(n_in) {
        *slot = v;
    }
    let mut vertices: Vec<[f64; 2]> = prep.pts.clone();
    let mut tris_raw = Vec::new();
    for f in cdt.inner_faces() {
        if parity[f.fix().index()] != Some(true) {
            continue;
        }
        tris_raw.push(f.vertices().map(|v| v.fix().index()));
    }
    let mut used = vec![false; nv];
    for t in &tris_raw {
        for &v in t {
            used[v] = true;
        }
    }
    if let Some(v) = (0..n_in).find(|&v| !used[v]) {
        return Err(CoreError::Numerical(format!(
            "internal error: input vertex {v} is in no inside triangle"
        )));
    }
    for v in n_in..nv {
        if used[v] {
            new_index[v] = vertices.len();
            let p = cdt.vertex(FixedVertexHandle::from_index(v)).position();
            vertices.push([p.x, p.y]);
        }
    }
    let mut triangles = Vec::with_capacity(tris_raw.len());
    for t in tris_raw {
        let mut t = t.map(|v| new_index[v]);
        if crate::mesh::signed_area2(vertices[t[0]], vertices[t[1]], vertices[t[2]]) < 0.0 {
            t.swap(1, 2);
        }
        triangles.push(t);
    }
    let map_chain = |c: &Vec<usize>| c.iter().map(|&v| new_index[v]).collect::<Vec<_>>();
    let edge_chains: Vec<Vec<usize>> = chains.iter().map(map_chain).collect();
    let segment_vertices = edge_chains[prep.n_ring_edges..].to_vec();
    Ok(Raw {
        tri: Triangulation {
            vertices,
            triangles,
            input_index: prep.input_index.clone(),
            segment_vertices,
            refinement_complete: complete,
        },
        edge_chains,
        n_inputs: n_in,
    })
}
