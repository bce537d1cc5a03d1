//! Power spectral density by Welch's method, with a small FFT of its own.
//!
//! Segments of `segment_len` samples, 50 % overlap, periodic Hann window,
//! segment mean removed; one-sided density `2·|X_k|²/(fs·Σw²)` (the DC and
//! Nyquist bins not doubled), averaged over segments. Units: `x`² per Hz of
//! `fs` (e.g. m³ for a profile sampled in samples/m). The transform is an
//! iterative radix-2 FFT for power-of-two lengths and a direct DFT otherwise.
//! Offline analysis: allocates, not for the control loop.
use std::f64::consts::TAU;

/// In-place FFT of (re, im); `re.len()` must be a power of two.
fn fft_radix2(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    let mut j = 0usize;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let ang = -TAU / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (s, c) = (ang * k as f64).sin_cos();
                let (a, b) = (start + k, start + k + len / 2);
                let tr = re[b] * c - im[b] * s;
                let ti = re[b] * s + im[b] * c;
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
            }
        }
        len <<= 1;
    }
}

/// |X_k|² for k = 0..=n/2 of a real signal.
fn power_spectrum(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    if n.is_power_of_two() {
        let mut re = x.to_vec();
        let mut im = vec![0.0; n];
        fft_radix2(&mut re, &mut im);
        (0..=n / 2).map(|k| re[k] * re[k] + im[k] * im[k]).collect()
    } else {
        (0..=n / 2)
            .map(|k| {
                let (mut r, mut i) = (0.0, 0.0);
                for (t, &v) in x.iter().enumerate() {
                    let (s, c) = (-TAU * ((k * t) % n) as f64 / n as f64).sin_cos();
                    r += v * c;
                    i += v * s;
                }
                r * r + i * i
            })
            .collect()
    }
}

/// Welch PSD of `x` sampled at `fs`: `(frequencies, one-sided density)`.
/// `segment_len` is cut to `x.len()` if longer; fewer than 2 samples (or
/// `fs` not > 0) give empty vectors.
pub fn welch_psd(x: &[f64], fs: f64, segment_len: usize) -> (Vec<f64>, Vec<f64>) {
    let n = segment_len.min(x.len());
    if n < 2 || fs.is_nan() || fs <= 0.0 {
        return (Vec::new(), Vec::new());
    }
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 * (1.0 - (TAU * i as f64 / n as f64).cos()))
        .collect();
    let u: f64 = window.iter().map(|w| w * w).sum();
    let hop = (n / 2).max(1);
    let mut acc = vec![0.0; n / 2 + 1];
    let mut segments = 0usize;
    let mut seg = vec![0.0; n];
    let mut start = 0;
    while start + n <= x.len() {
        let chunk = &x[start..start + n];
        let mean = chunk.iter().sum::<f64>() / n as f64;
        for ((s, &v), &w) in seg.iter_mut().zip(chunk).zip(&window) {
            *s = (v - mean) * w;
        }
        for (a, p) in acc.iter_mut().zip(power_spectrum(&seg)) {
            *a += p;
        }
        segments += 1;
        start += hop;
    }
    let scale = 1.0 / (fs * u * segments as f64);
    let last = n / 2;
    let psd = acc
        .iter()
        .enumerate()
        .map(|(k, &p)| {
            let one_sided = if k == 0 || (k == last && n.is_multiple_of(2)) {
                1.0
            } else {
                2.0
            };
            one_sided * p * scale
        })
        .collect();
    let freq = (0..=last).map(|k| k as f64 * fs / n as f64).collect();
    (freq, psd)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fft_matches_the_direct_dft() {
        let x: Vec<f64> = (0..64).map(|i| ((i * 7919) % 97) as f64 - 48.0).collect();
        let fast = power_spectrum(&x);
        let mut slow = Vec::new();
        for k in 0..=32 {
            let (mut r, mut i) = (0.0, 0.0);
            for (t, &v) in x.iter().enumerate() {
                let a = -TAU * (k * t) as f64 / 64.0;
                r += v * a.cos();
                i += v * a.sin();
            }
            slow.push(r * r + i * i);
        }
        for (a, b) in fast.iter().zip(&slow) {
            assert!((a - b).abs() < 1e-6 * b.max(1.0), "{a} vs {b}");
        }
    }

    #[test]
    fn white_noise_density_integrates_to_its_variance() {
        // Deterministic pseudo-noise, variance checked against the PSD area.
        let mut s = 12345u64;
        let x: Vec<f64> = (0..1 << 15)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let var = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
        let fs = 200.0;
        let (f, p) = welch_psd(&x, fs, 1024);
        let df = f[1] - f[0];
        let area: f64 = p.iter().sum::<f64>() * df;
        assert!((area / var - 1.0).abs() < 0.02, "{area} vs {var}");
        // A non-power-of-two segment goes through the DFT and agrees.
        let (_, p2) = welch_psd(&x[..6000], fs, 300);
        let area2: f64 = p2.iter().sum::<f64>() * fs / 300.0;
        assert!((area2 / var - 1.0).abs() < 0.05, "{area2} vs {var}");
    }
}
