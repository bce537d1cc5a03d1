//! Analytic road shapes: the paper's obstacle course and the speed hump.
//!
//! Raw heights only (before the tyre envelope), as plain functions of the
//! distance `x` in metres. Validation of the dimensions happens here so the
//! errors name the key; nothing here samples or allocates.
use super::{check, RoadError, RoadSpec};
use std::f64::consts::{PI, TAU};

/// A validated analytic road.
#[derive(Clone, Copy, Debug)]
pub(super) enum Shape {
    Paper {
        sine_start_m: f64,
        sine_height_m: f64,
        sine_length_m: f64,
        square_start_m: f64,
        square_height_m: f64,
        square_length_m: f64,
        square_ramp_m: f64,
        pothole_start_m: f64,
        pothole_depth_m: f64,
        pothole_length_m: f64,
    },
    Hump {
        start_m: f64,
        height_m: f64,
        length_m: f64,
    },
}

fn positive(kind: &'static str, key: &'static str, v: f64) -> Result<f64, RoadError> {
    check(kind, key, v, v.is_finite() && v > 0.0, "a finite value > 0")?;
    Ok(v)
}

fn non_negative(kind: &'static str, key: &'static str, v: f64) -> Result<f64, RoadError> {
    check(
        kind,
        key,
        v,
        v.is_finite() && v >= 0.0,
        "a finite value ≥ 0",
    )?;
    Ok(v)
}

impl Shape {
    /// Validate a `paper` or `speed-hump` spec; `speed_m_s` places the paper
    /// road's first obstacle at `speed · lead_in_s`.
    pub(super) fn from_spec(spec: &RoadSpec, speed_m_s: f64) -> Result<Shape, RoadError> {
        let kind = spec.kind();
        match *spec {
            RoadSpec::Paper {
                lead_in_s,
                spacing_m,
                sine_height_m,
                sine_length_m,
                square_height_m,
                square_length_m,
                square_ramp_m,
                pothole_depth_m,
                pothole_length_m,
            } => {
                let lead_in_s = non_negative(kind, "lead_in_s", lead_in_s)?;
                let sine_length_m = positive(kind, "sine_length_m", sine_length_m)?;
                let square_length_m = positive(kind, "square_length_m", square_length_m)?;
                let pothole_length_m = positive(kind, "pothole_length_m", pothole_length_m)?;
                let square_ramp_m = non_negative(kind, "square_ramp_m", square_ramp_m)?;
                check(
                    kind,
                    "square_ramp_m",
                    square_ramp_m,
                    2.0 * square_ramp_m <= square_length_m,
                    "at most half of square_length_m",
                )?;
                let longest = sine_length_m.max(square_length_m).max(pothole_length_m);
                check(
                    kind,
                    "spacing_m",
                    spacing_m,
                    spacing_m.is_finite() && spacing_m >= longest,
                    "at least the longest obstacle, so obstacles do not overlap",
                )?;
                let sine_start_m = speed_m_s * lead_in_s;
                Ok(Shape::Paper {
                    sine_start_m,
                    sine_height_m: non_negative(kind, "sine_height_m", sine_height_m)?,
                    sine_length_m,
                    square_start_m: sine_start_m + spacing_m,
                    square_height_m: non_negative(kind, "square_height_m", square_height_m)?,
                    square_length_m,
                    square_ramp_m,
                    pothole_start_m: sine_start_m + 2.0 * spacing_m,
                    pothole_depth_m: non_negative(kind, "pothole_depth_m", pothole_depth_m)?,
                    pothole_length_m,
                })
            }
            RoadSpec::SpeedHump {
                height_m,
                length_m,
                start_m,
            } => Ok(Shape::Hump {
                start_m: non_negative(kind, "start_m", start_m)?,
                height_m: non_negative(kind, "height_m", height_m)?,
                length_m: positive(kind, "length_m", length_m)?,
            }),
            _ => unreachable!("Shape::from_spec is only called for paper and speed-hump"),
        }
    }

    /// Raw road height at distance `x_m`, m.
    pub(super) fn height_m(&self, x_m: f64) -> f64 {
        match *self {
            Shape::Paper {
                sine_start_m,
                sine_height_m,
                sine_length_m,
                square_start_m,
                square_height_m,
                square_length_m,
                square_ramp_m,
                pothole_start_m,
                pothole_depth_m,
                pothole_length_m,
            } => {
                let u = x_m - sine_start_m;
                if (0.0..=sine_length_m).contains(&u) {
                    return 0.5 * sine_height_m * (1.0 - (TAU * u / sine_length_m).cos());
                }
                let u = x_m - square_start_m;
                if (0.0..=square_length_m).contains(&u) {
                    let from_edge = u.min(square_length_m - u);
                    return if square_ramp_m > 0.0 && from_edge < square_ramp_m {
                        square_height_m * from_edge / square_ramp_m
                    } else {
                        square_height_m
                    };
                }
                let u = x_m - pothole_start_m;
                if u > 0.0 && u < pothole_length_m {
                    return -pothole_depth_m;
                }
                0.0
            }
            Shape::Hump {
                start_m,
                height_m,
                length_m,
            } => {
                let u = x_m - start_m;
                if (0.0..=length_m).contains(&u) {
                    height_m * (PI * u / length_m).sin().powi(2)
                } else {
                    0.0
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_obstacles_sit_where_the_lead_in_and_spacing_put_them() {
        let s = Shape::from_spec(&RoadSpec::paper(), 10.0).unwrap();
        // Sine bump from 10 m to 11 m, peak at 10.5 m.
        assert_eq!(s.height_m(9.99), 0.0);
        assert!((s.height_m(10.5) - 0.05).abs() < 1e-12);
        assert!((s.height_m(10.25) - 0.025).abs() < 1e-12);
        // Square bump from 30 m: half-way up its 10 mm ramp, then the top.
        assert!((s.height_m(30.005) - 0.015).abs() < 1e-9);
        assert_eq!(s.height_m(30.25), 0.03);
        assert!((s.height_m(30.495) - 0.015).abs() < 1e-9);
        // Pothole from 50 m to 50.4 m.
        assert_eq!(s.height_m(50.2), -0.05);
        assert_eq!(s.height_m(50.45), 0.0);
    }

    #[test]
    fn overlapping_obstacles_are_rejected_naming_the_key() {
        let mut spec = RoadSpec::paper();
        if let RoadSpec::Paper { spacing_m, .. } = &mut spec {
            *spacing_m = 0.3;
        }
        let e = Shape::from_spec(&spec, 10.0).unwrap_err().to_string();
        assert!(e.contains("spacing_m = 0.3"), "{e}");
    }
}
