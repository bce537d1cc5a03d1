//! The bound's figure: Wk-weighted rms body acceleration against dynamic
//! tyre load, the LQR actuator front as a line and the project's cars as
//! labelled points ([`write_bound_plot`]).
use super::{canvas, colour, extent, padded, text_font, xy_chart, BoxError, PlotError, Pt};
use plotters::prelude::*;
use std::path::Path;

/// A labelled point of the bound's figure: (label, DTL, Wk rms m/s²).
pub type LabelledPoint<'a> = (&'a str, f64, f64);

/// Draw `bound.svg`: the fronts (`(label, points (DTL, Wk rms))`, each a line
/// in DTL order) and the labelled `points`.
pub fn write_bound_plot(
    path: &Path,
    title: &str,
    fronts: &[(&str, Vec<Pt>)],
    points: &[LabelledPoint<'_>],
) -> Result<(), PlotError> {
    draw(path, title, fronts, points).map_err(|error| PlotError::Draw {
        path: path.to_path_buf(),
        error,
    })
}

fn draw(
    path: &Path,
    title: &str,
    fronts: &[(&str, Vec<Pt>)],
    points: &[LabelledPoint<'_>],
) -> Result<(), BoxError> {
    let (root, body) = canvas(path, 800, title)?;
    let all: Vec<Pt> = fronts
        .iter()
        .flat_map(|f| f.1.iter().copied())
        .chain(points.iter().map(|p| (p.1, p.2)))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let (x_lo, x_hi) = extent(all.iter(), |p| p.0);
    let (y_lo, y_hi) = extent(all.iter(), |p| p.1);
    let mut chart = xy_chart(
        &body,
        padded(x_lo.min(0.0), x_hi),
        padded(y_lo.min(0.0), y_hi),
        "dynamic tyre load rms / static load",
        "Wk-weighted rms body acceleration (m/s²)",
    )?;
    for (i, (label, pts)) in fronts.iter().enumerate() {
        let c = colour(i);
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    for (i, (label, x, y)) in points.iter().enumerate() {
        let c = colour(fronts.len() + i);
        chart
            .draw_series(std::iter::once(Circle::new((*x, *y), 6, c.filled())))?
            .label(*label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
        chart.draw_series(std::iter::once(Text::new(
            label.to_string(),
            (*x, *y),
            text_font().color(&c),
        )))?;
    }
    chart
        .configure_series_labels()
        .label_font(text_font())
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK.mix(0.3))
        .draw()?;
    root.present()?;
    Ok(())
}
