//! `ridepop bench`: throughput of the evaluators (designs/s and RK4 steps/s) on random
//! designs inside the SPEC §6 bounds, per backend and precision, with the counted flop rate
//! and its share of the device's peak where that is known (the CPU's is measured), as a table
//! on stdout and optionally a CSV.

use super::args::BackendArg;
use super::emit;
use crate::eval::cpu::{CpuEvaluator, Precision};
use crate::eval::{self, Backend, Batch, Evaluator, Scenario};
use crate::optim::nsga2::survival;
use crate::optim::Evaluation;
use crate::problems::suspension::random_designs;
use crate::road::RoadSpec;
use anyhow::{bail, Result};
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;

/// One line of the bench table.
#[derive(Clone, Debug)]
pub struct BenchRow {
    pub backend: String,
    /// f64 or f32.
    pub precision: &'static str,
    pub adapter: String,
    pub designs: usize,
    pub wall_s: f64,
    pub kernel_s: Option<f64>,
    pub designs_per_s: f64,
    /// RK4 steps per second, all runs together.
    pub steps_per_s: f64,
    /// Counted flops per second (flops of one step from `equations::count` × steps/s).
    pub flop_s: f64,
    /// Counted vector arithmetic instructions per second, as flops.
    pub op_s: f64,
    /// The device's peak (flop/s) where it is known: the CPU's is measured.
    pub peak_flop_s: Option<f64>,
}

impl BenchRow {
    /// The counted flop rate as a share of the device's peak (%), where the peak is known.
    fn peak_share_pct(&self) -> Option<f64> {
        self.peak_flop_s.map(|p| 100.0 * self.flop_s / p)
    }

    /// Share of the FMA units' issue slots (peak / 2 per second: one multiply-add of 2 flops
    /// each) that the kernel's arithmetic fills. A rewrite that does the same work in fewer
    /// operations lowers the flops, and so the share of peak, but not this. On a CPU with
    /// adder pipes beside its FMA pipes (AMD Zen 4 and 5) single adds need no FMA slot, so
    /// this can exceed 100 %.
    fn slot_share_pct(&self) -> Option<f64> {
        self.peak_flop_s.map(|p| 100.0 * self.op_s / (p / 2.0))
    }
}

/// One evaluator to measure, with the device's peak (flop/s) where it is known.
struct Measured {
    backend: Backend,
    precision: Precision,
    evaluator: Box<dyn Evaluator>,
    peak: Option<f64>,
}

pub fn run(args: BenchArgs) -> Result<()> {
    super::args::check_outputs(&[("--out", args.out.as_ref())], &[])?;
    if args.repeat == 0 {
        // It used to run once: a median of no runs is not a measurement anyone asked for.
        anyhow::bail!("--repeat 0 is not valid: expected at least 1 timed run per point (the median is reported)");
    }
    if !args.survival.is_empty() {
        return bench_survival(&args);
    }
    // Named as the flags here: the batch's own check says `duration = …`, as a config has it.
    for (flag, seconds) in [("--dt", args.dt), ("--duration", args.duration)] {
        if !(seconds > 0.0 && seconds.is_finite()) {
            bail!("{flag} {seconds} is not valid: expected a number of seconds > 0");
        }
    }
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
    for &n in &args.designs {
        if n == 0 || n > crate::eval::MAX_BATCH_RUNS {
            bail!(
                "--designs {n} is not valid: expected 1 to {} designs per batch",
                crate::eval::MAX_BATCH_RUNS
            );
        }
    }
    // Each backend × precision: the CPU in both precisions unless --precision names one; the
    // GPU computes in f32.
    let mut evaluators: Vec<Measured> = Vec::new();
    for &choice in &args.backend {
        match Backend::from(choice) {
            Backend::Auto => {
                bail!("--backend for bench takes cpu and/or gpu, e.g. --backend gpu,cpu")
            }
            Backend::Cpu => {
                let precisions = match super::precision() {
                    Some(p) => vec![p],
                    None => vec![Precision::F64, Precision::F32],
                };
                for p in precisions {
                    let cpu = CpuEvaluator::with_precision(p);
                    let peak = cpu.measured_fma_peak();
                    evaluators.push(Measured {
                        backend: Backend::Cpu,
                        precision: p,
                        evaluator: Box::new(cpu),
                        peak: Some(peak),
                    });
                }
            }
            Backend::Gpu => {
                let gpu = super::make_evaluator(Backend::Gpu)?;
                evaluators.push(Measured {
                    backend: Backend::Gpu,
                    precision: Precision::F32,
                    evaluator: gpu,
                    peak: None,
                });
            }
        }
    }
    let mut rows: Vec<BenchRow> = Vec::new();
    // One batch per size, built once (outside the timings) and measured on every evaluator.
    let batches: Vec<Batch> = args
        .designs
        .iter()
        .map(|&n| Batch::new(random_designs(n, 7), scen.clone(), &road, 0.005, settings))
        .collect::<Result<_, _>>()?;
    for Measured {
        backend,
        precision,
        evaluator,
        peak,
    } in &evaluators
    {
        let label = evaluator.describe();
        let cost = crate::equations::count::step_cost(*precision == Precision::F32);
        for (&n, batch) in args.designs.iter().zip(&batches) {
            // Warm-up: pipelines, caches, thread pool. Then (wall, kernel) per run; the
            // reported pair is the median run's.
            evaluator.evaluate(batch)?;
            let mut times = Vec::new();
            for _ in 0..args.repeat {
                let t = Instant::now();
                let out = evaluator.evaluate(batch)?;
                times.push((t.elapsed().as_secs_f64(), evaluator.last_kernel_seconds()));
                std::hint::black_box(out);
            }
            times.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (wall, kernel_s) = times[times.len() / 2];
            let steps_per_s = (n * batch.steps()) as f64 / wall;
            let row = BenchRow {
                backend: backend.name().to_string(),
                precision: precision.name(),
                adapter: label.clone(),
                designs: n,
                wall_s: wall,
                kernel_s,
                designs_per_s: n as f64 / wall,
                steps_per_s,
                flop_s: steps_per_s * cost.flops,
                op_s: steps_per_s * cost.ops,
                peak_flop_s: *peak,
            };
            eprintln!(
                "{:<4} {} {:>8} designs  {:>9.4} s  {:>10.0} designs/s  {:>9.3e} steps/s{}",
                row.backend,
                row.precision,
                n,
                wall,
                row.designs_per_s,
                row.steps_per_s,
                row.peak_share_pct()
                    .zip(row.slot_share_pct())
                    .map(|(pct, slots)| format!(
                        "  {pct:.0} % of the measured FMA peak ({slots:.0} % of its issue slots)"
                    ))
                    .unwrap_or_default()
            );
            rows.push(row);
        }
    }
    print_bench(&rows, &args)?;
    Ok(())
}

/// A CSV cell for a share in %, empty where the peak is unknown.
fn percent(share: Option<f64>) -> String {
    share.map(|pct| format!("{pct:.1}")).unwrap_or_default()
}

fn print_bench(rows: &[BenchRow], args: &BenchArgs) -> Result<()> {
    let cpu_rate = |n: usize| {
        rows.iter()
            .find(|r| r.backend == "cpu" && r.precision == "f64" && r.designs == n)
            .map(|r| r.designs_per_s)
    };
    let header = "backend,precision,adapter,designs,duration_s,wall_s,kernel_s,designs_per_s,steps_per_s,gflop_s,peak_gflop_s,peak_share_pct,speedup_vs_cpu_f64,slot_share_pct";
    let mut lines = vec![header.to_string()];
    for r in rows {
        let speedup = match (r.backend.as_str(), r.precision, cpu_rate(r.designs)) {
            ("cpu", "f64", _) | (_, _, None) => String::new(),
            (_, _, Some(c)) => format!("{:.2}", r.designs_per_s / c),
        };
        lines.push(format!(
            "{},{},\"{}\",{},{},{:.6},{},{:.1},{:.4e},{:.2},{},{},{},{}",
            r.backend,
            r.precision,
            r.adapter,
            r.designs,
            args.duration,
            r.wall_s,
            r.kernel_s.map(|k| format!("{k:.6}")).unwrap_or_default(),
            r.designs_per_s,
            r.steps_per_s,
            r.flop_s / 1e9,
            r.peak_flop_s
                .map(|p| format!("{:.2}", p / 1e9))
                .unwrap_or_default(),
            percent(r.peak_share_pct()),
            speedup,
            percent(r.slot_share_pct()),
        ));
    }
    write_table(&lines, args)
}

/// Prints the CSV lines and writes them to `--out` when given.
fn write_table(lines: &[String], args: &BenchArgs) -> Result<()> {
    let text = lines.join("\n") + "\n";
    emit(&text)?;
    if let Some(path) = &args.out {
        crate::atomic::write_file(path, text.as_bytes())?;
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Backends to measure, comma-separated: cpu, gpu.
    #[arg(long, default_value = "cpu", value_delimiter = ',')]
    pub backend: Vec<BackendArg>,
    /// Batch sizes (runs), comma-separated.
    #[arg(
        long,
        default_value = "100,10000,100000,1000000",
        value_delimiter = ','
    )]
    pub designs: Vec<usize>,
    /// Simulated seconds per run (2 000 RK4 steps at the default dt).
    #[arg(long, default_value_t = 1.0)]
    pub duration: f64,
    /// RK4 step (s).
    #[arg(long, default_value_t = 0.5e-3)]
    pub dt: f64,
    /// Timed repetitions per point (the median is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Also write the table as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Instead of the evaluators, time NSGA-II survival selection (non-dominated sort, crowding,
    /// truncation to half) of this many random candidates, comma-separated, e.g. 10000,40000.
    #[arg(long, value_delimiter = ',', value_name = "N,...")]
    pub survival: Vec<usize>,
    /// Objectives of the --survival candidates (uniform in the unit cube unless
    /// --correlation is given).
    #[arg(long, default_value_t = 7, value_name = "M")]
    pub objectives: usize,
    /// Share of each --survival objective common to all of them, in [0, 1): objective j is
    /// `F·t + (1 − F)·u_j` with t and u_j uniform on [0, 1). 0 (the default) gives the unit
    /// cube, where a few fronts hold everything; near 1 the objectives move together and the
    /// candidates form many fronts, as an optimiser's population of correlated objectives does.
    #[arg(long, default_value_t = 0.0, value_name = "F")]
    pub correlation: f64,
}

/// `--survival`: median wall time of [`survival`] over `--repeat` runs per size.
fn bench_survival(args: &BenchArgs) -> Result<()> {
    use rand::{Rng, SeedableRng};
    if args.objectives < 2 {
        bail!(
            "--objectives {} is not valid: expected at least 2",
            args.objectives
        );
    }
    let f = args.correlation;
    if !(0.0..1.0).contains(&f) {
        bail!("--correlation {f} is not valid: expected a share in [0, 1)");
    }
    let mut lines =
        vec!["candidates,objectives,correlation,survivors,fronts,fronts_used,wall_s".to_string()];
    for &n in &args.survival {
        if !(2..=crate::optim::MAX_POPULATION).contains(&n) {
            bail!(
                "--survival {n} is not valid: expected 2 to {} candidates",
                crate::optim::MAX_POPULATION
            );
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let pop: Vec<Evaluation> = (0..n)
            .map(|_| {
                let t: f64 = rng.random();
                let o = (0..args.objectives)
                    .map(|_| f * t + (1.0 - f) * rng.random::<f64>())
                    .collect();
                Evaluation::new(o, 0.0)
            })
            .collect();
        let fronts = crate::optim::sorting::sort_fronts(&pop, pop.len()).len();
        let mut times = Vec::new();
        let mut fronts_used = 0;
        for _ in 0..args.repeat {
            let t = Instant::now();
            let kept = survival(&pop, n / 2);
            times.push(t.elapsed().as_secs_f64());
            fronts_used = kept.rank.last().map_or(0, |r| r + 1);
        }
        times.sort_by(f64::total_cmp);
        let wall = times[times.len() / 2];
        eprintln!(
            "survival {n:>8} candidates × {} objectives  {wall:>9.4} s  ({fronts} fronts, \
             {fronts_used} to fill the survivors)",
            args.objectives
        );
        lines.push(format!(
            "{n},{},{f},{},{fronts},{fronts_used},{wall:.6}",
            args.objectives,
            n / 2
        ));
    }
    write_table(&lines, args)
}
