//! The tuner's figure: every feasible candidate's aggregate Wk ratio
//! against its aggregate DTL ratio (both relative to the passive car), the
//! Pareto front as a line, the chosen candidate, the passive car at (1, 1)
//! and the DTL allowance as a vertical line ([`write_pareto_plot`]).
use super::{canvas, colour, extent, padded, text_font, xy_chart, BoxError, PlotError, Pt};
use plotters::prelude::*;
use std::path::Path;

/// Draw `pareto.svg`: the `feasible` candidates and the `front` (points
/// `(DTL ratio, Wk ratio)`, the front in DTL order), the `chosen` one
/// labelled, the line `DTL ratio = dtl_allowance`.
pub fn write_pareto_plot(
    path: &Path,
    title: &str,
    feasible: &[Pt],
    front: &[Pt],
    chosen: Option<(&str, Pt)>,
    dtl_allowance: f64,
) -> Result<(), PlotError> {
    draw(path, title, feasible, front, chosen, dtl_allowance).map_err(|error| PlotError::Draw {
        path: path.to_path_buf(),
        error,
    })
}

fn draw(
    path: &Path,
    title: &str,
    feasible: &[Pt],
    front: &[Pt],
    chosen: Option<(&str, Pt)>,
    dtl_allowance: f64,
) -> Result<(), BoxError> {
    let (root, body) = canvas(path, 800, title)?;
    let passive: Pt = (1.0, 1.0);
    let all: Vec<Pt> = feasible
        .iter()
        .chain(front)
        .copied()
        .chain([passive, (dtl_allowance, 1.0)])
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let (x_lo, x_hi) = extent(all.iter(), |p| p.0);
    let (y_lo, y_hi) = extent(all.iter(), |p| p.1);
    let (x, y) = (padded(x_lo, x_hi), padded(y_lo, y_hi));
    let mut chart = xy_chart(
        &body,
        x,
        y.clone(),
        "aggregate DTL ratio (dynamic tyre load rms / passive car's)",
        "aggregate Wk ratio (Wk rms / passive car's)",
    )?;
    let grey = RGBColor(150, 150, 150);
    chart
        .draw_series(feasible.iter().map(|&p| Circle::new(p, 4, grey.filled())))?
        .label("feasible candidates")
        .legend(move |(x, y)| Circle::new((x + 10, y), 4, grey.filled()));
    let c = colour(0);
    chart
        .draw_series(LineSeries::new(front.iter().copied(), c.stroke_width(2)))?
        .label("Pareto front")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    chart.draw_series(front.iter().map(|&p| Circle::new(p, 5, c.filled())))?;
    let a = colour(3);
    chart
        .draw_series(LineSeries::new(
            [(dtl_allowance, y.start), (dtl_allowance, y.end)],
            a.stroke_width(1),
        ))?
        .label(format!("DTL allowance {dtl_allowance}"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], a.stroke_width(1)));
    let p = colour(1);
    chart
        .draw_series(std::iter::once(Cross::new(passive, 8, p.stroke_width(3))))?
        .label("passive car (1, 1)")
        .legend(move |(x, y)| Cross::new((x + 10, y), 6, p.stroke_width(3)));
    if let Some((label, pt)) = chosen {
        let g = colour(2);
        chart
            .draw_series(std::iter::once(Circle::new(pt, 8, g.filled())))?
            .label(label.to_string())
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, g.filled()));
        chart.draw_series(std::iter::once(
            EmptyElement::at(pt) + Text::new(label.to_string(), (10, -22), text_font().color(&g)),
        ))?;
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
