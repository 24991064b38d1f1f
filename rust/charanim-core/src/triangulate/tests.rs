//! Unit tests of the refinement's working triangulation (see `run`).

use super::{triangulate, RefineOptions, Region};

/// Twice the signed area of a triangle.
fn area2(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// A figure standing on two feet (y up), its left sole a short edge lying a hundredth of a
/// unit inside the convex hull's long bottom edge from the left heel to the right toe (the
/// shape of ad_char1's prepared front outline, in units of about a pixel), with a skeleton
/// of bones as constraint segments.
fn flat_sole() -> Region {
    let outline = vec![
        [0.0, 0.0],
        [6.5, 0.012 + 6.5 * 0.5 / 290.0], // 0.012 above the hull edge (0, 0)-(290, 0.5)
        [21.0, 3.0],
        [60.0, 6.0],
        [120.0, 90.0],
        [180.0, 5.0],
        [270.0, 2.0],
        [290.0, 0.5],
        [300.0, 20.0],
        [200.0, 120.0],
        [160.0, 260.0],
        [80.0, 260.0],
        [60.0, 120.0],
        [-5.0, 20.0],
    ];
    let points = vec![
        [30.0, 15.0],   // 0 left ankle
        [70.0, 110.0],  // 1 left hip
        [120.0, 130.0], // 2 pelvis
        [170.0, 110.0], // 3 right hip
        [270.0, 15.0],  // 4 right ankle
        [120.0, 240.0], // 5 neck
    ];
    let segments = vec![[0, 1], [1, 2], [2, 3], [3, 4], [2, 5]];
    Region {
        outline: vec![outline],
        points,
        segments,
        ..Default::default()
    }
}

#[test]
fn an_outline_edge_along_the_hull_is_not_split_into_dust() {
    let region = flat_sole();
    let opts = RefineOptions {
        min_angle_deg: 25.0,
        max_area: Some(60.0),
        max_vertices: Some(30_000),
    };
    let tri = triangulate(&region, &opts).unwrap();
    assert!(tri.refinement_complete);
    let areas: Vec<f64> = tri
        .triangles
        .iter()
        .map(|t| 0.5 * area2(tri.vertices[t[0]], tri.vertices[t[1]], tri.vertices[t[2]]))
        .collect();
    let tiny = areas.iter().filter(|&&a| a < 0.05).count();
    let min = areas.iter().copied().fold(f64::INFINITY, f64::min);
    let total: f64 = areas.iter().sum();
    // The refinement's density follows the input: about total / max_area triangles, none
    // much smaller than the shortest input edge allows (the sole is 6.5 long).
    assert_eq!(tiny, 0, "{tiny} triangles under 0.05 (smallest {min:e})");
    assert!(min > 0.5, "smallest triangle {min:e}");
    assert!(
        (tri.triangles.len() as f64) < 6.0 * total / 60.0,
        "{} triangles for an area of {total} at max_area 60",
        tri.triangles.len()
    );
}
