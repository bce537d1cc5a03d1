//! The bound's figure: Wk-weighted rms body acceleration against dynamic
//! tyre load, the LQR actuator front as a line and the project's cars as
//! labelled points ([`write_bound_plot`]).
use super::{
    canvas, colour, padded, text_font, BoxError, PlotError, Pt, MARGIN, X_LABEL_AREA, Y_LABEL_AREA,
};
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
    draw(path, title, fronts, points).map_err(|source| PlotError::Draw {
        path: path.to_path_buf(),
        source,
    })
}

fn draw(
    path: &Path,
    title: &str,
    fronts: &[(&str, Vec<Pt>)],
    points: &[LabelledPoint<'_>],
) -> Result<(), BoxError> {
    let (root, body) = canvas(path, 800, title)?;
    let all_x = fronts
        .iter()
        .flat_map(|f| f.1.iter().map(|p| p.0))
        .chain(points.iter().map(|p| p.1))
        .filter(|v| v.is_finite());
    let (x_lo, x_hi) = all_x.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let all_y = fronts
        .iter()
        .flat_map(|f| f.1.iter().map(|p| p.1))
        .chain(points.iter().map(|p| p.2))
        .filter(|v| v.is_finite());
    let (y_lo, y_hi) = all_y.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let mut chart = ChartBuilder::on(&body)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(padded(x_lo.min(0.0), x_hi), padded(y_lo.min(0.0), y_hi))?;
    chart
        .configure_mesh()
        .x_desc("dynamic tyre load rms / static load")
        .y_desc("Wk-weighted rms body acceleration (m/s²)")
        .label_style(text_font())
        .axis_desc_style(text_font())
        .bold_line_style(BLACK.mix(0.2))
        .light_line_style(BLACK.mix(0.06))
        .max_light_lines(4)
        .draw()?;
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
