//! Criterion benchmarks of the prefactored ARAP / ASAP deformer (Igarashi et al. 2005;
//! Hornung et al. 2007 §6–§7): the once-per-mesh precomputation and one frame of each
//! kind, on structured grids of about 1k, 5k and 20k vertices (no triangulator needed).
//!
//! `cargo bench -p charanim-core --bench deform`

use std::hint::black_box;
use std::time::Duration;

use charanim_core::deform::{Deformer, HandleConstraint};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

type Mesh = (Vec<[f64; 2]>, Vec<[usize; 3]>, Vec<usize>);

/// An `n × n` grid with unit spacing, slightly sheared so no triangle is axis-aligned,
/// and 24 handles spread over it like the joints and bone points of a character.
fn grid(n: usize) -> Mesh {
    let mut v = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            v.push([i as f64 + 0.3 * j as f64 / n as f64, j as f64]);
        }
    }
    let mut t = Vec::with_capacity(2 * (n - 1) * (n - 1));
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let (a, b, c, d) = (
                i + j * n,
                i + 1 + j * n,
                i + (j + 1) * n,
                i + 1 + (j + 1) * n,
            );
            if (i + j) % 2 == 0 {
                t.extend([[a, b, d], [a, d, c]]);
            } else {
                t.extend([[a, b, c], [b, d, c]]);
            }
        }
    }
    let h = (0..24)
        .map(|k| {
            let (i, j) = ((k % 6) * (n - 1) / 5, (k / 6) * (n - 1) / 3);
            i + j * n
        })
        .collect();
    (v, t, h)
}

fn frame(mesh: &Mesh) -> (Vec<[f64; 2]>, Vec<[[f64; 2]; 3]>) {
    let (v, t, h) = mesh;
    let (s, c) = 0.3f64.sin_cos();
    let q = h
        .iter()
        .enumerate()
        .map(|(k, &i)| {
            let p = v[i];
            let wobble = 2.0 * (k as f64).sin();
            [c * p[0] - s * p[1] + wobble, s * p[0] + c * p[1] - wobble]
        })
        .collect();
    let targets = t
        .iter()
        .map(|tri| tri.map(|i| [1.1 * v[i][0], 0.9 * v[i][1]]))
        .collect();
    (q, targets)
}

fn deform(c: &mut Criterion) {
    let sizes = [(32, "1k"), (71, "5k"), (142, "20k")];
    let mut pre = c.benchmark_group("deform_precompute");
    for (n, label) in sizes {
        let mesh = grid(n);
        pre.bench_with_input(BenchmarkId::from_parameter(label), &mesh, |b, (v, t, h)| {
            b.iter(|| Deformer::new(v, t, h, HandleConstraint::Hard).unwrap())
        });
    }
    pre.finish();

    let mut solve = c.benchmark_group("deform_frame");
    for (n, label) in sizes {
        let mesh = grid(n);
        let d = Deformer::new(&mesh.0, &mesh.1, &mesh.2, HandleConstraint::Hard).unwrap();
        let (q, targets) = frame(&mesh);
        let mut out = vec![[0.0; 2]; d.n_vertices()];
        solve.bench_function(BenchmarkId::new("arap", label), |b| {
            b.iter(|| d.solve_into(black_box(&q), None, &mut out).unwrap())
        });
        solve.bench_function(BenchmarkId::new("asap", label), |b| {
            b.iter(|| {
                d.solve_into(black_box(&q), Some(black_box(&targets)), &mut out)
                    .unwrap()
            })
        });
    }
    solve.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(3)).sample_size(20);
    targets = deform
}
criterion_main!(benches);
