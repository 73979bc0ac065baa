//! Criterion benches: one scalar RK4 step of the reference model, and a CPU batch evaluation
//! (100 designs × 1 s). Throughput targets live in `ridepop bench`, not here.

use criterion::{criterion_group, criterion_main, Criterion};
use ridepop::eval::{cpu::CpuEvaluator, Batch, Evaluator, RunSettings, Scenario};
use ridepop::model::{rk4_step, Params, State};
use ridepop::road::RoadSpec;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let design = Params::default();
    let state = State::at_rest(0.01);
    c.bench_function("rk4_step (scalar reference)", |b| {
        b.iter(|| {
            rk4_step(
                black_box(&design),
                black_box(&state),
                [0.011, 0.012, 0.013],
                0.5e-3,
            )
        })
    });
    let road = RoadSpec::Iso8608 {
        gd_n0: 256e-6,
        n0: 0.1,
        n00: 0.011,
    };
    let settings = RunSettings {
        duration: 1.0,
        ..Default::default()
    };
    let batch = Batch::new(
        ridepop::problems::suspension::random_designs(100, 1),
        vec![Scenario {
            speed_kmh: 80.0,
            road_seed: 0,
        }],
        &road,
        0.005,
        settings,
    )
    .unwrap();
    let cpu = CpuEvaluator::new();
    let mut group = c.benchmark_group("cpu batch");
    group.sample_size(10);
    group.bench_function("100 designs x 1 s", |b| {
        b.iter(|| cpu.evaluate(black_box(&batch)).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
