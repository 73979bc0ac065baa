//! `ridepop bench`: throughput of the evaluators (designs/s) on random designs inside the
//! SPEC §6 bounds, as a table on stdout and optionally a CSV.

use crate::cli::BenchArgs;
use crate::eval::{self, BackendChoice, Batch, Evaluator, Scenario};
use crate::model::{param_index, Params};
use crate::road::RoadSpec;
use anyhow::{bail, Context, Result};
use std::io::Write;
use std::time::Instant;

/// `n` designs drawn uniformly inside SPEC §6's bounds of k_s, c_s, k_c, c_c (seeded).
pub fn random_designs(n: usize, seed: u64) -> Vec<Params> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let bounds = crate::config::OptimizeConfig::default();
    (0..n)
        .map(|_| {
            let mut d = Params::default();
            for (k, name) in bounds.variables.iter().enumerate() {
                let i = param_index(name).expect("default variables are parameters");
                d.set(i, rng.random_range(bounds.lower[k]..=bounds.upper[k]));
            }
            d
        })
        .collect()
}

/// One line of the bench table.
#[derive(Clone, Debug)]
pub struct BenchRow {
    pub backend: String,
    pub adapter: String,
    pub designs: usize,
    pub wall_s: f64,
    pub kernel_s: Option<f64>,
    pub designs_per_s: f64,
}

pub fn bench(args: BenchArgs) -> Result<()> {
    let road = RoadSpec::Iso8608 {
        gd_n0: 256e-6,
        n0: 0.1,
        n00: 0.011,
    };
    let settings = eval::RunSettings {
        dt: args.dt,
        duration: args.duration,
        ..Default::default()
    };
    let scen = vec![Scenario {
        speed_kmh: 80.0,
        road_seed: 0,
    }];
    let mut rows: Vec<BenchRow> = Vec::new();
    for &choice in &args.backend {
        if choice == BackendChoice::Auto {
            bail!("--backend for bench takes cpu and/or gpu, e.g. --backend gpu,cpu");
        }
        let evaluator: Box<dyn Evaluator> = eval::make_evaluator(choice)?;
        let label = evaluator.describe();
        for &n in &args.designs {
            let batch = Batch::new(random_designs(n, 7), scen.clone(), &road, 0.005, settings)?;
            evaluator.evaluate(&batch)?; // warm-up: pipelines, caches, thread pool
                                         // (wall, kernel) per run; the reported pair is the median run's.
            let mut times = Vec::new();
            for _ in 0..args.repeat.max(1) {
                let t = Instant::now();
                let out = evaluator.evaluate(&batch)?;
                times.push((t.elapsed().as_secs_f64(), evaluator.last_kernel_seconds()));
                std::hint::black_box(out);
            }
            times.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (wall, kernel_s) = times[times.len() / 2];
            let row = BenchRow {
                backend: format!("{choice:?}").to_lowercase(),
                adapter: label.clone(),
                designs: n,
                wall_s: wall,
                kernel_s,
                designs_per_s: n as f64 / wall,
            };
            eprintln!(
                "{:<4} {:>8} designs  {:>9.4} s  {:>12.0} designs/s",
                row.backend, n, wall, row.designs_per_s
            );
            rows.push(row);
        }
    }
    print_bench(&rows, &args)?;
    Ok(())
}

fn print_bench(rows: &[BenchRow], args: &BenchArgs) -> Result<()> {
    let cpu_rate = |n: usize| {
        rows.iter()
            .find(|r| r.backend == "cpu" && r.designs == n)
            .map(|r| r.designs_per_s)
    };
    let header = "backend,adapter,designs,duration_s,wall_s,kernel_s,designs_per_s,speedup_vs_cpu";
    let mut lines = vec![header.to_string()];
    for r in rows {
        let speedup = match (r.backend.as_str(), cpu_rate(r.designs)) {
            ("gpu", Some(c)) => format!("{:.2}", r.designs_per_s / c),
            _ => String::new(),
        };
        lines.push(format!(
            "{},\"{}\",{},{},{:.6},{},{:.1},{}",
            r.backend,
            r.adapter,
            r.designs,
            args.duration,
            r.wall_s,
            r.kernel_s.map(|k| format!("{k:.6}")).unwrap_or_default(),
            r.designs_per_s,
            speedup
        ));
    }
    let text = lines.join("\n") + "\n";
    print!("{text}");
    if let Some(path) = &args.out {
        std::fs::File::create(path)
            .and_then(|mut f| f.write_all(text.as_bytes()))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
