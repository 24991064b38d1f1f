//! Everything [`Deformer::new`] does once: validate the rest mesh and handles, check that
//! the handles pin every part of the mesh, number the unknowns, assemble the step 1
//! similarity energy and the step 2 edge Laplacian (Igarashi et al. 2005 §4.1–§4.2) and
//! factor both.

use faer::c64;

use super::sparse::{Coupling, SpdFactor};
use super::{Deformer, HandleConstraint, NONE};
use crate::error::{CoreError, Result};

/// A triangle's three corner rotations `(a, b, c)`: corner `c` is expressed in the frame
/// of the edge `a → b` (Igarashi 2005 §4.1 does this for every vertex of a triangle).
const CORNERS: [(usize, usize, usize); 3] = [(0, 1, 2), (1, 2, 0), (2, 0, 1)];
/// The three edges of a triangle, for the step 2 fit.
pub(super) const EDGES: [(usize, usize); 3] = [(0, 1), (1, 2), (2, 0)];

/// Relative area below which a rest triangle is a sliver: `|cross| ≤ SLIVER · l²_max`.
const SLIVER: f64 = 1e-12;
/// Relative size below which a rest triangle is a point: `l_max ≤ TINY · diagonal`.
const TINY: f64 = 1e-9;

pub(super) fn build(
    rest: &[[f64; 2]],
    triangles: &[[usize; 3]],
    handles: &[usize],
    constraint: HandleConstraint,
) -> Result<Deformer> {
    let n_v = rest.len();
    validate(rest, triangles, handles, constraint)?;

    let mut referenced = vec![false; n_v];
    for tri in triangles {
        for &v in tri {
            referenced[v] = true;
        }
    }
    let mut handle_of = vec![NONE; n_v];
    for (h, &v) in handles.iter().enumerate() {
        handle_of[v] = h;
    }
    check_pinned(n_v, triangles, &referenced, &handle_of)?;

    // Unknowns: referenced vertices, less the hard handles.
    let soft_weight = match constraint {
        HandleConstraint::Hard => None,
        HandleConstraint::Soft { weight } => Some(weight),
    };
    let mut unknown_of = vec![NONE; n_v];
    let mut unknown_vertex = Vec::with_capacity(n_v);
    for v in 0..n_v {
        if referenced[v] && (soft_weight.is_some() || handle_of[v] == NONE) {
            unknown_of[v] = unknown_vertex.len();
            unknown_vertex.push(v);
        }
    }
    let n_u = unknown_vertex.len();
    let tri_unknowns: Vec<[usize; 3]> =
        triangles.iter().map(|t| t.map(|v| unknown_of[v])).collect();
    let tri_handles: Vec<[usize; 3]> = triangles
        .iter()
        .map(|t| {
            t.map(|v| {
                if soft_weight.is_some() {
                    NONE
                } else {
                    handle_of[v]
                }
            })
        })
        .collect();
    let handle_unknown: Vec<usize> = match soft_weight {
        Some(_) => handles.iter().map(|&v| unknown_of[v]).collect(),
        None => Vec::new(),
    };
    let loose_handles: Vec<(usize, usize)> = handles
        .iter()
        .enumerate()
        .filter(|&(_, &v)| !referenced[v])
        .map(|(h, &v)| (v, h))
        .collect();

    // Step 1: Σ over triangles of the local 3 × 3 Hermitian similarity energy on complex
    // coordinates z = x + iy (the 2V real system in its block form [[A, −B], [B, A]]).
    let mut a1: Vec<(usize, usize, c64)> = Vec::with_capacity(triangles.len() * 6 + handles.len());
    let mut c1 = Vec::new();
    for (t, tri) in triangles.iter().enumerate() {
        let k = similarity_block(tri.map(|v| rest[v]));
        for l_row in 0..3 {
            let ur = tri_unknowns[t][l_row];
            if ur == NONE {
                continue;
            }
            for l_col in 0..3 {
                let (uc, hc) = (tri_unknowns[t][l_col], tri_handles[t][l_col]);
                if uc != NONE {
                    if ur >= uc {
                        a1.push((ur, uc, k[l_row][l_col]));
                    }
                } else if hc != NONE {
                    c1.push((ur, hc, k[l_row][l_col]));
                }
            }
        }
    }
    // Step 2: the edge Laplacian, one coordinate (x and y are two right-hand sides).
    let mut a2 = Vec::with_capacity(triangles.len() * 6 + handles.len());
    let mut c2 = Vec::new();
    for t in 0..triangles.len() {
        for (i, j) in EDGES {
            for (a, b) in [(i, j), (j, i)] {
                let ua = tri_unknowns[t][a];
                if ua == NONE {
                    continue;
                }
                a2.push((ua, ua, 1.0));
                let ub = tri_unknowns[t][b];
                if ub != NONE {
                    if ua >= ub {
                        a2.push((ua, ub, -1.0));
                    }
                } else if tri_handles[t][b] != NONE {
                    c2.push((ua, tri_handles[t][b], -1.0));
                }
            }
        }
    }
    if let Some(w) = soft_weight {
        for &u in handle_unknown.iter().filter(|&&u| u != NONE) {
            a1.push((u, u, c64::new(w, 0.0)));
            a2.push((u, u, w));
        }
    }
    let step1 = SpdFactor::new(n_u, &a1, "step 1 (similarity) system")?;
    drop(a1);
    let step2 = SpdFactor::new(n_u, &a2, "step 2 (edge fit) system")?;

    let rest_centred = triangles
        .iter()
        .map(|tri| centred(tri.map(|v| rest[v])))
        .collect();
    Ok(Deformer {
        rest: rest.to_vec(),
        triangles: triangles.to_vec(),
        handles: handles.to_vec(),
        constraint,
        tri_unknowns,
        unknown_vertex,
        handle_unknown,
        loose_handles,
        rest_centred,
        step1,
        step1_coupling: Coupling::new(handles.len(), c1),
        step2,
        step2_coupling: Coupling::new(handles.len(), c2),
    })
}

/// The triangle moved so that its centroid is the origin.
pub(super) fn centred(p: [[f64; 2]; 3]) -> [[f64; 2]; 3] {
    let cx = (p[0][0] + p[1][0] + p[2][0]) / 3.0;
    let cy = (p[0][1] + p[1][1] + p[2][1]) / 3.0;
    p.map(|q| [q[0] - cx, q[1] - cy])
}

/// The local 3 × 3 Hermitian matrix `K = Σ_corners βᴴ β` of Igarashi 2005 §4.1 for rest
/// triangle `p`, on complex coordinates `z = x + iy`: with `e = p_b − p_a` and
/// `p_c = p_a + x e + y R90 e`, i.e. `p_c = p_a + w (p_b − p_a)` for `w = x + iy` (`R90` is
/// multiplication by `i`), the corner residual `z_c − z_a − w (z_b − z_a)` is `β · z`
/// with `β_a = w − 1`, `β_b = −w`, `β_c = 1`.
fn similarity_block(p: [[f64; 2]; 3]) -> [[c64; 3]; 3] {
    let mut k = [[c64::new(0.0, 0.0); 3]; 3];
    for (a, b, c) in CORNERS {
        let e = [p[b][0] - p[a][0], p[b][1] - p[a][1]];
        let d = [p[c][0] - p[a][0], p[c][1] - p[a][1]];
        let n2 = e[0] * e[0] + e[1] * e[1];
        let w = c64::new(
            (d[0] * e[0] + d[1] * e[1]) / n2,
            (e[0] * d[1] - e[1] * d[0]) / n2,
        );
        let beta = [(a, w - 1.0), (b, -w), (c, c64::new(1.0, 0.0))];
        for &(i, bi) in &beta {
            for &(j, bj) in &beta {
                k[i][j] += bi.conj() * bj;
            }
        }
    }
    k
}

fn validate(
    rest: &[[f64; 2]],
    triangles: &[[usize; 3]],
    handles: &[usize],
    constraint: HandleConstraint,
) -> Result<()> {
    let bad = |m: String| Err(CoreError::InvalidInput(m));
    let n_v = rest.len();
    if n_v == 0 {
        return bad("rest_vertices is empty".into());
    }
    if let Some(i) = rest.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return bad(format!("rest_vertices {i} is not finite (NaN or infinity)"));
    }
    if triangles.is_empty() {
        return bad("triangles is empty".into());
    }
    for (t, tri) in triangles.iter().enumerate() {
        if let Some(&v) = tri.iter().find(|&&v| v >= n_v) {
            return bad(format!(
                "triangles {t} refers to vertex {v}, out of range for {n_v} rest vertices"
            ));
        }
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
            return bad(format!("triangles {t} repeats a vertex: {tri:?}"));
        }
    }
    if handles.len() < 2 {
        return bad(format!(
            "at least 2 handles are needed (a similarity is fixed by two points), got {}",
            handles.len()
        ));
    }
    let mut seen = vec![NONE; n_v];
    for (h, &v) in handles.iter().enumerate() {
        if v >= n_v {
            return bad(format!(
                "handle_indices {h} is vertex {v}, out of range for {n_v} rest vertices"
            ));
        }
        if seen[v] != NONE {
            return bad(format!(
                "handle_indices {h} repeats vertex {v} (also handle {})",
                seen[v]
            ));
        }
        seen[v] = h;
    }
    if let HandleConstraint::Soft { weight } = constraint {
        if !(weight.is_finite() && weight > 0.0) {
            return bad(format!(
                "handle_weight must be positive and finite, got {weight}"
            ));
        }
    }

    // Degenerate rest triangles, relative to their own size and to the mesh's.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for tri in triangles {
        for &v in tri {
            for c in 0..2 {
                lo[c] = lo[c].min(rest[v][c]);
                hi[c] = hi[c].max(rest[v][c]);
            }
        }
    }
    let diagonal = (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
    for (t, tri) in triangles.iter().enumerate() {
        let p = tri.map(|v| rest[v]);
        let e1 = [p[1][0] - p[0][0], p[1][1] - p[0][1]];
        let e2 = [p[2][0] - p[0][0], p[2][1] - p[0][1]];
        let cross = (e1[0] * e2[1] - e1[1] * e2[0]).abs();
        let longest2 = EDGES
            .iter()
            .map(|&(i, j)| (p[i][0] - p[j][0]).powi(2) + (p[i][1] - p[j][1]).powi(2))
            .fold(0.0, f64::max);
        if cross <= SLIVER * longest2 || longest2.sqrt() <= TINY * diagonal {
            return Err(CoreError::Geometry(format!(
                "rest triangle {t} (vertices {tri:?}) is degenerate: its area is zero or \
                 negligible relative to its edges or to the mesh"
            )));
        }
    }
    Ok(())
}

/// Check that the handles pin every part of the mesh for step 1.
///
/// Triangles that share an edge move by one common similarity in the null space of the
/// step 1 energy, so each such edge-connected part needs two pinned vertices. Pinned
/// vertices are the (referenced) handles, plus every vertex of a part that is already
/// pinned: parts touching at a vertex pin one another in turn. Whatever is left unpinned
/// would make the step 1 matrix singular; report it before factoring.
fn check_pinned(
    n_v: usize,
    triangles: &[[usize; 3]],
    referenced: &[bool],
    handle_of: &[usize],
) -> Result<()> {
    let n_t = triangles.len();
    // Edge-connected parts: union-find over triangles sharing an (undirected) edge.
    let mut edges: Vec<(usize, usize, usize)> = Vec::with_capacity(3 * n_t);
    for (t, tri) in triangles.iter().enumerate() {
        for (i, j) in EDGES {
            let (a, b) = (tri[i].min(tri[j]), tri[i].max(tri[j]));
            edges.push((a, b, t));
        }
    }
    edges.sort_unstable();
    let mut parent: Vec<usize> = (0..n_t).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for w in edges.windows(2) {
        if (w[0].0, w[0].1) == (w[1].0, w[1].1) {
            let (ra, rb) = (find(&mut parent, w[0].2), find(&mut parent, w[1].2));
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    // (part, vertex) incidences, deduplicated; parts numbered by their root triangle.
    let mut inc: Vec<(usize, usize)> = Vec::with_capacity(3 * n_t);
    for (t, tri) in triangles.iter().enumerate() {
        let root = find(&mut parent, t);
        inc.extend(tri.iter().map(|&v| (root, v)));
    }
    inc.sort_unstable();
    inc.dedup();
    // Part → vertices and vertex → parts, both compressed.
    let mut part_start = vec![NONE; n_t + 1];
    for (k, &(p, _)) in inc.iter().enumerate().rev() {
        part_start[p] = k;
    }
    let mut part_end = vec![0usize; n_t];
    for (k, &(p, _)) in inc.iter().enumerate() {
        part_end[p] = k + 1;
    }
    let mut v_ptr = vec![0usize; n_v + 1];
    for &(_, v) in &inc {
        v_ptr[v + 1] += 1;
    }
    for v in 0..n_v {
        v_ptr[v + 1] += v_ptr[v];
    }
    let mut v_parts = vec![0usize; inc.len()];
    let mut fill = v_ptr.clone();
    for &(p, v) in &inc {
        v_parts[fill[v]] = p;
        fill[v] += 1;
    }

    let mut pinned: Vec<bool> = (0..n_v)
        .map(|v| referenced[v] && handle_of[v] != NONE)
        .collect();
    let mut count = vec![0usize; n_t];
    for &(p, v) in &inc {
        if pinned[v] {
            count[p] += 1;
        }
    }
    let mut done = vec![false; n_t];
    let mut queue: Vec<usize> = (0..n_t)
        .filter(|&p| part_start[p] != NONE && count[p] >= 2)
        .collect();
    while let Some(p) = queue.pop() {
        if done[p] {
            continue;
        }
        done[p] = true;
        for &(_, v) in &inc[part_start[p]..part_end[p]] {
            if pinned[v] {
                continue;
            }
            pinned[v] = true;
            for &q in &v_parts[v_ptr[v]..v_ptr[v + 1]] {
                count[q] += 1;
                if count[q] == 2 && !done[q] {
                    queue.push(q);
                }
            }
        }
    }
    for t in 0..n_t {
        let p = find(&mut parent, t);
        if !done[p] {
            let size = part_end[p] - part_start[p];
            let vertex = inc[part_start[p]].1;
            return Err(CoreError::Numerical(format!(
                "the handles leave part of the mesh unconstrained: the {size} vertices \
                 connected to vertex {vertex} (triangle {t}) hold {} pinned vertex/vertices, \
                 but a similarity needs 2; add handles there",
                count[p]
            )));
        }
    }
    Ok(())
}
