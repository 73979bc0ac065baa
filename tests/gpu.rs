//! The GPU backend against the f64 CPU backend (parity), its shader layout (no GPU needed),
//! and its error paths. On a machine without a GPU these run on Mesa's lavapipe; with
//! `CI=true` a missing adapter fails the tests instead of skipping them.

use rand::{Rng, SeedableRng};
use ridepop::eval::{cpu::CpuEvaluator, gpu, Batch, Evaluator, RunSettings, Scenario};
use ridepop::model::{p, Params, MASS_INDEX, PARAM_COUNT};
use ridepop::road::RoadSpec;
use std::sync::OnceLock;

mod common;
use common::assert_parity;

/// The shared GPU evaluator (CPU-type adapters allowed: lavapipe is the CI GPU), or `None`
/// outside CI when there is no adapter.
fn gpu() -> Option<&'static gpu::GpuEvaluator> {
    static GPU: OnceLock<Option<gpu::GpuEvaluator>> = OnceLock::new();
    GPU.get_or_init(|| match gpu::GpuEvaluator::new(true) {
        Ok(g) => {
            eprintln!("GPU tests on {}", g.describe());
            Some(g)
        }
        Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
            panic!("CI=true but no GPU adapter: {e}")
        }
        Err(e) => {
            eprintln!("skipping GPU test: {e}");
            None
        }
    })
    .as_ref()
}

/// A fresh evaluator of its own, for tests that tune or destroy it: changing the shared one
/// would change the tests running beside them. `None` where [`gpu`] is `None`.
fn private_gpu() -> Option<gpu::GpuEvaluator> {
    gpu()?;
    Some(gpu::GpuEvaluator::new(true).expect("the adapter that opened once opens again"))
}

/// Random designs: every parameter ±50 % around the paper's, masses ±30 %, and the four
/// optimisation variables across (and beyond) their SPEC §6 bounds. Draws that RK4 cannot
/// integrate at the default dt (a few light, stiff, heavily damped cushions) are redrawn.
fn random_designs(n: usize, seed: u64) -> Vec<Params> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    std::iter::repeat_with(|| {
        let mut d = Params::default();
        for i in 0..PARAM_COUNT {
            let spread = if MASS_INDEX.contains(&i) { 0.3 } else { 0.5 };
            d.values[i] *= 1.0 + rng.random_range(-spread..spread);
        }
        d.set(p::K_S, rng.random_range(8_000.0..40_000.0));
        d.set(p::C_S, rng.random_range(300.0..1_200.0));
        d.set(p::K_C, rng.random_range(2_000.0..22_000.0));
        d.set(p::C_C, rng.random_range(120.0..1_700.0));
        d
    })
    .filter(|d| ridepop::model::check_stable_dt(d, 0.5e-3, 0.058, 0.125).is_ok())
    .take(n)
    .collect()
}

fn compare(
    designs: Vec<Params>,
    scenarios: Vec<Scenario>,
    road: RoadSpec,
    duration: f64,
    what: &str,
) {
    let Some(gpu) = gpu() else { return };
    let settings = RunSettings {
        duration,
        ..Default::default()
    };
    let batch = Batch::new(designs, scenarios, &road, 0.005, settings).unwrap();
    let g = gpu.evaluate(&batch).unwrap();
    let c = CpuEvaluator::new().evaluate(&batch).unwrap();
    assert_parity(&batch, &g, &c, what);
}

const CLASS_C: RoadSpec = RoadSpec::Iso8608 {
    gd_n0: 256e-6,
    n0: 0.1,
    n00: 0.011,
};

#[test]
fn parity_on_iso8608_nonlinear_across_speeds_and_seeds() {
    let scenarios = [50.0, 80.0, 120.0]
        .iter()
        .flat_map(|&v| {
            (0..2).map(move |s| Scenario {
                speed_kmh: v,
                road_seed: s,
            })
        })
        .collect();
    compare(
        random_designs(60, 1),
        scenarios,
        CLASS_C,
        3.0,
        "iso8608 nonlinear",
    );
}

#[test]
fn parity_on_iso8608_linear() {
    let designs = random_designs(40, 2)
        .into_iter()
        .map(Params::linearised)
        .collect();
    compare(
        designs,
        vec![Scenario {
            speed_kmh: 80.0,
            road_seed: 5,
        }],
        CLASS_C,
        3.0,
        "iso8608 linear",
    );
}

#[test]
fn parity_on_paper_road() {
    compare(
        random_designs(40, 3),
        vec![Scenario {
            speed_kmh: 100.0,
            road_seed: 9,
        }],
        RoadSpec::Paper {
            sq: 512e-6,
            n0: 0.1,
        },
        3.0,
        "paper road",
    );
}

#[test]
fn parity_on_step_and_bump() {
    let scenarios = vec![Scenario {
        speed_kmh: 80.0,
        road_seed: 0,
    }];
    compare(
        random_designs(30, 4),
        scenarios.clone(),
        RoadSpec::Step {
            height: 0.1,
            x0: 20.0,
        },
        3.0,
        "step",
    );
    compare(
        random_designs(30, 5),
        scenarios,
        RoadSpec::Bump {
            height: 0.1,
            length: 2.0,
            x0: 20.0,
        },
        3.0,
        "bump",
    );
}

#[test]
fn parity_over_many_dispatches_of_a_long_run() {
    // 12 s = 24 000 steps: twelve dispatches with the state kept on the device between them.
    compare(
        random_designs(8, 6),
        vec![Scenario {
            speed_kmh: 80.0,
            road_seed: 1,
        }],
        CLASS_C,
        12.0,
        "long run",
    );
}

#[test]
fn chunked_batches_and_2d_grids_give_the_same_rows() {
    let Some(own) = private_gpu() else { return };
    let gpu = &own;
    let settings = RunSettings {
        duration: 1.0,
        ..Default::default()
    };
    let scenarios = vec![
        Scenario {
            speed_kmh: 60.0,
            road_seed: 0,
        },
        Scenario {
            speed_kmh: 110.0,
            road_seed: 1,
        },
    ];
    let batch = Batch::new(random_designs(150, 8), scenarios, &CLASS_C, 0.005, settings).unwrap();
    let whole = gpu.evaluate(&batch).unwrap();
    // 300 runs in chunks of 70 (the last one short), each laid out 1 workgroup wide in x.
    gpu.set_tuning(gpu::Tuning {
        max_chunk_jobs: Some(70),
        max_groups_x: Some(1),
        ..Default::default()
    });
    let pieces = gpu.evaluate(&batch);
    gpu.set_tuning(gpu::Tuning::default());
    let pieces = pieces.unwrap();
    assert_eq!(whole.len(), 300);
    for (a, b) in whole.iter().zip(&pieces) {
        assert_eq!(a.values.map(f64::to_bits), b.values.map(f64::to_bits));
    }
}

#[test]
fn blown_up_design_is_nan_and_infeasible_on_both_backends() {
    let Some(gpu) = gpu() else { return };
    // A hard cubic spring passes the stability check (linearised inside the travel limit)
    // but a 0.5 m step drives it far past that limit, where RK4 at 0.5 ms diverges.
    let mut bad = Params::default();
    bad.set(p::K_SNL, 1e8);
    let designs = vec![Params::default(), bad, Params::default()];
    let settings = RunSettings {
        duration: 3.0,
        ..Default::default()
    };
    let batch = Batch::new(
        designs,
        vec![Scenario {
            speed_kmh: 80.0,
            road_seed: 0,
        }],
        &RoadSpec::Step {
            height: 0.5,
            x0: 20.0,
        },
        0.005,
        settings,
    )
    .unwrap();
    let g = gpu.evaluate(&batch).unwrap();
    let c = CpuEvaluator::new().evaluate(&batch).unwrap();
    for rows in [&g, &c] {
        assert!(rows[1].values.iter().all(|v| v.is_nan()) && !rows[1].feasible);
        assert!(rows[0].values.iter().all(|v| v.is_finite()) && rows[0] == rows[2]);
    }
}

#[test]
fn a_wait_that_times_out_is_an_error_and_the_evaluator_recovers() {
    let Some(own) = private_gpu() else { return };
    let gpu = &own;
    let settings = RunSettings {
        duration: 4.0,
        ..Default::default()
    };
    let batch = Batch::new(
        random_designs(64, 11),
        vec![Scenario {
            speed_kmh: 80.0,
            road_seed: 0,
        }],
        &CLASS_C,
        0.005,
        settings,
    )
    .unwrap();
    gpu.set_tuning(gpu::Tuning {
        timeout: Some(std::time::Duration::from_nanos(1)),
        ..Default::default()
    });
    let timed_out = gpu.evaluate(&batch);
    gpu.set_tuning(gpu::Tuning::default());
    let err = timed_out.expect_err("a 1 ns wait cannot finish 64 × 8 000 steps");
    assert!(err.to_string().contains("waiting"), "{err}");
    let again = gpu.evaluate(&batch).unwrap();
    let cpu = CpuEvaluator::new().evaluate(&batch).unwrap();
    assert_parity(&batch, &again, &cpu, "after a timeout");
    // The call after the failure started on fresh buffers: the same bits as a new evaluator.
    let fresh = gpu::GpuEvaluator::new(true)
        .unwrap()
        .evaluate(&batch)
        .unwrap();
    for (a, b) in again.iter().zip(&fresh) {
        assert_eq!(a.values, b.values, "after a timeout vs a fresh evaluator");
    }
}

#[test]
fn a_lost_device_is_reported_not_panicked_on() {
    let Some(own) = private_gpu() else { return };
    let settings = RunSettings {
        duration: 0.5,
        ..Default::default()
    };
    let batch = Batch::new(
        vec![Params::default()],
        vec![Scenario {
            speed_kmh: 80.0,
            road_seed: 0,
        }],
        &CLASS_C,
        0.005,
        settings,
    )
    .unwrap();
    own.evaluate(&batch).unwrap();
    own.destroy_device_for_test();
    let err = own
        .evaluate(&batch)
        .expect_err("a destroyed device must be reported");
    assert!(err.to_string().contains("GPU"), "{err}");
}

#[test]
fn broken_shader_is_an_error_not_a_panic() {
    if gpu().is_none() {
        return;
    }
    let broken = gpu::shader_source().replace("fn simulate(", "fn simulate_typo(");
    let err = gpu::GpuEvaluator::with_shader(true, &broken)
        .err()
        .expect("a shader without its entry point must be refused");
    assert!(err.to_string().contains("GPU"), "{err}");
    let garbage = gpu::GpuEvaluator::with_shader(true, "fn main( {")
        .err()
        .expect("garbage must be refused");
    assert!(garbage.to_string().contains("GPU"), "{garbage}");
}

/// Where the WGSL writes a literal index that should come from the Rust prelude: inside the
/// brackets of a buffer or reduction array, as an array length, or as a loop bound; and any
/// `const` of its own. Returns one line per finding.
fn hard_coded_indices(body: &str) -> Vec<String> {
    let literal = |t: &str| {
        t.split(|c: char| !c.is_ascii_alphanumeric() && c != '_' && c != '.')
            .any(|w| {
                !w.is_empty()
                    && w.trim_end_matches('u').chars().all(|c| c.is_ascii_digit())
                    && w.chars().next().unwrap().is_ascii_digit()
            })
    };
    let mut out = Vec::new();
    for (n, line) in body.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        if code.trim_start().starts_with("const ") {
            out.push(format!("line {}: its own constant: {}", n + 1, code.trim()));
        }
        for buffer in ["params[", "state[", "partials[", "sum[", "mx[", "rc.wk["] {
            for (i, _) in code.match_indices(buffer) {
                if i > 0 && code[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_') {
                    continue;
                }
                let inside = &code[i + buffer.len()..];
                let inside = &inside[..inside.find(']').unwrap_or(inside.len())];
                if literal(inside) {
                    out.push(format!(
                        "line {}: literal index in {buffer}{inside}]",
                        n + 1
                    ));
                }
            }
        }
        for (i, _) in code.match_indices("array<") {
            let rest = &code[i..];
            let args = &rest[..rest.find('>').unwrap_or(rest.len())];
            if let Some((_, len)) = args.split_once(',') {
                if literal(len) && !len.contains("SECTIONS") {
                    out.push(format!("line {}: literal array length {args}>", n + 1));
                }
            }
        }
        // A loop bound written as a bare number equal to one of the prelude's counts (DOF,
        // SECTIONS, the sum and max counts, twice SECTIONS…): `i < DOF - 1u` is fine.
        if code.contains("for (") {
            let bound = code.split(';').nth(1).unwrap_or("");
            let limit = bound
                .split('<')
                .nth(1)
                .unwrap_or("")
                .trim()
                .trim_start_matches('=');
            let counts = [
                ridepop::model::DOF,
                ridepop::weighting::SECTIONS,
                2 * ridepop::weighting::SECTIONS,
                gpu::SUM_COUNT,
                gpu::MAX_COUNT,
                ridepop::model::PARAM_COUNT,
                gpu::STATE_WORDS as usize,
            ];
            if let Ok(v) = limit.trim().trim_end_matches('u').parse::<usize>() {
                if counts.contains(&v) {
                    out.push(format!(
                        "line {}: literal loop bound: {}",
                        n + 1,
                        bound.trim()
                    ));
                }
            }
        }
    }
    out
}

/// Every index the shader uses comes from the prelude Rust prepends: the shader as written
/// holds none of them, and the checker catches planted ones.
#[test]
fn the_shader_takes_every_index_from_rust() {
    let found = hard_coded_indices(gpu::shader_body());
    assert!(
        found.is_empty(),
        "shaders/simulate.wgsl hard-codes:\n{}",
        found.join("\n")
    );
    for planted in [
        "md.k[1] = params[base + 10u];",
        "let x = state[(16u + i) * stride + job];",
        "var wk: array<f32, 8>;",
        "for (var s = 0u; s < 4u; s++) {",
        "const W_POS: u32 = 0u;",
        "sum[3] += x;",
    ] {
        assert!(!hard_coded_indices(planted).is_empty(), "missed: {planted}");
    }
    // The prelude names each parameter by its slot, and the state words tile STATE_WORDS.
    let prelude = gpu::shader_prelude();
    for (i, name) in ridepop::model::PARAM_NAMES.iter().enumerate() {
        let line = format!("const P_{}: u32 = {i}u;", name.to_uppercase());
        assert!(prelude.contains(&line), "{line}");
    }
    assert_eq!(gpu::STATE_WORDS, gpu::words::MAX + gpu::MAX_COUNT as u32);
}

/// Shared structs: every member's offset in the WGSL equals the Rust `#[repr(C)]` offset, and
/// the shader validates, without a GPU (naga, as wgpu's own shader tests do).
#[test]
fn shader_validates_and_struct_layouts_match() {
    use std::mem::offset_of;
    let source = gpu::shader_source();
    let module = naga::front::wgsl::parse_str(&source).expect("WGSL parses");
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&module)
    .expect("WGSL validates");
    let offsets = |name: &str| -> Vec<(String, u32)> {
        let ty = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("struct {name} in the shader"))
            .1;
        match &ty.inner {
            naga::TypeInner::Struct { members, .. } => members
                .iter()
                .map(|m| (m.name.clone().unwrap(), m.offset))
                .collect(),
            _ => panic!("{name} is not a struct"),
        }
    };
    let size = |name: &str| {
        module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap()
            .1
            .inner
            .size(module.to_ctx())
    };
    macro_rules! check {
        ($ty:ty, $name:literal, [$($field:ident),*]) => {{
            let wgsl = offsets($name);
            let rust: Vec<(String, u32)> = vec![$((stringify!($field).to_string(), offset_of!($ty, $field) as u32)),*];
            assert_eq!(wgsl, rust, "{} layout", $name);
            assert_eq!(size($name) as usize, std::mem::size_of::<$ty>(), "{} size", $name);
        }};
    }
    check!(
        gpu::GpuBiquad,
        "Biquad",
        [d, g0, g1, alpha0, alpha1, t, pad0, pad1]
    );
    check!(
        gpu::RunConstants,
        "RunConstants",
        [
            wk,
            steps,
            steps_per_dispatch,
            jobs,
            n_scenarios,
            row_stride,
            job_offset,
            dt,
            pad0
        ]
    );
    check!(
        gpu::ScenarioGpu,
        "ScenarioGpu",
        [adv_hi, adv_lo, road_offset, road_last]
    );
}

#[test]
fn parity_on_a_run_longer_than_a_minute() {
    // 150 s at 120 km/h = 300 000 steps: half-step indices past 2¹⁸, where a single f32
    // product m·advance is no longer exact.
    compare(
        random_designs(4, 12),
        vec![Scenario {
            speed_kmh: 120.0,
            road_seed: 3,
        }],
        CLASS_C,
        150.0,
        "150 s run",
    );
}

/// Three devices on the first adapter (lavapipe in CI, where their absence fails the test).
fn three_devices() -> Option<Vec<gpu::GpuEvaluator>> {
    match gpu::GpuEvaluator::open_devices(true, Some(&[0, 0, 0])) {
        Ok(p) => Some(p),
        Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
            panic!("CI=true but no GPU devices: {e}")
        }
        Err(_) => None,
    }
}

/// Several devices (here three on the one lavapipe adapter) split a batch into contiguous
/// parts and return the rows in order: exactly the one-device result.
#[test]
fn several_devices_split_a_batch_and_keep_its_order() {
    let Some(one) = gpu() else { return };
    let Some(parts) = three_devices() else {
        return;
    };
    assert_eq!(parts.len(), 3);
    let multi = gpu::MultiGpu::new(parts);
    let batch = Batch::new(
        random_designs(31, 5),
        vec![
            Scenario {
                speed_kmh: 60.0,
                road_seed: 1,
            },
            Scenario {
                speed_kmh: 90.0,
                road_seed: 2,
            },
        ],
        &RoadSpec::Iso8608 {
            gd_n0: 256e-6,
            n0: 0.1,
            n00: 0.011,
        },
        0.005,
        RunSettings {
            duration: 1.0,
            ..Default::default()
        },
    )
    .unwrap();
    let split = multi.evaluate(&batch).unwrap();
    assert_eq!(split, one.evaluate(&batch).unwrap());
    assert!(multi.describe().starts_with("3 devices"));
    // An index past the list is refused by name.
    let e = gpu::GpuEvaluator::open_devices(true, Some(&[99]))
        .err()
        .unwrap();
    assert!(e.to_string().contains("--devices 99"), "{e}");
}

/// An optimisation's generations share one road set: it is uploaded once, not per call, and
/// a batch with other roads uploads again, with the right results on both.
#[test]
fn a_road_set_is_uploaded_once_while_it_is_unchanged() {
    let Some(own) = private_gpu() else { return };
    let settings = RunSettings {
        duration: 0.5,
        ..Default::default()
    };
    let scenarios = vec![Scenario {
        speed_kmh: 80.0,
        road_seed: 4,
    }];
    let first = Batch::new(
        random_designs(8, 1),
        scenarios.clone(),
        &CLASS_C,
        0.005,
        settings,
    )
    .unwrap();
    let cpu = CpuEvaluator::new();
    for generation in 0..3 {
        let b = first
            .with_designs(random_designs(8, 10 + generation))
            .unwrap();
        let rows = own.evaluate(&b).unwrap();
        assert_parity(&b, &rows, &cpu.evaluate(&b).unwrap(), "shared roads");
    }
    assert_eq!(own.road_uploads(), 1);
    let other = Batch::new(
        random_designs(8, 1),
        vec![Scenario {
            speed_kmh: 80.0,
            road_seed: 5,
        }],
        &CLASS_C,
        0.005,
        settings,
    )
    .unwrap();
    let rows = own.evaluate(&other).unwrap();
    assert_parity(&other, &rows, &cpu.evaluate(&other).unwrap(), "new roads");
    assert_eq!(own.road_uploads(), 2);
}

/// A failure partway through a chunked batch keeps the rows of the chunks before it, in
/// order and the same as a whole run's, and the next call runs whole again.
#[test]
fn a_failure_partway_keeps_the_chunks_before_it() {
    let Some(own) = private_gpu() else { return };
    let settings = RunSettings {
        duration: 0.2,
        ..Default::default()
    };
    let batch = Batch::new(
        random_designs(40, 5),
        vec![
            Scenario {
                speed_kmh: 60.0,
                road_seed: 0,
            },
            Scenario {
                speed_kmh: 90.0,
                road_seed: 1,
            },
        ],
        &CLASS_C,
        0.005,
        settings,
    )
    .unwrap();
    own.set_tuning(gpu::Tuning {
        max_chunk_jobs: Some(16),
        fail_at_chunk: Some(3),
        ..Default::default()
    });
    let mut done = Vec::new();
    let err = own
        .evaluate_into(&batch, &mut done)
        .expect_err("chunk 4 fails on purpose");
    assert!(err.to_string().contains("failed on purpose"), "{err}");
    assert_eq!(done.len(), 3 * 16, "three chunks of 16 runs finished");
    own.set_tuning(gpu::Tuning {
        max_chunk_jobs: Some(16),
        ..Default::default()
    });
    let whole = own.evaluate(&batch).unwrap();
    assert_eq!(whole.len(), batch.len());
    for (a, b) in done.iter().zip(&whole) {
        assert_eq!(
            a.values, b.values,
            "a kept row differs from the whole run's"
        );
    }
}

/// Across several devices a failure keeps the parts before the failed one and what that one
/// finished: a prefix of the batch, as one device would keep it.
#[test]
fn several_devices_keep_the_rows_before_a_failure() {
    let Some(one) = gpu() else { return };
    let Some(parts) = three_devices() else {
        return;
    };
    // 31 designs × 2 scenarios: the devices take designs 0..10, 10..20 and 20..31. The
    // second fails at its second chunk of 8 runs; the third finishes but comes after it.
    parts[1].set_tuning(gpu::Tuning {
        max_chunk_jobs: Some(8),
        fail_at_chunk: Some(1),
        ..Default::default()
    });
    let multi = gpu::MultiGpu::new(parts);
    let scenarios = [60.0, 90.0].map(|speed_kmh| Scenario {
        speed_kmh,
        road_seed: 1,
    });
    let settings = RunSettings {
        duration: 0.2,
        ..Default::default()
    };
    let batch = Batch::new(
        random_designs(31, 5),
        scenarios.to_vec(),
        &CLASS_C,
        0.005,
        settings,
    )
    .unwrap();
    let mut done = Vec::new();
    let err = multi
        .evaluate_into(&batch, &mut done)
        .expect_err("the second device fails on purpose");
    assert!(err.to_string().contains("failed on purpose"), "{err}");
    assert_eq!(
        done.len(),
        20 + 8,
        "the first part and one chunk of the second"
    );
    let whole = one.evaluate(&batch).unwrap();
    assert_eq!(done[..], whole[..28]);
}
