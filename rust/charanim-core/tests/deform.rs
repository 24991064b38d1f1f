//! Invariants of the prefactored ARAP / ASAP deformer (Igarashi et al. 2005; Hornung et
//! al. 2007 §6–§7) on structured meshes, and one test per rejected input.

use charanim_core::deform::{checked_indices, Deformer, HandleConstraint};
use charanim_core::CoreError;

type P = [f64; 2];
type Tri = [[f64; 2]; 3];

/// An `nx × ny` vertex grid of spacing 1, quads split along alternating diagonals.
fn grid(nx: usize, ny: usize) -> (Vec<P>, Vec<[usize; 3]>) {
    let mut v = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            v.push([i as f64, j as f64]);
        }
    }
    let mut t = Vec::new();
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let (a, b, c, d) = (
                i + j * nx,
                i + 1 + j * nx,
                i + (j + 1) * nx,
                i + 1 + (j + 1) * nx,
            );
            if (i + j) % 2 == 0 {
                t.push([a, b, d]);
                t.push([a, d, c]);
            } else {
                t.push([a, b, c]);
                t.push([b, d, c]);
            }
        }
    }
    (v, t)
}

/// A disc of `rings` rings around a centre vertex, ring `r` holding `6 r` vertices.
fn disc(rings: usize) -> (Vec<P>, Vec<[usize; 3]>) {
    let mut v = vec![[0.0, 0.0]];
    let mut start = vec![0usize];
    for r in 1..=rings {
        start.push(v.len());
        for k in 0..6 * r {
            let a = std::f64::consts::TAU * k as f64 / (6 * r) as f64;
            v.push([r as f64 * a.cos(), r as f64 * a.sin()]);
        }
    }
    let mut t = Vec::new();
    for r in 1..=rings {
        let (n_in, n_out) = (if r == 1 { 1 } else { 6 * (r - 1) }, 6 * r);
        let (s_in, s_out) = (start[r - 1], start[r]);
        // Walk both rings by angle, emitting the triangle whose next vertex comes first.
        let (mut i, mut o) = (0usize, 0usize);
        while o < n_out || (r > 1 && i < n_in) {
            let ai = if r == 1 || i >= n_in {
                f64::INFINITY
            } else {
                (i as f64 + 0.5) / n_in as f64
            };
            let ao = if o >= n_out {
                f64::INFINITY
            } else {
                (o as f64 + 0.5) / n_out as f64
            };
            if ao <= ai {
                t.push([s_in + i % n_in, s_out + o, s_out + (o + 1) % n_out]);
                o += 1;
            } else {
                t.push([s_in + i, s_out + o % n_out, s_in + (i + 1) % n_in]);
                i += 1;
            }
        }
    }
    (v, t)
}

/// A tiny deterministic generator (xorshift64*), uniform in `[-1, 1)`.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        2.0 * (x as f64 / (1u64 << 53) as f64) - 1.0
    }
}

fn max_dist(a: &[P], b: &[P]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f64::max)
}

fn similarity(p: P, angle: f64, scale: f64, shift: P) -> P {
    let (s, c) = angle.sin_cos();
    [
        scale * (c * p[0] - s * p[1]) + shift[0],
        scale * (s * p[0] + c * p[1]) + shift[1],
    ]
}

fn tris(v: &[P], t: &[[usize; 3]]) -> Vec<Tri> {
    t.iter().map(|tr| tr.map(|i| v[i])).collect()
}

/// A named mesh with its handles.
type Case = (&'static str, Vec<P>, Vec<[usize; 3]>, Vec<usize>);

fn meshes() -> Vec<Case> {
    let (gv, gt) = grid(12, 9);
    let g_handles = vec![0, 11, 50, 9 * 12 - 1, 100];
    let (dv, dt) = disc(6);
    let d_handles = vec![0, 10, 40, 70, dv.len() - 1];
    vec![("grid", gv, gt, g_handles), ("disc", dv, dt, d_handles)]
}

const MODES: [HandleConstraint; 2] = [
    HandleConstraint::Hard,
    HandleConstraint::Soft { weight: 1e3 },
];

#[test]
fn disc_mesh_is_a_valid_triangulation() {
    let (v, t) = disc(4);
    let area: f64 = t
        .iter()
        .map(|tr| {
            let [a, b, c] = tr.map(|i| v[i]);
            ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])) / 2.0
        })
        .sum();
    let ring4 = 0.5 * 24.0 * 16.0 * (std::f64::consts::TAU / 24.0).sin();
    assert!((area - ring4).abs() < 1e-9, "area {area} vs {ring4}");
    assert_eq!(t.len(), 6 * 16);
}

#[test]
fn handles_at_rest_give_the_rest_mesh() {
    for (name, v, t, h) in meshes() {
        for mode in MODES {
            let d = Deformer::new(&v, &t, &h, mode).unwrap();
            let q: Vec<P> = h.iter().map(|&i| v[i]).collect();
            let out = d.solve(&q).unwrap();
            assert!(max_dist(&out, &v) < 1e-10, "{name} {mode:?}");
            let asap = d.solve_targets(&q, &tris(&v, &t)).unwrap();
            assert!(max_dist(&asap, &v) < 1e-10, "{name} {mode:?} ASAP");
            assert!(max_dist(&d.intermediate(&q).unwrap(), &v) < 1e-10);
        }
    }
}

#[test]
fn rigid_handle_motion_moves_every_vertex_rigidly() {
    for (name, v, t, h) in meshes() {
        for mode in MODES {
            let d = Deformer::new(&v, &t, &h, mode).unwrap();
            let moved: Vec<P> = v
                .iter()
                .map(|&p| similarity(p, 0.7, 1.0, [3.0, -2.0]))
                .collect();
            let q: Vec<P> = h.iter().map(|&i| moved[i]).collect();
            let out = d.solve(&q).unwrap();
            assert!(max_dist(&out, &moved) < 1e-9, "{name} {mode:?}");
            // ASAP with the rest triangles as targets is ARAP.
            let asap = d.solve_targets(&q, &tris(&v, &t)).unwrap();
            assert!(max_dist(&asap, &out) < 1e-12, "{name} {mode:?}");
        }
    }
}

#[test]
fn uniform_scaling_keeps_arap_triangles_rigid_and_scales_asap() {
    let (v, t) = grid(21, 21);
    // Two handles close together in the middle: scaling them barely stretches the mesh.
    let h = vec![10 + 10 * 21, 12 + 10 * 21];
    let scale = 1.5;
    let centre = [11.0, 10.0];
    let scaled: Vec<P> = v
        .iter()
        .map(|p| {
            [
                centre[0] + scale * (p[0] - centre[0]),
                centre[1] + scale * (p[1] - centre[1]),
            ]
        })
        .collect();
    let q: Vec<P> = h.iter().map(|&i| scaled[i]).collect();
    for mode in MODES {
        let d = Deformer::new(&v, &t, &h, mode).unwrap();
        // Step 1 is similarity-invariant: I is exactly the scaled mesh.
        assert!(max_dist(&d.intermediate(&q).unwrap(), &scaled) < 1e-9);
        // ARAP: triangles keep their rest size; the stretch goes to the handles' region.
        let out = d.solve(&q).unwrap();
        let mut ratios: Vec<f64> = t
            .iter()
            .flat_map(|tr| [(tr[0], tr[1]), (tr[1], tr[2]), (tr[2], tr[0])])
            .map(|(a, b)| {
                let l = (out[a][0] - out[b][0]).hypot(out[a][1] - out[b][1]);
                l / (v[a][0] - v[b][0]).hypot(v[a][1] - v[b][1])
            })
            .collect();
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        let p90 = ratios[ratios.len() * 9 / 10];
        assert!(
            (median - 1.0).abs() < 0.02,
            "{mode:?}: median edge ratio {median}"
        );
        assert!(p90 < 1.1, "{mode:?}: 90th percentile edge ratio {p90}");
        // ASAP with correspondingly scaled targets gives exactly the scaled mesh.
        let asap = d.solve_targets(&q, &tris(&scaled, &t)).unwrap();
        assert!(max_dist(&asap, &scaled) < 1e-9, "{mode:?}");
    }
}

#[test]
fn translating_and_scaling_the_input_commutes_with_the_solve() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for (name, v, t, h) in meshes() {
        let q: Vec<P> = h
            .iter()
            .map(|&i| [v[i][0] + rng.next(), v[i][1] + rng.next()])
            .collect();
        let targets: Vec<Tri> = tris(&v, &t)
            .into_iter()
            .map(|tr| tr.map(|p| [1.2 * p[0] + 0.1 * rng.next(), 0.9 * p[1] + 0.1 * rng.next()]))
            .collect();
        let (s, shift) = (37.5, [1e3, -250.0]);
        let f = |p: &P| [s * p[0] + shift[0], s * p[1] + shift[1]];
        let v2: Vec<P> = v.iter().map(f).collect();
        let q2: Vec<P> = q.iter().map(f).collect();
        let t2: Vec<Tri> = targets.iter().map(|tr| tr.map(|p| f(&p))).collect();
        for mode in MODES {
            let a = Deformer::new(&v, &t, &h, mode).unwrap();
            let b = Deformer::new(&v2, &t, &h, mode).unwrap();
            let expect: Vec<P> = a.solve(&q).unwrap().iter().map(f).collect();
            let got = b.solve(&q2).unwrap();
            assert!(
                max_dist(&got, &expect) < 1e-9 * s * 10.0,
                "{name} {mode:?} ARAP"
            );
            let expect: Vec<P> = a
                .solve_targets(&q, &targets)
                .unwrap()
                .iter()
                .map(f)
                .collect();
            let got = b.solve_targets(&q2, &t2).unwrap();
            assert!(
                max_dist(&got, &expect) < 1e-9 * s * 10.0,
                "{name} {mode:?} ASAP"
            );
        }
    }
}

#[test]
fn soft_handles_approach_hard_ones_as_the_weight_grows() {
    let (v, t) = grid(10, 10);
    let h = vec![0, 9, 99, 45];
    let q: Vec<P> = h
        .iter()
        .map(|&i| [v[i][0] * 1.1, v[i][1] + 0.3 * v[i][0]])
        .collect();
    let hard = Deformer::new(&v, &t, &h, HandleConstraint::Hard)
        .unwrap()
        .solve(&q)
        .unwrap();
    let mut last = f64::INFINITY;
    for w in [1.0, 1e2, 1e4, 1e6] {
        let soft = Deformer::new(&v, &t, &h, HandleConstraint::Soft { weight: w })
            .unwrap()
            .solve(&q)
            .unwrap();
        let gap = max_dist(&soft, &hard);
        assert!(gap < last, "weight {w}: {gap} !< {last}");
        last = gap;
    }
    assert!(last < 1e-4, "{last}");
}

#[test]
fn solve_many_equals_stacked_solves() {
    let mut rng = Rng(42);
    for (_, v, t, h) in meshes() {
        let d = Deformer::new(&v, &t, &h, HandleConstraint::Hard).unwrap();
        let frames = 4;
        let q: Vec<P> = (0..frames * h.len())
            .map(|k| {
                let p = v[h[k % h.len()]];
                [p[0] + rng.next(), p[1] + rng.next()]
            })
            .collect();
        let tg: Vec<Tri> = (0..frames)
            .flat_map(|_| tris(&v, &t))
            .map(|tr| tr.map(|p| [p[0] * 1.1 + 0.05 * rng.next(), p[1]]))
            .collect();
        let many = d.solve_many(&q, None).unwrap();
        let many_t = d.solve_many(&q, Some(&tg)).unwrap();
        let (nh, nv, nt) = (h.len(), v.len(), t.len());
        for f in 0..frames {
            let one = d.solve(&q[f * nh..(f + 1) * nh]).unwrap();
            assert_eq!(&many[f * nv..(f + 1) * nv], &one[..]);
            let one = d
                .solve_targets(&q[f * nh..(f + 1) * nh], &tg[f * nt..(f + 1) * nt])
                .unwrap();
            assert_eq!(&many_t[f * nv..(f + 1) * nv], &one[..]);
        }
    }
}

#[test]
fn unreferenced_vertices_stay_at_rest_or_follow_their_handle() {
    let (mut v, t) = grid(5, 5);
    v.push([100.0, 100.0]); // 25: unused, not a handle
    v.push([-50.0, 0.0]); // 26: unused handle
    let h = vec![0, 24, 26];
    let q = vec![[1.0, 1.0], [5.0, 5.0], [7.0, 8.0]];
    for mode in MODES {
        let d = Deformer::new(&v, &t, &h, mode).unwrap();
        let out = d.solve(&q).unwrap();
        assert_eq!(out[25], [100.0, 100.0]);
        assert_eq!(out[26], [7.0, 8.0]);
    }
}

#[test]
fn all_vertices_as_hard_handles_is_fine() {
    let (v, t) = grid(3, 3);
    let h: Vec<usize> = (0..9).collect();
    let d = Deformer::new(&v, &t, &h, HandleConstraint::Hard).unwrap();
    let q: Vec<P> = v.iter().map(|p| [p[0] * 2.0, p[1]]).collect();
    assert_eq!(d.solve(&q).unwrap(), q);
    assert_eq!(d.system_sizes(), (0, 0));
}

#[test]
fn parts_meeting_at_a_vertex_pin_each_other() {
    // Two triangles sharing vertex 2 only (a bow tie).
    let v = vec![[0.0, 0.0], [1.0, 0.0], [0.5, 1.0], [0.0, 2.0], [1.0, 2.0]];
    let t = vec![[0, 1, 2], [2, 4, 3]];
    // Handles 0, 1 pin the lower triangle, hence vertex 2; with 3 the upper one too.
    assert!(Deformer::new(&v, &t, &[0, 1, 3], HandleConstraint::Hard).is_ok());
    let err = Deformer::new(&v, &t, &[0, 1], HandleConstraint::Hard).unwrap_err();
    assert!(
        matches!(&err, CoreError::Numerical(m) if m.contains("3 vertices connected to vertex 2")),
        "{err}"
    );
}

fn input_error(r: Result<Deformer, CoreError>, needle: &str) {
    match r {
        Err(CoreError::InvalidInput(m)) => assert!(m.contains(needle), "{m:?} lacks {needle:?}"),
        other => panic!("expected InvalidInput({needle:?}), got {other:?}"),
    }
}

#[test]
fn bad_meshes_and_handles_are_rejected() {
    let (v, t) = grid(4, 4);
    let hard = HandleConstraint::Hard;
    input_error(
        Deformer::new(&[], &t, &[0, 1], hard),
        "rest_vertices is empty",
    );
    let mut nan = v.clone();
    nan[3][1] = f64::NAN;
    input_error(
        Deformer::new(&nan, &t, &[0, 1], hard),
        "rest_vertices 3 is not finite",
    );
    input_error(Deformer::new(&v, &[], &[0, 1], hard), "triangles is empty");
    let mut bad_t = t.clone();
    bad_t[2][1] = usize::MAX;
    input_error(
        Deformer::new(&v, &bad_t, &[0, 1], hard),
        "triangles 2 refers to vertex",
    );
    bad_t[2] = [1, 1, 5];
    input_error(
        Deformer::new(&v, &bad_t, &[0, 1], hard),
        "triangles 2 repeats a vertex",
    );
    input_error(Deformer::new(&v, &t, &[0], hard), "at least 2 handles");
    input_error(
        Deformer::new(&v, &t, &[0, 16], hard),
        "handle_indices 1 is vertex 16",
    );
    input_error(
        Deformer::new(&v, &t, &[0, 5, 0], hard),
        "handle_indices 2 repeats vertex 0",
    );
    for w in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        input_error(
            Deformer::new(&v, &t, &[0, 15], HandleConstraint::Soft { weight: w }),
            "handle_weight must be positive",
        );
    }
    assert_eq!(
        checked_indices(&[0, -3], "handle_indices", 1),
        Err(CoreError::InvalidInput(
            "handle_indices 1 is negative (-3)".into()
        ))
    );
    assert_eq!(
        checked_indices(&[0, 1, 2, 3, -4, 5], "triangles", 3),
        Err(CoreError::InvalidInput(
            "triangles 1 holds a negative index (-4)".into()
        ))
    );
}

#[test]
fn degenerate_rest_triangles_are_named() {
    let (v, t) = grid(4, 4);
    for (what, p) in [("zero area", [1.0, 0.0]), ("point", [1.0 + 1e-13, 1e-13])] {
        let mut w = v.clone();
        // Triangle 0 is (0, 1, 5): collapse vertex 5 onto the line or the point of 0 -> 1.
        w[5] = if what == "point" { w[1] } else { [0.5, 0.0] };
        w[1] = if what == "point" { p } else { w[1] };
        let err = Deformer::new(&w, &t, &[0, 15], HandleConstraint::Hard).unwrap_err();
        assert!(
            matches!(&err, CoreError::Geometry(m) if m.contains("rest triangle 0 ")),
            "{what}: {err}"
        );
    }
    let mut sliver = v.clone();
    sliver[5] = [0.5, 1e-14];
    let err = Deformer::new(&sliver, &t, &[0, 15], HandleConstraint::Hard).unwrap_err();
    assert!(
        matches!(&err, CoreError::Geometry(m) if m.contains("degenerate")),
        "{err}"
    );
}

#[test]
fn unconstrained_components_are_reported() {
    let (mut v, mut t) = grid(4, 4);
    let (v2, t2) = grid(3, 3);
    let off = v.len();
    v.extend(v2.iter().map(|p| [p[0] + 10.0, p[1]]));
    t.extend(t2.iter().map(|tr| tr.map(|i| i + off)));
    for handles in [vec![0, 15], vec![0, 15, off + 4]] {
        let err = Deformer::new(&v, &t, &handles, HandleConstraint::Hard).unwrap_err();
        assert!(
            matches!(&err, CoreError::Numerical(m)
                if m.contains("the 9 vertices connected to vertex 16") && m.contains("add handles")),
            "{err}"
        );
    }
    assert!(Deformer::new(&v, &t, &[0, 15, off, off + 8], HandleConstraint::Hard).is_ok());
}

#[test]
fn bad_frames_are_rejected() {
    let (v, t) = grid(4, 4);
    let d = Deformer::new(&v, &t, &[0, 15], HandleConstraint::Hard).unwrap();
    let frame_error = |r: Result<Vec<P>, CoreError>, needle: &str| match r {
        Err(CoreError::InvalidInput(m)) => assert!(m.contains(needle), "{m:?} lacks {needle:?}"),
        other => panic!("expected InvalidInput({needle:?}), got {other:?}"),
    };
    frame_error(
        d.solve(&[[0.0, 0.0]]),
        "handle_positions holds 1 points, expected 2",
    );
    frame_error(
        d.solve(&[[0.0, 0.0], [f64::NAN, 0.0]]),
        "handle_positions 1 is not finite",
    );
    let q = [[0.0, 0.0], [3.0, 3.0]];
    let mut tg = tris(&v, &t);
    frame_error(
        d.solve_targets(&q, &tg[1..]),
        "target_triangles holds 17 triangles",
    );
    tg[4][2][0] = f64::INFINITY;
    frame_error(d.solve_targets(&q, &tg), "target_triangles 4 is not finite");
    frame_error(d.solve_many(&q[..1], None), "not a whole number of frames");
    frame_error(
        d.solve_many(&q, Some(&tg[1..])),
        "expected 1 frames × 18 triangles",
    );
    let two = [q, [q[0], [f64::NAN, 1.0]]].concat();
    frame_error(
        d.solve_many(&two, None),
        "handle_positions of frame 1: point 1 is not finite",
    );
    let mut out = vec![[0.0; 2]; 3];
    assert!(matches!(
        d.solve_into(&q, None, &mut out),
        Err(CoreError::InvalidInput(_))
    ));
}
