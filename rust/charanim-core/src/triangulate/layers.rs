//! Triangulating a layered template (paper §6): every layer is its own [`Region`],
//! triangulated separately, and the layers are *stitched* at shared vertices.
//!
//! # Stitching
//! Input points (outline, hole and interior points) with exactly the same coordinates in
//! several layers become one vertex of the combined mesh. Shared boundary polylines must
//! therefore be given with identical points in each layer; input points of different
//! layers that nearly coincide (closer than 1e-9 of the template's size) without being
//! identical are an error, as they almost always mean a mistyped shared boundary.
//!
//! A constraint edge (boundary edge or segment) whose two end points appear as an edge in
//! several layers is a *shared edge*. Refinement may split it, and two layers would split
//! it differently, so the layers are triangulated in rounds: after each round, the points
//! any layer added on a shared edge are inserted, with their exact coordinates, into that
//! edge in every layer, and the layers are triangulated again, until no layer adds a point
//! on a shared edge (usually after two or three rounds). Should that not happen within
//! [`MAX_ROUNDS`] - 1 rounds, a last round forbids splitting constraint edges at all
//! ([`LayeredTriangulation::constraints_kept`] is then `true`; triangles along boundaries
//! may miss the angle bound).

use std::collections::HashMap;

use super::validate::{self, position_key, Prepared};
use super::{run, Raw, RefineOptions, Region};
use crate::error::{CoreError, Result};
use crate::mesh::LayeredMesh;

/// Rounds of triangulation before the fallback round that keeps constraint edges whole.
pub const MAX_ROUNDS: usize = 6;

/// A triangulated, stitched layered template.
#[derive(Debug, Clone, PartialEq)]
pub struct LayeredTriangulation {
    /// The combined mesh; triangle layer ids follow the order of the input layers.
    pub mesh: LayeredMesh,
    /// Per layer, the combined-mesh vertex of every input point of that layer (outline
    /// rings, holes, then points, as given).
    pub input_index: Vec<Vec<usize>>,
    /// Per layer, per input segment, the combined-mesh vertices along the segment.
    pub segment_vertices: Vec<Vec<Vec<usize>>>,
    /// `false` when some layer's refinement stopped at the vertex cap.
    pub refinement_complete: bool,
    /// Number of triangulation rounds needed to make shared edges agree.
    pub rounds: usize,
    /// `true` when the fallback round (no constraint splitting) was used.
    pub constraints_kept: bool,
}

type EdgeKey = ((u64, u64), (u64, u64));

fn edge_key(a: [f64; 2], b: [f64; 2]) -> EdgeKey {
    let (ka, kb) = (position_key(a), position_key(b));
    if ka <= kb {
        (ka, kb)
    } else {
        (kb, ka)
    }
}

fn in_layer(l: usize, e: CoreError) -> CoreError {
    match e {
        CoreError::InvalidInput(m) => CoreError::InvalidInput(format!("layers[{l}]: {m}")),
        CoreError::Geometry(m) => CoreError::Geometry(format!("layers[{l}]: {m}")),
        CoreError::Numerical(m) => CoreError::Numerical(format!("layers[{l}]: {m}")),
    }
}

/// A layer's prepared input with the shared edges pre-split at the extra points.
struct Augmented {
    prep: Prepared,
    /// For each base constraint edge, the range of augmented edges it became.
    pieces: Vec<std::ops::Range<usize>>,
}

fn augment(base: &Prepared, extra: &HashMap<EdgeKey, Vec<[f64; 2]>>) -> Augmented {
    let mut pts = base.pts.clone();
    let mut ring_edges = Vec::new();
    let mut seg_edges = Vec::new();
    let mut ring_pieces = Vec::new();
    let mut seg_pieces = Vec::new();
    for (k, &[a, b]) in base.edges.iter().enumerate() {
        let (pa, pb) = (base.pts[a], base.pts[b]);
        let mut chain = vec![a];
        if let Some(xs) = extra.get(&edge_key(pa, pb)) {
            // Order the extra points from a to b.
            let d = [pb[0] - pa[0], pb[1] - pa[1]];
            let t = |p: &[f64; 2]| (p[0] - pa[0]) * d[0] + (p[1] - pa[1]) * d[1];
            let mut xs: Vec<[f64; 2]> = xs.clone();
            xs.sort_by(|p, q| t(p).total_cmp(&t(q)));
            for x in xs {
                chain.push(pts.len());
                pts.push(x);
            }
        }
        chain.push(b);
        let (list, pieces) = if k < base.n_ring_edges {
            (&mut ring_edges, &mut ring_pieces)
        } else {
            (&mut seg_edges, &mut seg_pieces)
        };
        let start = list.len();
        list.extend(chain.windows(2).map(|w| [w[0], w[1]]));
        pieces.push(start..list.len());
    }
    let n_ring_edges = ring_edges.len();
    let mut pieces = ring_pieces;
    pieces.extend(
        seg_pieces
            .into_iter()
            .map(|r| r.start + n_ring_edges..r.end + n_ring_edges),
    );
    let mut edges = ring_edges;
    edges.extend(seg_edges);
    let prep = Prepared {
        pts,
        edges,
        n_ring_edges,
        rings: base.rings.clone(),
        points_start: base.points_start,
        input_index: base.input_index.clone(),
    };
    Augmented { prep, pieces }
}

/// The output chain of base edge `k`: its pieces' chains joined.
fn base_chain(raw: &Raw, aug: &Augmented, k: usize) -> Vec<usize> {
    let mut chain: Vec<usize> = Vec::new();
    for piece in aug.pieces[k].clone() {
        let c = &raw.edge_chains[piece];
        let skip = usize::from(!chain.is_empty());
        chain.extend_from_slice(&c[skip..]);
    }
    chain
}

/// Triangulate every layer and stitch them into one [`LayeredMesh`]. See the module docs.
///
/// `options` apply to every layer; `max_vertices` caps each layer separately. Errors are
/// those of [`super::triangulate`], prefixed with `layers[i]: `, plus a
/// [`CoreError::Geometry`] for nearly but not exactly coincident points across layers.
pub fn triangulate_layers(
    layers: &[Region],
    options: &RefineOptions,
) -> Result<LayeredTriangulation> {
    validate::check_options(options)?;
    if layers.is_empty() {
        return Err(CoreError::InvalidInput("layers is empty".into()));
    }
    let bases: Vec<Prepared> = layers
        .iter()
        .enumerate()
        .map(|(l, r)| validate::prepare(r).map_err(|e| in_layer(l, e)))
        .collect::<Result<_>>()?;
    check_near_coincident(&bases)?;

    // Shared edges: constraint edges present in more than one layer.
    let mut edge_layers: HashMap<EdgeKey, Vec<usize>> = HashMap::new();
    for (l, base) in bases.iter().enumerate() {
        for &[a, b] in &base.edges {
            edge_layers
                .entry(edge_key(base.pts[a], base.pts[b]))
                .or_default()
                .push(l);
        }
    }
    let shared: std::collections::HashSet<EdgeKey> = edge_layers
        .into_iter()
        .filter(|(_, ls)| ls.len() > 1)
        .map(|(k, _)| k)
        .collect();

    let mut extra: HashMap<EdgeKey, Vec<[f64; 2]>> = HashMap::new();
    let mut rounds = 0;
    let mut keep;
    let (augs, raws) = loop {
        rounds += 1;
        keep = rounds == MAX_ROUNDS;
        let augs: Vec<Augmented> = bases.iter().map(|b| augment(b, &extra)).collect();
        let raws: Vec<Raw> = augs
            .iter()
            .enumerate()
            .map(|(l, a)| run(&a.prep, options, keep).map_err(|e| in_layer(l, e)))
            .collect::<Result<_>>()?;
        let mut changed = false;
        for (l, base) in bases.iter().enumerate() {
            for (k, &[a, b]) in base.edges.iter().enumerate() {
                let key = edge_key(base.pts[a], base.pts[b]);
                if !shared.contains(&key) {
                    continue;
                }
                let n_in = raws[l].n_inputs;
                for v in base_chain(&raws[l], &augs[l], k) {
                    if v >= n_in {
                        let p = raws[l].tri.vertices[v];
                        let list = extra.entry(key).or_default();
                        if !list.iter().any(|q| position_key(*q) == position_key(p)) {
                            list.push(p);
                            changed = true;
                        }
                    }
                }
            }
        }
        if !changed {
            break (augs, raws);
        }
        if keep {
            return Err(CoreError::Numerical(
                "internal error: refinement split a shared edge although told not to".into(),
            ));
        }
    };

    // Stitch: input points (including the shared-edge points) merge by exact position,
    // refinement points stay private to their layer.
    let mut vertices: Vec<[f64; 2]> = Vec::new();
    let mut at: HashMap<(u64, u64), usize> = HashMap::new();
    let mut triangles = Vec::new();
    let mut triangle_layer = Vec::new();
    let mut input_index = Vec::with_capacity(layers.len());
    let mut segment_vertices = Vec::with_capacity(layers.len());
    for (l, raw) in raws.iter().enumerate() {
        let map: Vec<usize> = raw
            .tri
            .vertices
            .iter()
            .enumerate()
            .map(|(v, &p)| {
                if v < raw.n_inputs {
                    *at.entry(position_key(p)).or_insert_with(|| {
                        vertices.push(p);
                        vertices.len() - 1
                    })
                } else {
                    vertices.push(p);
                    vertices.len() - 1
                }
            })
            .collect();
        triangles.extend(raw.tri.triangles.iter().map(|t| t.map(|v| map[v])));
        triangle_layer.extend(std::iter::repeat_n(l, raw.tri.triangles.len()));
        input_index.push(raw.tri.input_index.iter().map(|&v| map[v]).collect());
        let n_ring = bases[l].n_ring_edges;
        let segs = (n_ring..bases[l].edges.len())
            .map(|k| {
                base_chain(raw, &augs[l], k)
                    .into_iter()
                    .map(|v| map[v])
                    .collect()
            })
            .collect();
        segment_vertices.push(segs);
    }
    let refinement_complete = raws.iter().all(|r| r.tri.refinement_complete);
    let mesh = LayeredMesh::new(vertices, triangles, triangle_layer, layers.len())?;
    Ok(LayeredTriangulation {
        mesh,
        input_index,
        segment_vertices,
        refinement_complete,
        rounds,
        constraints_kept: keep,
    })
}

/// Input points of different layers closer than 1e-9 of the template's size but not
/// identical: a shared boundary given with slightly different coordinates.
fn check_near_coincident(bases: &[Prepared]) -> Result<()> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in bases.iter().flat_map(|b| &b.pts) {
        for i in 0..2 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    let tol = 1e-9 * ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt();
    let cell = |p: [f64; 2]| {
        (
            ((p[0] - lo[0]) / tol).floor() as i64,
            ((p[1] - lo[1]) / tol).floor() as i64,
        )
    };
    let mut grid: HashMap<(i64, i64), Vec<(usize, usize)>> = HashMap::new();
    for (l, b) in bases.iter().enumerate() {
        for (v, &p) in b.pts.iter().enumerate() {
            grid.entry(cell(p)).or_default().push((l, v));
        }
    }
    for (l, b) in bases.iter().enumerate() {
        for &p in &b.pts {
            let (cx, cy) = cell(p);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for &(m, w) in grid.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                        if m <= l {
                            continue;
                        }
                        let q = bases[m].pts[w];
                        let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
                        if d > 0.0 && d <= tol {
                            return Err(CoreError::Geometry(format!(
                                "layers[{l}] point {p:?} and layers[{m}] point {q:?} nearly \
                                 coincide (distance {d:e}); shared boundaries must use \
                                 identical coordinates"
                            )));
                        }
                    }
                }
            }
        }
    }
    Ok(())
}
