//! PNG plots with `plotters` (bitmap backend, embedded DejaVu font registered once). Each
//! is drawn into a temporary file beside its destination and renamed over it when done.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// Registers the embedded font as "sans-serif" (once per process).
pub fn init_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow!("{}: cannot draw the plot: {e}", path.display())
}

type Chart<'a> = ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws the legend of every labelled series and writes the PNG.
fn legend_and_save<'a>(path: &Path, root: &DrawingArea<BitMapBackend<'a>, Shift>, chart: &mut Chart<'a>) -> Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(err(path))?;
    root.present().map_err(err(path))?;
    Ok(())
}

/// What a map shows, in local metres.
pub struct Map<'a> {
    /// Title.
    pub title: String,
    /// Each platform's path.
    pub paths: &'a [Vec<(f64, f64)>],
    /// Bearing rays: start (east, north) and world azimuth, radians.
    pub rays: &'a [(f64, f64, f64)],
    /// Particle cloud.
    pub cloud: &'a [(f64, f64)],
    /// Estimate.
    pub estimate: (f64, f64),
    /// 95 % ellipse polygon.
    pub ellipse: &'a [(f64, f64)],
    /// Truth.
    pub truth: Option<(f64, f64)>,
}

/// Draws a map to a PNG.
pub fn draw_map(dest: &Path, m: &Map) -> Result<()> {
    crate::outfile::replace_with(dest, |path| draw_map_to(path, m))
}

fn draw_map_to(path: &Path, m: &Map) -> Result<()> {
    init_font();
    let root = BitMapBackend::new(path, (900, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(err(path))?;
    let mut xs: Vec<f64> =
        m.paths.iter().flatten().map(|p| p.0).chain([m.estimate.0]).chain(m.ellipse.iter().map(|p| p.0)).collect();
    let mut ys: Vec<f64> =
        m.paths.iter().flatten().map(|p| p.1).chain([m.estimate.1]).chain(m.ellipse.iter().map(|p| p.1)).collect();
    if let Some(t) = m.truth {
        xs.push(t.0);
        ys.push(t.1);
    }
    let (x0, x1) =
        (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    let (y0, y1) =
        (ys.iter().copied().fold(f64::INFINITY, f64::min), ys.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    let span = (x1 - x0).max(y1 - y0).max(10.0) * 1.15;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(&m.title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(cx - span / 2.0..cx + span / 2.0, cy - span / 2.0..cy + span / 2.0)
        .map_err(err(path))?;
    chart
        .configure_mesh()
        .x_desc("east, m")
        .y_desc("north, m")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err(path))?;
    let ray_len = span * 0.6;
    for &(e, n, z) in m.rays {
        chart
            .draw_series(LineSeries::new(
                [(e, n), (e + ray_len * z.sin(), n + ray_len * z.cos())],
                RGBColor(255, 170, 60).mix(0.35),
            ))
            .map_err(err(path))?;
    }
    chart
        .draw_series(m.cloud.iter().map(|&(e, n)| Circle::new((e, n), 1, RGBColor(120, 120, 220).mix(0.4).filled())))
        .map_err(err(path))?
        .label("particles")
        .legend(|(x, y)| Circle::new((x, y), 3, RGBColor(120, 120, 220).filled()));
    for (k, p) in m.paths.iter().enumerate() {
        // Width 1: plotters joins wide polylines with mitres, which spike at the acute
        // zigzags GPS noise puts in a slow path.
        let s = chart.draw_series(LineSeries::new(p.iter().copied(), BLACK.stroke_width(1))).map_err(err(path))?;
        if k == 0 {
            s.label("path").legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], BLACK));
        }
    }
    chart
        .draw_series(LineSeries::new(m.ellipse.iter().copied(), RED.stroke_width(2)))
        .map_err(err(path))?
        .label("95 % ellipse")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], RED));
    chart
        .draw_series([Cross::new(m.estimate, 8, RED.stroke_width(3))])
        .map_err(err(path))?
        .label("estimate")
        .legend(|(x, y)| Cross::new((x, y), 5, RED));
    if let Some(t) = m.truth {
        chart
            .draw_series([TriangleMarker::new(t, 9, GREEN.filled())])
            .map_err(err(path))?
            .label("truth")
            .legend(|(x, y)| TriangleMarker::new((x, y), 5, GREEN.filled()));
    }
    legend_and_save(path, &root, &mut chart)
}

/// A line plot of several series (x, y) with a legend.
/// How [`draw_lines`] draws its series.
#[derive(Debug, Clone, Copy, Default)]
pub struct Style {
    /// Points instead of lines.
    pub points: bool,
    /// A logarithmic y axis (values at or below 0 are left out).
    pub log_y: bool,
}

pub fn draw_lines(
    dest: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[(&str, Vec<(f64, f64)>)],
    style: Style,
) -> Result<()> {
    crate::outfile::replace_with(dest, |path| draw_lines_to(path, title, xlabel, ylabel, series, style))
}

fn draw_lines_to(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[(&str, Vec<(f64, f64)>)],
    style: Style,
) -> Result<()> {
    let points = style.points;
    // A log axis as log10 of the values on a linear one, labelled with the values.
    let logged: Vec<(&str, Vec<(f64, f64)>)>;
    let series = if style.log_y {
        logged = series
            .iter()
            .map(|(n, pts)| (*n, pts.iter().filter(|p| p.1 > 0.0).map(|&(x, y)| (x, y.log10())).collect()))
            .collect();
        &logged[..]
    } else {
        series
    };
    init_font();
    let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(err(path))?;
    let all = series.iter().flat_map(|s| s.1.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in all {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
        x1 = x0 + 1.0;
    }
    if y0.partial_cmp(&y1) != Some(std::cmp::Ordering::Less) {
        y1 = y0 + 1.0;
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1 + 0.05 * (y1 - y0))
        .map_err(err(path))?;
    let unlog = |v: &f64| {
        let x = 10f64.powf(*v);
        if x >= 10.0 {
            format!("{x:.0}")
        } else if x >= 0.1 {
            format!("{x:.2}")
        } else {
            format!("{x:.1e}")
        }
    };
    let plain = |v: &f64| format!("{v}");
    let ylabels: &dyn Fn(&f64) -> String = if style.log_y { &unlog } else { &plain };
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .y_label_formatter(ylabels)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err(path))?;
    let colors = [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];
    for (k, (name, pts)) in series.iter().enumerate() {
        let c = colors[k % colors.len()];
        if points {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 1, c.filled())))
                .map_err(err(path))?
                .label(*name)
                .legend(move |(x, y)| Circle::new((x, y), 3, c.filled()));
        } else {
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                .map_err(err(path))?
                .label(*name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], c));
        }
    }
    legend_and_save(path, &root, &mut chart)
}

/// A histogram of several series given as (bin start, count) with bins `width` wide,
/// drawn as translucent bars over each other.
pub fn draw_histogram(
    dest: &Path,
    title: &str,
    xlabel: &str,
    width: f64,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<()> {
    crate::outfile::replace_with(dest, |path| draw_histogram_to(path, title, xlabel, width, series))
}

fn draw_histogram_to(
    path: &Path,
    title: &str,
    xlabel: &str,
    width: f64,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<()> {
    init_font();
    let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(err(path))?;
    let all = series.iter().flat_map(|s| s.1.iter());
    let (mut x0, mut x1, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, 1.0f64);
    for &(x, y) in all {
        x0 = x0.min(x);
        x1 = x1.max(x + width);
        y1 = y1.max(y);
    }
    if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
        (x0, x1) = (0.0, 1.0);
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, 0.0..y1 * 1.05)
        .map_err(err(path))?;
    chart.configure_mesh().x_desc(xlabel).y_desc("count").label_style(("sans-serif", 14)).draw().map_err(err(path))?;
    let colors = [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44)];
    for (k, (name, bins)) in series.iter().enumerate() {
        let c = colors[k % colors.len()];
        chart
            .draw_series(bins.iter().map(|&(x, y)| Rectangle::new([(x, 0.0), (x + width, y)], c.mix(0.45).filled())))
            .map_err(err(path))?
            .label(*name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.mix(0.45).filled()));
    }
    legend_and_save(path, &root, &mut chart)
}
