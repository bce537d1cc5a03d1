//! Manoeuvres of the full car as data: the vehicle's lateral and
//! longitudinal acceleration over time, `a_y(t)` and `a_x(t)`, in g
//! (the full-car design note: a tyre model is out of scope, the manoeuvre
//! is given as the accelerations it produces).
//!
//! A scenario's `[manoeuvre]` table has an optional profile per axis, each
//! either a list of named shapes after `start_s` or piecewise-linear
//! breakpoints:
//! ```toml
//! [manoeuvre.a_y]          # lateral, + to the left (a left turn)
//! start_s = 0.5            # the first shape starts here (0 g before)
//! segments = [
//!   { shape = "ramp", to_g = 0.6, duration_s = 6.0 },     # linear to 0.6 g
//!   { shape = "hold", duration_s = 2.0 },                 # stay there
//!   { shape = "step", to_g = 0.0, rise_s = 0.15 },        # a fast ramp
//!   { shape = "sine", amplitude_g = 0.5, period_s = 2.5, periods = 1 },
//! ]
//! [manoeuvre.a_x]          # longitudinal, + forward (braking < 0)
//! points = [[0.0, 0.0], [0.5, 0.0], [0.8, -0.8], [2.8, -0.8], [3.1, 0.0]]  # (t_s, g)
//! ```
//! A `sine` adds `amplitude_g·sin(2π(t − t0)/period_s)` to the level it
//! starts from, for whole periods (so it ends where it began). After the last
//! shape or breakpoint the last level is held; before the first, 0 g (shapes)
//! or the first point's level (breakpoints).
//!
//! [`Profile::compile`] validates a profile and turns it into pieces that
//! [`Profile::at_g`] evaluates (pure, no allocation). It also knows which
//! parts the metrics need: the *quasi-steady* parts (ramps of at least
//! [`QUASI_STEADY_MIN_S`], ISO 4138 style, where the roll gradient is fitted)
//! and the end of the last hold (where "steady" values are read).
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use toml::Spanned;

/// Largest |acceleration| a profile may reach, g.
pub const MAX_ACCEL_G: f64 = 1.5;
/// Shortest ramp whose samples count as quasi-steady (roll gradient), s.
pub const QUASI_STEADY_MIN_S: f64 = 1.0;
/// Longest profile, s.
const MAX_TIME_S: f64 = 3600.0;

/// A named shape of a profile, levels in g, times in s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Segment {
    /// Linear from the current level to `to_g` over `duration_s`.
    Ramp {
        /// Level at the end, g.
        to_g: f64,
        /// Length, s (> 0).
        duration_s: f64,
    },
    /// A step to `to_g` with a linear rise over `rise_s` (a short ramp that
    /// does not count as quasi-steady).
    Step {
        /// Level after the step, g.
        to_g: f64,
        /// Rise time, s (> 0).
        rise_s: f64,
    },
    /// The current level held for `duration_s`.
    Hold {
        /// Length, s (> 0).
        duration_s: f64,
    },
    /// Whole sine periods added to the current level.
    Sine {
        /// Amplitude, g (negative: the opposite sense first).
        amplitude_g: f64,
        /// Period, s (> 0).
        period_s: f64,
        /// Number of whole periods (1 ..= 100).
        #[serde(default = "one")]
        periods: u32,
    },
}

fn one() -> u32 {
    1
}

/// One axis's profile as written in the scenario: shapes after `start_s`,
/// or breakpoints `[t_s, g]`. Exactly one of the two.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileSpec {
    /// When the first shape starts, s (≥ 0; shapes only).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub start_s: f64,
    /// Named shapes, one after the other.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub segments: Vec<Spanned<Segment>>,
    /// Breakpoints `[t_s, g]`, `t_s` strictly increasing, linearly interpolated.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<Spanned<[f64; 2]>>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// `[manoeuvre]`: the accelerations a full-car scenario drives the car with.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManoeuvreSpec {
    /// Lateral acceleration, g, + to the left (a left turn rolls the body
    /// to the right: left side up).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a_y: Option<ProfileSpec>,
    /// Longitudinal acceleration, g, + forward (braking < 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a_x: Option<ProfileSpec>,
}

/// What is wrong with a profile: the message and, where known, the byte
/// range in the scenario file of the value at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ProfileError {
    /// Byte range of the offending value in the file, if known.
    pub span: Option<std::ops::Range<usize>>,
    /// What is wrong and what is allowed.
    pub message: String,
}

/// How a piece varies over its time span.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Shape {
    /// Linear from `g0` to `g1`.
    Linear { g0: f64, g1: f64 },
    /// `base + amp·sin(2π(t − t0)/period)`.
    Sine { base: f64, amp: f64, period_s: f64 },
}

/// A compiled piece over `[t0_s, t1_s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    t0_s: f64,
    t1_s: f64,
    shape: Shape,
    /// A ramp long enough to count as quasi-steady.
    quasi_steady: bool,
    /// A constant, non-zero level (a hold).
    hold: bool,
}

/// A validated profile, ready for [`Profile::at_g`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Profile {
    pieces: Vec<Piece>,
    /// Level before the first piece, g.
    before_g: f64,
}

impl Profile {
    /// Validate `spec` (`axis` names it in messages, e.g. `manoeuvre.a_y`)
    /// and compile it.
    pub fn compile(spec: &ProfileSpec, axis: &str) -> Result<Profile, ProfileError> {
        let err = |span: Option<std::ops::Range<usize>>, message: String| ProfileError {
            span,
            message: format!("{axis}: {message}"),
        };
        match (spec.segments.is_empty(), spec.points.is_empty()) {
            (true, true) => return Err(err(None, "give `segments` or `points`".into())),
            (false, false) => {
                return Err(err(
                    None,
                    "give either `segments` or `points`, not both".into(),
                ))
            }
            _ => {}
        }
        let level_ok = |g: f64| g.is_finite() && g.abs() <= MAX_ACCEL_G;
        let time_ok = |t: f64| t.is_finite() && t > 0.0 && t <= MAX_TIME_S;
        let mut pieces = Vec::new();
        if spec.points.is_empty() {
            if !(spec.start_s.is_finite() && (0.0..=MAX_TIME_S).contains(&spec.start_s)) {
                return Err(err(
                    None,
                    format!("start_s = {} is not allowed: 0 to 3600 s", spec.start_s),
                ));
            }
            let (mut t, mut g) = (spec.start_s, 0.0);
            for seg in &spec.segments {
                let span = Some(seg.span());
                let bad_level = |key: &str, v: f64| {
                    err(
                        span.clone(),
                        format!("{key} = {v} is not allowed: |level| at most {MAX_ACCEL_G} g"),
                    )
                };
                let bad_time = |key: &str, v: f64| {
                    err(
                        span.clone(),
                        format!("{key} = {v} is not allowed: greater than 0, at most 3600 s"),
                    )
                };
                let (dur, shape, quasi_steady, hold, end_g) = match *seg.get_ref() {
                    Segment::Ramp { to_g, duration_s }
                    | Segment::Step {
                        to_g,
                        rise_s: duration_s,
                    } => {
                        let (key, ramp) = match seg.get_ref() {
                            Segment::Ramp { .. } => ("duration_s", true),
                            _ => ("rise_s", false),
                        };
                        if !level_ok(to_g) {
                            return Err(bad_level("to_g", to_g));
                        }
                        if !time_ok(duration_s) {
                            return Err(bad_time(key, duration_s));
                        }
                        let qs = ramp && duration_s >= QUASI_STEADY_MIN_S && to_g != g;
                        (
                            duration_s,
                            Shape::Linear { g0: g, g1: to_g },
                            qs,
                            false,
                            to_g,
                        )
                    }
                    Segment::Hold { duration_s } => {
                        if !time_ok(duration_s) {
                            return Err(bad_time("duration_s", duration_s));
                        }
                        (
                            duration_s,
                            Shape::Linear { g0: g, g1: g },
                            false,
                            g != 0.0,
                            g,
                        )
                    }
                    Segment::Sine {
                        amplitude_g,
                        period_s,
                        periods,
                    } => {
                        if !level_ok(amplitude_g) || !level_ok(g.abs() + amplitude_g.abs()) {
                            return Err(bad_level("amplitude_g", amplitude_g));
                        }
                        if !time_ok(period_s) {
                            return Err(bad_time("period_s", period_s));
                        }
                        if !(1..=100).contains(&periods) {
                            return Err(err(
                                span,
                                format!("periods = {periods} is not allowed: 1 to 100"),
                            ));
                        }
                        let shape = Shape::Sine {
                            base: g,
                            amp: amplitude_g,
                            period_s,
                        };
                        (period_s * periods as f64, shape, false, false, g)
                    }
                };
                if t + dur > MAX_TIME_S {
                    return Err(err(span, "the profile lasts beyond 3600 s".into()));
                }
                pieces.push(Piece {
                    t0_s: t,
                    t1_s: t + dur,
                    shape,
                    quasi_steady,
                    hold,
                });
                t += dur;
                g = end_g;
            }
            Ok(Profile {
                pieces,
                before_g: 0.0,
            })
        } else {
            if spec.start_s != 0.0 {
                return Err(err(
                    None,
                    "start_s goes with `segments`; breakpoints carry their own times".into(),
                ));
            }
            if spec.points.len() < 2 {
                return Err(err(
                    Some(spec.points[0].span()),
                    "at least 2 breakpoints are needed".into(),
                ));
            }
            let mut prev: Option<[f64; 2]> = None;
            for p in &spec.points {
                let [t, g] = *p.get_ref();
                let span = Some(p.span());
                if !(t.is_finite() && (0.0..=MAX_TIME_S).contains(&t)) {
                    return Err(err(span, format!("t = {t} is not allowed: 0 to 3600 s")));
                }
                if !level_ok(g) {
                    return Err(err(
                        span,
                        format!("level {g} is not allowed: |level| at most {MAX_ACCEL_G} g"),
                    ));
                }
                if let Some([t0, g0]) = prev {
                    if t <= t0 {
                        return Err(err(
                            span,
                            format!("t = {t} is not after the previous t = {t0}: breakpoint times must be strictly increasing"),
                        ));
                    }
                    pieces.push(Piece {
                        t0_s: t0,
                        t1_s: t,
                        shape: Shape::Linear { g0, g1: g },
                        quasi_steady: g != g0 && t - t0 >= QUASI_STEADY_MIN_S,
                        hold: g == g0 && g != 0.0,
                    });
                }
                prev = Some([t, g]);
            }
            Ok(Profile {
                before_g: spec.points[0].get_ref()[1],
                pieces,
            })
        }
    }

    /// The level at `t_s`, g.
    pub fn at_g(&self, t_s: f64) -> f64 {
        let Some(first) = self.pieces.first() else {
            return 0.0;
        };
        if t_s.is_nan() || t_s < first.t0_s {
            return self.before_g;
        }
        for p in &self.pieces {
            if t_s < p.t1_s {
                let u = t_s - p.t0_s;
                return match p.shape {
                    Shape::Linear { g0, g1 } => g0 + (g1 - g0) * u / (p.t1_s - p.t0_s),
                    Shape::Sine {
                        base,
                        amp,
                        period_s,
                    } => base + amp * (TAU * u / period_s).sin(),
                };
            }
        }
        self.end_level_g()
    }

    fn end_level_g(&self) -> f64 {
        match self.pieces.last().map(|p| p.shape) {
            Some(Shape::Linear { g1, .. }) => g1,
            Some(Shape::Sine { base, .. }) => base,
            None => self.before_g,
        }
    }

    /// When the profile leaves its level before the first piece, s (0 for
    /// an empty one).
    pub fn start_s(&self) -> f64 {
        self.pieces.first().map_or(0.0, |p| p.t0_s)
    }

    /// When the profile reaches its final level, s (0 for an empty one).
    pub fn end_s(&self) -> f64 {
        self.pieces.last().map_or(0.0, |p| p.t1_s)
    }

    /// The end of the last hold (a constant, non-zero level), s: where a
    /// "steady" value is read.
    pub fn hold_end_s(&self) -> Option<f64> {
        self.pieces.iter().rev().find(|p| p.hold).map(|p| p.t1_s)
    }

    /// Whether `t_s` lies on a quasi-steady ramp (at least
    /// [`QUASI_STEADY_MIN_S`] long).
    pub fn quasi_steady_at(&self, t_s: f64) -> bool {
        self.pieces
            .iter()
            .any(|p| p.quasi_steady && t_s >= p.t0_s && t_s <= p.t1_s)
    }

    /// Whether the profile has any quasi-steady ramp.
    pub fn has_quasi_steady(&self) -> bool {
        self.pieces.iter().any(|p| p.quasi_steady)
    }
}

/// The compiled manoeuvre: a profile per axis (an absent axis is 0 g).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Manoeuvre {
    /// Lateral acceleration, g, + left.
    pub a_y: Option<Profile>,
    /// Longitudinal acceleration, g, + forward.
    pub a_x: Option<Profile>,
}

impl Manoeuvre {
    /// Validate and compile `spec`.
    pub fn compile(spec: &ManoeuvreSpec) -> Result<Manoeuvre, ProfileError> {
        let axis = |p: &Option<ProfileSpec>, name: &str| {
            p.as_ref().map(|p| Profile::compile(p, name)).transpose()
        };
        Ok(Manoeuvre {
            a_y: axis(&spec.a_y, "manoeuvre.a_y")?,
            a_x: axis(&spec.a_x, "manoeuvre.a_x")?,
        })
    }

    /// Lateral acceleration at `t_s`, g.
    pub fn a_y_g(&self, t_s: f64) -> f64 {
        self.a_y.as_ref().map_or(0.0, |p| p.at_g(t_s))
    }

    /// Longitudinal acceleration at `t_s`, g.
    pub fn a_x_g(&self, t_s: f64) -> f64 {
        self.a_x.as_ref().map_or(0.0, |p| p.at_g(t_s))
    }

    /// The earliest start of either profile, s (0 without a profile).
    pub fn start_s(&self) -> f64 {
        [&self.a_y, &self.a_x]
            .into_iter()
            .flatten()
            .map(Profile::start_s)
            .reduce(f64::min)
            .unwrap_or(0.0)
    }

    /// The latest end of either profile, s (0 without a profile).
    pub fn end_s(&self) -> f64 {
        [&self.a_y, &self.a_x]
            .into_iter()
            .flatten()
            .map(Profile::end_s)
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(toml_text: &str) -> ProfileSpec {
        toml::from_str(toml_text).unwrap()
    }

    #[test]
    fn shapes_follow_one_another_from_start_s() {
        let p = Profile::compile(
            &spec(
                "start_s = 1.0\nsegments = [{ shape = \"ramp\", to_g = 0.6, duration_s = 6.0 }, \
                 { shape = \"hold\", duration_s = 2.0 }, { shape = \"step\", to_g = 0.0, rise_s = 0.5 }, \
                 { shape = \"sine\", amplitude_g = -0.5, period_s = 2.0 }]",
            ),
            "a_y",
        )
        .unwrap();
        assert_eq!(p.at_g(0.5), 0.0);
        assert!((p.at_g(4.0) - 0.3).abs() < 1e-12);
        assert!((p.at_g(8.0) - 0.6).abs() < 1e-12);
        assert!((p.at_g(9.25) - 0.3).abs() < 1e-12);
        // The sine from 9.5 s: a quarter period in, −0.5 g.
        assert!((p.at_g(10.0) + 0.5).abs() < 1e-12);
        assert_eq!(p.at_g(20.0), 0.0);
        assert_eq!(p.end_s(), 11.5);
        assert_eq!(p.hold_end_s(), Some(9.0));
        assert!(p.quasi_steady_at(3.0) && !p.quasi_steady_at(9.2) && !p.quasi_steady_at(0.5));
    }

    #[test]
    fn breakpoints_interpolate_and_hold_their_ends() {
        let p = Profile::compile(
            &spec("points = [[0.5, 0.0], [0.8, -0.8], [2.8, -0.8], [3.1, 0.0]]"),
            "a_x",
        )
        .unwrap();
        assert_eq!(p.at_g(0.0), 0.0);
        assert!((p.at_g(0.65) + 0.4).abs() < 1e-12);
        assert_eq!(p.at_g(2.0), -0.8);
        assert_eq!(p.at_g(5.0), 0.0);
        assert_eq!(p.hold_end_s(), Some(2.8));
        assert!(!p.has_quasi_steady());
    }

    #[test]
    fn bad_profiles_say_what_is_wrong() {
        let e = |t: &str| Profile::compile(&spec(t), "manoeuvre.a_y").unwrap_err();
        let m = e("segments = [{ shape = \"ramp\", to_g = 2.0, duration_s = 1.0 }]");
        assert!(m.message.contains("manoeuvre.a_y: to_g = 2"), "{m:?}");
        assert!(m.span.is_some());
        let m = e("segments = [{ shape = \"hold\", duration_s = 0.0 }]");
        assert!(m.message.contains("duration_s = 0"), "{m:?}");
        let m = e("points = [[0.0, 0.0], [1.0, 0.1], [1.0, 0.2]]");
        assert!(m.message.contains("strictly increasing"), "{m:?}");
        let m = e("start_s = 1.0");
        assert!(m.message.contains("`segments` or `points`"), "{m:?}");
        let m =
            e("segments = [{ shape = \"sine\", amplitude_g = 0.5, period_s = 1.0, periods = 0 }]");
        assert!(m.message.contains("periods = 0"), "{m:?}");
    }
}
