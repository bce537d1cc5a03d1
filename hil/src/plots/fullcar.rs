//! SVG figures of a full-car scenario's runs, in the style of the quarter
//! car's ([`super`]):
//!
//! | file                | what it shows                                                         |
//! |---------------------|-----------------------------------------------------------------------|
//! | `roll_gradient.svg` | roll (°) against a_y (g), body to ground and in the suspension, with each run's fitted gradient; only for a quasi-steady ramp |
//! | `roll_pitch.svg`    | the manoeuvre (a_y, a_x in g), roll (°) and pitch (°) over time        |
//! | `strokes.svg`       | the four strokes (mm) over time, one panel per corner                 |
//! | `comparison.svg`    | the vehicle metrics of every run relative to the passive car (100 %)  |
//!
//! A figure no run has data for is skipped (and a stale file of its name
//! removed), as for the quarter car.
//!
//! The first three need a run's ground truth only, and its roll gradients
//! for the first ([`FullTrace`], [`write_full_trace_plots`]): a HIL run's
//! figures (`hps-report`, from the plant's `plant.csv` and
//! `plant-metrics.json`).
use super::{
    canvas, colour, draw_comparison, padded, stacked, with_legend, write_figures, xy_panel,
    Compared, FigResult, Line, PlotError, PANEL_H,
};
use crate::fullsim::{FullRecord, VehicleMetrics};
use crate::model::fullcar::CORNER_NAMES;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// File names [`write_full_plots`] can produce, in the order it writes them.
pub const FULL_FIGURES: [&str; 4] = [
    "roll_gradient.svg",
    "roll_pitch.svg",
    "strokes.svg",
    "comparison.svg",
];

/// The figures of [`FULL_FIGURES`] drawn from the ground truth alone
/// ([`write_full_trace_plots`]'s): all but the comparison.
pub const FULL_TRACE_FIGURES: [&str; 3] = ["roll_gradient.svg", "roll_pitch.svg", "strokes.svg"];

/// One full-car run's ground truth as the time figures need it.
#[derive(Debug, Clone, Copy)]
pub struct FullTrace<'a> {
    /// The run's name.
    pub name: &'a str,
    /// Ground truth of the run, in time order.
    pub records: &'a [FullRecord],
    /// Gravity the accelerations are expressed in, m/s².
    pub g_m_s2: f64,
    /// Front and rear track, m (the axle rolls of the suspension's share).
    pub tracks_m: (f64, f64),
    /// The fitted roll gradients, body to ground and in the suspension, °/g
    /// ([`VehicleMetrics`]'), when the run had a quasi-steady ramp.
    pub roll_gradients_deg_per_g: Option<(f64, f64)>,
}

/// One run of a full-car scenario as the figures need it.
#[derive(Debug, Clone, Copy)]
pub struct FullRunPlot<'a> {
    /// Variant name, e.g. `"passive"`, `"hydro-neutral"`.
    pub name: &'a str,
    /// Ground truth of the run, in time order.
    pub records: &'a [FullRecord],
    /// The run's vehicle metrics.
    pub metrics: &'a VehicleMetrics,
    /// Gravity the accelerations are expressed in, m/s².
    pub g_m_s2: f64,
    /// Front and rear track, m (the axle rolls of the suspension's share).
    pub tracks_m: (f64, f64),
}

impl<'a> FullRunPlot<'a> {
    /// The run's ground truth and roll gradients.
    pub fn trace(&self) -> FullTrace<'a> {
        let m = self.metrics;
        FullTrace {
            name: self.name,
            records: self.records,
            g_m_s2: self.g_m_s2,
            tracks_m: self.tracks_m,
            roll_gradients_deg_per_g: m
                .roll_gradient_deg_per_g
                .zip(m.roll_gradient_suspension_deg_per_g),
        }
    }
}

/// Write the scenario's full-car figures into `out_dir` (created if
/// missing) and return the paths written, in the order of [`FULL_FIGURES`].
pub fn write_full_plots(
    out_dir: &Path,
    scenario_name: &str,
    runs: &[FullRunPlot<'_>],
) -> Result<Vec<PathBuf>, PlotError> {
    let traces: Vec<FullTrace<'_>> = runs.iter().map(FullRunPlot::trace).collect();
    write_figures(out_dir, &FULL_FIGURES, |i, path| match TRACE_FIGS.get(i) {
        Some(fig) => fig(path, scenario_name, &traces),
        None => fig_comparison(path, scenario_name, runs),
    })
}

type TraceFig = fn(&Path, &str, &[FullTrace<'_>]) -> FigResult;
/// The figures of [`FULL_TRACE_FIGURES`], in its order.
const TRACE_FIGS: [TraceFig; 3] = [fig_roll_gradient, fig_roll_pitch, fig_strokes];

/// Write the figures of [`FULL_TRACE_FIGURES`] of `runs` into `out_dir`
/// (created if missing) and return the paths written, in that order; a
/// figure without data is skipped and a stale file of its name removed.
pub fn write_full_trace_plots(
    out_dir: &Path,
    scenario_name: &str,
    runs: &[FullTrace<'_>],
) -> Result<Vec<PathBuf>, PlotError> {
    write_figures(out_dir, &FULL_TRACE_FIGURES, |i, path| {
        TRACE_FIGS[i](path, scenario_name, runs)
    })
}

/// The manoeuvre's colours: greys, apart from every run's.
const A_Y_GREY: RGBColor = RGBColor(40, 40, 40);
const A_X_GREY: RGBColor = RGBColor(150, 150, 150);

/// The colour of the fitted gradient lines.
const FIT_GREY: RGBColor = RGBColor(90, 90, 90);

/// `c` blended half way to white.
fn lighter(c: RGBColor) -> RGBColor {
    let half = |v: u8| v / 2 + 128;
    RGBColor(half(c.0), half(c.1), half(c.2))
}

/// A line of `f(record)` over time.
fn over_time(
    label: &str,
    c: RGBColor,
    run: &FullTrace<'_>,
    f: impl Fn(&FullRecord) -> f64,
) -> Line {
    Line::from_points(label, c, run.records.iter().map(|r| (r.t_s, f(r))))
}

fn run_legend<'a>(runs: &'a [FullTrace<'_>]) -> Vec<(&'a str, RGBColor)> {
    runs.iter()
        .enumerate()
        .map(|(i, r)| (r.name, colour(i)))
        .collect()
}

fn fig_roll_gradient(path: &Path, scenario: &str, runs: &[FullTrace<'_>]) -> FigResult {
    let with: Vec<(usize, &FullTrace<'_>, f64, f64)> = runs
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let (body, susp) = r.roll_gradients_deg_per_g?;
            Some((i, r, body, susp))
        })
        .collect();
    if with.is_empty() {
        return Ok(false);
    }
    let mut lines = Vec::new();
    let mut labels = Vec::new();
    let mut top_g = 0.0f64;
    for &(i, run, body, susp) in &with {
        let c = colour(i);
        let g = run.g_m_s2;
        let (tf, tr) = run.tracks_m;
        top_g = top_g.max(run.records.iter().fold(0.0, |m, r| m.max(r.a_y_m_s2 / g)));
        lines.push(
            Line::from_points(
                "",
                c,
                run.records
                    .iter()
                    .map(|r| (r.a_y_m_s2 / g, r.truth.roll_rad.to_degrees())),
            )
            .wide(),
        );
        lines.push(Line::from_points(
            "",
            lighter(c),
            run.records.iter().map(|r| {
                let k = &r.truth.corner;
                let axle = 0.5 * ((k[0].z_u_m - k[1].z_u_m) / tf + (k[2].z_u_m - k[3].z_u_m) / tr);
                (r.a_y_m_s2 / g, (r.truth.roll_rad - axle).to_degrees())
            }),
        ));
        labels.push((
            format!(
                "{}: body to ground {body:.2} °/g, suspension {susp:.2} °/g",
                run.name
            ),
            c,
        ));
    }
    // The fitted gradients, thin, through the origin.
    for &(_, _, body, susp) in &with {
        for k in [body, susp] {
            lines.push(Line::from_points(
                "",
                FIT_GREY,
                [(0.0, 0.0), (top_g, k * top_g)].into_iter(),
            ));
        }
    }
    let title = format!("{scenario}: roll angle against lateral acceleration (quasi-steady ramp)");
    let (root, area) = canvas(path, 120 + 2 * PANEL_H, &title)?;
    let legend: Vec<(&str, RGBColor)> = labels.iter().map(|(l, c)| (l.as_str(), *c)).collect();
    let area = with_legend(&area, &legend, false)?;
    let area = area.titled(
        "thick: body to ground; thin, lighter: in the suspension (body less the axles); grey: the fitted gradients (0.1–0.5 g)",
        super::note_font(),
    )?;
    let (lo, hi) = super::extent(lines.iter().flat_map(Line::points), |p| p.1);
    xy_panel(
        &area,
        0.0..top_g.max(0.1) * 1.05,
        padded(lo.min(0.0), hi),
        "lateral acceleration a_y (g)",
        "roll angle φ (°), left side up +",
        &lines.iter().collect::<Vec<_>>(),
    )?;
    root.present()?;
    Ok(true)
}

fn fig_roll_pitch(path: &Path, scenario: &str, runs: &[FullTrace<'_>]) -> FigResult {
    let Some(first) = runs.first() else {
        return Ok(false);
    };
    let g = first.g_m_s2;
    let manoeuvre = vec![
        over_time("a_y", A_Y_GREY, first, |r| r.a_y_m_s2 / g).wide(),
        over_time("a_x", A_X_GREY, first, |r| r.a_x_m_s2 / g).wide(),
    ];
    let per_run = |f: fn(&FullRecord) -> f64| -> Vec<Line> {
        runs.iter()
            .enumerate()
            .map(|(i, r)| over_time(r.name, colour(i), r, f))
            .collect()
    };
    // The manoeuvre's panel only if there is one.
    let driven = first
        .records
        .iter()
        .any(|r| r.a_y_m_s2 != 0.0 || r.a_x_m_s2 != 0.0);
    let mut legend = run_legend(runs);
    if driven {
        legend.push(("manoeuvre a_y", A_Y_GREY));
        legend.push(("manoeuvre a_x", A_X_GREY));
    }
    let panels = [
        (
            "manoeuvre: lateral a_y (+ left) and longitudinal a_x (+ forward)".to_string(),
            "acceleration (g)",
            if driven { manoeuvre } else { Vec::new() },
        ),
        (
            "roll φ, body to ground (left side up +)".to_string(),
            "roll (°)",
            per_run(|r| r.truth.roll_rad.to_degrees()),
        ),
        (
            "pitch θ, body to ground (nose down +)".to_string(),
            "pitch (°)",
            per_run(|r| r.truth.pitch_rad.to_degrees()),
        ),
    ];
    let title = format!("{scenario}: roll and pitch of the body");
    stacked(path, &title, &legend, &panels, PANEL_H)
}

fn fig_strokes(path: &Path, scenario: &str, runs: &[FullTrace<'_>]) -> FigResult {
    let panels: Vec<(String, &str, Vec<Line>)> = (0..CORNER_NAMES.len())
        .map(|c| {
            let lines = runs
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    over_time(r.name, colour(i), r, move |x| {
                        x.truth.corner[c].stroke_m * 1e3
                    })
                })
                .collect();
            (
                format!("stroke s_{}", CORNER_NAMES[c]),
                "stroke s (mm)",
                lines,
            )
        })
        .collect();
    let title = format!("{scenario}: strut strokes (extension +)");
    stacked(path, &title, &run_legend(runs), &panels, PANEL_H)
}

fn fig_comparison(path: &Path, scenario: &str, runs: &[FullRunPlot<'_>]) -> FigResult {
    let names: Vec<&str> = runs.iter().map(|r| r.name).collect();
    // The last number: a reference value at or below it is round-off (a
    // symmetric manoeuvre's heave, a flat road's Wk), not a figure to
    // compare against.
    let row = |label, unit, f: &dyn Fn(&VehicleMetrics) -> f64, negligible| Compared {
        label,
        unit,
        values: runs.iter().map(|r| f(r.metrics)).collect(),
        negligible,
    };
    let rows = [
        row("peak roll", "φ (°)", &|m| m.roll_peak_deg, 0.01),
        row("peak roll rate", "(°/s)", &|m| m.roll_rate_peak_deg_s, 0.01),
        row("peak pitch", "θ (°)", &|m| m.pitch_peak_deg, 0.01),
        row("peak heave", "z (mm)", &|m| m.heave_peak_m * 1e3, 0.1),
        row("peak warp", "(mm)", &|m| m.warp_peak_m * 1e3, 0.1),
        row("Wk rms at CG", "a_w (m/s²)", &|m| m.wk_rms_cg_m_s2, 1e-3),
        row(
            "Wk rms at seat",
            "a_w (m/s²)",
            &|m| m.wk_rms_seat_m_s2,
            1e-3,
        ),
        row(
            "worst DTL rms",
            "(–)",
            &|m| m.worst_corner(|c| c.dtl_rms),
            1e-3,
        ),
        row(
            "worst peak stroke",
            "|s| (mm)",
            &|m| m.worst_corner(|c| c.stroke_peak_m) * 1e3,
            0.1,
        ),
    ];
    let subject = format!("{scenario}: vehicle metrics");
    draw_comparison(path, &subject, &names, &rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fullsim::metrics::Context;
    use crate::model::fullcar::FullTruth;

    /// A ramp of a_y to 0.6 g over 6 s with roll growing `k` °/g.
    fn ramp(k: f64) -> Vec<FullRecord> {
        (0..=8000)
            .map(|i| {
                let t = i as f64 * 1e-3;
                let ay = 0.6 * (t / 6.0).min(1.0);
                // Heave at round-off for one run, a millimetre for the other.
                let mut truth = FullTruth {
                    roll_rad: (k * ay).to_radians(),
                    heave_m: if k > 3.0 { 1e-18 } else { 1e-3 },
                    ..Default::default()
                };
                for (c, corner) in truth.corner.iter_mut().enumerate() {
                    corner.stroke_m = 0.01 * ay * if c % 2 == 0 { 1.0 } else { -1.0 };
                    corner.tyre_force_n = 3000.0 + 100.0 * ay;
                    corner.spool_x = f64::NAN;
                }
                FullRecord {
                    t_s: t,
                    a_y_m_s2: ay * 9.81,
                    a_x_m_s2: 0.0,
                    truth,
                }
            })
            .collect()
    }

    #[test]
    fn writes_the_full_car_figures() {
        let dir = std::env::temp_dir().join(format!("hps-fullplots-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let spec: crate::scenario::manoeuvre::ProfileSpec = toml::from_str(
            "segments = [{ shape = \"ramp\", to_g = 0.6, duration_s = 6.0 }, { shape = \"hold\", duration_s = 2.0 }]",
        )
        .unwrap();
        let mut ctx = Context {
            dt_s: 1e-3,
            g_m_s2: 9.81,
            a_m: 1.35,
            b_m: 1.35,
            track_front_m: 1.55,
            track_rear_m: 1.55,
            s_min_m: -0.09,
            s_max_m: 0.09,
            a_y: Some(crate::scenario::manoeuvre::Profile::compile(&spec, "a_y").unwrap()),
            a_x: None,
            payload_at_s: None,
        };
        let (ra, rb) = (ramp(4.0), ramp(2.0));
        let (ma, mb) = (
            VehicleMetrics::compute(&ra, &ctx),
            VehicleMetrics::compute(&rb, &ctx),
        );
        assert!((ma.roll_gradient_deg_per_g.unwrap() - 4.0).abs() < 1e-9);
        let run = |name, records, metrics| FullRunPlot {
            name,
            records,
            metrics,
            g_m_s2: 9.81,
            tracks_m: (1.55, 1.55),
        };
        let runs = [
            run("passive", &ra[..], &ma),
            run("hydro-neutral", &rb[..], &mb),
        ];
        let written = write_full_plots(&dir, "ramp-test", &runs).unwrap();
        assert_eq!(written.len(), 4);
        let text = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(text("roll_gradient.svg").contains("4.00 °/g"));
        assert!(text("roll_gradient.svg").contains("2.00 °/g"));
        assert!(text("strokes.svg").contains("stroke s_RR"));
        assert!(text("roll_pitch.svg").contains("hydro-neutral"));
        let cmp = text("comparison.svg");
        assert!(
            cmp.contains("relative to passive") && cmp.contains("50 %"),
            "comparison"
        );
        // The passive run's round-off heave is nothing to compare with.
        assert!(
            cmp.contains("n/a") && !cmp.contains("00000000"),
            "comparison"
        );
        // Without a quasi-steady ramp there is no gradient figure.
        ctx.a_y = None;
        let (ma, mb) = (
            VehicleMetrics::compute(&ra, &ctx),
            VehicleMetrics::compute(&rb, &ctx),
        );
        let runs = [
            run("passive", &ra[..], &ma),
            run("hydro-neutral", &rb[..], &mb),
        ];
        let written = write_full_plots(&dir, "ramp-test", &runs).unwrap();
        assert_eq!(written.len(), 3);
        assert!(!dir.join("roll_gradient.svg").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
