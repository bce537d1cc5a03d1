//! Files a run leaves behind: the ground-truth CSV and the ride metrics.
//!
//! CSV columns (SI, one row per sensor period): `t, z_r, z_s, z_u, s, a_s,
//! a_u, F_t, p_B, p_A, p_gB, p_gA, K, c, x_spool, u`. Values a plant does not
//! have (pressures of the passive car) are empty cells.
use crate::bench::Record;
use crate::metrics::{MetricsConfig, RideMetrics, Series};
use std::io::{BufWriter, Write};
use std::path::Path;

/// Header of the ground-truth CSV.
pub const CSV_HEADER: &str = "t,z_r,z_s,z_u,s,a_s,a_u,F_t,p_B,p_A,p_gB,p_gA,K,c,x_spool,u";

/// Write the records as CSV.
pub fn write_csv(path: &Path, records: &[Record]) -> std::io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{CSV_HEADER}")?;
    for r in records {
        let t = &r.truth;
        let cols = [
            r.t_s,
            t.z_r_m,
            t.z_s_m,
            t.z_u_m,
            t.stroke_m,
            t.a_s_m_s2,
            t.a_u_m_s2,
            t.tyre_force_n,
            t.p_b_pa,
            t.p_a_pa,
            t.p_gb_pa,
            t.p_ga_pa,
            t.stiffness_n_m,
            t.damping_n_s_m,
            t.spool_x,
            t.spool_u,
        ];
        for (i, v) in cols.iter().enumerate() {
            if i > 0 {
                w.write_all(b",")?;
            }
            if v.is_finite() {
                write!(w, "{v:.9e}")?;
            }
        }
        w.write_all(b"\n")?;
    }
    w.flush()
}

/// What the metrics need to know about the car and the scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricsContext {
    /// Stroke setpoint, m.
    pub s_ref_m: f64,
    /// End stops, m.
    pub s_min_m: f64,
    /// End stops, m.
    pub s_max_m: f64,
    /// Payload step time, if any (settling is measured from it), s.
    pub settle_from_s: Option<f64>,
}

/// Ride metrics of a recorded run. The static tyre force is the one at t = 0
/// (every run starts at static equilibrium).
pub fn ride_metrics(records: &[Record], dt_s: f64, ctx: &MetricsContext) -> RideMetrics {
    let col = |f: fn(&Record) -> f64| records.iter().map(f).collect::<Vec<f64>>();
    let a_s = col(|r| r.truth.a_s_m_s2);
    let z_s = col(|r| r.truth.z_s_m);
    let stroke = col(|r| r.truth.stroke_m);
    let tyre = col(|r| r.truth.tyre_force_n);
    let series = Series {
        dt_s,
        a_s_m_s2: &a_s,
        z_s_m: &z_s,
        stroke_m: &stroke,
        tyre_force_n: &tyre,
    };
    let cfg = MetricsConfig {
        static_tyre_force_n: tyre.first().copied().unwrap_or(0.0),
        s_ref_m: ctx.s_ref_m,
        s_min_m: ctx.s_min_m,
        s_max_m: ctx.s_max_m,
        settle_from_s: ctx.settle_from_s,
        settle_band_m: 0.002,
    };
    RideMetrics::compute(&series, &cfg)
}
