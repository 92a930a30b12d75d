//! Figures: lines with shaded bands against training steps (learning curves)
//! and grouped bars, as PNG or SVG by the file's extension, drawn into a
//! temporary sibling and renamed into place. `feint plot` and the report
//! share them.

use anyhow::{Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (900, 540);

/// One line: (x, y, band low, band high) points.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// Renders with the backend `out`'s extension names, then renames into place.
fn render(out: &Path, paint: impl Fn(&Path, bool) -> Result<()>) -> Result<()> {
    let ext = out.extension().and_then(|e| e.to_str());
    let svg = ext == Some("svg");
    if !svg && ext != Some("png") {
        bail!("{}: a figure is a .png or .svg file", out.display());
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = out.with_extension(if svg { "partial.svg" } else { "partial.png" });
    paint(&tmp, svg)?;
    std::fs::rename(&tmp, out)?;
    Ok(())
}

fn err<E: std::error::Error + Send + Sync + 'static>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow::anyhow!("drawing failed: {e}")
}

/// Lines with bands; x in steps (drawn in millions), y in [0, 1].
pub fn lines(out: &Path, title: &str, y_desc: &str, series: &[Series]) -> Result<()> {
    let max_x = series.iter().flat_map(|s| s.points.iter().map(|p| p.0)).fold(1.0, f64::max);
    render(out, |tmp, svg| {
        if svg {
            lines_on(SVGBackend::new(tmp, SIZE).into_drawing_area(), title, y_desc, series, max_x)
        } else {
            lines_on(BitMapBackend::new(tmp, SIZE).into_drawing_area(), title, y_desc, series, max_x)
        }
    })
}

fn lines_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    series: &[Series],
    max_x: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..max_x / 1e6, 0.0..1.0)
        .map_err(err)?;
    chart.configure_mesh().x_desc("training steps (millions)").y_desc(y_desc).draw().map_err(err)?;
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let band: Vec<(f64, f64)> =
            s.points.iter().map(|p| (p.0 / 1e6, p.3)).chain(s.points.iter().rev().map(|p| (p.0 / 1e6, p.2))).collect();
        chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2)))).map_err(err)?;
        chart
            .draw_series(LineSeries::new(s.points.iter().map(|p| (p.0 / 1e6, p.1)), color.stroke_width(2)))
            .map_err(err)?
            .label(s.name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Grouped bars in [0, 1]: one group per `groups` entry, one bar per `bars`
/// entry (name, a value per group; NaN draws nothing).
pub fn bars(out: &Path, title: &str, y_desc: &str, groups: &[String], bars: &[(String, Vec<f64>)]) -> Result<()> {
    render(out, |tmp, svg| {
        if svg {
            bars_on(SVGBackend::new(tmp, SIZE).into_drawing_area(), title, y_desc, groups, bars)
        } else {
            bars_on(BitMapBackend::new(tmp, SIZE).into_drawing_area(), title, y_desc, groups, bars)
        }
    })
}

fn bars_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    groups: &[String],
    bars: &[(String, Vec<f64>)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let n = groups.len() as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(-0.5..n - 0.5, 0.0..1.0)
        .map_err(err)?;
    let names = groups.to_vec();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(groups.len().max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(y_desc)
        .draw()
        .map_err(err)?;
    let width = 0.8 / bars.len().max(1) as f64;
    for (b, (name, values)) in bars.iter().enumerate() {
        let color = Palette99::pick(b).to_rgba();
        let rects = values.iter().enumerate().filter(|(_, v)| v.is_finite()).map(|(g, &v)| {
            let x0 = g as f64 - 0.4 + b as f64 * width;
            Rectangle::new([(x0, 0.0), (x0 + width * 0.95, v)], color.filled())
        });
        chart
            .draw_series(rects)
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled()));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
