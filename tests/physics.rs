//! The model, road and metrics against independent truth: RK4's convergence order, the
//! frequency-domain oracle for the linear model, step responses, and the ISO 8608 road's
//! variance and spectrum.

use ridepop::eval::{
    cpu::CpuEvaluator, simulate_reference, Batch, Evaluator, RunSettings, Scenario,
};
use ridepop::model::{self, Params, State};
use ridepop::road::{RoadProfile, RoadSpec};
use ridepop::studies::response::spectral_moments;
use std::f64::consts::PI;

const CLASS_C: RoadSpec = RoadSpec::Iso8608 {
    gd_n0: 256e-6,
    n0: 0.1,
    n00: 0.011,
};

/// Integrates the linear model over a smooth analytic road input for 0.5 s at step `dt`.
fn final_state(dt: f64) -> State {
    let design = Params::default().linearised();
    let road = |t: f64| 0.02 * (2.0 * PI * 3.0 * t).sin() + 0.01 * (2.0 * PI * 11.0 * t).sin();
    let steps = (0.5 / dt).round() as usize;
    let mut s = State::at_rest(0.0);
    for n in 0..steps {
        let t = n as f64 * dt;
        s = model::rk4_step(&design, &s, [road(t), road(t + dt / 2.0), road(t + dt)], dt).0;
    }
    s
}

#[test]
fn rk4_converges_at_fourth_order() {
    let reference = final_state(1.25e-5);
    let err = |dt: f64| {
        let s = final_state(dt);
        (0..8)
            .map(|i| (s.vel[i] - reference.vel[i]).abs())
            .fold(0.0, f64::max)
    };
    let (e1, e2, e3) = (err(4e-4), err(2e-4), err(1e-4));
    for (coarse, fine) in [(e1, e2), (e2, e3)] {
        let order = (coarse / fine).log2();
        assert!(
            (3.7..4.4).contains(&order),
            "observed order {order} (errors {e1:e}, {e2:e}, {e3:e})"
        );
    }
}

#[test]
fn linear_model_matches_frequency_domain_oracle_on_class_c_road() {
    // 16 roads × 300 s = 4 800 s of driving: the sampling error of the RMS estimates is ≈ 0.5 %.
    let design = Params::default().linearised();
    let speed_kmh = 80.0;
    let scenarios: Vec<Scenario> = (0..16)
        .map(|seed| Scenario {
            speed_kmh,
            road_seed: 100 + seed,
        })
        .collect();
    let settings = RunSettings {
        duration: 300.0,
        ..Default::default()
    };
    let batch = Batch::new(vec![design], scenarios, &CLASS_C, 0.005, settings).unwrap();
    let rows = CpuEvaluator::new().evaluate(&batch).unwrap();
    let mean_sq = |name: &str| {
        rows.iter()
            .map(|m| m.get(name).unwrap().powi(2))
            .sum::<f64>()
            / rows.len() as f64
    };
    let oracle = spectral_moments(&design, &CLASS_C, speed_kmh / 3.6).unwrap();
    for (name, expected) in [
        ("a_wh", oracle.a_wh2),
        ("rms_susp", oracle.susp2),
        ("rms_tyre", oracle.tyre2),
    ] {
        let (time, freq) = (mean_sq(name).sqrt(), expected.sqrt());
        eprintln!(
            "{name}: time domain {time:.6} vs oracle {freq:.6} ({:+.2} %)",
            100.0 * (time / freq - 1.0)
        );
        assert!(
            (time / freq - 1.0).abs() < 0.03,
            "{name}: time domain {time} vs oracle {freq}"
        );
    }
}

fn step_batch(designs: Vec<Params>, height: f64, duration: f64) -> Batch {
    let road = RoadSpec::Step { height, x0: 20.0 };
    let settings = RunSettings {
        duration,
        ..Default::default()
    };
    Batch::new(
        designs,
        vec![Scenario {
            speed_kmh: 80.0,
            road_seed: 0,
        }],
        &road,
        0.005,
        settings,
    )
    .unwrap()
}

#[test]
fn step_response_settles_every_body_on_the_step() {
    for design in [Params::default(), Params::default().linearised()] {
        let batch = step_batch(vec![design], 0.1, 12.0);
        let mut last = None;
        let mut record = |row: &ridepop::eval::SeriesRow| last = Some(row.x);
        simulate_reference(&batch, 0, 0, Some(&mut record));
        for (i, x) in last.unwrap().iter().enumerate() {
            assert!((x - 0.1).abs() < 1e-4, "body {i} ends at {x} m");
        }
    }
}

#[test]
fn flat_road_gives_zero_metrics() {
    let batch = step_batch(vec![Params::default()], 0.0, 2.0);
    let m = CpuEvaluator::new().evaluate(&batch).unwrap()[0];
    assert!(m.values.iter().all(|v| *v == 0.0), "{:?}", m.values);
    assert!(m.feasible);
}

#[test]
fn nonlinear_model_rides_harder_on_the_step() {
    // Paper Table 1: step VDV 3.74 (linear) vs 5.82 (nonlinear), A_wh 1.04 vs 1.56.
    let batch = step_batch(
        vec![Params::default().linearised(), Params::default()],
        0.1,
        10.0,
    );
    let rows = CpuEvaluator::new().evaluate(&batch).unwrap();
    for name in ["vdv_h", "a_wh"] {
        assert!(
            rows[1].get(name).unwrap() > rows[0].get(name).unwrap(),
            "{name}: nonlinear {:?} vs linear {:?}",
            rows[1].get(name),
            rows[0].get(name)
        );
    }
}

#[test]
fn iso8608_road_has_the_target_variance() {
    // The AR(1) is exact at any grid step, so a coarse grid makes a 400 km profile cheap.
    let (_, sigma) = CLASS_C.ar1(0.5).unwrap();
    let road = RoadProfile::generate(&CLASS_C, 11, 400_000.0, 0.5).unwrap();
    let var = road.z.iter().map(|z| z * z).sum::<f64>() / road.z.len() as f64;
    let target = PI * 256e-6 * 0.1f64.powi(2) / (2.0 * 0.011);
    assert!((sigma * sigma - target).abs() < 1e-15);
    assert!(
        (var / target - 1.0).abs() < 0.05,
        "variance {var} vs {target}"
    );
}

#[test]
fn iso8608_road_has_the_target_psd() {
    use rustfft::{num_complex::Complex, FftPlanner};
    let dx = 0.02;
    let road = RoadProfile::generate(&CLASS_C, 3, 60_000.0, dx).unwrap();
    let seg = 8192;
    let fft = FftPlanner::new().plan_fft_forward(seg);
    let window: Vec<f64> = (0..seg)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / seg as f64).cos())
        .collect();
    let wpow: f64 = window.iter().map(|w| w * w).sum();
    let mut psd = vec![0.0; seg / 2 + 1];
    let mut count = 0;
    let mut start = 0;
    while start + seg <= road.z.len() {
        let mut buf: Vec<Complex<f64>> = (0..seg)
            .map(|i| Complex::new(road.z[start + i] * window[i], 0.0))
            .collect();
        fft.process(&mut buf);
        for (k, p) in psd.iter_mut().enumerate() {
            *p += buf[k].norm_sqr();
        }
        count += 1;
        start += seg / 2;
    }
    // One-sided PSD in m³ (m² per cycle/m).
    let scale = 2.0 * dx / (wpow * count as f64);
    let dn = 1.0 / (seg as f64 * dx);
    // Compare in ⅓-octave bands so that each check averages a few bins.
    let mut lo = 0.05;
    while lo < 2.0 {
        let hi = (lo * 2f64.powf(1.0 / 3.0)).min(2.0);
        let bins: Vec<usize> = (1..psd.len())
            .filter(|&k| (lo..hi).contains(&(k as f64 * dn)))
            .collect();
        let measured = bins.iter().map(|&k| psd[k] * scale).sum::<f64>() / bins.len() as f64;
        let target = bins
            .iter()
            .map(|&k| CLASS_C.psd(k as f64 * dn).unwrap())
            .sum::<f64>()
            / bins.len() as f64;
        assert!(
            (measured / target - 1.0).abs() < 0.10,
            "band {lo:.3}–{hi:.3} cycle/m: {measured:e} vs {target:e}"
        );
        lo = hi;
    }
}

#[test]
fn same_seed_reproduces_the_road_bit_for_bit() {
    let a = RoadProfile::generate(&CLASS_C, 42, 500.0, 0.005).unwrap();
    let b = RoadProfile::generate(&CLASS_C, 42, 500.0, 0.005).unwrap();
    let c = RoadProfile::generate(&CLASS_C, 43, 500.0, 0.005).unwrap();
    assert!(a
        .z
        .iter()
        .zip(&b.z)
        .all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_ne!(a.z, c.z);
    // A golden value guards the stream across platforms and crate updates: re-mint only when
    // the road generator is meant to change, and say why in the commit.
    assert_eq!(format!("{:.12e}", a.z[1000]), GOLDEN_Z1000);
}

const GOLDEN_Z1000: &str = "4.072134455651e-3";

#[test]
fn blown_up_design_is_nan_and_infeasible_without_touching_others() {
    let good = Params::default();
    // A hard cubic spring passes the stability check (linearised inside the travel limit),
    // but a 0.5 m step drives it far past the limit, where RK4 at 0.5 ms diverges.
    let mut bad = Params::default();
    bad.set(model::p::K_SNL, 1e8);
    let batch = step_batch(vec![good, bad, good], 0.5, 3.0);
    let rows = CpuEvaluator::new().evaluate(&batch).unwrap();
    assert!(rows[1].values.iter().all(|v| v.is_nan()) && !rows[1].feasible);
    assert_eq!(rows[0], rows[2]);
    assert!(rows[0].values.iter().all(|v| v.is_finite()));
}
