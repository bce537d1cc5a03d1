//! SVG figures of a scenario's runs, redrawing the paper's figures.
//!
//! [`write_plots`] takes the ground truth and the ride metrics of every
//! variant of one scenario (conventional passive car, hydropneumatic with the
//! valve neutral, hydropneumatic with the PID, …) and writes into a directory:
//!
//! | file                | what it shows                                                   |
//! |---------------------|-----------------------------------------------------------------|
//! | `displacement.svg`  | body `z_s`, wheel `z_u` and road `z_r` (mm), one panel per run  |
//! | `acceleration.svg`  | body acceleration `a_s` (m/s²), all runs overlaid              |
//! | `gas_pressure.svg`  | accumulator gas pressures `p_gB`, `p_gA` (bar), hydro runs      |
//! | `gas_stiffness.svg` | suspension stiffness `K` (kN/m), hydro runs                     |
//! | `damping.svg`       | damping coefficient `c` (kN·s/m), hydro runs, spikes clipped    |
//! | `stroke_spool.svg`  | stroke `s` (mm) and spool position `x` (−1…1), all runs        |
//! | `comparison.svg`    | ride metrics of every run relative to the passive car (100 %)   |
//!
//! The first six are the ground truth's alone ([`TRACE_FIGURES`]): a run's
//! [`Trace`] (its name and records) is all they need, so
//! [`write_trace_plots`] draws them for a HIL run too, from the plant's
//! `plant.csv` (`hps-report`); the comparison needs two runs' metrics.
//!
//! A run counts as hydropneumatic for the gas figures when it has any finite
//! gas pressure (the passive car records NaN pressures). A figure no run has
//! data for is skipped, and a file of that name left by an earlier call is
//! removed so the directory describes this call only. Non-finite samples are
//! not drawn: a line is broken where its data is missing.
//!
//! Every line is decimated to at most [`MAX_POINTS_PER_LINE`] points by
//! keeping the minimum and the maximum of each bucket ([`decimate`]), which
//! keeps the peaks while a 30 s run at 1 kHz stays a small file.
//!
//! The bound's figure (Wk rms against DTL, the LQR front and the cars) is
//! [`write_bound_plot`]'s.
//!
//! The tuner's figure (Wk ratio against DTL ratio of every candidate, the
//! Pareto front, the chosen one) is [`write_pareto_plot`]'s.
//!
//! The full car's figures (roll against a_y, roll and pitch, the four
//! strokes, the comparison) are [`write_full_plots`]'s.
//!
//! The bus's figures of a HIL run (each message's rate over time, the age
//! of the sample at each valve command) are [`write_bus_plots`]'s.
//!
//! Text is written as SVG `<text>` elements (plotters' SVG backend without a
//! font engine), so the viewer's sans-serif font renders it.
use crate::bench::Record;
use crate::metrics::RideMetrics;
use crate::model::Truth;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;
use std::path::{Path, PathBuf};

mod bound;
mod bus;
mod fullcar;
mod pareto;

pub use bus::{write_bus_plots, BusTiming, BUS_FIGURES};

pub use bound::{write_bound_plot, LabelledPoint};
pub use pareto::write_pareto_plot;

pub use fullcar::{
    write_full_plots, write_full_trace_plots, FullRunPlot, FullTrace, FULL_FIGURES,
    FULL_TRACE_FIGURES,
};

/// Most points drawn per line: two per pixel column of a figure.
pub const MAX_POINTS_PER_LINE: usize = 2400;

/// File names [`write_plots`] can produce, in the order it writes them.
pub const FIGURES: [&str; 7] = [
    "displacement.svg",
    "acceleration.svg",
    "gas_pressure.svg",
    "gas_stiffness.svg",
    "damping.svg",
    "stroke_spool.svg",
    "comparison.svg",
];

/// The figures of [`FIGURES`] drawn from the ground truth alone
/// ([`write_trace_plots`]'s): all but the comparison.
pub const TRACE_FIGURES: &[&str] = FIGURES.split_at(6).0;

/// One run's ground truth as the time figures need it.
#[derive(Debug, Clone, Copy)]
pub struct Trace<'a> {
    /// The run's name, e.g. `"hydro-pid"`, or a HIL run's.
    pub name: &'a str,
    /// Ground truth of the run, in time order.
    pub records: &'a [Record],
}

/// One run of a scenario as the figures need it.
#[derive(Debug, Clone, Copy)]
pub struct RunPlot<'a> {
    /// Variant name, e.g. `"passive"`, `"hydro-neutral"`, `"hydro-pid"`.
    pub name: &'a str,
    /// Ground truth of the run, in time order.
    pub records: &'a [Record],
    /// Ride metrics of the run.
    pub metrics: &'a RideMetrics,
}

impl<'a> RunPlot<'a> {
    /// The run's name and records.
    pub fn trace(&self) -> Trace<'a> {
        Trace {
            name: self.name,
            records: self.records,
        }
    }
}

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output directory could not be created.
    /// Each variant's cause is in its message, not also a `source()`: a chain printer
    /// (anyhow's `{:#}`) would print it twice.
    #[error("cannot create plot directory {}: {error}", path.display())]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// What the file system said.
        error: std::io::Error,
    },
    /// A stale figure from an earlier call could not be removed.
    #[error("cannot remove stale figure {}: {error}", path.display())]
    RemoveStale {
        /// The file.
        path: PathBuf,
        /// What the file system said.
        error: std::io::Error,
    },
    /// Drawing or writing a figure failed.
    #[error("cannot draw {}: {error}", path.display())]
    Draw {
        /// The figure's file.
        path: PathBuf,
        /// What plotters or the file system said.
        error: Box<dyn std::error::Error + Send + Sync>,
    },
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;
/// `Ok(false)`: the figure has no data and was not drawn.
type FigResult = Result<bool, BoxError>;
type Pt = (f64, f64);
type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type XyChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
/// How a compared metric is read, in the unit of its label.
type MetricFn = fn(&RideMetrics) -> f64;

/// Write the scenario's figures into `out_dir` (created if missing) and
/// return the paths written, in the order of [`FIGURES`].
pub fn write_plots(
    out_dir: &Path,
    scenario_name: &str,
    runs: &[RunPlot<'_>],
) -> Result<Vec<PathBuf>, PlotError> {
    let traces: Vec<Trace<'_>> = runs.iter().map(RunPlot::trace).collect();
    write_figures(out_dir, &FIGURES, |i, path| match TRACE_FIGS.get(i) {
        Some(fig) => fig(path, scenario_name, &traces),
        None => fig_comparison(path, scenario_name, runs),
    })
}

/// The figures of [`TRACE_FIGURES`], in its order.
const TRACE_FIGS: [TraceFig; 6] = [
    fig_displacement,
    fig_acceleration,
    fig_gas_pressure,
    fig_gas_stiffness,
    fig_damping,
    fig_stroke_spool,
];
type TraceFig = fn(&Path, &str, &[Trace<'_>]) -> FigResult;

/// Write the figures of [`TRACE_FIGURES`] of `runs` into `out_dir` (created
/// if missing) and return the paths written, in that order. A figure
/// without data is skipped and a stale file of its name removed, as by
/// [`write_plots`]; the comparison's file is left alone.
pub fn write_trace_plots(
    out_dir: &Path,
    scenario_name: &str,
    runs: &[Trace<'_>],
) -> Result<Vec<PathBuf>, PlotError> {
    write_figures(out_dir, TRACE_FIGURES, |i, path| {
        TRACE_FIGS[i](path, scenario_name, runs)
    })
}

/// Draw figure `i` of `files` into its file in `out_dir` (created if
/// missing) with `draw(i, path)`; a figure without data is not written and a
/// stale file of its name is removed. The paths written, in order.
fn write_figures(
    out_dir: &Path,
    files: &[&str],
    mut draw: impl FnMut(usize, &Path) -> FigResult,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(out_dir).map_err(|error| PlotError::CreateDir {
        path: out_dir.to_path_buf(),
        error,
    })?;
    let mut written = Vec::new();
    for (i, file) in files.iter().enumerate() {
        let path = out_dir.join(file);
        let drawn = draw(i, &path).map_err(|error| PlotError::Draw {
            path: path.clone(),
            error,
        })?;
        if drawn {
            written.push(path);
        } else if path.exists() {
            std::fs::remove_file(&path).map_err(|error| PlotError::RemoveStale { path, error })?;
        }
    }
    Ok(written)
}

/// Reduce `points` to at most `max_points` (at least 2) by keeping, in each
/// of `max_points / 2` equal index buckets, the minimum and the maximum of
/// `y` in their time order. The global extremes always survive. Points are
/// expected finite; shorter input is returned unchanged.
pub fn decimate(points: &[Pt], max_points: usize) -> Vec<Pt> {
    let max_points = max_points.max(2);
    if points.len() <= max_points {
        return points.to_vec();
    }
    let buckets = max_points / 2;
    let mut out = Vec::with_capacity(2 * buckets);
    for b in 0..buckets {
        let chunk = &points[b * points.len() / buckets..(b + 1) * points.len() / buckets];
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        out.push(chunk[lo.min(hi)]);
        if lo != hi {
            out.push(chunk[lo.max(hi)]);
        }
    }
    out
}

/// The finite `(t, f(truth))` stretches of a run, each decimated so that the
/// whole line stays within about `max_points`.
fn segments(records: &[Record], f: impl Fn(&Truth) -> f64, max_points: usize) -> Vec<Vec<Pt>> {
    segments_of(records.iter().map(|r| (r.t_s, f(&r.truth))), max_points)
}

/// The finite stretches of `points`, each decimated so that the whole line
/// stays within about `max_points`.
fn segments_of(points: impl Iterator<Item = Pt>, max_points: usize) -> Vec<Vec<Pt>> {
    let mut segs = Vec::new();
    let mut cur = Vec::new();
    for (x, y) in points {
        if x.is_finite() && y.is_finite() {
            cur.push((x, y));
        } else if !cur.is_empty() {
            segs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        segs.push(cur);
    }
    let total: usize = segs.iter().map(Vec::len).sum();
    segs.into_iter()
        .map(|s| {
            let share = (max_points * s.len()).div_ceil(total.max(1));
            decimate(&s, share)
        })
        .collect()
}

fn has_data(run: &Trace<'_>, f: impl Fn(&Truth) -> f64) -> bool {
    run.records.iter().any(|r| f(&r.truth).is_finite())
}

fn is_hydro(run: &Trace<'_>) -> bool {
    has_data(run, |t| t.p_gb_pa) || has_data(run, |t| t.p_ga_pa)
}

/// A run's colour, by its position in the caller's list (the same in every
/// figure).
fn colour(i: usize) -> RGBColor {
    const PALETTE: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    PALETTE[i % PALETTE.len()]
}

/// One line of a time plot.
struct Line {
    label: String,
    colour: RGBColor,
    width: u32,
    segs: Vec<Vec<Pt>>,
}

impl Line {
    fn new(label: &str, colour: RGBColor, records: &[Record], f: impl Fn(&Truth) -> f64) -> Self {
        Line {
            label: label.to_string(),
            colour,
            width: 1,
            segs: segments(records, f, MAX_POINTS_PER_LINE),
        }
    }

    /// A line through `points` (non-finite ones break it).
    fn from_points(label: &str, colour: RGBColor, points: impl Iterator<Item = Pt>) -> Self {
        Line {
            label: label.to_string(),
            colour,
            width: 1,
            segs: segments_of(points, MAX_POINTS_PER_LINE),
        }
    }

    fn wide(self) -> Self {
        Line { width: 2, ..self }
    }

    fn is_empty(&self) -> bool {
        self.segs.is_empty()
    }

    fn points(&self) -> impl Iterator<Item = &Pt> {
        self.segs.iter().flatten()
    }
}

const WIDTH: u32 = 1200;
const PANEL_H: u32 = 330;
const Y_LABEL_AREA: u32 = 85;
const X_LABEL_AREA: u32 = 50;
const MARGIN: u32 = 12;

fn title_font() -> FontDesc<'static> {
    FontDesc::new(FontFamily::SansSerif, 24.0, FontStyle::Bold)
}

fn caption_font() -> FontDesc<'static> {
    FontDesc::new(FontFamily::SansSerif, 18.0, FontStyle::Normal)
}

fn note_font() -> FontDesc<'static> {
    FontDesc::new(FontFamily::SansSerif, 15.0, FontStyle::Italic)
}

fn text_font() -> FontDesc<'static> {
    FontDesc::new(FontFamily::SansSerif, 15.0, FontStyle::Normal)
}

/// `lo..hi` widened by 5 % each side; a flat or empty range gets a width.
fn padded(lo: f64, hi: f64) -> Range<f64> {
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return -1.0..1.0;
    }
    let span = hi - lo;
    let pad = if span > 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        0.05 * span
    } else if hi.abs() > 0.0 {
        0.05 * hi.abs()
    } else {
        1.0
    };
    lo - pad..hi + pad
}

fn extent<'a>(pts: impl Iterator<Item = &'a Pt>, axis: impl Fn(&Pt) -> f64) -> (f64, f64) {
    pts.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(axis(p)), hi.max(axis(p)))
    })
}

fn time_range<'a>(lines: impl Iterator<Item = &'a Line>) -> Range<f64> {
    let (lo, hi) = extent(lines.flat_map(Line::points), |p| p.0);
    if lo.is_finite() && hi > lo {
        lo..hi
    } else if lo.is_finite() {
        lo..lo + 1.0
    } else {
        0.0..1.0
    }
}

fn value_range<'a>(lines: impl Iterator<Item = &'a Line>) -> Range<f64> {
    let (lo, hi) = extent(lines.flat_map(Line::points), |p| p.1);
    padded(lo, hi)
}

/// Legend entries laid out left to right, wrapping: `(x, row)` per entry and
/// the number of rows.
fn legend_layout(area: &Area<'_>, labels: &[&str]) -> Result<(Vec<(i32, i32)>, i32), BoxError> {
    let style = TextStyle::from(text_font());
    let width = area.dim_in_pixel().0 as i32 - MARGIN as i32;
    let x0 = (MARGIN + Y_LABEL_AREA) as i32;
    let (mut x, mut row) = (x0, 0);
    let mut at = Vec::with_capacity(labels.len());
    for label in labels {
        let w = 30 + area.estimate_text_size(label, &style)?.0 as i32 + 28;
        if x > x0 && x + w > width {
            x = x0;
            row += 1;
        }
        at.push((x, row));
        x += w;
    }
    Ok((at, row + 1))
}

const LEGEND_ROW_H: i32 = 24;

fn legend_height(area: &Area<'_>, labels: &[&str]) -> Result<u32, BoxError> {
    let (_, rows) = legend_layout(area, labels)?;
    Ok((rows * LEGEND_ROW_H + 8) as u32)
}

/// Draw a legend strip: a sample of each entry's colour, then its label.
/// `boxes` draws filled squares (bar charts) instead of line samples.
fn draw_legend(area: &Area<'_>, entries: &[(&str, RGBColor)], boxes: bool) -> Result<(), BoxError> {
    let labels: Vec<&str> = entries.iter().map(|e| e.0).collect();
    let (at, _) = legend_layout(area, &labels)?;
    let style = TextStyle::from(text_font()).pos(Pos::new(HPos::Left, VPos::Center));
    for ((label, c), (x, row)) in entries.iter().zip(at) {
        let y = 4 + row * LEGEND_ROW_H + LEGEND_ROW_H / 2;
        if boxes {
            area.draw(&Rectangle::new(
                [(x + 4, y - 8), (x + 20, y + 8)],
                c.filled(),
            ))?;
        } else {
            area.draw(&PathElement::new(
                vec![(x, y), (x + 24, y)],
                c.stroke_width(3),
            ))?;
        }
        area.draw(&Text::new(label.to_string(), (x + 30, y), style.clone()))?;
    }
    Ok(())
}

/// Split off a legend strip at the top of `area` and draw it there; return
/// the rest.
fn with_legend<'a>(
    area: &Area<'a>,
    entries: &[(&str, RGBColor)],
    boxes: bool,
) -> Result<Area<'a>, BoxError> {
    let labels: Vec<&str> = entries.iter().map(|e| e.0).collect();
    let h = legend_height(area, &labels)?;
    let (strip, rest) = area.split_vertically(h);
    draw_legend(&strip, entries, boxes)?;
    Ok(rest)
}

/// A time plot of `lines` on `area` with a grid and the axes described.
fn time_panel(
    area: &Area<'_>,
    t: Range<f64>,
    y: Range<f64>,
    y_desc: &str,
    lines: &[&Line],
) -> Result<(), BoxError> {
    xy_panel(area, t, y, "time t (s)", y_desc, lines)
}

/// A plot of `lines` on `area` with a grid and the axes described.
/// An x-y chart on `area` with the project's mesh style and axis labels.
fn xy_chart<'a, 'b>(
    area: &'a Area<'b>,
    x: Range<f64>,
    y: Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> Result<XyChart<'a, 'b>, BoxError> {
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .margin_top(4)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(text_font())
        .axis_desc_style(text_font())
        .bold_line_style(BLACK.mix(0.2))
        .light_line_style(BLACK.mix(0.06))
        .max_light_lines(4)
        .draw()?;
    Ok(chart)
}

fn xy_panel(
    area: &Area<'_>,
    x: Range<f64>,
    y: Range<f64>,
    x_desc: &str,
    y_desc: &str,
    lines: &[&Line],
) -> Result<(), BoxError> {
    let mut chart = xy_chart(area, x, y, x_desc, y_desc)?;
    for line in lines {
        for seg in &line.segs {
            chart.draw_series(LineSeries::new(
                seg.iter().copied(),
                line.colour.stroke_width(line.width),
            ))?;
        }
    }
    Ok(())
}

/// The figure's canvas, white, with the title on top; returns the canvas and
/// the area under the title.
fn canvas<'a>(path: &'a Path, height: u32, title: &str) -> Result<(Area<'a>, Area<'a>), BoxError> {
    let root = SVGBackend::new(path, (WIDTH, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let body = root.titled(title, title_font())?;
    Ok((root, body))
}

fn fig_displacement(path: &Path, scenario: &str, runs: &[Trace<'_>]) -> FigResult {
    let road = RGBColor(110, 110, 110);
    let body = RGBColor(31, 119, 180);
    let wheel = RGBColor(214, 39, 40);
    let panels: Vec<(&str, [Line; 3])> = runs
        .iter()
        .filter(|r| has_data(r, |t| t.z_s_m))
        .map(|r| {
            (
                r.name,
                [
                    Line::new("road z_r", road, r.records, |t| t.z_r_m * 1e3).wide(),
                    Line::new("wheel z_u", wheel, r.records, |t| t.z_u_m * 1e3),
                    Line::new("body z_s", body, r.records, |t| t.z_s_m * 1e3),
                ],
            )
        })
        .collect();
    if panels.is_empty() {
        return Ok(false);
    }
    let all = || panels.iter().flat_map(|p| p.1.iter());
    let (t, y) = (time_range(all()), value_range(all()));
    let height = 120 + PANEL_H * panels.len() as u32;
    let title = format!("{scenario}: body and wheel displacement over the road");
    let (root, area) = canvas(path, height, &title)?;
    let area = with_legend(
        &area,
        &[
            ("road input z_r", road),
            ("body (sprung) z_s", body),
            ("wheel (unsprung) z_u", wheel),
        ],
        false,
    )?;
    for (panel, (name, lines)) in area.split_evenly((panels.len(), 1)).iter().zip(&panels) {
        let panel = panel.titled(name, caption_font())?;
        let lines: Vec<&Line> = lines.iter().filter(|l| !l.is_empty()).collect();
        time_panel(&panel, t.clone(), y.clone(), "displacement (mm)", &lines)?;
    }
    root.present()?;
    Ok(true)
}

/// Panels of `panel_h` pixels stacked under one legend, sharing the time
/// axis: `(caption, y axis, lines)` each; empty panels are left out, and
/// with none left the figure is not drawn.
fn stacked(
    path: &Path,
    title: &str,
    legend: &[(&str, RGBColor)],
    panels: &[(String, &str, Vec<Line>)],
    panel_h: u32,
) -> FigResult {
    let shown: Vec<&(String, &str, Vec<Line>)> = panels
        .iter()
        .filter(|p| p.2.iter().any(|l| !l.is_empty()))
        .collect();
    if shown.is_empty() {
        return Ok(false);
    }
    let (root, area) = canvas(path, 120 + panel_h * shown.len() as u32, title)?;
    let area = with_legend(&area, legend, false)?;
    let t = time_range(shown.iter().flat_map(|p| p.2.iter()));
    for (panel, (caption, desc, lines)) in area.split_evenly((shown.len(), 1)).iter().zip(shown) {
        let panel = panel.titled(caption, caption_font())?;
        let y = value_range(lines.iter());
        let lines: Vec<&Line> = lines.iter().filter(|l| !l.is_empty()).collect();
        time_panel(&panel, t.clone(), y, desc, &lines)?;
    }
    root.present()?;
    Ok(true)
}

/// One line per run that has data for `f`, coloured by the run's index.
fn run_lines(
    runs: &[Trace<'_>],
    keep: impl Fn(&Trace<'_>) -> bool,
    f: fn(&Truth) -> f64,
) -> Vec<Line> {
    runs.iter()
        .enumerate()
        .filter(|(_, r)| keep(r))
        .map(|(i, r)| Line::new(r.name, colour(i), r.records, f))
        .filter(|l| !l.is_empty())
        .collect()
}

fn legend_of(lines: &[Line]) -> Vec<(&str, RGBColor)> {
    lines.iter().map(|l| (l.label.as_str(), l.colour)).collect()
}

/// A figure of one time panel, one line per run.
fn single_panel(
    path: &Path,
    title: &str,
    note: Option<&str>,
    y_desc: &str,
    lines: &[Line],
    y: Option<Range<f64>>,
) -> FigResult {
    if lines.is_empty() {
        return Ok(false);
    }
    let (root, mut area) = canvas(path, 120 + PANEL_H + 120, title)?;
    if let Some(note) = note {
        area = area.titled(note, note_font())?;
    }
    let area = with_legend(&area, &legend_of(lines), false)?;
    let t = time_range(lines.iter());
    let y = y.unwrap_or_else(|| value_range(lines.iter()));
    time_panel(&area, t, y, y_desc, &lines.iter().collect::<Vec<_>>())?;
    root.present()?;
    Ok(true)
}

fn fig_acceleration(path: &Path, scenario: &str, runs: &[Trace<'_>]) -> FigResult {
    let lines = run_lines(runs, |_| true, |t| t.a_s_m_s2);
    let title = format!("{scenario}: body (sprung mass) acceleration");
    single_panel(
        path,
        &title,
        None,
        "body acceleration a_s (m/s²)",
        &lines,
        None,
    )
}

fn fig_gas_pressure(path: &Path, scenario: &str, runs: &[Trace<'_>]) -> FigResult {
    let b = run_lines(runs, is_hydro, |t| t.p_gb_pa * 1e-5);
    let a = run_lines(runs, is_hydro, |t| t.p_ga_pa * 1e-5);
    if a.is_empty() && b.is_empty() {
        return Ok(false);
    }
    let title = format!("{scenario}: accumulator gas pressures");
    let shown: Vec<(&str, &str, &Vec<Line>)> = [
        (
            "accumulator B (full bore, load side)",
            "gas pressure p_gB (bar)",
            &b,
        ),
        ("accumulator A (rod annulus)", "gas pressure p_gA (bar)", &a),
    ]
    .into_iter()
    .filter(|p| !p.2.is_empty())
    .collect();
    let (root, area) = canvas(path, 120 + PANEL_H * shown.len() as u32, &title)?;
    let area = with_legend(&area, &legend_of(shown[0].2), false)?;
    let t = time_range(a.iter().chain(&b));
    for (panel, (caption, desc, lines)) in area.split_evenly((shown.len(), 1)).iter().zip(&shown) {
        let panel = panel.titled(caption, caption_font())?;
        let y = value_range(lines.iter());
        let lines: Vec<&Line> = lines.iter().collect();
        time_panel(&panel, t.clone(), y, desc, &lines)?;
    }
    root.present()?;
    Ok(true)
}

fn fig_gas_stiffness(path: &Path, scenario: &str, runs: &[Trace<'_>]) -> FigResult {
    let lines = run_lines(runs, is_hydro, |t| t.stiffness_n_m * 1e-3);
    let title = format!("{scenario}: gas stiffness of the hydropneumatic strut");
    single_panel(path, &title, None, "stiffness K (kN/m)", &lines, None)
}

/// The `q`-quantile (0…1) of finite `v`, by nearest rank; NaN when empty.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    quantile_of_sorted(v, q)
}

/// [`quantile`] of `v` already sorted ascending.
fn quantile_of_sorted(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let i = (q * (v.len() - 1) as f64).round() as usize;
    v[i.min(v.len() - 1)]
}

fn fig_damping(path: &Path, scenario: &str, runs: &[Trace<'_>]) -> FigResult {
    let hydro: Vec<&Trace<'_>> = runs.iter().filter(|r| is_hydro(r)).collect();
    let mut all: Vec<f64> = hydro
        .iter()
        .flat_map(|r| r.records.iter().map(|x| x.truth.damping_n_s_m * 1e-3))
        .filter(|v| v.is_finite())
        .collect();
    if all.is_empty() {
        return Ok(false);
    }
    let (lo, hi) = (quantile(&mut all, 0.0), quantile(&mut all, 1.0));
    let (p1, p99) = (quantile(&mut all, 0.01), quantile(&mut all, 0.99));
    let clip = padded(p1, p99);
    let clipped = lo < clip.start || hi > clip.end;
    let (y, note) = if clipped {
        let note = format!(
            "y axis clipped to the 1st–99th percentile, c can spike when a port closes \
             (range of c {lo:.3} … {hi:.3} kN·s/m)"
        );
        (clip, Some(note))
    } else {
        (padded(lo, hi), None)
    };
    let (ylo, yhi) = (y.start, y.end);
    let lines: Vec<Line> = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| is_hydro(r))
        .map(|(i, r)| {
            Line::new(r.name, colour(i), r.records, move |t| {
                (t.damping_n_s_m * 1e-3).clamp(ylo, yhi)
            })
        })
        .filter(|l| !l.is_empty())
        .collect();
    let title = if clipped {
        format!("{scenario}: damping coefficient of the strut (clipped)")
    } else {
        format!("{scenario}: damping coefficient of the strut")
    };
    single_panel(
        path,
        &title,
        note.as_deref(),
        "damping c (kN·s/m)",
        &lines,
        Some(y),
    )
}

fn fig_stroke_spool(path: &Path, scenario: &str, runs: &[Trace<'_>]) -> FigResult {
    let stroke = run_lines(runs, |_| true, |t| t.stroke_m * 1e3);
    let spool = run_lines(runs, |_| true, |t| t.spool_x);
    if stroke.is_empty() && spool.is_empty() {
        return Ok(false);
    }
    let legend: Vec<(&str, RGBColor)> = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| has_data(r, |t| t.stroke_m) || has_data(r, |t| t.spool_x))
        .map(|(i, r)| (r.name, colour(i)))
        .collect();
    let n = usize::from(!stroke.is_empty()) + usize::from(!spool.is_empty());
    let title = format!("{scenario}: strut stroke and valve spool position");
    let (root, area) = canvas(path, 120 + PANEL_H * n as u32, &title)?;
    let area = with_legend(&area, &legend, false)?;
    let t = time_range(stroke.iter().chain(&spool));
    let panels = area.split_evenly((n, 1));
    let mut panels = panels.iter();
    if !stroke.is_empty() {
        let panel = panels.next().ok_or("no stroke panel")?;
        let panel = panel.titled("stroke s = z_s − z_u", caption_font())?;
        let y = value_range(stroke.iter());
        let lines: Vec<&Line> = stroke.iter().collect();
        time_panel(&panel, t.clone(), y, "stroke s (mm)", &lines)?;
    }
    if !spool.is_empty() {
        let panel = panels.next().ok_or("no spool panel")?;
        let panel = panel.titled("spool position x (normalised)", caption_font())?;
        let (lo, hi) = extent(spool.iter().flat_map(Line::points), |p| p.1);
        let y = padded(lo.min(-1.0), hi.max(1.0));
        let lines: Vec<&Line> = spool.iter().collect();
        time_panel(&panel, t, y, "spool x (−1…1)", &lines)?;
    }
    root.present()?;
    Ok(true)
}

/// The metrics of the comparison: label, unit, value.
const COMPARED: [(&str, &str, MetricFn); 6] = [
    ("Wk-weighted rms", "a_w (m/s²)", |m| m.wk_rms_m_s2),
    ("peak body accel.", "a_s (m/s²)", |m| {
        m.peak_body_accel_m_s2
    }),
    ("peak body disp.", "z_s (mm)", |m| m.peak_body_disp_m * 1e3),
    ("rms body disp.", "z_s (mm)", |m| m.rms_body_disp_m * 1e3),
    ("dynamic tyre load", "DTL rms (–)", |m| m.dtl_rms),
    ("peak stroke dev.", "|s − s_ref| (mm)", |m| {
        m.stroke_peak_m * 1e3
    }),
];

/// One metric of a comparison chart: its label, its unit, each run's value,
/// and the magnitude at or below which the reference's value is taken as
/// nothing to compare with (0: only an exact 0).
struct Compared {
    label: &'static str,
    unit: &'static str,
    values: Vec<f64>,
    negligible: f64,
}

/// The comparison's numbers: the reference run's index (the first run named
/// `passive`, else the first run) and, per metric of [`COMPARED`] and run,
/// the value in percent of the reference (None when either is not finite or
/// the reference is 0, or for [`draw_comparison`]'s rows negligible).
#[cfg(test)]
fn normalised(runs: &[RunPlot<'_>]) -> (usize, Vec<Vec<Option<f64>>>) {
    let names: Vec<&str> = runs.iter().map(|r| r.name).collect();
    normalised_rows(&names, &compared(runs))
}

/// [`COMPARED`]'s values of `runs`.
fn compared(runs: &[RunPlot<'_>]) -> Vec<Compared> {
    COMPARED
        .iter()
        .map(|&(label, unit, f)| Compared {
            label,
            unit,
            values: runs.iter().map(|r| f(r.metrics)).collect(),
            negligible: 0.0,
        })
        .collect()
}

/// As [`normalised`], for runs named `names` and metrics `rows`.
fn normalised_rows(names: &[&str], rows: &[Compared]) -> (usize, Vec<Vec<Option<f64>>>) {
    let r = names.iter().position(|n| *n == "passive").unwrap_or(0);
    let table = rows
        .iter()
        .map(|row| {
            let base = row.values[r];
            row.values
                .iter()
                .map(|&v| {
                    (v.is_finite() && base.is_finite() && base.abs() > row.negligible)
                        .then(|| 100.0 * v / base)
                })
                .collect()
        })
        .collect();
    (r, table)
}

/// A value with three significant digits.
fn sig3(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let decimals = (2 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
    format!("{v:.decimals$}")
}

fn fig_comparison(path: &Path, scenario: &str, runs: &[RunPlot<'_>]) -> FigResult {
    let names: Vec<&str> = runs.iter().map(|r| r.name).collect();
    let subject = format!("{scenario}: ride metrics");
    draw_comparison(path, &subject, &names, &compared(runs))
}

/// A bar chart of `rows` for the runs `names`, each metric relative to the
/// reference run of [`normalised_rows`] (= 100 %), each bar labelled with its
/// percentage and its value.
fn draw_comparison(path: &Path, subject: &str, names: &[&str], rows: &[Compared]) -> FigResult {
    if names.is_empty() {
        return Ok(false);
    }
    let (r, table) = normalised_rows(names, rows);
    let reference = names[r];
    let top = table
        .iter()
        .flatten()
        .flatten()
        .fold(100.0_f64, |m, &v| m.max(v));
    let title = format!("{subject} relative to {reference} (= 100 %)");
    let (root, area) = canvas(path, 700, &title)?;
    let legend: Vec<(&str, RGBColor)> = names
        .iter()
        .enumerate()
        .map(|(i, n)| (*n, colour(i)))
        .collect();
    let area = with_legend(&area, &legend, true)?;
    let n = rows.len() as f64;
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA + 10)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(0.0..n, 0.0..top * 1.22)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(format!("relative to {reference} (%)"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(text_font())
        .axis_desc_style(text_font())
        .bold_line_style(BLACK.mix(0.2))
        .light_line_style(BLACK.mix(0.06))
        .max_light_lines(4)
        .draw()?;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, 100.0), (n, 100.0)],
        BLACK.mix(0.5).stroke_width(1),
    )))?;
    let width = 0.8 / names.len() as f64;
    let pct_style = TextStyle::from(FontDesc::new(FontFamily::SansSerif, 13.0, FontStyle::Bold))
        .pos(Pos::new(HPos::Center, VPos::Bottom));
    let val_style = TextStyle::from(FontDesc::new(
        FontFamily::SansSerif,
        11.0,
        FontStyle::Normal,
    ))
    .pos(Pos::new(HPos::Center, VPos::Bottom));
    for (m, (row, metric)) in table.iter().zip(rows).enumerate() {
        for (j, (pct, value)) in row.iter().zip(&metric.values).enumerate() {
            let x0 = m as f64 + 0.1 + j as f64 * width;
            let xc = x0 + width / 2.0;
            let c = colour(j);
            match pct {
                Some(p) => {
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(x0 + 0.06 * width, 0.0), (x0 + 0.94 * width, *p)],
                        c.filled(),
                    )))?;
                    chart.draw_series(std::iter::once(
                        EmptyElement::at((xc, *p))
                            + Text::new(format!("{p:.0} %"), (0, -17), pct_style.clone())
                            + Text::new(sig3(*value), (0, -3), val_style.clone()),
                    ))?;
                }
                None => {
                    chart.draw_series(std::iter::once(
                        EmptyElement::at((xc, 0.0)) + Text::new("n/a", (0, -3), val_style.clone()),
                    ))?;
                }
            }
        }
    }
    let name_style = TextStyle::from(text_font()).pos(Pos::new(HPos::Center, VPos::Top));
    for (m, metric) in rows.iter().enumerate() {
        let (x, y) = chart.backend_coord(&(m as f64 + 0.5, 0.0));
        root.draw(&Text::new(
            metric.label.to_string(),
            (x, y + 8),
            name_style.clone(),
        ))?;
        root.draw(&Text::new(
            metric.unit.to_string(),
            (x, y + 28),
            name_style.clone(),
        ))?;
    }
    root.present()?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ride metrics with every compared value set from `k`.
    fn metrics(k: f64) -> RideMetrics {
        RideMetrics {
            wk_rms_m_s2: 0.5 * k,
            rms_body_accel_m_s2: 0.7 * k,
            peak_body_accel_m_s2: 2.0 * k,
            crest_factor: 3.0,
            vdv_m_s175: 1.0 * k,
            mtvv_m_s2: 0.6 * k,
            peak_body_disp_m: 0.03 * k,
            rms_body_disp_m: 0.01 * k,
            dtl_rms: 0.1 * k,
            liftoff_s: 0.0,
            stroke_peak_m: 0.02 * k,
            stroke_rms_m: 0.01 * k,
            stroke_margin_m: 0.05,
            levelling_error_m: 0.001,
            settling_time_s: None,
        }
    }

    /// A run of sines at 1 kHz over `duration_s`; a passive one has NaN
    /// pressures and spool, a hydropneumatic one a damping spike at 7 s.
    fn records(duration_s: f64, hydro: bool, scale: f64) -> Vec<Record> {
        let n = (duration_s * 1000.0) as usize + 1;
        let nan = f64::NAN;
        (0..n)
            .map(|i| {
                let t = i as f64 * 1e-3;
                let w = 2.0 * std::f64::consts::PI * 1.3 * t;
                let z_r = 0.02 * (0.7 * w).sin();
                let z_s = scale * 0.03 * w.sin();
                let z_u = 0.01 * (9.0 * w).sin() + z_r;
                let hydro_or = |v: f64| if hydro { v } else { nan };
                let spike = if (7.0..7.01).contains(&t) { 400e3 } else { 0.0 };
                Record {
                    t_s: t,
                    truth: Truth {
                        z_r_m: z_r,
                        z_s_m: z_s,
                        z_u_m: z_u,
                        stroke_m: z_s - z_u,
                        a_s_m_s2: -scale * 3.0 * w.sin() + 0.3 * (11.0 * w).cos(),
                        a_u_m_s2: 20.0 * (9.0 * w).sin(),
                        tyre_force_n: 4000.0 + 800.0 * (9.0 * w).sin(),
                        p_b_pa: hydro_or(50e5 + 5e5 * w.sin()),
                        p_a_pa: hydro_or(20e5 - 2e5 * w.sin()),
                        p_gb_pa: hydro_or(49e5 + 4e5 * w.sin()),
                        p_ga_pa: hydro_or(21e5 - 1e5 * w.sin()),
                        stiffness_n_m: if hydro { 30e3 + 5e3 * w.cos() } else { 25e3 },
                        damping_n_s_m: if hydro {
                            2e3 + 500.0 * w.sin() + spike
                        } else {
                            2.2e3
                        },
                        spool_x: hydro_or(0.8 * (0.5 * w).sin()),
                        spool_u: hydro_or(0.9 * (0.5 * w).sin()),
                    },
                }
            })
            .collect()
    }

    fn out_dir(test: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hps-plots-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn read(path: &Path) -> String {
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    fn assert_svg(path: &Path, must_contain: &[&str]) -> String {
        let text = read(path);
        let size = text.len();
        assert!(size > 2048, "{}: only {size} bytes", path.display());
        assert!(size < 1_500_000, "{}: {size} bytes", path.display());
        let head = text.trim_start();
        assert!(
            head.starts_with("<svg") || head.starts_with("<?xml"),
            "{}: starts {:?}",
            path.display(),
            &head[..head.len().min(40)]
        );
        assert!(text.trim_end().ends_with("</svg>"), "{}", path.display());
        for s in must_contain {
            assert!(text.contains(s), "{}: no {s:?}", path.display());
        }
        text
    }

    #[test]
    fn writes_every_figure_for_passive_and_hydro() {
        let dir = out_dir("all");
        let (rp, rh) = (records(30.0, false, 1.0), records(30.0, true, 0.6));
        let (mp, mh) = (metrics(1.0), metrics(0.5));
        let runs = [
            RunPlot {
                name: "passive",
                records: &rp,
                metrics: &mp,
            },
            RunPlot {
                name: "hydro-pid",
                records: &rh,
                metrics: &mh,
            },
        ];
        let written = write_plots(&dir, "bump-test", &runs).expect("plots");
        let expected: Vec<PathBuf> = FIGURES.iter().map(|f| dir.join(f)).collect();
        assert_eq!(written, expected);
        let both = ["bump-test", "passive", "hydro-pid"];
        assert_svg(&dir.join("displacement.svg"), &both);
        assert_svg(&dir.join("acceleration.svg"), &both);
        assert_svg(&dir.join("stroke_spool.svg"), &both);
        for (file, title) in [
            ("gas_pressure.svg", "accumulator gas pressures"),
            ("gas_stiffness.svg", "gas stiffness"),
            ("damping.svg", "damping coefficient"),
        ] {
            let text = assert_svg(&dir.join(file), &["bump-test", title, "hydro-pid"]);
            assert!(!text.contains("passive"), "{file} shows the passive run");
        }
        // The damping spike is clipped off the axis and the figure says so.
        assert_svg(&dir.join("damping.svg"), &["clipped", "99th percentile"]);
        // Hydro metrics are half the passive ones: 50 % bars, passive 100 %.
        let cmp = assert_svg(
            &dir.join("comparison.svg"),
            &[
                "relative to passive",
                "passive",
                "hydro-pid",
                "50 %",
                "100 %",
            ],
        );
        assert!(cmp.contains("dynamic tyre load"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn passive_only_has_no_gas_figures() {
        let dir = out_dir("passive");
        // A stale hydro figure from an earlier call must not survive.
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("gas_pressure.svg"), "<svg/>").unwrap();
        let rp = records(5.0, false, 1.0);
        let mp = metrics(1.0);
        let runs = [RunPlot {
            name: "passive",
            records: &rp,
            metrics: &mp,
        }];
        let written = write_plots(&dir, "passive-only", &runs).expect("plots");
        let names: Vec<String> = written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "displacement.svg",
                "acceleration.svg",
                "stroke_spool.svg",
                "comparison.svg"
            ]
        );
        for f in ["gas_pressure.svg", "gas_stiffness.svg", "damping.svg"] {
            assert!(!dir.join(f).exists(), "{f} written for a passive car");
        }
        for p in &written {
            assert_svg(p, &["passive-only", "passive"]);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn gas_figure_with_one_accumulator_only() {
        let dir = out_dir("one-acc");
        let mut rh = records(2.0, true, 1.0);
        for r in &mut rh {
            r.truth.p_ga_pa = f64::NAN;
        }
        let mh = metrics(1.0);
        let runs = [RunPlot {
            name: "hydro-neutral",
            records: &rh,
            metrics: &mh,
        }];
        write_plots(&dir, "one-acc", &runs).expect("plots");
        let text = assert_svg(
            &dir.join("gas_pressure.svg"),
            &["accumulator B", "hydro-neutral"],
        );
        assert!(!text.contains("accumulator A"), "empty p_gA panel drawn");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn no_runs_no_figures() {
        let dir = out_dir("empty");
        assert!(write_plots(&dir, "none", &[]).unwrap().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn decimation_keeps_extremes_and_order() {
        // A noisy series with one narrow spike up and one down.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut pts: Vec<Pt> = (0..100_000)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                (i as f64 * 1e-3, (i as f64 * 0.01).sin() + 0.1 * noise)
            })
            .collect();
        pts[31_337].1 = 9.0;
        pts[77_777].1 = -7.5;
        let d = decimate(&pts, 4000);
        assert!(d.len() <= 4000 && d.len() > 3000, "{} points", d.len());
        let (lo, hi) = extent(d.iter(), |p| p.1);
        assert_eq!((lo, hi), (-7.5, 9.0));
        assert!(d.contains(&pts[31_337]) && d.contains(&pts[77_777]));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "time order lost");
        // Every bucket's own extremes survive too, not just the global ones
        // (2000 buckets of 50 points: this is bucket 1000).
        let b = &pts[50_000..50_050];
        let (blo, bhi) = extent(b.iter(), |p| p.1);
        let (dlo, dhi) = extent(d.iter().filter(|p| p.0 >= b[0].0 && p.0 <= b[49].0), |p| {
            p.1
        });
        assert_eq!((dlo, dhi), (blo, bhi));
        // Short input is untouched.
        assert_eq!(decimate(&pts[..10], 4000), pts[..10].to_vec());
    }

    #[test]
    fn nan_breaks_the_line() {
        let mut r = records(1.0, true, 1.0);
        for x in &mut r[300..400] {
            x.truth.p_gb_pa = f64::NAN;
        }
        r[700].truth.p_gb_pa = f64::INFINITY;
        let segs = segments(&r, |t| t.p_gb_pa, 4000);
        let lens: Vec<usize> = segs.iter().map(Vec::len).collect();
        assert_eq!(lens, [300, 300, 300]);
        assert!(segs.iter().flatten().all(|p| p.1.is_finite()));
        assert!(segments(&r, |t| t.p_gb_pa * f64::NAN, 4000).is_empty());
        // The budget is shared between the stretches.
        let total: usize = segments(&r, |t| t.p_gb_pa, 100).iter().map(Vec::len).sum();
        assert!(total <= 102, "{total}");
    }

    #[test]
    fn comparison_is_relative_to_the_passive_run() {
        let (m1, m2, m3) = (metrics(2.0), metrics(1.0), metrics(0.0));
        let r: Vec<Record> = Vec::new();
        let runs = [
            RunPlot {
                name: "hydro-pid",
                records: &r,
                metrics: &m2,
            },
            RunPlot {
                name: "passive",
                records: &r,
                metrics: &m1,
            },
        ];
        let (reference, table) = normalised(&runs);
        assert_eq!(reference, 1);
        assert_eq!(table.len(), COMPARED.len());
        for row in &table {
            assert_eq!(row, &[Some(50.0), Some(100.0)]);
        }
        // A zero reference gives no bars rather than infinities.
        let runs = [
            RunPlot {
                name: "passive",
                records: &r,
                metrics: &m3,
            },
            runs[0],
        ];
        let (_, table) = normalised(&runs);
        assert!(table.iter().flatten().all(Option::is_none));
    }

    #[test]
    fn sig3_formats() {
        assert_eq!(sig3(0.41234), "0.412");
        assert_eq!(sig3(12.345), "12.3");
        assert_eq!(sig3(1234.5), "1234");
        assert_eq!(sig3(0.0), "0");
    }

    #[test]
    fn error_names_the_file() {
        // A regular file where the directory should be.
        let dir = out_dir("err");
        std::fs::create_dir_all(&dir).unwrap();
        let blocker = dir.join("blocker");
        std::fs::write(&blocker, "x").unwrap();
        let e = write_plots(&blocker.join("sub"), "x", &[]).unwrap_err();
        assert!(e.to_string().contains("blocker"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
