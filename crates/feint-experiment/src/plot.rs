//! Figures: lines with shaded bands against training steps (learning curves)
//! or another x (Figure S4's adversarial share), with dashed reference levels,
//! and grouped bars, as PNG or SVG by the file's extension, drawn into a
//! temporary sibling and renamed into place. `feint plot` and the report
//! share them.

use anyhow::{Context, Result, bail};
use plotters::chart::MeshStyle;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (1080, 560);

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
    let cannot = || format!("cannot draw the figure {}", out.display());
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(cannot)?;
    }
    let tmp = out.with_extension(if svg { "partial.svg" } else { "partial.png" });
    let drawn = paint(&tmp, svg).and_then(|()| Ok(feint_assets::commit_atomic(&tmp, out)?));
    if drawn.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    drawn.with_context(cannot)
}

fn err<E: std::error::Error + Send + Sync + 'static>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow::anyhow!("drawing failed: {e}")
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Mark {
    Line,
    Dashed,
    Box,
    Dot,
}

/// Legend entries in a column of their own, beside the data (never over it).
fn legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &[(String, RGBAColor, Mark)]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for (i, (name, color, mark)) in entries.iter().enumerate() {
        let (x, y) = (8, 60 + i as i32 * 26);
        let style = color.stroke_width(3);
        match mark {
            Mark::Line => area.draw(&PathElement::new(vec![(x, y + 8), (x + 24, y + 8)], style)),
            Mark::Dashed => area.draw(&DashedPathElement::new(vec![(x, y + 8), (x + 24, y + 8)], 5, 3, style)),
            Mark::Box => area.draw(&Rectangle::new([(x + 4, y + 1), (x + 20, y + 15)], color.filled())),
            Mark::Dot => area.draw(&Circle::new((x + 12, y + 8), 5, color.filled())),
        }
        .map_err(err)?;
        area.draw(&Text::new(name.clone(), (x + 32, y), ("sans-serif", 16))).map_err(err)?;
    }
    Ok(())
}

/// The legend column's width for `names`, in pixels.
fn legend_width<'a>(names: impl Iterator<Item = &'a str>) -> u32 {
    let longest = names.map(|n| n.chars().count()).max().unwrap_or(0) as u32;
    (48 + 9 * longest).clamp(120, 420)
}

/// Axis text readable at README size, and a grid that stays behind the data.
const LABELS: (&str, u32) = ("sans-serif", 16);

/// Every chart's axis text and grid (see [`LABELS`]).
fn styled<'m, 'a, 'b, X: Ranged, Y: Ranged, DB: DrawingBackend>(
    mesh: &'m mut MeshStyle<'a, 'b, X, Y, DB>,
) -> &'m mut MeshStyle<'a, 'b, X, Y, DB> {
    mesh.label_style(LABELS)
        .axis_desc_style(LABELS)
        .bold_line_style(BLACK.mix(0.12).stroke_width(1))
        .light_line_style(TRANSPARENT)
}

/// The x axis of a line plot.
#[derive(Debug, Clone, Copy)]
pub struct XAxis<'a> {
    pub desc: &'a str,
    /// Values are drawn divided by this (steps in millions: 1e6).
    pub scale: f64,
    /// The axis' end, in drawn units (`None`: the data's largest x).
    pub max: Option<f64>,
}

impl XAxis<'_> {
    /// Training steps, drawn in millions.
    pub const STEPS: XAxis<'static> = XAxis { desc: "training steps (millions)", scale: 1e6, max: None };
}

/// Lines with bands; x in steps (drawn in millions), y in [0, 1].
pub fn lines(out: &Path, title: &str, y_desc: &str, series: &[Series]) -> Result<()> {
    lines_with(out, title, XAxis::STEPS, y_desc, series, &[])
}

/// Lines with bands on `x`, y in [0, 1], and `levels`: dashed horizontal
/// lines (name, y), each in the colour of the series of the same index.
pub fn lines_with(
    out: &Path,
    title: &str,
    x: XAxis,
    y_desc: &str,
    series: &[Series],
    levels: &[(String, f64)],
) -> Result<()> {
    let max_x =
        x.max.unwrap_or_else(|| series.iter().flat_map(|s| s.points.iter().map(|p| p.0)).fold(1.0, f64::max) / x.scale);
    render(out, |tmp, svg| {
        if svg {
            lines_on(SVGBackend::new(tmp, SIZE).into_drawing_area(), title, x, max_x, y_desc, series, levels)
        } else {
            lines_on(BitMapBackend::new(tmp, SIZE).into_drawing_area(), title, x, max_x, y_desc, series, levels)
        }
    })
}

#[allow(clippy::too_many_arguments)]
fn lines_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x: XAxis,
    max_x: f64,
    y_desc: &str,
    series: &[Series],
    levels: &[(String, f64)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let names = series.iter().map(|s| s.name.as_str()).chain(levels.iter().map(|l| l.0.as_str()));
    let (w, _) = root.dim_in_pixel();
    let (plot, side) = root.split_horizontally(w - legend_width(names));
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..max_x, 0.0..1.0)
        .map_err(err)?;
    styled(&mut chart.configure_mesh()).x_desc(x.desc).y_desc(y_desc).draw().map_err(err)?;
    let mut entries = Vec::new();
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let at = |v: f64| v / x.scale;
        let band: Vec<(f64, f64)> =
            s.points.iter().map(|p| (at(p.0), p.3)).chain(s.points.iter().rev().map(|p| (at(p.0), p.2))).collect();
        chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2)))).map_err(err)?;
        chart
            .draw_series(LineSeries::new(s.points.iter().map(|p| (at(p.0), p.1)), color.stroke_width(2)))
            .map_err(err)?;
        entries.push((s.name.clone(), color, Mark::Line));
        // A few points (a sweep rather than a curve) are marked.
        if s.points.len() <= 12 {
            let marks = s.points.iter().map(|p| Circle::new((at(p.0), p.1), 4, color.filled()));
            chart.draw_series(marks).map_err(err)?;
        }
    }
    for (i, (name, y)) in levels.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let style = color.stroke_width(2);
        chart.draw_series(DashedLineSeries::new([(0.0, *y), (max_x, *y)], 8, 6, style)).map_err(err)?;
        entries.push((name.clone(), color, Mark::Dashed));
    }
    legend(&side, &entries)?;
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
    let (w, _) = root.dim_in_pixel();
    let (plot, side) = root.split_horizontally(w - legend_width(bars.iter().map(|b| b.0.as_str())));
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(-0.5..n - 0.5, 0.0..1.0)
        .map_err(err)?;
    let names = groups.to_vec();
    styled(&mut chart.configure_mesh())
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
    let mut entries = Vec::new();
    for (b, (name, values)) in bars.iter().enumerate() {
        let color = Palette99::pick(b).to_rgba();
        let rects = values.iter().enumerate().filter(|(_, v)| v.is_finite()).map(|(g, &v)| {
            let x0 = g as f64 - 0.4 + b as f64 * width;
            Rectangle::new([(x0, 0.0), (x0 + width * 0.95, v)], color.filled())
        });
        chart.draw_series(rects).map_err(err)?;
        entries.push((name.clone(), color, Mark::Box));
    }
    legend(&side, &entries)?;
    root.present().map_err(err)?;
    Ok(())
}

/// One panel of [`bar_panels`]: a title, and a bar with an error bar per label.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    /// (label, value, ± error); a NaN value draws nothing, a NaN error no whisker.
    pub bars: Vec<(String, f64, f64)>,
}

/// The group of a bar label: `OBJECTIVE.sSEED` → (`OBJECTIVE`, `sSEED`);
/// any other label is a group of its own.
fn group_of(label: &str) -> (&str, &str) {
    match label.rsplit_once('.') {
        Some((g, seed)) if seed.len() > 1 && seed.starts_with('s') && seed[1..].parse::<u32>().is_ok() => (g, seed),
        _ => (label, ""),
    }
}

/// Panels side by side, each a bar (with an error bar) per label on one
/// y-axis fitted to the values (any sign). Labels `OBJECTIVE.sSEED` are
/// grouped by objective, seeds side by side within a group, one colour per
/// group in every panel; a legend below names the groups.
pub fn bar_panels(out: &Path, title: &str, y_desc: &str, panels: &[Panel]) -> Result<()> {
    let size = (480 * panels.len().max(1) as u32, 600);
    render(out, |tmp, svg| {
        if svg {
            panels_on(SVGBackend::new(tmp, size).into_drawing_area(), title, y_desc, panels)
        } else {
            panels_on(BitMapBackend::new(tmp, size).into_drawing_area(), title, y_desc, panels)
        }
    })
}

fn panels_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    panels: &[Panel],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
    let mut groups: Vec<&str> = Vec::new();
    for b in panels.iter().flat_map(|p| p.bars.iter()) {
        let g = group_of(&b.0).0;
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let (w, h) = root.dim_in_pixel();
    let per_row = ((w as usize) / 240).max(1);
    let rows = groups.len().div_ceil(per_row);
    let (root, legend) = root.split_vertically(h - (rows as u32 * 22 + 12));
    for (i, name) in groups.iter().enumerate() {
        let (x, y) = (20 + (i % per_row) as i32 * 240, 6 + (i / per_row) as i32 * 22);
        let color = Palette99::pick(i).to_rgba();
        legend.draw(&Rectangle::new([(x, y + 2), (x + 14, y + 16)], color.filled())).map_err(err)?;
        legend.draw(&Text::new(name.to_string(), (x + 20, y + 2), LABELS)).map_err(err)?;
    }
    // One y-range for all panels, so bars compare across them.
    let values = panels.iter().flat_map(|p| p.bars.iter()).filter(|b| b.1.is_finite());
    let (lo, hi) = values.fold((0.0f64, 0.0f64), |(lo, hi), b| {
        let e = if b.2.is_finite() { b.2 } else { 0.0 };
        (lo.min(b.1 - e), hi.max(b.1 + e))
    });
    let pad = 0.05 * (hi - lo).max(1e-9);
    let (lo, hi) = (if lo < 0.0 { lo - pad } else { 0.0 }, if hi > 0.0 { hi + pad } else { 0.0 });
    for (area, panel) in root.split_evenly((1, panels.len().max(1))).into_iter().zip(panels) {
        // Bars in group order, a gap between groups: (x, group, seed, value, error).
        let mut order: Vec<(usize, &(String, f64, f64))> =
            panel.bars.iter().map(|b| (groups.iter().position(|g| *g == group_of(&b.0).0).unwrap_or(0), b)).collect();
        order.sort_by_key(|(g, _)| *g);
        let (mut x, mut last) = (0.0, None);
        let mut placed = Vec::new();
        for (g, b) in order {
            if last.is_some_and(|l| l != g) {
                x += 0.6;
            }
            placed.push((x, g, group_of(&b.0).1, b.1, b.2));
            (x, last) = (x + 1.0, Some(g));
        }
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(24)
            .y_label_area_size(64)
            .build_cartesian_2d(-0.6..x - 0.4, lo..hi)
            .map_err(err)?;
        styled(&mut chart.configure_mesh())
            .disable_x_mesh()
            .x_label_formatter(&|_| String::new())
            .y_desc(y_desc)
            .draw()
            .map_err(err)?;
        for &(x, g, seed, v, e) in placed.iter().filter(|p| p.3.is_finite()) {
            let color = Palette99::pick(g).to_rgba();
            chart
                .draw_series(std::iter::once(Rectangle::new([(x - 0.4, 0.0), (x + 0.4, v)], color.filled())))
                .map_err(err)?;
            if e.is_finite() {
                let whisker = vec![(x, v - e), (x, v + e)];
                chart.draw_series(std::iter::once(PathElement::new(whisker, BLACK.stroke_width(2)))).map_err(err)?;
            }
            if !seed.is_empty() {
                // The seed inside the bar, at its base.
                let dy = if v < 0.0 { 4 } else { -16 };
                let label = EmptyElement::at((x, 0.0)) + Text::new(seed.to_string(), (-8, dy), ("sans-serif", 12));
                chart.draw_series(std::iter::once(label)).map_err(err)?;
            }
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// A scatter plot of named point groups, each in its own colour, with a legend.
pub fn scatter(out: &Path, title: &str, groups: &[(String, Vec<(f64, f64)>)]) -> Result<()> {
    let all = groups.iter().flat_map(|g| g.1.iter());
    let (x0, x1, y0, y1) = all.fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |(a, b, c, d), &(x, y)| {
        (a.min(x), b.max(x), c.min(y), d.max(y))
    });
    let (x0, x1, y0, y1) = if x0 > x1 { (0.0, 1.0, 0.0, 1.0) } else { (x0, x1, y0, y1) };
    let (px, py) = (0.05 * (x1 - x0).max(1e-9), 0.05 * (y1 - y0).max(1e-9));
    let range = (x0 - px..x1 + px, y0 - py..y1 + py);
    render(out, |tmp, svg| {
        if svg {
            scatter_on(SVGBackend::new(tmp, (960, 800)).into_drawing_area(), title, groups, range.clone())
        } else {
            scatter_on(BitMapBackend::new(tmp, (960, 800)).into_drawing_area(), title, groups, range.clone())
        }
    })
}

fn scatter_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    groups: &[(String, Vec<(f64, f64)>)],
    (xr, yr): (std::ops::Range<f64>, std::ops::Range<f64>),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (w, _) = root.dim_in_pixel();
    let (plot, side) = root.split_horizontally(w - legend_width(groups.iter().map(|g| g.0.as_str())));
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 20))
        .margin(16)
        .build_cartesian_2d(xr, yr)
        .map_err(err)?;
    chart.configure_mesh().disable_mesh().disable_axes().draw().map_err(err)?;
    let mut entries = Vec::new();
    for (i, (name, points)) in groups.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 2, color.mix(0.6).filled()))).map_err(err)?;
        entries.push((name.clone(), color, Mark::Dot));
    }
    legend(&side, &entries)?;
    root.present().map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bars_group_by_objective_with_seeds_inside() {
        assert_eq!(group_of("value-diff.s2"), ("value-diff", "s2"));
        assert_eq!(group_of("own-reward.s10"), ("own-reward", "s10"));
        // Anything else is a group of its own.
        for label in ["regular", "zoo.s", "run.sx", "a.b"] {
            assert_eq!(group_of(label), (label, ""));
        }
    }

    #[test]
    fn a_figure_that_cannot_be_drawn_names_its_file() {
        let dir = std::env::temp_dir().join(format!("feint-plot-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // Where the temporary PNG would go there is a folder, so the image cannot be saved.
        std::fs::create_dir_all(dir.join("curves.partial.png")).unwrap();
        let series = [Series { name: "a".into(), points: vec![(0.0, 0.5, 0.4, 0.6), (1e6, 0.7, 0.6, 0.8)] }];
        let err = format!("{:#}", lines(&dir.join("curves.png"), "t", "y", &series).unwrap_err());
        assert!(err.contains(&format!("cannot draw the figure {}", dir.join("curves.png").display())), "{err}");
        assert!(!dir.join("curves.png").exists());
        lines(&dir.join("fine.png"), "t", "y", &series).unwrap();
        assert!(dir.join("fine.png").is_file() && !dir.join("fine.partial.png").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
