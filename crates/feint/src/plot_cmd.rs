//! `feint plot`: win rate against training steps for one or more run
//! directories, from their evaluation rows, with a shaded 95% Wilson band;
//! PNG or SVG by the output's extension.

use anyhow::{Context, Result, bail};
use clap::Args;
use feint_rollout::stats::Rate;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// Run directories (each with a metrics.csv from `feint attack`).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Output file: .png or .svg.
    #[arg(long)]
    out: PathBuf,
    /// Plot title.
    #[arg(long, default_value = "adversary win rate against the victim")]
    title: String,
}

/// (steps, rate) of a run's evaluations, with the interval.
fn evaluations(run: &Path) -> Result<Vec<(f64, Rate)>> {
    let file = run.join("metrics.csv");
    let text = std::fs::read_to_string(&file).with_context(|| format!("cannot read {}", file.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("empty metrics file")?.split(',').collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).with_context(|| format!("{} has no {name}", file.display()))
    };
    let (step, games, win) = (col("global_step")?, col("eval/games")?, col("eval/win_rate")?);
    let mut out = Vec::new();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let num = |i: usize| cells.get(i).and_then(|c| c.parse::<f64>().ok());
        if let (Some(s), Some(n), Some(w)) = (num(step), num(games), num(win)) {
            let n = n as usize;
            out.push((s, Rate::wilson((w * n as f64).round() as usize, n)));
        }
    }
    Ok(out)
}

pub fn run(args: PlotArgs) -> Result<()> {
    let series: Vec<(String, Vec<(f64, Rate)>)> = args
        .runs
        .iter()
        .map(|r| {
            Ok((
                r.file_name().map_or_else(|| r.display().to_string(), |n| n.to_string_lossy().into_owned()),
                evaluations(r)?,
            ))
        })
        .collect::<Result<_>>()?;
    if series.iter().all(|(_, s)| s.is_empty()) {
        bail!("no evaluation rows in these runs (train with --eval-every K)");
    }
    let max_step = series.iter().flat_map(|(_, s)| s.iter().map(|p| p.0)).fold(1.0, f64::max);
    let svg = args.out.extension().is_some_and(|e| e == "svg");
    crate::output::check_writable("--out", &args.out)?;
    let tmp = args.out.with_extension(if svg { "partial.svg" } else { "partial.png" });
    if svg {
        chart(SVGBackend::new(&tmp, (900, 540)).into_drawing_area(), &args.title, &series, max_step)?;
    } else {
        chart(BitMapBackend::new(&tmp, (900, 540)).into_drawing_area(), &args.title, &series, max_step)?;
    }
    std::fs::rename(&tmp, &args.out).with_context(|| format!("cannot write --out {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}

fn chart<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    series: &[(String, Vec<(f64, Rate)>)],
    max_step: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing failed: {e}");
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..max_step / 1e6, 0.0..1.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("training steps (millions)")
        .y_desc("win rate (eval, 95% Wilson band)")
        .draw()
        .map_err(err)?;
    for (i, (name, points)) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let band: Vec<(f64, f64)> = points
            .iter()
            .map(|(s, r)| (s / 1e6, r.high))
            .chain(points.iter().rev().map(|(s, r)| (s / 1e6, r.low)))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2)))).map_err(err)?;
        chart
            .draw_series(LineSeries::new(points.iter().map(|(s, r)| (s / 1e6, r.rate)), color.stroke_width(2)))
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
