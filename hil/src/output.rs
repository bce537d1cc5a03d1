//! Files a run leaves behind: the ground-truth CSV and the ride metrics.
//!
//! CSV columns (SI, one row per sensor period): `t, z_r, z_s, z_u, s, a_s,
//! a_u, F_t, p_B, p_A, p_gB, p_gA, K, c, x_spool, u`. Values a plant does not
//! have (pressures of the passive car) are empty cells.
//!
//! The full car's CSV ([`write_full_csv`], header [`FULL_CSV_HEADER`]): time,
//! the manoeuvre's `a_y`, `a_x` (m/s²), the body's heave (m), roll and pitch
//! (rad), then per corner (FL, FR, RL, RR) the stroke `s` (m), the spool
//! position `x_spool` (empty for the passive car), the tyre load `F_t` (N)
//! and the road height `z_r` (m).
use crate::bench::Record;
use crate::fullsim::FullRecord;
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
        write_row(
            &mut w,
            &[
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
            ],
        )?;
    }
    w.flush()
}

/// One CSV row: the values comma-separated, non-finite ones as empty cells.
fn write_row(w: &mut impl Write, cols: &[f64]) -> std::io::Result<()> {
    for (i, v) in cols.iter().enumerate() {
        if i > 0 {
            w.write_all(b",")?;
        }
        if v.is_finite() {
            write!(w, "{v:.9e}")?;
        }
    }
    w.write_all(b"\n")
}

/// Header of the full car's ground-truth CSV.
pub const FULL_CSV_HEADER: &str = "t,a_y,a_x,heave,roll,pitch,\
s_FL,s_FR,s_RL,s_RR,x_spool_FL,x_spool_FR,x_spool_RL,x_spool_RR,\
F_t_FL,F_t_FR,F_t_RL,F_t_RR,z_r_FL,z_r_FR,z_r_RL,z_r_RR";

/// Write the full car's records as CSV.
pub fn write_full_csv(path: &Path, records: &[FullRecord]) -> std::io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{FULL_CSV_HEADER}")?;
    let mut cols = Vec::with_capacity(22);
    for r in records {
        let t = &r.truth;
        cols.clear();
        cols.extend([
            r.t_s,
            r.a_y_m_s2,
            r.a_x_m_s2,
            t.heave_m,
            t.roll_rad,
            t.pitch_rad,
        ]);
        cols.extend(t.corner.iter().map(|c| c.stroke_m));
        cols.extend(t.corner.iter().map(|c| c.spool_x));
        cols.extend(t.corner.iter().map(|c| c.tyre_force_n));
        cols.extend(t.corner.iter().map(|c| c.z_r_m));
        write_row(&mut w, &cols)?;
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
