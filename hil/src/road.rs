//! Road profiles: what the tyre rolls over.
//!
//! A [`RoadSpec`] (from a scenario's `[road]` table) describes a road as a
//! height over distance `x` (or over time, for a `t,z` CSV). [`Road::build`]
//! samples the raw profile on a uniform grid, passes it through the tyre
//! envelope ([`tyre_envelope`]) and keeps the result, so that the plant's hot
//! path, [`Road::at`], is a constant-time linear interpolation with no
//! allocation.
//!
//! Distance-based roads are driven at a constant speed: `x = speed_m_s · t_s`.
//! The grid is [`DISTANCE_GRID_M`] (5 mm) in space, or [`TIME_GRID_S`] for a
//! `t,z` profile replayed without a speed (a shaker rig). Heights are in
//! metres, up positive, 0 = the flat road the plant is in equilibrium on.
//!
//! The full car's road is a [`TwoTrackRoad`]: a left and a right track (the
//! same for a single-track road; two correlated ISO 8608 tracks, or a CSV
//! `x,z_left,z_right`), the rear wheels on the front wheels' tracks a
//! wheelbase later ([`two_track`]).
//!
//! This module does no I/O except reading a CSV road in [`Road::build`] and
//! [`TwoTrackRoad::build`]; it knows nothing of the plant, CAN or clocks.
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod csv;
mod envelope;
mod iso8608;
mod shapes;
pub mod two_track;

pub use envelope::tyre_envelope;
pub use iso8608::{iso8608_gd0_m3, iso8608_gd_m3, ISO8608_N0_CYCLES_M};
pub use two_track::{coherence_default, two_track_coherence, TwoTrackRoad};

/// Grid step of distance-based roads, m. The tyre envelope and the
/// interpolation in [`Road::at`] use it; the paper's 10 mm ramps get two cells.
pub const DISTANCE_GRID_M: f64 = 0.005;
/// Grid step of time-based roads (`t,z` CSV with no speed), s.
pub const TIME_GRID_S: f64 = 0.0005;
/// Largest grid [`Road::build`] will allocate (8 bytes a point).
pub const MAX_GRID_POINTS: usize = 20_000_000;
/// Road sampled beyond the end of the run, m (distance) or s (time), so a
/// sub-step past `duration_s` still reads a real profile.
const END_MARGIN: f64 = 1.0;

/// How the sinusoids of an ISO 8608 road are spread over the band.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WaveSpacing {
    /// Geometric spacing: equal resolution per octave, no repetition.
    #[default]
    Log,
    /// Even spacing in `n`: the profile repeats every `1/Δn` metres.
    Linear,
}

/// A road, as written in a scenario file (`[road]`, `kind = "..."`).
///
/// TOML examples:
/// ```toml
/// [road]
/// kind = "iso8608"
/// class = "C"
/// seed = 1
/// ```
/// ```toml
/// [road]
/// kind = "csv"
/// path = "roads/sample-xz.csv"
/// ```
#[derive(Deserialize, Serialize, Clone, Debug, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RoadSpec {
    /// Height 0 everywhere.
    Flat,
    /// The paper's test road: flat for `lead_in_s` at the run's speed, then a
    /// sine bump, a square bump and a pothole, their starts `spacing_m` apart,
    /// then flat again.
    Paper {
        /// Flat time before the first obstacle, s (≥ 0).
        #[serde(default = "defaults::lead_in_s")]
        lead_in_s: f64,
        /// Distance from the start of one obstacle to the start of the next, m.
        #[serde(default = "defaults::spacing_m")]
        spacing_m: f64,
        /// Sine bump `h/2·(1 − cos 2πx/L)`: height `h`, m.
        #[serde(default = "defaults::sine_height_m")]
        sine_height_m: f64,
        /// Sine bump length `L`, m.
        #[serde(default = "defaults::sine_length_m")]
        sine_length_m: f64,
        /// Square bump height, m.
        #[serde(default = "defaults::square_height_m")]
        square_height_m: f64,
        /// Square bump length at its base, ramps included, m.
        #[serde(default = "defaults::square_length_m")]
        square_length_m: f64,
        /// Length of each of the two square-bump ramps, m.
        #[serde(default = "defaults::square_ramp_m")]
        square_ramp_m: f64,
        /// Pothole depth (positive = down), m; walls are vertical.
        #[serde(default = "defaults::pothole_depth_m")]
        pothole_depth_m: f64,
        /// Pothole length, m.
        #[serde(default = "defaults::pothole_length_m")]
        pothole_length_m: f64,
    },
    /// A random road of ISO 8608 class A..H as a sum of sinusoids with seeded
    /// phases: `Σ sqrt(2·G_d(n_i)·Δn_i)·cos(2π n_i x + φ_i)`.
    Iso8608 {
        /// Road class, one of "A" .. "H".
        class: String,
        /// Seed of the ChaCha8 generator of the phases.
        seed: u64,
        /// Lowest spatial frequency, cycles/m.
        #[serde(default = "defaults::n_min_cycles_m")]
        n_min_cycles_m: f64,
        /// Highest spatial frequency, cycles/m.
        #[serde(default = "defaults::n_max_cycles_m")]
        n_max_cycles_m: f64,
        /// Number of sinusoids.
        #[serde(default = "defaults::waves")]
        waves: usize,
        /// How the sinusoids are spread over the band.
        #[serde(default)]
        spacing: WaveSpacing,
        /// Raised-cosine fade-in from x = 0, m, so the run starts on level
        /// ground at equilibrium (0 = none).
        #[serde(default = "defaults::fade_in_m")]
        fade_in_m: f64,
    },
    /// The full car's random road: ISO 8608 left and right tracks of one
    /// class, each with the class's PSD, correlated by the coherence model
    /// of [`two_track`] (γ(n) falling with the wavenumber and the track
    /// width). The waves are those of `iso8608` with the same keys.
    Iso8608TwoTrack {
        /// Road class, one of "A" .. "H".
        class: String,
        /// Seed of the ChaCha8 generator of the phases.
        seed: u64,
        /// Lowest spatial frequency, cycles/m.
        #[serde(default = "defaults::n_min_cycles_m")]
        n_min_cycles_m: f64,
        /// Highest spatial frequency, cycles/m.
        #[serde(default = "defaults::n_max_cycles_m")]
        n_max_cycles_m: f64,
        /// Number of sinusoids per part (common, left, right).
        #[serde(default = "defaults::waves")]
        waves: usize,
        /// How the sinusoids are spread over the band.
        #[serde(default)]
        spacing: WaveSpacing,
        /// Raised-cosine fade-in from x = 0, m (0 = none).
        #[serde(default = "defaults::fade_in_m")]
        fade_in_m: f64,
        /// Coherence parameter `Ω_p`, rad (default: the class's, A to E).
        #[serde(default)]
        coherence_omega_p_rad: Option<f64>,
        /// Coherence exponent `p` (default: the class's, A to E).
        #[serde(default)]
        coherence_p: Option<f64>,
    },
    /// A haversine hump `h·sin²(π(x − start)/L)`.
    SpeedHump {
        /// Hump height, m.
        #[serde(default = "defaults::hump_height_m")]
        height_m: f64,
        /// Hump length, m.
        #[serde(default = "defaults::hump_length_m")]
        length_m: f64,
        /// Distance from the start of the run to the start of the hump, m.
        #[serde(default = "defaults::hump_start_m")]
        start_m: f64,
    },
    /// A user's profile: a CSV file with header `x,z` (m, m) or `t,z` (s, m),
    /// linearly interpolated, its end values held outside its range.
    Csv {
        /// The file; a relative path is resolved against the `base_dir`
        /// given to [`Road::build`].
        path: PathBuf,
    },
}

mod defaults {
    pub fn lead_in_s() -> f64 {
        1.0
    }
    pub fn spacing_m() -> f64 {
        20.0
    }
    pub fn sine_height_m() -> f64 {
        0.05
    }
    pub fn sine_length_m() -> f64 {
        1.0
    }
    pub fn square_height_m() -> f64 {
        0.03
    }
    pub fn square_length_m() -> f64 {
        0.5
    }
    pub fn square_ramp_m() -> f64 {
        0.01
    }
    pub fn pothole_depth_m() -> f64 {
        0.05
    }
    pub fn pothole_length_m() -> f64 {
        0.4
    }
    pub fn n_min_cycles_m() -> f64 {
        0.011
    }
    pub fn n_max_cycles_m() -> f64 {
        2.83
    }
    pub fn waves() -> usize {
        2000
    }
    pub fn fade_in_m() -> f64 {
        5.0
    }
    pub fn hump_height_m() -> f64 {
        0.075
    }
    pub fn hump_length_m() -> f64 {
        3.7
    }
    pub fn hump_start_m() -> f64 {
        10.0
    }
}

impl RoadSpec {
    /// The paper road with its default dimensions.
    pub fn paper() -> Self {
        RoadSpec::Paper {
            lead_in_s: defaults::lead_in_s(),
            spacing_m: defaults::spacing_m(),
            sine_height_m: defaults::sine_height_m(),
            sine_length_m: defaults::sine_length_m(),
            square_height_m: defaults::square_height_m(),
            square_length_m: defaults::square_length_m(),
            square_ramp_m: defaults::square_ramp_m(),
            pothole_depth_m: defaults::pothole_depth_m(),
            pothole_length_m: defaults::pothole_length_m(),
        }
    }

    /// An ISO 8608 road with the default band, wave count and fade-in.
    pub fn iso8608(class: &str, seed: u64) -> Self {
        RoadSpec::Iso8608 {
            class: class.to_string(),
            seed,
            n_min_cycles_m: defaults::n_min_cycles_m(),
            n_max_cycles_m: defaults::n_max_cycles_m(),
            waves: defaults::waves(),
            spacing: WaveSpacing::Log,
            fade_in_m: defaults::fade_in_m(),
        }
    }

    /// The default speed hump (0.075 m × 3.7 m) starting at `start_m`.
    pub fn speed_hump(start_m: f64) -> Self {
        RoadSpec::SpeedHump {
            height_m: defaults::hump_height_m(),
            length_m: defaults::hump_length_m(),
            start_m,
        }
    }

    /// The waves of an ISO 8608 road (`iso8608` or `iso8608-two-track`: for
    /// the two tracks, the single-track road whose phases their common
    /// part keeps), validated; None for other roads.
    fn iso_generator(&self) -> Option<Result<iso8608::Generator, RoadError>> {
        match self {
            RoadSpec::Iso8608 {
                class,
                seed,
                n_min_cycles_m,
                n_max_cycles_m,
                waves,
                spacing,
                fade_in_m,
            }
            | RoadSpec::Iso8608TwoTrack {
                class,
                seed,
                n_min_cycles_m,
                n_max_cycles_m,
                waves,
                spacing,
                fade_in_m,
                ..
            } => Some(iso8608::Generator::new(
                class,
                *seed,
                *n_min_cycles_m,
                *n_max_cycles_m,
                *waves,
                *spacing,
                *fade_in_m,
                DISTANCE_GRID_M,
            )),
            _ => None,
        }
    }

    /// Where a `csv` road ends (None for the other kinds): the file is read
    /// (relative to `base_dir`) and parsed as the quarter car's road, or as
    /// the full car's when `two_track`.
    pub fn csv_end(&self, base_dir: &Path, two_track: bool) -> Option<Result<CsvEnd, RoadError>> {
        let RoadSpec::Csv { path } = self else {
            return None;
        };
        Some(read_csv(path, base_dir).and_then(|(resolved, text)| {
            let profile = if two_track {
                csv::parse_two_track(&text, &resolved)?
            } else {
                csv::parse(&text, &resolved)?
            };
            let at = *profile.u.last().expect("a profile has at least two rows");
            Ok(CsvEnd {
                path: resolved,
                axis: profile.axis,
                at,
            })
        }))
    }

    /// The `kind` string of this variant, as in the TOML.
    pub fn kind(&self) -> &'static str {
        match self {
            RoadSpec::Flat => "flat",
            RoadSpec::Paper { .. } => "paper",
            RoadSpec::Iso8608 { .. } => "iso8608",
            RoadSpec::Iso8608TwoTrack { .. } => "iso8608-two-track",
            RoadSpec::SpeedHump { .. } => "speed-hump",
            RoadSpec::Csv { .. } => "csv",
        }
    }
}

/// Why a road could not be built. Each names the key, file or line at fault
/// and what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum RoadError {
    /// A parameter is out of range.
    #[error("road ({kind}): {key} = {value} is not allowed: {allowed}")]
    Invalid {
        /// The road kind.
        kind: &'static str,
        /// The offending key (`speed_m_s`, `class`, ...).
        key: &'static str,
        /// Its value, printed.
        value: String,
        /// What would be accepted.
        allowed: &'static str,
    },
    /// A distance-based road was asked for at a speed that is not > 0.
    #[error("road ({kind}) is a height over distance and needs speed_m_s > 0, got {speed_m_s}")]
    SpeedRequired {
        /// The road kind.
        kind: &'static str,
        /// The speed given.
        speed_m_s: f64,
    },
    /// The CSV file could not be read.
    /// The cause is in the message, not also a `source()`: a chain printer
    /// (anyhow's `{:#}`) would print it twice.
    #[error("road CSV {}: cannot read: {error}", path.display())]
    Io {
        /// The resolved path.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// The CSV file is malformed.
    #[error("road CSV {}:{line}: {what}", path.display())]
    Csv {
        /// The resolved path.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong and what is expected.
        what: String,
    },
    /// A CSV road whose last row is at or before the start of the run.
    #[error("road CSV {}: ends at {end}, at or before the start of the run (0): nothing to drive", path.display())]
    EndsBeforeStart {
        /// The resolved path.
        path: PathBuf,
        /// Where it ends (`x = … m` or `t = … s`).
        end: String,
    },
    /// A two-track road was given to the quarter car.
    #[error("road ({kind}) has two tracks and drives the full car (car = \"full\")")]
    TwoTrack {
        /// The road kind.
        kind: &'static str,
    },
    /// The run would need a grid larger than [`MAX_GRID_POINTS`].
    #[error(
        "road ({kind}): {points} grid points needed (speed × duration / grid step), at most {max} allowed; shorten the run"
    )]
    TooLong {
        /// The road kind.
        kind: &'static str,
        /// Points the run would need.
        points: usize,
        /// [`MAX_GRID_POINTS`].
        max: usize,
    },
}

/// Where a CSV road ends: the abscissa of its last row ([`RoadSpec::csv_end`]).
#[derive(Clone, Debug, PartialEq)]
pub struct CsvEnd {
    /// The resolved file.
    pub path: PathBuf,
    /// What the abscissa is: distance (`x`, m) or time (`t`, s).
    pub axis: RoadAxis,
    /// The last row's abscissa, m or s.
    pub at: f64,
}

impl CsvEnd {
    /// When a wheel that starts at `x = 0` (or `t = 0`) and drives at
    /// `speed_m_s` is on the last row, s. A distance road needs a speed
    /// > 0; a road that ends at or before the start is an error.
    pub fn time_s(&self, speed_m_s: f64) -> Result<f64, RoadError> {
        let t = match self.axis {
            RoadAxis::Distance if speed_m_s > 0.0 => self.at / speed_m_s,
            RoadAxis::Distance => {
                return Err(RoadError::SpeedRequired {
                    kind: "csv",
                    speed_m_s,
                })
            }
            RoadAxis::Time => self.at,
        };
        if t > 0.0 {
            Ok(t)
        } else {
            Err(RoadError::EndsBeforeStart {
                path: self.path.clone(),
                end: self.describe(),
            })
        }
    }

    /// `x = 150 m` or `t = 12 s`.
    pub fn describe(&self) -> String {
        match self.axis {
            RoadAxis::Distance => format!("x = {} m", self.at),
            RoadAxis::Time => format!("t = {} s", self.at),
        }
    }
}

/// The road under the tyre at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RoadSample {
    /// Height after the tyre envelope, m, up positive.
    pub z_m: f64,
    /// Its time derivative, m/s (the slope of the interpolation segment).
    pub rate_m_s: f64,
}

/// What the road grid is indexed by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoadAxis {
    /// Distance travelled, m.
    Distance,
    /// Time, s (a `t,z` profile replayed with no speed).
    Time,
}

/// A built road: the enveloped profile on a uniform grid, ready for [`Road::at`].
#[derive(Clone, Debug)]
pub struct Road {
    /// Enveloped heights, m, at `k · step` for k = 0, 1, ...
    heights_m: Vec<f64>,
    /// Grid step, m or s.
    step: f64,
    inv_step: f64,
    /// Grid coordinate per second of time: the speed for a distance grid, 1 for time.
    axis_per_s: f64,
    axis: RoadAxis,
    speed_m_s: f64,
}

impl Road {
    /// Build the road for a run at a constant `speed_m_s` lasting `duration_s`,
    /// seen through a tyre of radius `tyre_radius_m` (0 = point contact, the
    /// raw profile). A relative CSV path is resolved against `base_dir`.
    ///
    /// Distance-based roads (all but `flat` and a `t,z` CSV) need
    /// `speed_m_s > 0`. A `t,z` CSV at speed 0 is replayed in time without an
    /// envelope (a shaker under a stationary tyre); at a speed > 0 it is mapped
    /// to distance `x = v·t` and enveloped like the others.
    pub fn build(
        spec: &RoadSpec,
        speed_m_s: f64,
        duration_s: f64,
        tyre_radius_m: f64,
        base_dir: &Path,
    ) -> Result<Road, RoadError> {
        let kind = spec.kind();
        check_run(kind, speed_m_s, duration_s, tyre_radius_m)?;
        let need_speed = || {
            if speed_m_s > 0.0 {
                Ok(())
            } else {
                Err(RoadError::SpeedRequired { kind, speed_m_s })
            }
        };
        match spec {
            RoadSpec::Flat => Ok(Road {
                heights_m: vec![0.0],
                step: DISTANCE_GRID_M,
                inv_step: 1.0 / DISTANCE_GRID_M,
                axis_per_s: speed_m_s,
                axis: RoadAxis::Distance,
                speed_m_s,
            }),
            RoadSpec::Paper { .. } | RoadSpec::SpeedHump { .. } => {
                need_speed()?;
                let shape = shapes::Shape::from_spec(spec, speed_m_s)?;
                Self::from_distance_fn(kind, speed_m_s, duration_s, tyre_radius_m, |x| {
                    shape.height_m(x)
                })
            }
            RoadSpec::Iso8608 { .. } => {
                need_speed()?;
                let gen = spec.iso_generator().expect("an iso8608 road")?;
                Self::from_generators(kind, &[&gen], speed_m_s, duration_s, tyre_radius_m)
            }
            RoadSpec::Iso8608TwoTrack { .. } => Err(RoadError::TwoTrack { kind }),
            RoadSpec::Csv { path } => {
                let text = read_csv(path, base_dir)?;
                let profile = csv::parse(&text.1, &text.0)?;
                Self::from_profile(kind, &profile, 0, speed_m_s, duration_s, tyre_radius_m)
            }
        }
    }

    /// Column `col` of a CSV profile as a road (see [`Road::build`] for the
    /// time and distance cases).
    fn from_profile(
        kind: &'static str,
        profile: &csv::Profile,
        col: usize,
        speed_m_s: f64,
        duration_s: f64,
        tyre_radius_m: f64,
    ) -> Result<Road, RoadError> {
        let mut cursor = csv::Cursor::new(profile, col);
        match profile.axis {
            RoadAxis::Distance => {
                if speed_m_s <= 0.0 {
                    return Err(RoadError::SpeedRequired { kind, speed_m_s });
                }
                Self::from_distance_fn(kind, speed_m_s, duration_s, tyre_radius_m, |x| cursor.at(x))
            }
            RoadAxis::Time if speed_m_s > 0.0 => {
                Self::from_distance_fn(kind, speed_m_s, duration_s, tyre_radius_m, |x| {
                    cursor.at(x / speed_m_s)
                })
            }
            RoadAxis::Time => {
                let n = grid_points(kind, (duration_s + END_MARGIN) / TIME_GRID_S)?;
                let heights_m = (0..n).map(|k| cursor.at(k as f64 * TIME_GRID_S)).collect();
                Ok(Road {
                    heights_m,
                    step: TIME_GRID_S,
                    inv_step: 1.0 / TIME_GRID_S,
                    axis_per_s: 1.0,
                    axis: RoadAxis::Time,
                    speed_m_s,
                })
            }
        }
    }

    /// The sum of the waves of `gens` as a distance road.
    fn from_generators(
        kind: &'static str,
        gens: &[&iso8608::Generator],
        speed_m_s: f64,
        duration_s: f64,
        tyre_radius_m: f64,
    ) -> Result<Road, RoadError> {
        let (pad, n) = Self::distance_extent(kind, speed_m_s, duration_s, tyre_radius_m)?;
        let x0 = -(pad as f64) * DISTANCE_GRID_M;
        let mut raw = vec![0.0; n];
        for g in gens {
            for (r, z) in raw.iter_mut().zip(g.sample(x0, DISTANCE_GRID_M, n)) {
                *r += z;
            }
        }
        Ok(Self::finish_distance(raw, pad, speed_m_s, tyre_radius_m))
    }

    /// `(pad, n)`: a grid of `n` points, point `i` at `x = (i − pad) · grid`,
    /// covering the run plus the envelope half-width `pad` on both sides.
    fn distance_extent(
        kind: &'static str,
        speed_m_s: f64,
        duration_s: f64,
        tyre_radius_m: f64,
    ) -> Result<(usize, usize), RoadError> {
        let pad = envelope::half_width(DISTANCE_GRID_M, tyre_radius_m);
        let run = grid_points(
            kind,
            (speed_m_s * duration_s + END_MARGIN) / DISTANCE_GRID_M,
        )?;
        let n = run + 2 * pad;
        if n > MAX_GRID_POINTS {
            return Err(RoadError::TooLong {
                kind,
                points: n,
                max: MAX_GRID_POINTS,
            });
        }
        Ok((pad, n))
    }

    fn from_distance_fn(
        kind: &'static str,
        speed_m_s: f64,
        duration_s: f64,
        tyre_radius_m: f64,
        mut raw_at: impl FnMut(f64) -> f64,
    ) -> Result<Road, RoadError> {
        let (pad, n) = Self::distance_extent(kind, speed_m_s, duration_s, tyre_radius_m)?;
        let raw: Vec<f64> = (0..n)
            .map(|i| raw_at((i as f64 - pad as f64) * DISTANCE_GRID_M))
            .collect();
        Ok(Self::finish_distance(raw, pad, speed_m_s, tyre_radius_m))
    }

    /// Envelope the padded raw grid and keep the part from x = 0 on.
    fn finish_distance(raw: Vec<f64>, pad: usize, speed_m_s: f64, tyre_radius_m: f64) -> Road {
        let env = tyre_envelope(&raw, DISTANCE_GRID_M, tyre_radius_m);
        let heights_m = env[pad..env.len() - pad].to_vec();
        Road {
            heights_m,
            step: DISTANCE_GRID_M,
            inv_step: 1.0 / DISTANCE_GRID_M,
            axis_per_s: speed_m_s,
            axis: RoadAxis::Distance,
            speed_m_s,
        }
    }

    /// The road under the tyre at time `t_s` from the start of the run:
    /// linear interpolation on the grid, O(1), no allocation. Before the start
    /// (and for NaN) the first height is held, after the end the last; the
    /// rate is then 0.
    #[inline]
    pub fn at(&self, t_s: f64) -> RoadSample {
        let pos = self.axis_per_s * t_s * self.inv_step;
        let last = self.heights_m.len() - 1;
        // Before the start, or NaN.
        if pos.is_nan() || pos <= 0.0 {
            return RoadSample {
                z_m: self.heights_m[0],
                rate_m_s: 0.0,
            };
        }
        let i = pos as usize;
        if i >= last {
            return RoadSample {
                z_m: self.heights_m[last],
                rate_m_s: 0.0,
            };
        }
        let z0 = self.heights_m[i];
        let dz = self.heights_m[i + 1] - z0;
        let frac = pos - i as f64;
        RoadSample {
            z_m: z0 + frac * dz,
            rate_m_s: dz * self.inv_step * self.axis_per_s,
        }
    }

    /// Distance travelled at `t_s`, m (`speed_m_s · t_s`).
    #[inline]
    pub fn distance_m(&self, t_s: f64) -> f64 {
        self.speed_m_s * t_s
    }

    /// The speed the road was built for, m/s.
    pub fn speed_m_s(&self) -> f64 {
        self.speed_m_s
    }

    /// What the grid is indexed by.
    pub fn axis(&self) -> RoadAxis {
        self.axis
    }

    /// Grid step: m for [`RoadAxis::Distance`], s for [`RoadAxis::Time`].
    pub fn grid_step(&self) -> f64 {
        self.step
    }

    /// The enveloped heights on the grid, m (sample k at `k · grid_step()`).
    pub fn heights_m(&self) -> &[f64] {
        &self.heights_m
    }
}

/// Check the arguments of a run a road is built for.
fn check_run(
    kind: &'static str,
    speed_m_s: f64,
    duration_s: f64,
    tyre_radius_m: f64,
) -> Result<(), RoadError> {
    check(
        kind,
        "speed_m_s",
        speed_m_s,
        speed_m_s.is_finite() && speed_m_s >= 0.0,
        "a finite speed ≥ 0 m/s",
    )?;
    check(
        kind,
        "duration_s",
        duration_s,
        duration_s.is_finite() && duration_s >= 0.0,
        "a finite duration ≥ 0 s",
    )?;
    check(
        kind,
        "tyre_radius_m",
        tyre_radius_m,
        tyre_radius_m.is_finite() && (0.0..=5.0).contains(&tyre_radius_m),
        "0 ≤ radius ≤ 5 m (0 = point contact)",
    )
}

/// The CSV file at `path` (relative to `base_dir`): its resolved path and text.
fn read_csv(path: &Path, base_dir: &Path) -> Result<(PathBuf, String), RoadError> {
    let resolved = if path.is_absolute() {
        path.to_path_buf()
    } else {
        base_dir.join(path)
    };
    let text = std::fs::read_to_string(&resolved).map_err(|error| RoadError::Io {
        path: resolved.clone(),
        error,
    })?;
    Ok((resolved, text))
}

fn check(
    kind: &'static str,
    key: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<(), RoadError> {
    if ok {
        Ok(())
    } else {
        Err(RoadError::Invalid {
            kind,
            key,
            value: value.to_string(),
            allowed,
        })
    }
}

/// `count` rounded up to whole grid points (+1 for the end point), bounded.
fn grid_points(kind: &'static str, count: f64) -> Result<usize, RoadError> {
    let points = count.ceil() + 1.0;
    if points > MAX_GRID_POINTS as f64 {
        return Err(RoadError::TooLong {
            kind,
            points: points.min(usize::MAX as f64) as usize,
            max: MAX_GRID_POINTS,
        });
    }
    Ok(points as usize)
}
