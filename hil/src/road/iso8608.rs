//! ISO 8608 random roads as a sum of sinusoids with seeded phases.
//!
//! Displacement PSD `G_d(n) = G_d(n0)·(n/n0)^−2`, `n0` = 0.1 cycles/m, with the
//! class's geometric-mean `G_d(n0) = 16·4^k × 1e-6 m³` (A: k = 0 ... H: k = 7).
//! The band `[n_min, n_max]` is cut into `waves` bins (geometric or even);
//! each bin `[a, b]` contributes one cosine at `n_i = sqrt(a·b)` of amplitude
//! `sqrt(2·G_d(n_i)·Δn_i)`, `Δn_i = b − a`. For an `n^−2` spectrum
//! `G_d(sqrt(ab))·(b − a)` is exactly `∫_a^b G_d`, so every bin carries its
//! exact share of the class's power. Phases are uniform on [0, 2π) from a
//! ChaCha8 generator seeded with `seed` (portable: same seed, same road on
//! every platform).
//!
//! Sampling is cheap: the sum is evaluated by rotating each wave's phasor from
//! sample to sample (re-anchored with an exact `sin_cos` every 1024 samples),
//! on a grid of at least 16 points per shortest wavelength, then refined to
//! the caller's grid by Catmull-Rom interpolation. Pure: no I/O.
use super::{check, RoadError, WaveSpacing};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

/// Reference spatial frequency of ISO 8608, cycles/m.
pub const ISO8608_N0_CYCLES_M: f64 = 0.1;
const KIND: &str = "iso8608";
/// Coarse-grid points per shortest wavelength before interpolation.
const POINTS_PER_WAVE: f64 = 16.0;
/// Samples between exact re-anchoring of a rotating phasor.
const ANCHOR_EVERY: usize = 1024;

/// Geometric-mean `G_d(n0)` of an ISO 8608 class "A" .. "H", m³.
pub fn iso8608_gd0_m3(class: &str) -> Result<f64, RoadError> {
    const CLASSES: [&str; 8] = ["A", "B", "C", "D", "E", "F", "G", "H"];
    match CLASSES.iter().position(|c| *c == class) {
        Some(k) => Ok(16e-6 * 4f64.powi(k as i32)),
        None => Err(RoadError::Invalid {
            kind: KIND,
            key: "class",
            value: format!("{class:?}"),
            allowed: "one of \"A\", \"B\", \"C\", \"D\", \"E\", \"F\", \"G\", \"H\"",
        }),
    }
}

/// Displacement PSD `G_d(n) = gd0·(n/n0)^−2` at `n_cycles_m`, m³.
pub fn iso8608_gd_m3(gd0_m3: f64, n_cycles_m: f64) -> f64 {
    let r = n_cycles_m / ISO8608_N0_CYCLES_M;
    gd0_m3 / (r * r)
}

/// A validated ISO 8608 road: its waves and fade-in.
#[derive(Clone, Debug)]
pub(super) struct Generator {
    /// Angular spatial frequency `2π n_i`, rad/m.
    k_rad_m: Vec<f64>,
    amp_m: Vec<f64>,
    phase_rad: Vec<f64>,
    n_max_cycles_m: f64,
    fade_in_m: f64,
}

impl Generator {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        class: &str,
        seed: u64,
        n_min_cycles_m: f64,
        n_max_cycles_m: f64,
        waves: usize,
        spacing: WaveSpacing,
        fade_in_m: f64,
        grid_m: f64,
    ) -> Result<Generator, RoadError> {
        let gd0 = iso8608_gd0_m3(class)?;
        check(
            KIND,
            "n_min_cycles_m",
            n_min_cycles_m,
            n_min_cycles_m.is_finite() && n_min_cycles_m > 0.0,
            "a finite frequency > 0 cycles/m",
        )?;
        let nyquist_quarter = 0.25 / grid_m;
        check(
            KIND,
            "n_max_cycles_m",
            n_max_cycles_m,
            n_max_cycles_m.is_finite()
                && n_max_cycles_m > n_min_cycles_m
                && n_max_cycles_m <= nyquist_quarter,
            "above n_min_cycles_m and at most a quarter of the grid's sampling rate (50 cycles/m)",
        )?;
        check(
            KIND,
            "waves",
            waves as f64,
            (1..=100_000).contains(&waves),
            "1 ..= 100000 sinusoids",
        )?;
        check(
            KIND,
            "fade_in_m",
            fade_in_m,
            fade_in_m.is_finite() && fade_in_m >= 0.0,
            "a finite length ≥ 0 m",
        )?;
        let edge = |j: usize| -> f64 {
            let f = j as f64 / waves as f64;
            match spacing {
                WaveSpacing::Log => n_min_cycles_m * (n_max_cycles_m / n_min_cycles_m).powf(f),
                WaveSpacing::Linear => n_min_cycles_m + (n_max_cycles_m - n_min_cycles_m) * f,
            }
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut k_rad_m = Vec::with_capacity(waves);
        let mut amp_m = Vec::with_capacity(waves);
        let mut phase_rad = Vec::with_capacity(waves);
        for j in 0..waves {
            let (a, b) = (edge(j), edge(j + 1));
            let n = (a * b).sqrt();
            k_rad_m.push(TAU * n);
            amp_m.push((2.0 * iso8608_gd_m3(gd0, n) * (b - a)).sqrt());
            phase_rad.push(TAU * rng.random::<f64>());
        }
        Ok(Generator {
            k_rad_m,
            amp_m,
            phase_rad,
            n_max_cycles_m,
            fade_in_m,
        })
    }

    /// The two tracks' parts of a road of these waves (the
    /// [`super::two_track`] model): `[common, left, right]`. The common part
    /// keeps these waves' phases with each amplitude scaled by
    /// `sqrt(γ(n_i))`, the two independent parts get phases of their own
    /// (drawn from the generator seeded with `seed` after this road's
    /// phases) and amplitudes scaled by `sqrt(1 − γ(n_i))`; `coherence`
    /// maps `n` (cycles/m) to γ ∈ [0, 1].
    pub(super) fn two_track_parts(
        &self,
        seed: u64,
        coherence: impl Fn(f64) -> f64,
    ) -> [Generator; 3] {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in &self.phase_rad {
            rng.random::<f64>();
        }
        let gamma: Vec<f64> = self
            .k_rad_m
            .iter()
            .map(|k| coherence(k / TAU).clamp(0.0, 1.0))
            .collect();
        let part = |share: &dyn Fn(f64) -> f64, phase_rad: Vec<f64>| Generator {
            k_rad_m: self.k_rad_m.clone(),
            amp_m: self
                .amp_m
                .iter()
                .zip(&gamma)
                .map(|(a, &g)| a * share(g).sqrt())
                .collect(),
            phase_rad,
            n_max_cycles_m: self.n_max_cycles_m,
            fade_in_m: self.fade_in_m,
        };
        let mut own = || -> Vec<f64> {
            (0..self.phase_rad.len())
                .map(|_| TAU * rng.random::<f64>())
                .collect()
        };
        let (left, right) = (own(), own());
        [
            part(&|g| g, self.phase_rad.clone()),
            part(&|g| 1.0 - g, left),
            part(&|g| 1.0 - g, right),
        ]
    }

    /// The sum of sinusoids at `x0_m + j·dx_m`, j = 0..n, no fade.
    fn sum(&self, x0_m: f64, dx_m: f64, n: usize) -> Vec<f64> {
        let mut out = vec![0.0; n];
        for ((&k, &a), &phi) in self.k_rad_m.iter().zip(&self.amp_m).zip(&self.phase_rad) {
            let (s_step, c_step) = (k * dx_m).sin_cos();
            for (block, chunk) in out.chunks_mut(ANCHOR_EVERY).enumerate() {
                let x = x0_m + (block * ANCHOR_EVERY) as f64 * dx_m;
                let (mut s, mut c) = (k * x + phi).sin_cos();
                for z in chunk {
                    *z += a * c;
                    let c_next = c * c_step - s * s_step;
                    s = s * c_step + c * s_step;
                    c = c_next;
                }
            }
        }
        out
    }

    /// Road heights at `x0_m + i·dx_m`, i = 0..n, m, faded in from x = 0.
    pub(super) fn sample(&self, x0_m: f64, dx_m: f64, n: usize) -> Vec<f64> {
        let ratio = ((1.0 / (POINTS_PER_WAVE * self.n_max_cycles_m)) / dx_m).floor();
        let m = (ratio as usize).max(1);
        let mut z = if m == 1 {
            self.sum(x0_m, dx_m, n)
        } else {
            // Coarse point j at x0 + (j − 1)·m·dx; fine point i lies between
            // coarse 1 + i/m and 2 + i/m.
            let nc = n.saturating_sub(1) / m + 4;
            let coarse = self.sum(x0_m - m as f64 * dx_m, m as f64 * dx_m, nc);
            let weights: Vec<[f64; 4]> = (0..m).map(|r| catmull_rom(r as f64 / m as f64)).collect();
            (0..n)
                .map(|i| {
                    let j = 1 + i / m;
                    let w = &weights[i % m];
                    w[0] * coarse[j - 1]
                        + w[1] * coarse[j]
                        + w[2] * coarse[j + 1]
                        + w[3] * coarse[j + 2]
                })
                .collect()
        };
        if self.fade_in_m > 0.0 {
            for (i, zi) in z.iter_mut().enumerate() {
                let x = x0_m + i as f64 * dx_m;
                if x >= self.fade_in_m {
                    break;
                }
                *zi *= if x <= 0.0 {
                    0.0
                } else {
                    0.5 * (1.0 - (PI * x / self.fade_in_m).cos())
                };
            }
        }
        z
    }
}

/// Catmull-Rom weights of points p0..p3 at `t` ∈ [0, 1) between p1 and p2.
fn catmull_rom(t: f64) -> [f64; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    [
        0.5 * (-t + 2.0 * t2 - t3),
        0.5 * (2.0 - 5.0 * t2 + 3.0 * t3),
        0.5 * (t + 4.0 * t2 - 3.0 * t3),
        0.5 * (-t2 + t3),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_levels_follow_iso_8608() {
        assert_eq!(iso8608_gd0_m3("A").unwrap(), 16e-6);
        assert!((iso8608_gd0_m3("C").unwrap() - 256e-6).abs() < 1e-18);
        assert!((iso8608_gd0_m3("H").unwrap() - 262_144e-6).abs() < 1e-15);
        let e = iso8608_gd0_m3("Z").unwrap_err().to_string();
        assert!(e.contains("class = \"Z\"") && e.contains("\"H\""), "{e}");
    }

    #[test]
    fn waves_carry_the_class_variance() {
        // Σ a_i²/2 = ∫ G_d dn = G0·n0²·(1/n_min − 1/n_max).
        let g = Generator::new("C", 3, 0.011, 2.83, 500, WaveSpacing::Log, 0.0, 0.005).unwrap();
        let var: f64 = g.amp_m.iter().map(|a| a * a / 2.0).sum();
        let expect = 256e-6 * 0.01 * (1.0 / 0.011 - 1.0 / 2.83);
        assert!((var / expect - 1.0).abs() < 1e-9, "{var} vs {expect}");
    }

    #[test]
    fn interpolated_grid_matches_the_direct_sum() {
        let g = Generator::new("D", 9, 0.011, 2.83, 300, WaveSpacing::Log, 0.0, 0.005).unwrap();
        let fine = g.sample(-0.3, 0.005, 4000);
        let direct = g.sum(-0.3, 0.005, 4000);
        let rms = (direct.iter().map(|z| z * z).sum::<f64>() / 4000.0).sqrt();
        let err = fine
            .iter()
            .zip(&direct)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 0.01 * rms, "max error {err} vs rms {rms}");
    }

    #[test]
    fn rotating_phasors_stay_on_the_exact_cosines() {
        let g = Generator::new("B", 1, 0.5, 2.0, 3, WaveSpacing::Linear, 0.0, 0.005).unwrap();
        let z = g.sum(2.0, 0.005, 5000);
        let i = 4321;
        let x = 2.0 + i as f64 * 0.005;
        let exact: f64 = (0..3)
            .map(|w| g.amp_m[w] * (g.k_rad_m[w] * x + g.phase_rad[w]).cos())
            .sum();
        assert!((z[i] - exact).abs() < 1e-12, "{} vs {exact}", z[i]);
    }
}
