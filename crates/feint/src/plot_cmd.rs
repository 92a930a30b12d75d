//! `feint plot`: win rate against training steps for one or more run
//! directories, from their evaluation rows, with a shaded 95% Wilson band;
//! PNG or SVG by the output's extension.

use anyhow::{Context, Result, bail};
use clap::Args;
use feint_experiment::plot::{Series, lines};
use feint_rollout::stats::Rate;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// Run directories (each with a metrics.jsonl from `feint attack`).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Output file: .png or .svg.
    #[arg(long)]
    out: PathBuf,
    /// Plot title.
    #[arg(long, default_value = "adversary win rate against the victim")]
    title: String,
}

/// A run's evaluations as (steps, rate, Wilson interval) points.
fn evaluations(run: &Path) -> Result<Vec<(f64, f64, f64, f64)>> {
    let file = run.join("metrics.jsonl");
    let text = std::fs::read_to_string(&file).with_context(|| format!("cannot read {}", file.display()))?;
    let mut out = Vec::new();
    for line in text.lines() {
        let row: serde_json::Value =
            serde_json::from_str(line).with_context(|| format!("{} has a corrupt line", file.display()))?;
        let get = |k: &str| row[k].as_f64();
        if let (Some(s), Some(n), Some(w)) = (get("global_step"), get("eval/games"), get("eval/win_rate")) {
            let n = n as usize;
            let r = Rate::wilson((w * n as f64).round() as usize, n);
            out.push((s, r.rate, r.low, r.high));
        }
    }
    Ok(out)
}

pub fn run(args: PlotArgs) -> Result<()> {
    let series: Vec<Series> = args
        .runs
        .iter()
        .map(|r| {
            let name = r.file_name().map_or_else(|| r.display().to_string(), |n| n.to_string_lossy().into_owned());
            Ok(Series { name, points: evaluations(r)? })
        })
        .collect::<Result<_>>()?;
    if series.iter().all(|s| s.points.is_empty()) {
        bail!("no evaluation rows in these runs (train with --eval-every K)");
    }
    crate::output::check_writable("--out", &args.out)?;
    lines(&args.out, &args.title, "win rate (eval, 95% Wilson band)", &series)?;
    say!("wrote {}", args.out.display());
    Ok(())
}
