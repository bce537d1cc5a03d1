//! The full car's road: a left and a right wheel track, the rear wheels on
//! the front wheels' tracks a wheelbase later (`(a + b)/V`), each track
//! through the tyre envelope like the quarter car's road.
//!
//! A single-track road (`flat`, `paper`, `speed-hump`, `iso8608`, a CSV
//! `x,z` or `t,z`) is the same on both tracks: a symmetric road. Two tracks
//! come from a CSV `x,z_left,z_right` or from `iso8608-two-track`.
//!
//! **Coherence model of `iso8608-two-track`.** Measured left and right
//! tracks agree at long wavelengths and are unrelated at short ones. The
//! coherence used is that of Löhe and Zehelein (K. Löhe, Th. Zehelein,
//! "Modellierung und Parametrierung stochastischer Fahrbahnunebenheiten mit
//! Hub-, Wank-, Nick- und Verspannanteil", conference paper, 2005; the same
//! form is in M. Mitschke, H. Wallentowitz, *Dynamik der Kraftfahrzeuge*,
//! Springer 2014, and in Project Chrono's `RandomSurfaceTerrain`, whose
//! table of the class parameters is used here):
//! ```text
//! γ(Ω) = [1 + (Ω·B / Ω_p)^w]^(−p),   Ω = 2π·n (rad/m), B the track width (m), w = 2
//! ```
//! `w` is the waviness of the ISO 8608 spectrum; `Ω_p` (rad) and `p` were
//! fitted to measured roads: class A 8.5 and 3.5, B 5.3 and 2.2, C 3.0 and
//! 1.3, D 1.6 and 0.8, E 0.8 and 0.5 ([`coherence_default`]); for F to H
//! there are no measurements and the scenario must give them. For class C
//! on a 1.55 m track γ is 0.5 at n ≈ 0.26 cycles/m (a 3.8 m wavelength).
//!
//! The pair is built as a *parallel-track* model: both tracks share a common
//! random part and each has an independent one, wave by wave,
//! ```text
//! z_L = Σ A_i·[√γ_i·cos(k_i x + φ_i) + √(1 − γ_i)·cos(k_i x + ψ_i)]
//! z_R = Σ A_i·[√γ_i·cos(k_i x + φ_i) + √(1 − γ_i)·cos(k_i x + χ_i)]
//! ```
//! with `A_i`, `k_i` the single-track road's waves (`iso8608`), `φ_i` its
//! phases and `ψ_i`, `χ_i` further independent uniform phases from the same
//! seeded generator. Each track then has the class's PSD `G_d(n)` (in
//! expectation), and the cross-PSD is `γ(n)·G_d(n)`, real: `γ` is the
//! coherency `G_LR/√(G_LL·G_RR)` (its square is the magnitude-squared
//! coherence). With γ = 1 both tracks are the `iso8608` road of the same
//! seed. The rear axle rolls on the front tracks (the front track width is
//! used for `B`).
//!
//! Pure apart from reading a CSV road; [`TwoTrackRoad::at`] is O(1) and
//! does not allocate.
use super::{check, check_run, csv, iso8608, read_csv, Road, RoadError, RoadSample, RoadSpec};
use std::f64::consts::TAU;
use std::path::Path;

/// Waviness `w` of the coherence function (ISO 8608's spectral exponent).
const WAVINESS: f64 = 2.0;

/// The coherence parameters `(Ω_p rad, p)` of an ISO 8608 class measured by
/// Löhe and Zehelein (classes A to E; None for F to H and unknown classes).
pub fn coherence_default(class: &str) -> Option<(f64, f64)> {
    match class {
        "A" => Some((8.5, 3.5)),
        "B" => Some((5.3, 2.2)),
        "C" => Some((3.0, 1.3)),
        "D" => Some((1.6, 0.8)),
        "E" => Some((0.8, 0.5)),
        _ => None,
    }
}

/// The coherency γ of the left and right tracks `track_m` apart at the
/// spatial frequency `n_cycles_m`: `[1 + (2πn·B/Ω_p)^2]^(−p)`.
pub fn two_track_coherence(n_cycles_m: f64, track_m: f64, omega_p_rad: f64, p: f64) -> f64 {
    let r = TAU * n_cycles_m * track_m / omega_p_rad;
    (1.0 + r.powf(WAVINESS)).powf(-p)
}

/// The full car's road: what each of the four tyres rolls over.
#[derive(Clone, Debug)]
pub struct TwoTrackRoad {
    left: Road,
    right: Road,
    /// Time from the front to the rear axle, s (0 at speed 0).
    delay_s: f64,
}

impl TwoTrackRoad {
    /// Build the tracks of `spec` for a run at `speed_m_s` lasting
    /// `duration_s`, tracks `track_m` apart, axles `wheelbase_m` apart, each
    /// seen through a tyre of `tyre_radius_m`; a relative CSV path resolves
    /// against `base_dir`. At speed 0 (a flat road, or a `t,z` profile
    /// replayed in time) the rear wheels see the road at the same time as
    /// the front ones.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        spec: &RoadSpec,
        speed_m_s: f64,
        duration_s: f64,
        tyre_radius_m: f64,
        track_m: f64,
        wheelbase_m: f64,
        base_dir: &Path,
    ) -> Result<TwoTrackRoad, RoadError> {
        let kind = spec.kind();
        check(
            kind,
            "track_m",
            track_m,
            track_m.is_finite() && track_m > 0.0,
            "a finite track width > 0 m",
        )?;
        check(
            kind,
            "wheelbase_m",
            wheelbase_m,
            wheelbase_m.is_finite() && wheelbase_m >= 0.0,
            "a finite wheelbase ≥ 0 m",
        )?;
        check_run(kind, speed_m_s, duration_s, tyre_radius_m)?;
        let (left, right) = match spec {
            RoadSpec::Iso8608TwoTrack {
                class,
                seed,
                coherence_omega_p_rad,
                coherence_p,
                ..
            } => {
                if speed_m_s <= 0.0 {
                    return Err(RoadError::SpeedRequired { kind, speed_m_s });
                }
                let gen = spec.iso_generator().expect("an iso8608 road")?;
                let measured = coherence_default(class);
                let param = |key: &'static str, given: Option<f64>, default: Option<f64>| {
                    let v = given.or(default).ok_or(RoadError::Invalid {
                        kind,
                        key,
                        value: "none".into(),
                        allowed: "a value > 0: no measured coherence for this class (A to E only)",
                    })?;
                    check(kind, key, v, v.is_finite() && v > 0.0, "a finite value > 0")?;
                    Ok::<f64, RoadError>(v)
                };
                let omega_p = param(
                    "coherence_omega_p_rad",
                    *coherence_omega_p_rad,
                    measured.map(|m| m.0),
                )?;
                let p = param("coherence_p", *coherence_p, measured.map(|m| m.1))?;
                let [common, own_l, own_r] =
                    gen.two_track_parts(*seed, |n| two_track_coherence(n, track_m, omega_p, p));
                let track = |own: &iso8608::Generator| {
                    Road::from_generators(
                        kind,
                        &[&common, own],
                        speed_m_s,
                        duration_s,
                        tyre_radius_m,
                    )
                };
                (track(&own_l)?, track(&own_r)?)
            }
            RoadSpec::Csv { path } => {
                let (resolved, text) = read_csv(path, base_dir)?;
                let profile = csv::parse_two_track(&text, &resolved)?;
                let track = |col: usize| {
                    Road::from_profile(kind, &profile, col, speed_m_s, duration_s, tyre_radius_m)
                };
                let left = track(0)?;
                let right = if profile.z_m.len() > 1 {
                    track(1)?
                } else {
                    left.clone()
                };
                (left, right)
            }
            _ => {
                let road = Road::build(spec, speed_m_s, duration_s, tyre_radius_m, base_dir)?;
                (road.clone(), road)
            }
        };
        let delay_s = if speed_m_s > 0.0 {
            wheelbase_m / speed_m_s
        } else {
            0.0
        };
        Ok(TwoTrackRoad {
            left,
            right,
            delay_s,
        })
    }

    /// The road under each tyre at `t_s` (corners 0 FL, 1 FR, 2 RL, 3 RR):
    /// the front wheels on the tracks now, the rear wheels on them a
    /// wheelbase ago. O(1), no allocation.
    #[inline]
    pub fn at(&self, t_s: f64) -> [RoadSample; 4] {
        let rear = t_s - self.delay_s;
        [
            self.left.at(t_s),
            self.right.at(t_s),
            self.left.at(rear),
            self.right.at(rear),
        ]
    }

    /// The left track.
    pub fn left(&self) -> &Road {
        &self.left
    }

    /// The right track.
    pub fn right(&self) -> &Road {
        &self.right
    }

    /// Time from the front to the rear axle, s.
    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coherence_falls_with_wavenumber_and_track_width() {
        let (op, p) = coherence_default("C").unwrap();
        assert_eq!(two_track_coherence(0.0, 1.55, op, p), 1.0);
        let g = |n: f64, b: f64| two_track_coherence(n, b, op, p);
        assert!(g(0.1, 1.55) > g(0.3, 1.55) && g(0.3, 1.55) > g(1.0, 1.55));
        assert!(g(0.3, 1.2) > g(0.3, 1.8));
        // γ = 0.5 at Ω·B/Ω_p = sqrt(2^(1/p) − 1).
        let n_half = (2f64.powf(1.0 / p) - 1.0).sqrt() * op / (TAU * 1.55);
        assert!((g(n_half, 1.55) - 0.5).abs() < 1e-12);
        assert!((n_half - 0.26).abs() < 0.01, "{n_half}");
        assert!(coherence_default("F").is_none());
    }
}
