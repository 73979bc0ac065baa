//! Criterion benches: NSGA-III's association of 20 000 front-like points with their closest
//! reference lines, by scanning every direction and by the lattice search (which returns the
//! same lines; `optim::association`), for lattices of a few sizes and objective counts.

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use ridepop::optim::association::ReferenceLines;
use ridepop::optim::directions::{reference_directions, Partitions};
use std::hint::black_box;

/// `n` points spread like a normalised front in `m` objectives: exponential coordinates over
/// their sum, scaled by 0.8–1.3.
fn front_like(n: usize, m: usize) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    (0..n)
        .map(|_| {
            let v: Vec<f64> = (0..m).map(|_| -rng.random::<f64>().ln()).collect();
            let s: f64 = v.iter().sum::<f64>() * rng.random_range(0.8..1.3);
            v.iter().map(|x| x / s).collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("association, 20 000 points");
    group.sample_size(10);
    for (m, partitions) in [
        (3, Partitions::One(80)),
        (7, Partitions::One(9)),
        (7, Partitions::Two(15, 14)),
        (10, Partitions::Two(5, 4)),
    ] {
        let pts = front_like(20_000, m);
        let refs: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
        let (ideal, nadir) = (vec![0.0; m], vec![1.0; m]);
        let dirs = reference_directions(m, partitions).unwrap();
        let label = format!(
            "M = {m}, partitions {partitions} ({} directions)",
            dirs.len()
        );
        let scan = ReferenceLines::from_directions(&dirs, m);
        let lattice = ReferenceLines::new(m, partitions).unwrap();
        group.bench_function(format!("{label}: scan"), |b| {
            b.iter(|| scan.associate(black_box(&refs), &ideal, &nadir))
        });
        group.bench_function(format!("{label}: lattice search"), |b| {
            b.iter(|| lattice.associate(black_box(&refs), &ideal, &nadir))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
