//! The tyre envelope: what a point contact sees of a road under a real tyre.
//!
//! A rigid circle of radius `R` rolling on the profile `z(ξ)` has its lowest
//! point at `z_env(x) = max over |ξ − x| ≤ R of z(ξ) + sqrt(R² − (ξ − x)²) − R`.
//! Steps become circular arcs whose slope is at most
//! `sqrt(2Rh − h²)/(R − h)` for a step of height `h < R`, so a square edge
//! gives a finite road rate, and a hole narrower than `2·sqrt(2Rd − d²)` is
//! not felt to its full depth `d`.
//!
//! Computed on the sample grid itself (the caller's `dx`, 5 mm for roads):
//! exact at the grid points for the sampled profile, O(N·R/dx). Pure, no I/O.

/// Grid points on each side that the envelope of radius `radius_m` reaches.
pub(super) fn half_width(dx_m: f64, radius_m: f64) -> usize {
    if radius_m > 0.0 {
        (radius_m / dx_m).floor() as usize
    } else {
        0
    }
}

/// Upper envelope of a circle of `radius_m` rolling on `raw` (heights, m, on
/// a uniform grid of step `dx_m`). Near the ends the window is cut off, so
/// pad the input by `radius_m` on both sides if the ends matter.
/// `radius_m = 0` returns the profile unchanged.
///
/// # Panics
/// If `dx_m` is not > 0.
pub fn tyre_envelope(raw: &[f64], dx_m: f64, radius_m: f64) -> Vec<f64> {
    assert!(
        dx_m > 0.0,
        "tyre_envelope: grid step must be > 0, got {dx_m}"
    );
    let w = half_width(dx_m, radius_m);
    if w == 0 {
        return raw.to_vec();
    }
    // Drop of the circle below its lowest point, j cells off centre (≤ 0).
    let drop: Vec<f64> = (0..=w)
        .map(|j| {
            let d = j as f64 * dx_m;
            (radius_m * radius_m - d * d).max(0.0).sqrt() - radius_m
        })
        .collect();
    let n = raw.len();
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut best = raw[i];
        let lo = i.saturating_sub(w);
        let hi = (i + w).min(n - 1);
        for (k, &z) in (lo..).zip(&raw[lo..=hi]) {
            let c = z + drop[k.abs_diff(i)];
            if c > best {
                best = c;
            }
        }
        out.push(best);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_becomes_an_arc_of_the_tyre() {
        let dx = 0.001;
        let r = 0.3;
        let h = 0.03;
        // Step up at x = 1 m.
        let raw: Vec<f64> = (0..2000).map(|k| if k >= 1000 { h } else { 0.0 }).collect();
        let env = tyre_envelope(&raw, dx, r);
        // 50 mm before the edge the tyre already rides on the corner.
        let d: f64 = 0.05;
        let expect = h + (r * r - d * d).sqrt() - r;
        assert!(
            (env[950] - expect).abs() < 1e-12,
            "{} vs {expect}",
            env[950]
        );
        // Far before the edge it is on the flat.
        assert_eq!(env[500], 0.0);
        assert_eq!(env[1500], h);
    }

    #[test]
    fn zero_radius_is_the_identity() {
        let raw = [0.0, 1.0, -1.0, 0.5];
        assert_eq!(tyre_envelope(&raw, 0.01, 0.0), raw.to_vec());
    }
}
