//! The modal transform of the full car: four corner strokes (or body
//! accelerations, or strut forces) ⇄ heave, roll, pitch and warp. Pure
//! arithmetic on fixed arrays; built once from the geometry, no allocation.
//!
//! Corners (ISO 8855, as the plant): 0 front-left `(a, +t_f/2)`, 1
//! front-right `(a, −t_f/2)`, 2 rear-left `(−b, +t_r/2)`, 3 rear-right
//! `(−b, −t_r/2)`, `x` forward from the centre of gravity, `y` left.
//!
//! **Modes in corner metres.** So that one kind of gain (spool per metre, the
//! paper's) serves every mode, the modal coordinates are displacements at a
//! reference corner: heave `h` (m, up +), roll `r = φ·t̄/2` (m, left side up
//! +, `t̄` the mean track), pitch `p = θ·l/2` (m, nose down +, `l = a + b`)
//! and warp `w` (m). The corner displacements are `s = G·q` with the rows
//! `G_i = [1, y_i/(t̄/2), −x_i/(l/2), ω_i]`, `ω = (+¼, −¼, −¼, +¼)`; `q =
//! G⁻¹·s`. For equal tracks the warp coordinate is exactly the design
//! note's `s_FL − s_FR − s_RL + s_RR`. A modal *command* (a spool per mode)
//! goes back to the corners through the same `G`: a flow pattern that is
//! the rigid-body motion of that mode, so a heave command moves no roll.
//!
//! **Forces.** The struts' forces `F_i` act on the body as the generalised
//! forces `Gᵀ·F`; the fourth component is the warp force. It is reported as
//! `W_F = F_FL − F_FR − F_RL + F_RR` (N, `4·ω·F`): the diagonal pattern of
//! forces that no body motion balances, the one four levelling loops fight
//! over through the tyres. Corner forces for wanted modal forces (heave force
//! N, roll and pitch moments N·m, warp force N) come from `G⁻ᵀ`.
//!
//! Must not: read clocks, allocate, or know about frames.
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Number of corners.
pub const CORNERS: usize = 4;
/// Warp column of `G`: the corner pattern of one metre of warp.
const WARP: [f64; CORNERS] = [0.25, -0.25, -0.25, 0.25];

/// A geometry the transform cannot be built from.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum ModalError {
    /// A length that must be positive and finite is not.
    #[error("{name} = {value} m: must be positive and finite")]
    Length {
        /// Which length.
        name: &'static str,
        /// The value given.
        value: f64,
    },
}

/// Where the corners are, relative to the sprung centre of gravity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CarGeometry {
    /// Centre of gravity behind the front axle, m (> 0).
    pub a_m: f64,
    /// Centre of gravity ahead of the rear axle, m (> 0).
    pub b_m: f64,
    /// Front track, m (> 0).
    pub track_front_m: f64,
    /// Rear track, m (> 0).
    pub track_rear_m: f64,
}

impl Default for CarGeometry {
    /// The design note's car: a = b = 1.35 m, tracks 1.55 m.
    fn default() -> Self {
        Self {
            a_m: 1.35,
            b_m: 1.35,
            track_front_m: 1.55,
            track_rear_m: 1.55,
        }
    }
}

impl CarGeometry {
    /// `(x_i, y_i)` of corner `i` from the centre of gravity, m.
    pub fn corner_xy_m(&self, i: usize) -> (f64, f64) {
        match i {
            0 => (self.a_m, 0.5 * self.track_front_m),
            1 => (self.a_m, -0.5 * self.track_front_m),
            2 => (-self.b_m, 0.5 * self.track_rear_m),
            _ => (-self.b_m, -0.5 * self.track_rear_m),
        }
    }

    /// Mean track, m.
    pub fn mean_track_m(&self) -> f64 {
        0.5 * (self.track_front_m + self.track_rear_m)
    }

    /// Wheelbase, m.
    pub fn wheelbase_m(&self) -> f64 {
        self.a_m + self.b_m
    }

    fn check(&self) -> Result<(), ModalError> {
        for (name, value) in [
            ("a_m", self.a_m),
            ("b_m", self.b_m),
            ("track_front_m", self.track_front_m),
            ("track_rear_m", self.track_rear_m),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ModalError::Length { name, value });
            }
        }
        Ok(())
    }
}

/// Modal coordinates, all in corner metres (see the module doc), or a spool
/// command per mode.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Modes {
    /// Heave, m, up +.
    pub heave: f64,
    /// Roll at the corner, m (`φ·t̄/2`), left side up +.
    pub roll: f64,
    /// Pitch at the corner, m (`θ·l/2`), nose down +.
    pub pitch: f64,
    /// Warp, m (`s_FL − s_FR − s_RL + s_RR` for equal tracks).
    pub warp: f64,
}

impl Modes {
    /// As `[heave, roll, pitch, warp]`.
    pub fn to_array(self) -> [f64; CORNERS] {
        [self.heave, self.roll, self.pitch, self.warp]
    }

    /// From `[heave, roll, pitch, warp]`.
    pub fn from_array(v: [f64; CORNERS]) -> Self {
        Self {
            heave: v[0],
            roll: v[1],
            pitch: v[2],
            warp: v[3],
        }
    }
}

/// Modal forces on the body.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ModalForces {
    /// Total vertical force, N, up +.
    pub heave_n: f64,
    /// Roll moment, N·m, left side up +.
    pub roll_n_m: f64,
    /// Pitch moment, N·m, nose down +.
    pub pitch_n_m: f64,
    /// Warp force `F_FL − F_FR − F_RL + F_RR`, N.
    pub warp_n: f64,
}

/// `G` and `G⁻¹` of a geometry. See the module doc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModalTransform {
    geometry: CarGeometry,
    /// `s = g·q`.
    g: [[f64; CORNERS]; CORNERS],
    /// `q = g_inv·s`.
    g_inv: [[f64; CORNERS]; CORNERS],
    half_track_m: f64,
    half_base_m: f64,
}

fn mat_vec(m: &[[f64; CORNERS]; CORNERS], v: &[f64; CORNERS]) -> [f64; CORNERS] {
    std::array::from_fn(|i| (0..CORNERS).map(|j| m[i][j] * v[j]).sum())
}

fn mat_t_vec(m: &[[f64; CORNERS]; CORNERS], v: &[f64; CORNERS]) -> [f64; CORNERS] {
    std::array::from_fn(|i| (0..CORNERS).map(|j| m[j][i] * v[j]).sum())
}

/// Gauss–Jordan inverse with partial pivoting; `None` when singular.
fn invert(m: &[[f64; CORNERS]; CORNERS]) -> Option<[[f64; CORNERS]; CORNERS]> {
    let mut a = *m;
    let mut inv: [[f64; CORNERS]; CORNERS] =
        std::array::from_fn(|i| std::array::from_fn(|j| f64::from(u8::from(i == j))));
    for col in 0..CORNERS {
        let piv = (col..CORNERS).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if a[piv][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, piv);
        inv.swap(col, piv);
        let d = a[col][col];
        for j in 0..CORNERS {
            a[col][j] /= d;
            inv[col][j] /= d;
        }
        for r in 0..CORNERS {
            if r != col {
                let f = a[r][col];
                for j in 0..CORNERS {
                    a[r][j] -= f * a[col][j];
                    inv[r][j] -= f * inv[col][j];
                }
            }
        }
    }
    Some(inv)
}

impl ModalTransform {
    /// Build the transform of a geometry (lengths positive and finite).
    pub fn new(geometry: &CarGeometry) -> Result<Self, ModalError> {
        geometry.check()?;
        let half_track_m = 0.5 * geometry.mean_track_m();
        let half_base_m = 0.5 * geometry.wheelbase_m();
        let g: [[f64; CORNERS]; CORNERS] = std::array::from_fn(|i| {
            let (x, y) = geometry.corner_xy_m(i);
            [1.0, y / half_track_m, -x / half_base_m, WARP[i]]
        });
        // Four distinct corners on a positive wheelbase and tracks: never
        // singular; the check keeps the error path honest anyway.
        let g_inv = invert(&g).ok_or(ModalError::Length {
            name: "wheelbase_m",
            value: geometry.wheelbase_m(),
        })?;
        Ok(Self {
            geometry: *geometry,
            g,
            g_inv,
            half_track_m,
            half_base_m,
        })
    }

    /// The geometry it was built from.
    pub fn geometry(&self) -> &CarGeometry {
        &self.geometry
    }

    /// Four corner values (strokes, body accelerations) → modes.
    pub fn to_modes(&self, corners: &[f64; CORNERS]) -> Modes {
        Modes::from_array(mat_vec(&self.g_inv, corners))
    }

    /// Modes (or a spool command per mode) → the four corners.
    pub fn to_corners(&self, modes: &Modes) -> [f64; CORNERS] {
        mat_vec(&self.g, &modes.to_array())
    }

    /// Roll in corner metres → rad.
    pub fn roll_rad(&self, roll_m: f64) -> f64 {
        roll_m / self.half_track_m
    }

    /// Pitch in corner metres → rad.
    pub fn pitch_rad(&self, pitch_m: f64) -> f64 {
        pitch_m / self.half_base_m
    }

    /// Strut forces on the body → modal forces.
    pub fn forces_to_modes(&self, f_n: &[f64; CORNERS]) -> ModalForces {
        let q = mat_t_vec(&self.g, f_n);
        ModalForces {
            heave_n: q[0],
            roll_n_m: q[1] * self.half_track_m,
            pitch_n_m: q[2] * self.half_base_m,
            warp_n: 4.0 * q[3],
        }
    }

    /// The corner forces that make the wanted modal forces: `G⁻ᵀ·Q`.
    pub fn modes_to_forces(&self, m: &ModalForces) -> [f64; CORNERS] {
        let q = [
            m.heave_n,
            m.roll_n_m / self.half_track_m,
            m.pitch_n_m / self.half_base_m,
            0.25 * m.warp_n,
        ];
        mat_t_vec(&self.g_inv, &q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn asym() -> CarGeometry {
        CarGeometry {
            a_m: 1.1,
            b_m: 1.6,
            track_front_m: 1.58,
            track_rear_m: 1.52,
        }
    }

    #[test]
    fn strokes_round_trip_through_the_modes() {
        for g in [CarGeometry::default(), asym()] {
            let t = ModalTransform::new(&g).unwrap();
            let s = [0.011, -0.004, 0.007, 0.002];
            let back = t.to_corners(&t.to_modes(&s));
            for i in 0..CORNERS {
                assert!((back[i] - s[i]).abs() < 1e-15, "{back:?} vs {s:?}");
            }
        }
    }

    #[test]
    fn rigid_body_motion_has_no_warp_and_the_right_angles() {
        let g = asym();
        let t = ModalTransform::new(&g).unwrap();
        let (z, phi, theta) = (0.01, 0.02, -0.015);
        let s: [f64; CORNERS] = std::array::from_fn(|i| {
            let (x, y) = g.corner_xy_m(i);
            z + y * phi - x * theta
        });
        let m = t.to_modes(&s);
        assert!((m.heave - z).abs() < 1e-15);
        assert!((t.roll_rad(m.roll) - phi).abs() < 1e-14);
        assert!((t.pitch_rad(m.pitch) - theta).abs() < 1e-14);
        assert!(m.warp.abs() < 1e-15, "{m:?}");
    }

    #[test]
    fn warp_is_the_design_notes_diagonal_for_equal_tracks() {
        let t = ModalTransform::new(&CarGeometry::default()).unwrap();
        let s = [0.003, 0.001, -0.002, 0.0005];
        let w = s[0] - s[1] - s[2] + s[3];
        assert!((t.to_modes(&s).warp - w).abs() < 1e-15);
        // One metre of warp command: +¼ on the diagonal FL–RR, −¼ on FR–RL.
        let u = t.to_corners(&Modes {
            warp: 1.0,
            ..Modes::default()
        });
        assert_eq!(u, [0.25, -0.25, -0.25, 0.25]);
    }

    #[test]
    fn forces_round_trip_and_the_warp_force_is_the_diagonal() {
        for g in [CarGeometry::default(), asym()] {
            let t = ModalTransform::new(&g).unwrap();
            let f = [3100.0, 2900.0, 2500.0, 2650.0];
            let m = t.forces_to_modes(&f);
            assert!((m.heave_n - f.iter().sum::<f64>()).abs() < 1e-9);
            let roll: f64 = (0..4).map(|i| g.corner_xy_m(i).1 * f[i]).sum();
            let pitch: f64 = (0..4).map(|i| -g.corner_xy_m(i).0 * f[i]).sum();
            assert!((m.roll_n_m - roll).abs() < 1e-9, "{m:?}");
            assert!((m.pitch_n_m - pitch).abs() < 1e-9, "{m:?}");
            assert!((m.warp_n - (f[0] - f[1] - f[2] + f[3])).abs() < 1e-9);
            let back = t.modes_to_forces(&m);
            for i in 0..CORNERS {
                assert!((back[i] - f[i]).abs() < 1e-9, "{back:?}");
            }
        }
    }

    #[test]
    fn a_bad_geometry_is_a_typed_error() {
        let g = CarGeometry {
            track_rear_m: 0.0,
            ..CarGeometry::default()
        };
        assert_eq!(
            ModalTransform::new(&g),
            Err(ModalError::Length {
                name: "track_rear_m",
                value: 0.0
            })
        );
        let g = CarGeometry {
            a_m: f64::NAN,
            ..CarGeometry::default()
        };
        assert!(ModalTransform::new(&g).is_err());
    }
}
