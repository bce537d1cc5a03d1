//! Files a run leaves behind: the ground-truth CSV and the ride metrics.
//!
//! CSV columns (SI, one row per sensor period): `t, z_r, z_s, z_u, s, a_s,
//! a_u, F_t, p_B, p_A, p_gB, p_gA, K, c, x_spool, u`. Values a plant does not
//! have (pressures of the passive car) are empty cells.
//!
//! The full car's CSV ([`write_full_csv`], header [`FULL_CSV_HEADER`]): time,
//! the manoeuvre's `a_y`, `a_x` (m/s²), the body's heave (m), roll and pitch
//! (rad), then per corner (FL, FR, RL, RR) the stroke `s` (m), the spool
//! position `x_spool` (empty for the passive car), the tyre load `F_t` (N),
//! the road height `z_r` (m) and the wheel's displacement `z_u` (m).
//!
//! [`read_plant_csv`] reads either back ([`PlantTrace`]), by the header's
//! column names, for the figures of a HIL run (`hps-report`). A full-car CSV
//! written before the `z_u` columns reads with `z_u` unknown (NaN). Columns
//! neither CSV has are NaN in the records read.
use crate::bench::Record;
use crate::fullsim::FullRecord;
use crate::metrics::{MetricsConfig, RideMetrics, Series};
use crate::model::fullcar::{FullTruth, CORNERS};
use crate::model::Truth;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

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
F_t_FL,F_t_FR,F_t_RL,F_t_RR,z_r_FL,z_r_FR,z_r_RL,z_r_RR,\
z_u_FL,z_u_FR,z_u_RL,z_u_RR";

/// Write the full car's records as CSV.
pub fn write_full_csv(path: &Path, records: &[FullRecord]) -> std::io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{FULL_CSV_HEADER}")?;
    let mut cols = Vec::with_capacity(26);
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
        cols.extend(t.corner.iter().map(|c| c.z_u_m));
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

/// A plant's ground truth read back from its CSV.
#[derive(Debug, Clone, PartialEq)]
pub enum PlantTrace {
    /// The quarter car's ([`CSV_HEADER`]).
    Quarter(Vec<Record>),
    /// The full car's ([`FULL_CSV_HEADER`]).
    Full(Vec<FullRecord>),
}

impl PlantTrace {
    /// Rows read.
    pub fn len(&self) -> usize {
        match self {
            PlantTrace::Quarter(r) => r.len(),
            PlantTrace::Full(r) => r.len(),
        }
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Why a ground-truth CSV could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be read.
    #[error("cannot read {}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the file system said.
        error: std::io::Error,
    },
    /// The header is neither car's.
    #[error("{}: line 1: not a plant's ground truth (header {found:?}, expected {CSV_HEADER:?} or the full car's {FULL_CSV_HEADER:?})", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// The first line, as found (shortened).
        found: String,
    },
    /// A row is not one of the header's.
    #[error("{}: line {line}: {what}", path.display())]
    Row {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        what: String,
    },
    /// The header and no row.
    #[error("{}: no rows after the header", path.display())]
    NoRows {
        /// The file.
        path: PathBuf,
    },
}

/// Every field unknown.
fn nan_truth() -> Truth {
    let n = f64::NAN;
    Truth {
        z_r_m: n,
        z_s_m: n,
        z_u_m: n,
        stroke_m: n,
        a_s_m_s2: n,
        a_u_m_s2: n,
        tyre_force_n: n,
        p_b_pa: n,
        p_a_pa: n,
        p_gb_pa: n,
        p_ga_pa: n,
        stiffness_n_m: n,
        damping_n_s_m: n,
        spool_x: n,
        spool_u: n,
    }
}

/// Read a plant's ground-truth CSV ([`write_csv`]'s or [`write_full_csv`]'s,
/// told apart by the header). Every row must have the header's number of
/// cells, each empty (NaN) or a number, and a finite time after the row
/// before's; the error names the line.
pub fn read_plant_csv(path: &Path) -> Result<PlantTrace, CsvError> {
    let text = std::fs::read_to_string(path).map_err(|error| CsvError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let mut lines = text.lines().enumerate();
    let header = lines.next().map_or("", |(_, l)| l.trim_end());
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| names.iter().position(|n| *n == name);
    let quarter: Vec<&str> = CSV_HEADER.split(',').collect();
    let full: Vec<&str> = FULL_CSV_HEADER.split(',').collect();
    // The columns a car's CSV must have; the full car's z_u are optional.
    let required = |want: &[&str]| -> Option<Vec<usize>> { want.iter().map(|n| col(n)).collect() };
    let full_required = &full[..full.len() - CORNERS];
    enum Car {
        Quarter(Vec<usize>),
        Full(Vec<usize>, Vec<Option<usize>>),
    }
    let car = if let Some(idx) = required(&quarter) {
        Car::Quarter(idx)
    } else if let Some(idx) = required(full_required) {
        let z_u = full[full.len() - CORNERS..]
            .iter()
            .map(|n| col(n))
            .collect();
        Car::Full(idx, z_u)
    } else {
        return Err(CsvError::Header {
            path: path.to_path_buf(),
            found: header.chars().take(200).collect(),
        });
    };
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut t_prev = f64::NEG_INFINITY;
    for (i, line) in lines {
        let line = line.trim_end();
        if line.is_empty() {
            continue;
        }
        let row_err = |what: String| CsvError::Row {
            path: path.to_path_buf(),
            line: i + 1,
            what,
        };
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != names.len() {
            return Err(row_err(format!(
                "{} cells, the header has {}",
                cells.len(),
                names.len()
            )));
        }
        let values = cells
            .iter()
            .enumerate()
            .map(|(j, c)| {
                let c = c.trim();
                if c.is_empty() {
                    Ok(f64::NAN)
                } else {
                    c.parse::<f64>().map_err(|e| {
                        row_err(format!("column {} ({}): {c:?}: {e}", j + 1, names[j]))
                    })
                }
            })
            .collect::<Result<Vec<f64>, CsvError>>()?;
        let t = values[col("t").unwrap_or(0)];
        if !(t.is_finite() && t > t_prev) {
            return Err(row_err(format!(
                "time {t} is not finite and after the row before's ({t_prev})"
            )));
        }
        t_prev = t;
        rows.push(values);
    }
    if rows.is_empty() {
        return Err(CsvError::NoRows {
            path: path.to_path_buf(),
        });
    }
    Ok(match car {
        Car::Quarter(idx) => PlantTrace::Quarter(
            rows.iter()
                .map(|v| {
                    let c = |k: usize| v[idx[k]];
                    Record {
                        t_s: c(0),
                        truth: Truth {
                            z_r_m: c(1),
                            z_s_m: c(2),
                            z_u_m: c(3),
                            stroke_m: c(4),
                            a_s_m_s2: c(5),
                            a_u_m_s2: c(6),
                            tyre_force_n: c(7),
                            p_b_pa: c(8),
                            p_a_pa: c(9),
                            p_gb_pa: c(10),
                            p_ga_pa: c(11),
                            stiffness_n_m: c(12),
                            damping_n_s_m: c(13),
                            spool_x: c(14),
                            spool_u: c(15),
                        },
                    }
                })
                .collect(),
        ),
        Car::Full(idx, z_u) => PlantTrace::Full(
            rows.iter()
                .map(|v| {
                    let c = |k: usize| v[idx[k]];
                    let n = f64::NAN;
                    let mut truth = FullTruth {
                        corner: [nan_truth(); CORNERS],
                        heave_m: c(3),
                        roll_rad: c(4),
                        pitch_rad: c(5),
                        heave_rate_m_s: n,
                        roll_rate_rad_s: n,
                        pitch_rate_rad_s: n,
                        heave_accel_m_s2: n,
                        roll_accel_rad_s2: n,
                        pitch_accel_rad_s2: n,
                    };
                    for (k, corner) in truth.corner.iter_mut().enumerate() {
                        corner.stroke_m = c(6 + k);
                        corner.spool_x = c(6 + CORNERS + k);
                        corner.tyre_force_n = c(6 + 2 * CORNERS + k);
                        corner.z_r_m = c(6 + 3 * CORNERS + k);
                        corner.z_u_m = z_u[k].map_or(n, |j| v[j]);
                    }
                    FullRecord {
                        t_s: c(0),
                        a_y_m_s2: c(1),
                        a_x_m_s2: c(2),
                        truth,
                    }
                })
                .collect(),
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("hps-output-{}-{name}", std::process::id()))
    }

    fn quarter_records() -> Vec<Record> {
        (0..50)
            .map(|i| {
                let t = i as f64 * 1e-3;
                let mut truth = nan_truth();
                truth.z_s_m = 0.01 * (7.0 * t).sin();
                truth.z_u_m = -0.002 * t;
                truth.stroke_m = truth.z_s_m - truth.z_u_m;
                truth.a_s_m_s2 = 0.3 * t;
                truth.p_gb_pa = 5e6 + i as f64;
                truth.spool_x = 0.25;
                Record { t_s: t, truth }
            })
            .collect()
    }

    /// NaN == NaN for the comparison of records.
    fn same(a: f64, b: f64) -> bool {
        (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-8 * a.abs().max(1e-300)
    }

    #[test]
    fn quarter_csv_reads_back() {
        let p = tmp("q.csv");
        let written = quarter_records();
        write_csv(&p, &written).unwrap();
        let PlantTrace::Quarter(read) = read_plant_csv(&p).unwrap() else {
            panic!("not read as the quarter car")
        };
        assert_eq!(read.len(), written.len());
        for (a, b) in written.iter().zip(&read) {
            assert!(same(a.t_s, b.t_s));
            let (x, y) = (a.truth, b.truth);
            for (u, v) in [
                (x.z_s_m, y.z_s_m),
                (x.z_u_m, y.z_u_m),
                (x.stroke_m, y.stroke_m),
                (x.a_s_m_s2, y.a_s_m_s2),
                (x.p_gb_pa, y.p_gb_pa),
                (x.p_a_pa, y.p_a_pa),
                (x.spool_x, y.spool_x),
                (x.spool_u, y.spool_u),
            ] {
                assert!(same(u, v), "{u} read as {v}");
            }
        }
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn full_csv_reads_back_with_or_without_z_u() {
        let p = tmp("f.csv");
        let written: Vec<FullRecord> = (0..20)
            .map(|i| {
                let mut truth = FullTruth {
                    roll_rad: 1e-3 * i as f64,
                    pitch_rad: -2e-4 * i as f64,
                    heave_m: 1e-4,
                    ..Default::default()
                };
                for (k, c) in truth.corner.iter_mut().enumerate() {
                    c.stroke_m = 0.001 * k as f64 + 1e-5 * i as f64;
                    c.z_u_m = -0.0003 * k as f64;
                    c.spool_x = f64::NAN;
                }
                FullRecord {
                    t_s: i as f64 * 1e-3,
                    a_y_m_s2: 0.5,
                    a_x_m_s2: 0.0,
                    truth,
                }
            })
            .collect();
        write_full_csv(&p, &written).unwrap();
        let PlantTrace::Full(read) = read_plant_csv(&p).unwrap() else {
            panic!("not read as the full car")
        };
        assert_eq!(read.len(), 20);
        let (a, b) = (&written[7], &read[7]);
        assert!(same(a.truth.roll_rad, b.truth.roll_rad));
        assert!(same(a.truth.pitch_rad, b.truth.pitch_rad));
        assert!(same(a.a_y_m_s2, b.a_y_m_s2));
        for k in 0..CORNERS {
            assert!(same(a.truth.corner[k].stroke_m, b.truth.corner[k].stroke_m));
            assert!(same(a.truth.corner[k].z_u_m, b.truth.corner[k].z_u_m));
            assert!(b.truth.corner[k].spool_x.is_nan());
            // Not in the CSV: unknown, not 0.
            assert!(b.truth.corner[k].a_s_m_s2.is_nan());
        }
        // The CSV before the z_u columns: z_u unknown.
        let old: String = std::fs::read_to_string(&p)
            .unwrap()
            .lines()
            .map(|l| l.rsplitn(CORNERS + 1, ',').last().unwrap().to_string() + "\n")
            .collect();
        assert!(old.starts_with("t,a_y,a_x,heave,roll,pitch,s_FL"));
        assert!(old.lines().next().unwrap().ends_with("z_r_RR"));
        std::fs::write(&p, old).unwrap();
        let PlantTrace::Full(read) = read_plant_csv(&p).unwrap() else {
            panic!("old header not read as the full car")
        };
        assert!(same(
            read[7].truth.corner[2].stroke_m,
            a.truth.corner[2].stroke_m
        ));
        assert!(read[7].truth.corner[2].z_u_m.is_nan());
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn garbled_csv_names_the_line() {
        let p = tmp("bad.csv");
        write_csv(&p, &quarter_records()).unwrap();
        let good = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = good.lines().collect();
        let case = |text: String, want: &str| {
            std::fs::write(&p, text).unwrap();
            let e = read_plant_csv(&p).unwrap_err().to_string();
            assert!(e.contains(want), "{e:?} lacks {want:?}");
            assert!(e.contains(&*p.to_string_lossy()), "{e}");
        };
        // A row cut short (a truncated write), a cell that is no number,
        // time going back, no header, only the header, no file.
        let mut cut = lines[..10].join("\n");
        cut.push_str("\n1.0e-2,3.0");
        case(cut, "line 11: 2 cells, the header has 16");
        let bad_cell = lines[..5].join("\n") + "\n" + &lines[5].replacen(',', ",x", 2);
        case(bad_cell, "line 6: column");
        let back = [lines[0], lines[3], lines[2]].join("\n");
        case(back, "line 3: time");
        case(lines[1..].join("\n"), "line 1: not a plant's ground truth");
        case(lines[0].to_string(), "no rows after the header");
        let _ = std::fs::remove_file(&p);
        let e = read_plant_csv(&p).unwrap_err().to_string();
        assert!(e.contains("cannot read"), "{e}");
    }
}
