//! ISO 2631-1 frequency weighting Wk (vertical whole-body vibration).
//!
//! `Wk(s) = H_h·H_l·H_t·H_s` with the sections of model.md:
//! band limiting `H_h` (high-pass, 0.4 Hz, Q = 1/√2) and `H_l` (low-pass,
//! 100 Hz, Q = 1/√2), acceleration-velocity transition `H_t` (f3 = f4 =
//! 12.5 Hz, Q4 = 0.63) and upward step `H_s` (f5 = 2.37 Hz, Q5 = 0.91,
//! f6 = 3.35 Hz, Q6 = 0.91). [`wk_gain`] is the exact analogue magnitude.
//!
//! [`WkFilter`] is its discrete form: one biquad per section, each by the
//! bilinear transform `s = K·(1 − z⁻¹)/(1 + z⁻¹)` prewarped at the section's
//! characteristic frequency `f_p`, `K = 2π f_p / tan(π f_p / fs)`, so each
//! section's corner (or resonance) lands at the right frequency: `f1` for
//! `H_h`, `f2` for `H_l`, `f4` for `H_t`, and `sqrt(f5·f6)` for `H_s` (whose
//! numerator and denominator corners are close, so one K serves both). A
//! corner at or above Nyquist is clamped to 0.45·fs for the prewarp.
//! Filtering is allocation-free; transposed direct form II.
use std::f64::consts::{FRAC_1_SQRT_2, PI, TAU};

const F1_HZ: f64 = 0.4;
const F2_HZ: f64 = 100.0;
const Q1: f64 = FRAC_1_SQRT_2;
const Q2: f64 = FRAC_1_SQRT_2;
const F3_HZ: f64 = 12.5;
const F4_HZ: f64 = 12.5;
const Q4: f64 = 0.63;
const F5_HZ: f64 = 2.37;
const Q5: f64 = 0.91;
const F6_HZ: f64 = 3.35;
const Q6: f64 = 0.91;

/// An analogue second-order section `(b0 s² + b1 s + b2)/(a0 s² + a1 s + a2)`
/// and the frequency it is prewarped at.
struct Analog {
    b: [f64; 3],
    a: [f64; 3],
    prewarp_hz: f64,
}

fn sections() -> [Analog; 4] {
    let w1 = TAU * F1_HZ;
    let w2 = TAU * F2_HZ;
    let w3 = TAU * F3_HZ;
    let w4 = TAU * F4_HZ;
    let w5 = TAU * F5_HZ;
    let w6 = TAU * F6_HZ;
    [
        // H_h = s² / (s² + ω1 s/Q1 + ω1²)
        Analog {
            b: [1.0, 0.0, 0.0],
            a: [1.0, w1 / Q1, w1 * w1],
            prewarp_hz: F1_HZ,
        },
        // H_l = ω2² / (s² + ω2 s/Q2 + ω2²)
        Analog {
            b: [0.0, 0.0, w2 * w2],
            a: [1.0, w2 / Q2, w2 * w2],
            prewarp_hz: F2_HZ,
        },
        // H_t = (1 + s/ω3) / (1 + s/(Q4 ω4) + s²/ω4²)
        Analog {
            b: [0.0, 1.0 / w3, 1.0],
            a: [1.0 / (w4 * w4), 1.0 / (Q4 * w4), 1.0],
            prewarp_hz: F4_HZ,
        },
        // H_s = (s² + ω5 s/Q5 + ω5²) / (s² + ω6 s/Q6 + ω6²)
        Analog {
            b: [1.0, w5 / Q5, w5 * w5],
            a: [1.0, w6 / Q6, w6 * w6],
            prewarp_hz: (F5_HZ * F6_HZ).sqrt(),
        },
    ]
}

/// The four analogue sections of Wk, `(numerator, denominator)` as
/// `[c0, c1, c2]` of `c0 s² + c1 s + c2`, in the order `H_h, H_l, H_t, H_s`
/// (for a continuous state-space realisation, [`crate::bound`]).
pub fn wk_sections() -> [([f64; 3], [f64; 3]); 4] {
    sections().map(|s| (s.b, s.a))
}

/// |p(jω)| for p(s) = c0 s² + c1 s + c2.
fn quad_mag(c: &[f64; 3], w: f64) -> f64 {
    (c[2] - c[0] * w * w).hypot(c[1] * w)
}

/// Magnitude of the analogue Wk weighting at `f_hz` (dimensionless).
pub fn wk_gain(f_hz: f64) -> f64 {
    let w = TAU * f_hz;
    sections()
        .iter()
        .map(|s| quad_mag(&s.b, w) / quad_mag(&s.a, w))
        .product()
}

/// One discrete biquad, transposed direct form II.
#[derive(Clone, Copy, Debug)]
struct Biquad {
    b: [f64; 3],
    a1: f64,
    a2: f64,
    s1: f64,
    s2: f64,
}

impl Biquad {
    fn bilinear(sec: &Analog, fs_hz: f64) -> Biquad {
        let fp = sec.prewarp_hz.min(0.45 * fs_hz);
        let k = TAU * fp / (PI * fp / fs_hz).tan();
        let k2 = k * k;
        let [b0, b1, b2] = sec.b;
        let [a0, a1, a2] = sec.a;
        let d0 = a0 * k2 + a1 * k + a2;
        let d1 = 2.0 * (a2 - a0 * k2);
        let d2 = a0 * k2 - a1 * k + a2;
        let n0 = b0 * k2 + b1 * k + b2;
        let n1 = 2.0 * (b2 - b0 * k2);
        let n2 = b0 * k2 - b1 * k + b2;
        Biquad {
            b: [n0 / d0, n1 / d0, n2 / d0],
            a1: d1 / d0,
            a2: d2 / d0,
            s1: 0.0,
            s2: 0.0,
        }
    }

    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.s1;
        self.s1 = self.b[1] * x - self.a1 * y + self.s2;
        self.s2 = self.b[2] * x - self.a2 * y;
        y
    }
}

/// The Wk weighting as a causal discrete filter at a fixed sample rate.
#[derive(Clone, Debug)]
pub struct WkFilter {
    stages: [Biquad; 4],
    fs_hz: f64,
}

impl WkFilter {
    /// A filter for samples at `fs_hz`, state at rest.
    ///
    /// # Panics
    /// If `fs_hz` is not finite and > 0.
    pub fn new(fs_hz: f64) -> WkFilter {
        assert!(
            fs_hz.is_finite() && fs_hz > 0.0,
            "WkFilter: sample rate must be finite and > 0 Hz, got {fs_hz}"
        );
        let s = sections();
        WkFilter {
            stages: [
                Biquad::bilinear(&s[0], fs_hz),
                Biquad::bilinear(&s[1], fs_hz),
                Biquad::bilinear(&s[2], fs_hz),
                Biquad::bilinear(&s[3], fs_hz),
            ],
            fs_hz,
        }
    }

    /// Weighted value of the next sample `x` (same unit as `x`).
    #[inline]
    pub fn filter(&mut self, x: f64) -> f64 {
        self.stages.iter_mut().fold(x, |v, st| st.step(v))
    }

    /// Back to rest (all states 0).
    pub fn reset(&mut self) {
        for st in &mut self.stages {
            st.s1 = 0.0;
            st.s2 = 0.0;
        }
    }

    /// The sample rate it was built for, Hz.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// Magnitude of the discrete filter's frequency response at `f_hz`
    /// (evaluated from the coefficients, not by simulation).
    pub fn gain(&self, f_hz: f64) -> f64 {
        let w = TAU * f_hz / self.fs_hz;
        let (c1, s1) = (w.cos(), -w.sin());
        let (c2, s2) = ((2.0 * w).cos(), -(2.0 * w).sin());
        self.stages
            .iter()
            .map(|st| {
                let nr = st.b[0] + st.b[1] * c1 + st.b[2] * c2;
                let ni = st.b[1] * s1 + st.b[2] * s2;
                let dr = 1.0 + st.a1 * c1 + st.a2 * c2;
                let di = st.a1 * s1 + st.a2 * s2;
                nr.hypot(ni) / dr.hypot(di)
            })
            .product()
    }
}
