//! SVG figures of a HIL run's bus timing, from the kernel timestamps of its
//! `candump.log` (`hps-report`), in the style of the scenario figures
//! ([`super`]):
//!
//! | file             | what it shows                                                            |
//! |------------------|--------------------------------------------------------------------------|
//! | `bus_rates.svg`  | each message's rate over the run (Hz, frames per [`RATE_BIN_S`] bin), a panel and a line per message |
//! | `sample_age.svg` | histogram of the age of the newest sensor frame at each valve command (µs), the sensor period marked |
//!
//! A figure without data (no frames, no command between two sensor frames)
//! is skipped and a stale file of its name removed.
use super::{
    canvas, colour, note_font, stacked, with_legend, write_figures, xy_chart, FigResult, Line,
    PlotError,
};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// File names [`write_bus_plots`] can produce, in the order it writes them.
pub const BUS_FIGURES: [&str; 2] = ["bus_rates.svg", "sample_age.svg"];

/// Width of the bins the message rates are counted in, s.
pub const RATE_BIN_S: f64 = 0.1;

/// Height of one message's panel in `bus_rates.svg`, px.
const RATE_PANEL_H: u32 = 210;

/// What the bus figures show of a run.
#[derive(Debug, Clone, Copy)]
pub struct BusTiming<'a> {
    /// Each message's name and the times of its frames (s, in order, from
    /// the log's first frame).
    pub messages: &'a [(String, Vec<f64>)],
    /// The age of the newest sensor frame at each valve command, s.
    pub sample_ages_s: &'a [f64],
    /// The sensor period, s (marked on the histogram), when known.
    pub sensor_period_s: Option<f64>,
}

/// Write the bus figures of `timing` into `out_dir` (created if missing)
/// and return the paths written, in the order of [`BUS_FIGURES`]; `name`
/// heads the titles (the scenario's).
pub fn write_bus_plots(
    out_dir: &Path,
    name: &str,
    timing: &BusTiming<'_>,
) -> Result<Vec<PathBuf>, PlotError> {
    write_figures(out_dir, &BUS_FIGURES, |i, path| match i {
        0 => fig_rates(path, name, timing),
        _ => fig_sample_age(path, name, timing),
    })
}

/// `(bin centre, frames per second)` of `times_s` in whole bins of `bin_s`
/// from 0 to `end_s` (a last bin shorter than `bin_s` is left out).
pub fn binned_rate_hz(times_s: &[f64], bin_s: f64, end_s: f64) -> Vec<(f64, f64)> {
    if !(bin_s > 0.0 && end_s.is_finite()) {
        return Vec::new();
    }
    let bins = (end_s / bin_s).floor().max(0.0) as usize;
    let mut counts = vec![0u32; bins];
    for &t in times_s {
        let k = (t / bin_s).floor();
        if k >= 0.0 && (k as usize) < bins {
            counts[k as usize] += 1;
        }
    }
    counts
        .iter()
        .enumerate()
        .map(|(k, &n)| ((k as f64 + 0.5) * bin_s, f64::from(n) / bin_s))
        .collect()
}

fn fig_rates(path: &Path, name: &str, timing: &BusTiming<'_>) -> FigResult {
    let end_s = timing
        .messages
        .iter()
        .filter_map(|(_, t)| t.last().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    let panels: Vec<(String, &str, Vec<Line>)> = timing
        .messages
        .iter()
        .enumerate()
        .map(|(i, (msg, times))| {
            let pts = binned_rate_hz(times, RATE_BIN_S, end_s);
            let mean = match (times.first(), times.last()) {
                (Some(a), Some(b)) if times.len() > 1 && b > a => {
                    format!("{:.1} Hz", (times.len() - 1) as f64 / (b - a))
                }
                _ => "a single frame".to_string(),
            };
            (
                format!("{msg}: {} frames, {mean} over its span", times.len()),
                "rate (Hz)",
                vec![Line::from_points(msg, colour(i), pts.into_iter())],
            )
        })
        .collect();
    let legend: Vec<(&str, RGBColor)> = timing
        .messages
        .iter()
        .enumerate()
        .map(|(i, (m, _))| (m.as_str(), colour(i)))
        .collect();
    let title = format!(
        "{name}: rate of each message on the bus ({:.0} ms bins)",
        RATE_BIN_S * 1e3
    );
    stacked(path, &title, &legend, &panels, RATE_PANEL_H)
}

/// A round bin width at or above `raw`: 1, 2 or 5 times a power of ten.
fn bin_width(raw: f64) -> f64 {
    let raw = raw.max(1e-12);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&w| w >= raw)
        .unwrap_or(10.0 * p)
}

fn fig_sample_age(path: &Path, name: &str, timing: &BusTiming<'_>) -> FigResult {
    let mut ages_us: Vec<f64> = timing
        .sample_ages_s
        .iter()
        .map(|a| a * 1e6)
        .filter(|a| a.is_finite())
        .collect();
    if ages_us.is_empty() {
        return Ok(false);
    }
    ages_us.sort_by(f64::total_cmp);
    let q = |p: f64| super::quantile_of_sorted(&ages_us, p);
    let (p50, p99, max) = (q(0.5), q(0.99), q(1.0));
    let period_us = timing.sensor_period_s.map(|p| p * 1e6);
    let top = max.max(period_us.unwrap_or(0.0) * 1.05);
    // Fine enough for the spread of the ages (40 bins across it), at most
    // 1000 bins over the axis.
    let w = bin_width(((max - q(0.0)) / 40.0).max(top / 1000.0));
    let bins = (top / w).floor() as usize + 1;
    let mut counts = vec![0u64; bins];
    for a in &ages_us {
        counts[((a / w).floor().max(0.0) as usize).min(bins - 1)] += 1;
    }
    let c_max = counts.iter().copied().max().unwrap_or(1) as f64;
    let title = format!("{name}: age of the newest sensor frame at each valve command");
    let (root, area) = canvas(path, 120 + 420, &title)?;
    let older = period_us.map_or(String::new(), |p| {
        let n = ages_us.iter().filter(|&&a| a > p).count();
        format!("; {n} older than the sensor period ({p:.0} µs)")
    });
    let note = format!(
        "{} commands; p50 {p50:.0} µs, p99 {p99:.0} µs, max {max:.0} µs{older}; bins of {w} µs",
        ages_us.len()
    );
    let area = area.titled(&note, note_font())?;
    let bar = colour(0);
    let mark = RGBColor(214, 39, 40);
    let mut legend = vec![("valve commands", bar)];
    if period_us.is_some() {
        legend.push(("one sensor period: older means hpsd slipped a period", mark));
    }
    let area = with_legend(&area, &legend, true)?;
    let mut chart = xy_chart(
        &area,
        0.0..bins as f64 * w,
        0.0..c_max * 1.1,
        "sample age at the command (µs)",
        "valve commands",
    )?;
    chart.draw_series(
        counts
            .iter()
            .enumerate()
            .filter(|(_, &n)| n > 0)
            .map(|(k, &n)| {
                let x0 = k as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w, n as f64)], bar.filled())
            }),
    )?;
    if let Some(p) = period_us {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(p, 0.0), (p, c_max * 1.1)],
            mark.stroke_width(2),
        )))?;
    }
    root.present()?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_counted_in_whole_bins() {
        // 1 kHz for 0.35 s from 0.0505 s (off the bins' edges, as kernel
        // timestamps are): bins 0..3 of 0.1 s, the last short one
        // (0.3..0.35) left out.
        let t: Vec<f64> = (0..350).map(|i| 0.0505 + i as f64 * 1e-3).collect();
        let r = binned_rate_hz(&t, 0.1, 0.35);
        assert_eq!(r.len(), 3);
        assert!((r[0].0 - 0.05).abs() < 1e-12 && (r[0].1 - 500.0).abs() < 1e-9);
        assert!((r[1].1 - 1000.0).abs() < 1e-9 && (r[2].1 - 1000.0).abs() < 1e-9);
        assert!(binned_rate_hz(&t, 0.1, 0.05).is_empty());
        assert!(binned_rate_hz(&t, 0.0, 1.0).is_empty());
    }

    #[test]
    fn bin_widths_are_round() {
        assert_eq!(bin_width(17.5), 20.0);
        assert_eq!(bin_width(10.0), 10.0);
        assert_eq!(bin_width(1.05), 2.0);
        assert_eq!(bin_width(0.3), 0.5);
        assert_eq!(bin_width(48.0), 50.0);
    }

    #[test]
    fn nothing_to_draw_draws_nothing() {
        let dir = std::env::temp_dir().join(format!("hps-busplots-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("sample_age.svg"), "<svg/>").unwrap();
        let timing = BusTiming {
            messages: &[],
            sample_ages_s: &[],
            sensor_period_s: None,
        };
        assert!(write_bus_plots(&dir, "empty", &timing).unwrap().is_empty());
        assert!(!dir.join("sample_age.svg").exists(), "stale figure kept");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
