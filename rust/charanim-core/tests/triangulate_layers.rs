//! Layered templates: layers triangulated separately and stitched at shared vertices.

use std::collections::{HashMap, HashSet};

use charanim_core::mesh::signed_area2;
use charanim_core::triangulate::{triangulate_layers, RefineOptions, Region};
use charanim_core::CoreError;

fn ring_area(r: &[[f64; 2]]) -> f64 {
    let n = r.len();
    0.5 * (0..n)
        .map(|i| signed_area2([0.0, 0.0], r[i], r[(i + 1) % n]))
        .sum::<f64>()
}

fn min_angle(p: [[f64; 2]; 3]) -> f64 {
    (0..3)
        .map(|k| {
            let (a, b, c) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
            let (u, w) = ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
            (u[0] * w[1] - u[1] * w[0])
                .abs()
                .atan2(u[0] * w[0] + u[1] * w[1])
                .to_degrees()
        })
        .fold(f64::INFINITY, f64::min)
}

fn region(outline: &[[f64; 2]]) -> Region {
    Region {
        outline: vec![outline.to_vec()],
        ..Default::default()
    }
}

/// Two squares side by side sharing the polyline x = 20 (with an inner point on it).
fn side_by_side() -> Vec<Region> {
    vec![
        region(&[
            [0.0, 0.0],
            [20.0, 0.0],
            [20.0, 7.0],
            [20.0, 20.0],
            [0.0, 20.0],
        ]),
        region(&[
            [20.0, 0.0],
            [40.0, 0.0],
            [40.0, 20.0],
            [20.0, 20.0],
            [20.0, 7.0],
        ]),
    ]
}

/// A torso and an arm layer overlapping it near the shoulder, sharing the shoulder edge
/// (30,40)-(40,40) and the vertex (40,30); the arm carries a bone.
fn torso_and_arm() -> Vec<Region> {
    let torso = region(&[
        [0.0, 0.0],
        [40.0, 0.0],
        [40.0, 30.0],
        [40.0, 40.0],
        [30.0, 40.0],
        [0.0, 40.0],
    ]);
    let mut arm = region(&[
        [30.0, 40.0],
        [32.0, 32.0],
        [40.0, 30.0],
        [80.0, 30.0],
        [80.0, 40.0],
        [40.0, 40.0],
    ]);
    arm.points = vec![[36.0, 36.0], [55.0, 35.0], [76.0, 35.0]];
    arm.segments = vec![[0, 1], [1, 2]];
    vec![torso, arm]
}

fn check_layers(layers: &[Region], opts: &RefineOptions) {
    let lt = triangulate_layers(layers, opts).unwrap();
    let m = &lt.mesh;
    assert!(lt.refinement_complete);
    assert!(!lt.constraints_kept, "needed the fallback round");
    let v = m.vertices();
    // Input points keep their positions; identical inputs across layers share one vertex.
    let mut by_pos: HashMap<(u64, u64), usize> = HashMap::new();
    for (l, layer) in layers.iter().enumerate() {
        let inputs: Vec<[f64; 2]> = layer
            .outline
            .iter()
            .chain(&layer.holes)
            .flatten()
            .chain(&layer.points)
            .copied()
            .collect();
        for (i, p) in inputs.iter().enumerate() {
            let vi = lt.input_index[l][i];
            assert_eq!(v[vi], *p);
            let key = (p[0].to_bits(), p[1].to_bits());
            assert_eq!(
                *by_pos.entry(key).or_insert(vi),
                vi,
                "shared point {p:?} not stitched"
            );
        }
    }
    // No two distinct vertices of different layers within tolerance, unless stitched.
    for a in 0..v.len() {
        for b in a + 1..v.len() {
            let d = ((v[a][0] - v[b][0]).powi(2) + (v[a][1] - v[b][1]).powi(2)).sqrt();
            assert!(
                d > 1e-9,
                "vertices {a} and {b} coincide but are not stitched"
            );
        }
    }
    for (l, layer) in layers.iter().enumerate() {
        // Each layer covers exactly its region.
        let expected: f64 = layer
            .outline
            .iter()
            .map(|r| ring_area(r).abs())
            .sum::<f64>()
            - layer.holes.iter().map(|r| ring_area(r).abs()).sum::<f64>();
        assert!((m.layer_area(l) - expected).abs() <= 1e-9 * expected);
        // The layer's triangles form a mesh whose boundary edges are on its outline, and
        // a vertex on the boundary of two layers is used by both.
        let mut count: HashMap<(usize, usize), usize> = HashMap::new();
        for t in m.layer_triangles(l) {
            let tri = m.triangles()[t];
            assert!(signed_area2(v[tri[0]], v[tri[1]], v[tri[2]]) > 0.0);
            assert!(
                min_angle(tri.map(|i| v[i])) >= opts.min_angle_deg - 1e-6,
                "sharp {tri:?}"
            );
            for k in 0..3 {
                let (p, q) = (tri[k], tri[(k + 1) % 3]);
                *count.entry((p.min(q), p.max(q))).or_default() += 1;
            }
        }
        assert!(
            count.values().all(|&c| c <= 2),
            "non-manifold edge inside a layer"
        );
    }
    // Shared boundary edges: the union of sub-edges is identical in both layers.
    let layer_edges: Vec<HashSet<(usize, usize)>> = (0..m.n_layers())
        .map(|l| {
            m.layer_triangles(l)
                .flat_map(|t| {
                    let tri = m.triangles()[t];
                    (0..3)
                        .map(move |k| (tri[k].min(tri[(k + 1) % 3]), tri[k].max(tri[(k + 1) % 3])))
                })
                .collect()
        })
        .collect();
    let shared_vertices: Vec<usize> = (0..v.len())
        .filter(|&i| m.vertex_layers(i).len() > 1)
        .collect();
    for &a in &shared_vertices {
        for &b in &shared_vertices {
            let e = (a.min(b), a.max(b));
            if a < b && layer_edges[0].contains(&e) != layer_edges[1].contains(&e) {
                // An edge between two shared vertices exists in one layer only: allowed
                // only if it is not on a shared input edge; here every shared vertex pair
                // on a shared edge must be joined in both layers.
                let on_shared =
                    |p: [f64; 2]| p[1] == 40.0 && (30.0..=40.0).contains(&p[0]) || p[0] == 20.0;
                assert!(
                    !(on_shared(v[a]) && on_shared(v[b])),
                    "shared edge {e:?} split differently"
                );
            }
        }
    }
}

#[test]
fn side_by_side_layers_are_stitched() {
    let opts = RefineOptions {
        min_angle_deg: 25.0,
        max_area: Some(2.0),
        max_vertices: Some(100_000),
    };
    check_layers(&side_by_side(), &opts);
    let lt = triangulate_layers(&side_by_side(), &opts).unwrap();
    // Every vertex on x = 20 belongs to both layers.
    for (i, p) in lt.mesh.vertices().iter().enumerate() {
        if p[0] == 20.0 {
            assert_eq!(lt.mesh.vertex_layers(i), &[0, 1], "vertex {i} at {p:?}");
        }
    }
}

#[test]
fn overlapping_layers_share_the_shoulder() {
    for max_area in [5.0, 0.5] {
        let opts = RefineOptions {
            min_angle_deg: 20.0,
            max_area: Some(max_area),
            max_vertices: Some(100_000),
        };
        check_layers(&torso_and_arm(), &opts);
        let lt = triangulate_layers(&torso_and_arm(), &opts).unwrap();
        let shared: Vec<[f64; 2]> = (0..lt.mesh.num_vertices())
            .filter(|&i| lt.mesh.vertex_layers(i).len() == 2)
            .map(|i| lt.mesh.vertices()[i])
            .collect();
        // The two shared inputs plus every refinement point on the shared edge.
        assert!(shared.contains(&[40.0, 30.0]) && shared.contains(&[30.0, 40.0]));
        assert!(
            shared.len() > 3,
            "the shoulder edge was not refined: {shared:?}"
        );
        assert!(shared.iter().all(|p| p[1] == 40.0 || *p == [40.0, 30.0]));
        assert_eq!(lt.segment_vertices[1].len(), 2);
    }
}

#[test]
fn layer_errors_name_the_layer() {
    let mut layers = side_by_side();
    layers[1].outline[0][2] = [20.0, 0.0];
    let err = triangulate_layers(&layers, &RefineOptions::default()).unwrap_err();
    assert!(
        matches!(&err, CoreError::Geometry(m) if m.starts_with("layers[1]: ")),
        "{err:?}"
    );
    let mut layers = side_by_side();
    layers[1].outline[0][4] = [20.0 + 1e-12, 7.0];
    let err = triangulate_layers(&layers, &RefineOptions::default()).unwrap_err();
    assert!(
        matches!(&err, CoreError::Geometry(m) if m.contains("nearly coincide")),
        "{err:?}"
    );
    let err = triangulate_layers(&[], &RefineOptions::default()).unwrap_err();
    assert_eq!(err, CoreError::InvalidInput("layers is empty".into()));
}
