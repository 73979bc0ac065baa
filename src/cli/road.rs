//! `ridepop road`: exports one road profile as CSV (x,z).

use super::args::{resolve_config, ScenarioArgs};
use crate::road::RoadProfile;
use anyhow::{bail, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RoadArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Profile length (m).
    #[arg(long, default_value_t = 250.0, value_name = "M")]
    pub length: f64,
    /// Grid step (m); default from the config (5 mm).
    #[arg(long, value_name = "M")]
    pub dx: Option<f64>,
    /// Output CSV (x,z).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
}

pub fn run(args: RoadArgs) -> Result<()> {
    super::args::check_outputs(&[("--out", Some(&args.out))], &args.scenario.inputs())?;
    let mut cfg = resolve_config(&args.scenario)?;
    if let Some(dx) = args.dx {
        cfg.road.dx = dx;
    }
    if !(args.length > 0.0 && args.length.is_finite()) {
        bail!("--length {} is not valid: expected > 0 m", args.length);
    }
    let spec = cfg.road_spec()?;
    let seed = cfg.scenarios.road_seeds[0];
    if cfg.scenarios.road_seeds.len() > 1 {
        eprintln!("note: `road` exports one profile; using road seed {seed}");
    }
    let profile = RoadProfile::generate(&spec, seed, args.length, cfg.road.dx)?;
    if let crate::road::RoadSpec::File { path } = &spec {
        if profile.length() + profile.dx < args.length {
            bail!(
                "--length {} m is longer than the road file {} ({} m): give --length {} or less",
                args.length,
                path.display(),
                profile.length(),
                profile.length()
            );
        }
    }
    profile.write_csv(&args.out)?;
    let rms = (profile.z.iter().map(|z| z * z).sum::<f64>() / profile.z.len() as f64).sqrt();
    eprintln!(
        "wrote {} points ({} m, rms {:.4e} m) to {}",
        profile.z.len(),
        profile.length(),
        rms,
        args.out.display()
    );
    Ok(())
}
