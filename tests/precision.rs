//! `--precision f32` on the CPU backend, held to the f64 backend with the GPU's parity
//! tolerances (RMS/VDV-type metrics 1e-3 relative, max-type metrics and the crest factor
//! 1e-2; feasibility may differ only for a run on a constraint limit), on every kernel this
//! CPU can run, on short runs over the three road kinds and on a 150 s run.

use ridepop::eval::cpu::{CpuEvaluator, KernelChoice, Precision};
use ridepop::eval::{Batch, Evaluator, RunSettings, Scenario};
use ridepop::problems::suspension::random_designs;
use ridepop::road::RoadSpec;

mod common;
use common::assert_parity;

const CLASS_C: RoadSpec = RoadSpec::Iso8608 {
    gd_n0: 256e-6,
    n0: 0.1,
    n00: 0.011,
};

fn compare(batch: &Batch, what: &str) {
    let f64_rows = CpuEvaluator::new().evaluate(batch).unwrap();
    for kernel in [
        KernelChoice::Avx512,
        KernelChoice::Avx2,
        KernelChoice::Portable,
    ] {
        let Some(cpu) = CpuEvaluator::with_kernel(kernel, Precision::F32) else {
            continue;
        };
        let rows = cpu.evaluate(batch).unwrap();
        assert_parity(batch, &rows, &f64_rows, &format!("{what}, {kernel:?}"));
    }
}

#[test]
fn f32_agrees_with_f64_on_every_road_kind() {
    let scenarios = vec![
        Scenario {
            speed_kmh: 50.0,
            road_seed: 1,
        },
        Scenario {
            speed_kmh: 120.0,
            road_seed: 2,
        },
    ];
    let settings = RunSettings {
        duration: 2.0,
        ..Default::default()
    };
    for (name, road) in [
        ("class C", CLASS_C),
        (
            "step",
            RoadSpec::Step {
                height: 0.05,
                x0: 5.0,
            },
        ),
        (
            "bump",
            RoadSpec::Bump {
                height: 0.05,
                length: 1.0,
                x0: 5.0,
            },
        ),
    ] {
        // 37 designs × 2 scenarios: blocks that straddle the two scenarios, and a short last one.
        let batch = Batch::new(
            random_designs(37, 5),
            scenarios.clone(),
            &road,
            0.005,
            settings,
        )
        .unwrap();
        compare(&batch, name);
    }
}

#[test]
fn f32_agrees_with_f64_on_a_150_s_run() {
    let settings = RunSettings {
        duration: 150.0,
        ..Default::default()
    };
    let batch = Batch::new(
        random_designs(16, 12),
        vec![Scenario {
            speed_kmh: 120.0,
            road_seed: 3,
        }],
        &CLASS_C,
        0.005,
        settings,
    )
    .unwrap();
    compare(&batch, "150 s run");
}
