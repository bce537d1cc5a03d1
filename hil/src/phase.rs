//! The HIL plant's phase to the controller: where in hpsd's period the
//! plant samples, so that a HIL run has the ordering of the offline lockstep.
//!
//! hps-sim runs the plant's step, then the controller's tick on the new
//! sample, then applies its command from the next step on. On a bus the two
//! processes run on their own fixed-rate tickers of the same period, and the
//! HIL run reproduces the simulation only if every controller tick falls
//! between the plant's sample and its next step. Where it falls depends on
//! when the two processes happened to start: a tick just before the sample
//! makes the loop one period slower than the simulation, and one close to it
//! slips now and then. So at start the plant listens to the controller's
//! valve commands, finds the phase they are sent at ([`phase_of`]), and puts
//! its own deadlines half a period after it ([`first_deadline`]): the
//! controller then ticks half a period after each sample, as far from both
//! edges as it can be.
//!
//! Pure: the caller passes the receive times and the clock reading.

/// The phase of `times_ns` on a grid of `period_ns`, in `[0, period_ns)`:
/// the circular mean of `t mod period`, so a phase near the wrap (some
/// times just below a multiple of the period, some just above) is found
/// correctly. `None` without times.
pub fn phase_of(times_ns: &[i64], period_ns: i64) -> Option<i64> {
    if times_ns.is_empty() || period_ns <= 0 {
        return None;
    }
    let w = std::f64::consts::TAU / period_ns as f64;
    let (s, c) = times_ns.iter().fold((0.0, 0.0), |(s, c), &t| {
        let a = (t.rem_euclid(period_ns)) as f64 * w;
        (s + a.sin(), c + a.cos())
    });
    let phase = (s.atan2(c) / w).round() as i64;
    Some(phase.rem_euclid(period_ns))
}

/// How far the phases of `times_ns` scatter around their [`phase_of`], ns:
/// the largest circular distance of one from it.
pub fn phase_spread_ns(times_ns: &[i64], period_ns: i64) -> Option<i64> {
    let p = phase_of(times_ns, period_ns)?;
    times_ns
        .iter()
        .map(|&t| {
            let d = (t - p).rem_euclid(period_ns);
            d.min(period_ns - d)
        })
        .max()
}

/// The first deadline after `now_ns + period_ns` that lies `offset_ns`
/// after the phase `phase_ns` on the grid of `period_ns`.
pub fn first_deadline(now_ns: i64, period_ns: i64, phase_ns: i64, offset_ns: i64) -> i64 {
    let target = (phase_ns + offset_ns).rem_euclid(period_ns);
    let earliest = now_ns + period_ns;
    let k = (earliest - target).div_euclid(period_ns) + 1;
    let d = target + k * period_ns;
    debug_assert!(d > earliest && d <= earliest + period_ns);
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: i64 = 1_000_000;

    #[test]
    fn phase_of_a_steady_sender() {
        let times: Vec<i64> = (0..20).map(|k| 5 * T + k * T + 250_000).collect();
        assert_eq!(phase_of(&times, T), Some(250_000));
        assert_eq!(phase_spread_ns(&times, T), Some(0));
        assert_eq!(phase_of(&[], T), None);
    }

    #[test]
    fn phase_near_the_wrap_is_not_averaged_to_the_middle() {
        // Jitter around a phase of 0: 999.9 us and 0.1 us. A plain mean of
        // `t mod T` would say 500 us, the opposite of the truth.
        let times = [
            3 * T - 100_000,
            4 * T + 100_000,
            5 * T - 100_000,
            6 * T + 100_000,
        ];
        let p = phase_of(&times, T).unwrap();
        assert!(p <= 1 || p >= T - 1, "{p}");
        assert_eq!(phase_spread_ns(&times, T), Some(100_000));
    }

    #[test]
    fn first_deadline_is_on_the_grid_half_a_period_after_the_phase() {
        for now in [
            0,
            123_456,
            7 * T + 999_999,
            7 * T + 250_000,
            7 * T + 750_000,
        ] {
            let d = first_deadline(now, T, 250_000, T / 2);
            assert_eq!(d.rem_euclid(T), 750_000, "now {now}");
            assert!(d > now + T && d <= now + 2 * T, "now {now}: {d}");
        }
        // An offset past a period wraps.
        assert_eq!(first_deadline(0, T, 800_000, T / 2).rem_euclid(T), 300_000);
    }
}
