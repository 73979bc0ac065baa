//! `ridepop slurm evaluate|sweep --shards N …`: writes a plain job-array script (one shard per
//! `SLURM_ARRAY_TASK_ID`), a merge job that runs once every task succeeded (`afterok`) and
//! writes `--out`, and a report job that runs instead when a task failed and names the shards to
//! rerun; with `--submit` it calls `sbatch` and prints the job ids. The scripts are meant to be read and
//! adapted (docs/CLUSTER.md explains them).

use super::evaluate::EvaluateArgs;
use super::sweep::SweepArgs;
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct SlurmArgs {
    #[command(subcommand)]
    pub job: SlurmJob,
}

#[derive(Subcommand, Debug)]
pub enum SlurmJob {
    /// A sharded `ridepop evaluate` (takes evaluate's flags).
    Evaluate {
        #[command(flatten)]
        slurm: SlurmOptions,
        #[command(flatten)]
        args: EvaluateArgs,
    },
    /// A sharded `ridepop sweep` (takes sweep's flags).
    Sweep {
        #[command(flatten)]
        slurm: SlurmOptions,
        #[command(flatten)]
        args: SweepArgs,
    },
}

/// The job's shape on the cluster.
#[derive(Args, Debug)]
pub struct SlurmOptions {
    /// Array tasks (shards).
    #[arg(long, value_name = "N")]
    pub shards: usize,
    /// Submit with sbatch (array, then the merge job after it) and print the job ids.
    #[arg(long)]
    pub submit: bool,
    /// Folder for the scripts, the parts and the logs (default: ridepop-slurm).
    #[arg(long, value_name = "DIR", default_value = "ridepop-slurm")]
    pub workdir: PathBuf,
    /// Slurm partition.
    #[arg(long, value_name = "P")]
    pub partition: Option<String>,
    /// Wall-time limit per task, as Slurm writes it (e.g. 01:00:00).
    #[arg(long, value_name = "T")]
    pub time: Option<String>,
    /// GPUs per task (`--gres=gpu:G`).
    #[arg(long, value_name = "G")]
    pub gpus_per_task: Option<usize>,
    /// CPU cores per task.
    #[arg(long, value_name = "C")]
    pub cpus_per_task: Option<usize>,
}

/// Flags of `ridepop slurm` that the tasks must not see, with whether they take a value.
const SLURM_FLAGS: [(&str, bool); 7] = [
    ("--shards", true),
    ("--submit", false),
    ("--workdir", true),
    ("--partition", true),
    ("--time", true),
    ("--gpus-per-task", true),
    ("--cpus-per-task", true),
];

/// The subcommand's own flags as the user gave them, less the Slurm flags, `--out` and
/// `--shard` (the tasks get their own). `--quiet` and `--log-every` go through: a task's
/// log gets a progress line every 10 s unless the user asks otherwise.
fn task_flags(raw: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < raw.len() {
        let a = &raw[i];
        let (name, inline) = match a.split_once('=') {
            Some((n, _)) if n.starts_with("--") => (n, true),
            _ => (a.as_str(), false),
        };
        let takes_value = SLURM_FLAGS
            .iter()
            .find(|(f, _)| *f == name)
            .map(|(_, v)| *v)
            .or(match name {
                "--out" | "--shard" => Some(true),
                _ => None,
            });
        match takes_value {
            Some(true) if !inline => i += 2,
            Some(_) => i += 1,
            None => {
                out.push(a.clone());
                i += 1;
            }
        }
    }
    out
}

/// Quotes a word for bash.
fn quote(word: &str) -> String {
    if !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
    {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

fn absolute(p: &Path) -> Result<PathBuf> {
    Ok(if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir()?.join(p)
    })
}

pub fn run(args: SlurmArgs) -> Result<()> {
    let (command, slurm, out) = match &args.job {
        SlurmJob::Evaluate { slurm, args } => {
            let [config, road_file] = args.scenario.inputs();
            super::args::check_shard_inputs(true, &[Some(&args.designs), config, road_file])?;
            ("evaluate", slurm, args.out.clone())
        }
        SlurmJob::Sweep { slurm, args } => {
            let [config, road_file] = args.scenario.inputs();
            super::args::check_shard_inputs(true, &[args.designs.as_ref(), config, road_file])?;
            ("sweep", slurm, args.out.clone())
        }
    };
    let Some(out) = out else {
        bail!("ridepop slurm {command} needs --out: the merge job writes the whole result there");
    };
    if !(1..=crate::output::shard::MAX_SHARDS).contains(&slurm.shards) {
        bail!(
            "--shards {} is not valid: expected 1 to {}",
            slurm.shards,
            crate::output::shard::MAX_SHARDS
        );
    }
    // The words after `slurm evaluate` / `slurm sweep` on the command line.
    let raw: Vec<String> = std::env::args().collect();
    let at = raw
        .iter()
        .position(|a| a == command)
        .context("the command line has no subcommand")?;
    let flags = task_flags(&raw[at + 1..]);
    let exe = std::env::current_exe().context("cannot find the ridepop executable")?;
    let cwd = std::env::current_dir()?;
    let work = absolute(&slurm.workdir)?;
    let out = absolute(&out)?;
    if !crate::atomic::is_plain_file_output(&out) {
        anyhow::bail!(
            "{}: --out is a device or pipe; the merge job runs later on a compute node, so \
             give a file on storage every node shares",
            out.display()
        );
    }
    std::fs::create_dir_all(work.join("logs"))
        .with_context(|| format!("cannot create {}", work.display()))?;
    super::args::check_outputs(&[("--out", Some(&out))], &[])?;
    let n = slurm.shards;
    let mut head = String::from("#!/bin/bash\n");
    let mut directive = |s: String| head.push_str(&format!("#SBATCH {s}\n"));
    directive(format!("--chdir={}", quote(&cwd.to_string_lossy())));
    if let Some(p) = &slurm.partition {
        directive(format!("--partition={}", quote(p)));
    }
    if let Some(t) = &slurm.time {
        directive(format!("--time={}", quote(t)));
    }
    if let Some(c) = slurm.cpus_per_task {
        directive(format!("--cpus-per-task={c}"));
    }
    let common = head.clone();
    let mut array = common.clone();
    array.push_str(&format!(
        "#SBATCH --job-name=ridepop-{command}\n#SBATCH --array=1-{n}\n#SBATCH --output={}/logs/part-%a.log\n",
        quote(&work.to_string_lossy())
    ));
    if let Some(g) = slurm.gpus_per_task {
        array.push_str(&format!("#SBATCH --gres=gpu:{g}\n"));
    }
    array.push_str(&format!(
        "# One shard of `ridepop {command}` per array task: task K writes part-K.csv and its\n\
         # manifest. Resubmit failed tasks alone with: sbatch --array=K,L {}\n\
         set -euo pipefail\n\
         exec {} {command} {} \\\n    --shard \"${{SLURM_ARRAY_TASK_ID}}/{n}\" \\\n    --out {}/\"part-${{SLURM_ARRAY_TASK_ID}}.csv\"\n",
        quote(&work.join("array.sh").to_string_lossy()),
        quote(&exe.to_string_lossy()),
        flags.iter().map(|f| quote(f)).collect::<Vec<_>>().join(" "),
        quote(&work.to_string_lossy()),
    ));
    let parts_and_merge = format!(
        "parts=()\n\
         for k in $(seq 1 {n}); do parts+=({}/\"part-$k.csv\"); done\n\
         {} merge \"${{parts[@]}}\" --out {}",
        quote(&work.to_string_lossy()),
        quote(&exe.to_string_lossy()),
        quote(&out.to_string_lossy()),
    );
    let mut merge = common.clone();
    merge.push_str(&format!(
        "#SBATCH --job-name=ridepop-merge\n#SBATCH --output={}/logs/merge.log\n\
         # Joins the parts into --out once every array task succeeded (afterok); run by hand it\n\
         # names any shard that is missing.\n\
         set -euo pipefail\n\
         {parts_and_merge}\n",
        quote(&work.to_string_lossy()),
    ));
    let mut report = common;
    report.push_str(&format!(
        "#SBATCH --job-name=ridepop-report\n#SBATCH --output={}/logs/report.log\n\
         # Runs only when an array task failed (afternotok): the merge below then names each\n\
         # missing shard and the `sbatch --array=…` line that reruns it.\n\
         set -uo pipefail\n\
         {parts_and_merge} && exit 0\n\
         echo \"after the rerun finishes, merge with: sbatch --dependency=afterok:RERUN_JOB_ID {}\" >&2\n\
         exit 1\n",
        quote(&work.to_string_lossy()),
        quote(&work.join("merge.sh").to_string_lossy()),
    ));
    let (array_path, merge_path, report_path) = (
        work.join("array.sh"),
        work.join("merge.sh"),
        work.join("report.sh"),
    );
    for (path, text) in [
        (&array_path, &array),
        (&merge_path, &merge),
        (&report_path, &report),
    ] {
        crate::atomic::write_file(path, text.as_bytes())?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))?;
        }
    }
    eprintln!(
        "wrote {} ({n} tasks), {} and {}",
        array_path.display(),
        merge_path.display(),
        report_path.display()
    );
    if slurm.submit {
        let sbatch = |extra: &[String], script: &Path| -> Result<String> {
            let o = std::process::Command::new("sbatch")
                .arg("--parsable")
                .args(extra)
                .arg(script)
                .output()
                .context("cannot run sbatch: is Slurm installed and on PATH?")?;
            if !o.status.success() {
                bail!(
                    "sbatch {} failed: {}",
                    script.display(),
                    String::from_utf8_lossy(&o.stderr).trim()
                );
            }
            let id = String::from_utf8_lossy(&o.stdout);
            Ok(id.trim().split(';').next().unwrap_or("").to_string())
        };
        let array_id = sbatch(&[], &array_path)?;
        // The merge runs when every task succeeded, the report when one failed; Slurm cancels
        // whichever of the two can then never run, so nothing waits in the queue for ever.
        let after = |kind: &str| {
            [
                format!("--dependency={kind}:{array_id}"),
                "--kill-on-invalid-dep=yes".to_string(),
            ]
        };
        let merge_id = sbatch(&after("afterok"), &merge_path)?;
        let report_id = sbatch(&after("afternotok"), &report_path)?;
        super::emit(&format!(
            "array job {array_id}\nmerge job {merge_id}\nreport job {report_id} (runs only if a task fails)\n"
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_flags_drop_what_the_tasks_get_their_own_of() {
        let raw: Vec<String> = [
            "--designs",
            "d.csv",
            "--shards",
            "4",
            "--out",
            "r.csv",
            "--speed=50,80",
            "--submit",
            "--partition",
            "gpu",
            "--quiet",
            "--backend",
            "cpu",
        ]
        .map(String::from)
        .to_vec();
        assert_eq!(
            task_flags(&raw),
            [
                "--designs",
                "d.csv",
                "--speed=50,80",
                "--quiet",
                "--backend",
                "cpu"
            ]
        );
        assert_eq!(quote("a b'c"), r"'a b'\''c'");
        assert_eq!(quote("50:120:10"), "50:120:10");
    }
}
