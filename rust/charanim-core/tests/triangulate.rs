//! Invariants of `triangulate` over a small corpus of template-like regions: every
//! triangle inside, positively oriented, meeting the angle and area bounds; constraint
//! segments kept as chains of edges; area preserved; bad input rejected with a message.

use std::collections::HashSet;
use std::f64::consts::PI;

use charanim_core::mesh::signed_area2;
use charanim_core::triangulate::{triangulate, RefineOptions, Region, Triangulation};
use charanim_core::CoreError;

fn circle(c: [f64; 2], r: f64, n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let t = 2.0 * PI * i as f64 / n as f64;
            [c[0] + r * t.cos(), c[1] + r * t.sin()]
        })
        .collect()
}

/// A star whose tips are 72° wide: no input angle below the refinement bound.
fn star() -> Vec<[f64; 2]> {
    (0..10)
        .map(|i| {
            let t = PI * i as f64 / 5.0 + 0.1;
            let r = if i % 2 == 0 { 10.0 } else { 6.0 };
            [r * t.cos(), r * t.sin()]
        })
        .collect()
}

fn l_shape_with_hole() -> Region {
    Region {
        outline: vec![vec![
            [0.0, 0.0],
            [6.0, 0.0],
            [6.0, 2.0],
            [2.0, 2.0],
            [2.0, 6.0],
            [0.0, 6.0],
        ]],
        holes: vec![vec![[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]]],
        ..Default::default()
    }
}

/// A humanoid silhouette (arms out, legs apart, y up) with a 15-bone skeleton, each bone
/// split into three constraint segments by two extra vertices.
fn humanoid() -> (Region, Vec<usize>) {
    let mut outline = vec![
        [-40.0, 0.0],
        [-20.0, 0.0],
        [0.0, 80.0],
        [20.0, 0.0],
        [40.0, 0.0],
        [15.0, 100.0],
        [15.0, 140.0],
        [70.0, 120.0],
        [75.0, 130.0],
        [20.0, 165.0],
        [8.0, 170.0],
        [8.0, 178.0],
    ];
    for i in 0..=20 {
        let t = (-62.0f64 + 304.0 * i as f64 / 20.0).to_radians();
        outline.push([17.0 * t.cos(), 195.0 + 17.0 * t.sin()]);
    }
    outline.extend([
        [-8.0, 178.0],
        [-8.0, 170.0],
        [-20.0, 165.0],
        [-75.0, 130.0],
        [-70.0, 120.0],
        [-15.0, 140.0],
        [-15.0, 100.0],
    ]);
    let joints: Vec<[f64; 2]> = vec![
        [0.0, 95.0],   // 0 pelvis
        [0.0, 130.0],  // 1 spine
        [0.0, 168.0],  // 2 neck
        [0.0, 192.0],  // 3 head
        [-10.0, 92.0], // 4 l hip
        [-18.0, 45.0], // 5 l knee
        [-28.0, 8.0],  // 6 l ankle
        [10.0, 92.0],  // 7 r hip
        [18.0, 45.0],  // 8 r knee
        [28.0, 8.0],   // 9 r ankle
        [-18.0, 160.0],
        [-45.0, 143.0],
        [-68.0, 128.0],
        [18.0, 160.0],
        [45.0, 143.0],
        [68.0, 128.0],
    ];
    let bones = [
        [0, 1],
        [1, 2],
        [2, 3],
        [0, 4],
        [4, 5],
        [5, 6],
        [0, 7],
        [7, 8],
        [8, 9],
        [2, 10],
        [10, 11],
        [11, 12],
        [2, 13],
        [13, 14],
        [14, 15],
    ];
    let mut points = joints.clone();
    let mut segments = Vec::new();
    for [a, b] in bones {
        let (pa, pb) = (joints[a], joints[b]);
        let mut prev = a;
        for k in 1..3 {
            let t = k as f64 / 3.0;
            points.push([pa[0] + t * (pb[0] - pa[0]), pa[1] + t * (pb[1] - pa[1])]);
            segments.push([prev, points.len() - 1]);
            prev = points.len() - 1;
        }
        segments.push([prev, b]);
    }
    let n_outline = outline.len();
    let joint_index = (0..joints.len()).map(|j| n_outline + j).collect();
    (
        Region {
            outline: vec![outline],
            points,
            segments,
            ..Default::default()
        },
        joint_index,
    )
}

fn ring_area(r: &[[f64; 2]]) -> f64 {
    let n = r.len();
    0.5 * (0..n)
        .map(|i| signed_area2([0.0, 0.0], r[i], r[(i + 1) % n]))
        .sum::<f64>()
}

fn inside_ring(r: &[[f64; 2]], p: [f64; 2]) -> bool {
    let n = r.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (r[i], r[(i + 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

fn angles(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> [f64; 3] {
    let ang = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        let u = [q[0] - p[0], q[1] - p[1]];
        let v = [r[0] - p[0], r[1] - p[1]];
        let cross = u[0] * v[1] - u[1] * v[0];
        let dot = u[0] * v[0] + u[1] * v[1];
        cross.abs().atan2(dot).to_degrees()
    };
    [ang(a, b, c), ang(b, c, a), ang(c, a, b)]
}

/// Check every invariant of a triangulation of `region` made with `opts`.
fn check(region: &Region, opts: &RefineOptions, tri: &Triangulation) {
    let v = &tri.vertices;
    // Inputs first, in order.
    let inputs: Vec<[f64; 2]> = region
        .outline
        .iter()
        .chain(&region.holes)
        .flatten()
        .chain(&region.points)
        .copied()
        .collect();
    assert_eq!(tri.input_index.len(), inputs.len());
    for (i, &p) in inputs.iter().enumerate() {
        assert_eq!(v[tri.input_index[i]], p, "input point {i} moved");
    }
    if let Some(cap) = opts.max_vertices {
        assert!(v.len() <= cap, "{} vertices exceed the cap {cap}", v.len());
    }
    let mut area = 0.0;
    let mut used = vec![false; v.len()];
    let mut edges: HashSet<(usize, usize)> = HashSet::new();
    for t in &tri.triangles {
        let [a, b, c] = t.map(|i| v[i]);
        let a2 = signed_area2(a, b, c);
        assert!(a2 > 0.0, "triangle {t:?} is not counter-clockwise");
        area += 0.5 * a2;
        if let (Some(m), true) = (opts.max_area, tri.refinement_complete) {
            assert!(
                0.5 * a2 <= m * (1.0 + 1e-12),
                "triangle {t:?} area {} > {m}",
                0.5 * a2
            );
        }
        let g = [(a[0] + b[0] + c[0]) / 3.0, (a[1] + b[1] + c[1]) / 3.0];
        assert!(
            region.outline.iter().any(|r| inside_ring(r, g)),
            "triangle {t:?} outside"
        );
        assert!(
            !region.holes.iter().any(|r| inside_ring(r, g)),
            "triangle {t:?} in a hole"
        );
        if opts.min_angle_deg > 0.0 && tri.refinement_complete {
            let m = angles(a, b, c).into_iter().fold(f64::INFINITY, f64::min);
            assert!(
                m >= opts.min_angle_deg - 1e-6,
                "triangle {t:?} has angle {m}"
            );
        }
        for k in 0..3 {
            used[t[k]] = true;
            let (p, q) = (t[k], t[(k + 1) % 3]);
            edges.insert((p.min(q), p.max(q)));
        }
    }
    assert!(used.iter().all(|&u| u), "unused vertex");
    let expected: f64 = region
        .outline
        .iter()
        .map(|r| ring_area(r).abs())
        .sum::<f64>()
        - region.holes.iter().map(|r| ring_area(r).abs()).sum::<f64>();
    assert!(
        (area - expected).abs() <= 1e-9 * expected,
        "area {area} != {expected}"
    );
    // Segments: chains of mesh edges lying on the segment, in order.
    assert_eq!(tri.segment_vertices.len(), region.segments.len());
    for (s, chain) in tri.segment_vertices.iter().enumerate() {
        let [a, b] = region.segments[s];
        let n_rings: usize = region
            .outline
            .iter()
            .chain(&region.holes)
            .map(Vec::len)
            .sum();
        assert_eq!(chain[0], tri.input_index[n_rings + a]);
        assert_eq!(*chain.last().unwrap(), tri.input_index[n_rings + b]);
        let (pa, pb) = (v[chain[0]], v[*chain.last().unwrap()]);
        let len = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2)).sqrt();
        let mut last_t = -1.0;
        for w in chain.windows(2) {
            assert!(
                edges.contains(&(w[0].min(w[1]), w[0].max(w[1]))),
                "segment {s} lost"
            );
            let p = v[w[1]];
            let dist = signed_area2(pa, pb, p).abs() / len;
            assert!(
                dist <= 1e-9 * len,
                "segment {s} vertex off the segment by {dist}"
            );
            let t = ((p[0] - pa[0]) * (pb[0] - pa[0]) + (p[1] - pa[1]) * (pb[1] - pa[1])) / len;
            assert!(t > last_t, "segment {s} chain out of order");
            last_t = t;
        }
    }
}

fn opts(min_angle_deg: f64, max_area: Option<f64>) -> RefineOptions {
    RefineOptions {
        min_angle_deg,
        max_area,
        max_vertices: Some(200_000),
    }
}

#[test]
fn circle_meets_all_bounds() {
    let region = Region {
        outline: vec![circle([0.0, 0.0], 10.0, 64)],
        ..Default::default()
    };
    for o in [
        opts(0.0, None),
        opts(20.0, None),
        opts(30.0, Some(1.0)),
        opts(25.0, Some(0.05)),
    ] {
        let tri = triangulate(&region, &o).unwrap();
        assert!(tri.refinement_complete);
        check(&region, &o, &tri);
    }
}

#[test]
fn star_and_l_shape_with_hole() {
    let star = Region {
        outline: vec![star()],
        ..Default::default()
    };
    let l = l_shape_with_hole();
    for region in [star, l] {
        for o in [opts(20.0, None), opts(28.0, Some(0.02))] {
            let tri = triangulate(&region, &o).unwrap();
            assert!(tri.refinement_complete);
            check(&region, &o, &tri);
        }
    }
}

#[test]
fn humanoid_with_bones_keeps_every_bone() {
    let (region, joints) = humanoid();
    for o in [opts(20.0, Some(20.0)), opts(25.0, Some(2.0))] {
        let tri = triangulate(&region, &o).unwrap();
        assert!(tri.refinement_complete);
        check(&region, &o, &tri);
        for (j, &v) in joints.iter().enumerate() {
            assert_eq!(tri.vertices[tri.input_index[v]], region.points[j]);
        }
    }
}

#[test]
fn several_outlines_with_points() {
    let region = Region {
        outline: vec![circle([0.0, 0.0], 3.0, 40), circle([10.0, 0.0], 2.0, 30)],
        holes: vec![circle([0.0, 0.0], 1.0, 20)],
        points: vec![[0.0, 2.0], [10.0, 1.0], [10.0, -1.0]],
        segments: vec![[1, 2]],
    };
    let o = opts(25.0, Some(0.1));
    let tri = triangulate(&region, &o).unwrap();
    check(&region, &o, &tri);
}

#[test]
fn vertex_cap_is_honoured() {
    let region = Region {
        outline: vec![circle([0.0, 0.0], 10.0, 64)],
        ..Default::default()
    };
    let o = RefineOptions {
        min_angle_deg: 30.0,
        max_area: Some(0.001),
        max_vertices: Some(500),
    };
    let tri = triangulate(&region, &o).unwrap();
    assert!(!tri.refinement_complete);
    check(&region, &o, &tri);
    assert!(tri.vertices.len() <= 500);
}

#[test]
fn closing_and_repeated_points_are_dropped() {
    let sq = vec![
        [0.0, 0.0],
        [1.0, 0.0],
        [1.0, 0.0],
        [1.0, 1.0],
        [0.0, 1.0],
        [0.0, 0.0],
    ];
    let region = Region {
        outline: vec![sq],
        ..Default::default()
    };
    let tri = triangulate(&region, &RefineOptions::default()).unwrap();
    assert_eq!(tri.input_index, vec![0, 1, 1, 2, 3, 0]);
    assert_eq!(
        &tri.vertices[..4],
        &[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    );
}

fn geometry_err(region: Region) -> String {
    match triangulate(&region, &RefineOptions::default()) {
        Err(CoreError::Geometry(m)) => m,
        other => panic!("expected a geometry error, got {other:?}"),
    }
}

fn input_err(region: Region, o: RefineOptions) -> String {
    match triangulate(&region, &o) {
        Err(CoreError::InvalidInput(m)) => m,
        other => panic!("expected an input error, got {other:?}"),
    }
}

fn outline(pts: &[[f64; 2]]) -> Region {
    Region {
        outline: vec![pts.to_vec()],
        ..Default::default()
    }
}

const SQUARE: [[f64; 2]; 4] = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];

#[test]
fn bad_outlines_are_errors() {
    let bowtie = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]];
    let m = geometry_err(outline(&bowtie));
    assert_eq!(
        m,
        "outline[0] intersects itself: outline[0] edge 0-1 and outline[0] edge 2-3 cross"
    );
    let m = geometry_err(outline(&[[0.0, 0.0], [1.0, 0.0]]));
    assert_eq!(
        m,
        "outline[0] has 2 distinct points; a polygon needs at least 3"
    );
    let m = geometry_err(outline(&[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]));
    assert!(m.contains("has 2 distinct points"), "{m}");
    let m = geometry_err(outline(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]));
    assert_eq!(m, "outline[0] has zero area (all its points are collinear)");
    // A spike doubling back on itself.
    let m = geometry_err(outline(&[
        [0.0, 0.0],
        [2.0, 0.0],
        [4.0, 0.0],
        [3.0, 0.0],
        [2.0, 2.0],
    ]));
    assert!(m.contains("intersects itself"), "{m}");
    // A vertex touching another edge; a repeated non-consecutive vertex.
    let m = geometry_err(outline(&[
        [0.0, 0.0],
        [4.0, 0.0],
        [2.0, 2.0],
        [2.0, 0.0],
        [1.0, 3.0],
    ]));
    assert!(m.contains("intersects itself"), "{m}");
    let m = geometry_err(outline(&[
        [0.0, 0.0],
        [2.0, 0.0],
        [2.0, 2.0],
        [1.0, 0.0],
        [4.0, 0.0],
        [4.0, 3.0],
    ]));
    assert!(m.contains("intersects itself"), "{m}");
    let m = geometry_err(outline(&[
        [0.0, 0.0],
        [2.0, 0.0],
        [1.0, 1.0],
        [2.0, 2.0],
        [0.0, 2.0],
        [1.0, 1.0],
    ]));
    assert!(m.contains("are the same point"), "{m}");
    let m = input_err(
        outline(&[[0.0, 0.0], [f64::NAN, 0.0], [0.0, 1.0]]),
        RefineOptions::default(),
    );
    assert_eq!(m, "outline[0][1] is not finite: [NaN, 0.0]");
    let m = input_err(
        outline(&[[0.0, 0.0], [f64::INFINITY, 0.0], [0.0, 1.0]]),
        RefineOptions::default(),
    );
    assert!(m.contains("is not finite"), "{m}");
    let m = input_err(Region::default(), RefineOptions::default());
    assert_eq!(m, "outline has no polygon");
}

#[test]
fn bad_holes_points_and_segments_are_errors() {
    let base = || outline(&SQUARE);
    let with = |f: &dyn Fn(&mut Region)| {
        let mut r = base();
        f(&mut r);
        r
    };
    let m = geometry_err(with(&|r| {
        r.holes = vec![vec![[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]]]
    }));
    assert_eq!(m, "holes[0] is not inside the outline");
    let m = geometry_err(with(&|r| {
        r.holes = vec![vec![[3.0, 1.0], [5.0, 1.0], [5.0, 2.0]]]
    }));
    assert!(
        m.starts_with("outline[0] edge 1-2 and holes[0] edge") && m.ends_with("cross"),
        "{m}"
    );
    let m = geometry_err(with(&|r| r.points = vec![[5.0, 1.0]]));
    assert_eq!(m, "points[0] = [5.0, 1.0] lies outside the outline");
    let m = geometry_err(with(&|r| r.points = vec![[4.0, 1.0]]));
    assert_eq!(m, "points[0] lies on outline[0] edge 1-2");
    let m = geometry_err(with(&|r| r.points = vec![[4.0, 4.0]]));
    assert_eq!(
        m,
        "outline[0][2] and points[0] are the same point [4.0, 4.0]"
    );
    let m = geometry_err(with(&|r| {
        r.holes = vec![vec![[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]];
        r.points = vec![[1.8, 1.2]];
    }));
    assert_eq!(m, "points[0] = [1.8, 1.2] lies inside holes[0]");
    // Crossing bones: spade would panic on these without the checks.
    let m = geometry_err(with(&|r| {
        r.points = vec![[1.0, 1.0], [3.0, 3.0], [1.0, 3.0], [3.0, 1.0]];
        r.segments = vec![[0, 1], [2, 3]];
    }));
    assert_eq!(m, "segments[0] and segments[1] cross");
    let m = geometry_err(with(&|r| {
        r.points = vec![[1.0, 1.0], [3.0, 3.0], [2.0, 2.0]];
        r.segments = vec![[0, 1]];
    }));
    assert_eq!(m, "points[2] lies on segments[0]");
    let m = geometry_err(with(&|r| {
        r.points = vec![[1.0, 1.0], [3.0, 3.0], [2.0, 2.0], [3.5, 3.5]];
        r.segments = vec![[0, 1], [2, 3]];
    }));
    assert_eq!(m, "segments[0] and segments[1] overlap");
    let m = input_err(
        with(&|r| {
            r.points = vec![[1.0, 1.0]];
            r.segments = vec![[0, 3]];
        }),
        RefineOptions::default(),
    );
    assert!(m.contains("refers to a point that does not exist"), "{m}");
    let m = input_err(
        with(&|r| {
            r.points = vec![[1.0, 1.0], [2.0, 1.0]];
            r.segments = vec![[0, 1], [1, 0]];
        }),
        RefineOptions::default(),
    );
    assert_eq!(m, "segments[1] repeats segments[0]");
}

#[test]
fn bad_options_are_errors() {
    let r = outline(&SQUARE);
    let m = input_err(
        r.clone(),
        RefineOptions {
            min_angle_deg: 50.0,
            ..Default::default()
        },
    );
    assert!(
        m.starts_with("min_angle_deg must be between 0 and 35"),
        "{m}"
    );
    let m = input_err(
        r.clone(),
        RefineOptions {
            max_area: Some(-1.0),
            ..Default::default()
        },
    );
    assert_eq!(m, "max_area must be positive and finite, got -1");
    let m = input_err(
        r,
        RefineOptions {
            max_vertices: Some(2),
            ..Default::default()
        },
    );
    assert_eq!(
        m,
        "max_vertices = 2 is below the number of input points (4)"
    );
}
