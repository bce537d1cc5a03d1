//! The bus budget: how much of the CAN bus one quarter car's traffic takes.
//!
//! Pure arithmetic for `hpsd --check-config`: frames per second of each
//! message this controller's corner puts on the bus (or reads from it), bits
//! per frame, and the load as a fraction of the bitrate. Must not: do I/O or
//! read the configuration file (it takes plain rates; `config` fills them in).
//!
//! # Bits per classic CAN frame (11-bit identifier, `n` data bytes)
//! - Fixed fields: SOF 1, identifier 11, RTR 1, IDE 1, r0 1, DLC 4, CRC 15,
//!   CRC delimiter 1, ACK slot and delimiter 2, EOF 7 = 44 bits, plus the
//!   3-bit interframe space before the next frame can start:
//!   **nominal = 8·n + 47** (111 bits for 8 bytes).
//! - Bit stuffing applies from SOF to the end of the CRC, 34 + 8·n bits; in
//!   the worst case the first stuff bit comes after 5 equal bits and one more
//!   after every 4 further bits, so at most ⌊(34 + 8·n − 1)/4⌋ stuff bits:
//!   **worst case = 8·n + 47 + ⌊(34 + 8·n − 1)/4⌋** (135 bits for 8 bytes).
//!
//! The load uses the worst case (what has to fit); the nominal figure is
//! reported beside it.
use super::{message_spec, MessageKind};
use std::fmt;

/// Bits of a classic standard-identifier CAN frame with `data_bytes` of
/// payload, without stuffing, including the 3-bit interframe space.
pub const fn frame_bits_nominal(data_bytes: u32) -> u32 {
    8 * data_bytes + 47
}

/// Largest number of stuff bits in such a frame: ⌊(34 + 8·n − 1)/4⌋.
pub const fn stuff_bits_worst(data_bytes: u32) -> u32 {
    (34 + 8 * data_bytes - 1) / 4
}

/// Bits of such a frame with worst-case stuffing, interframe space included.
pub const fn frame_bits_worst(data_bytes: u32) -> u32 {
    frame_bits_nominal(data_bytes) + stuff_bits_worst(data_bytes)
}

/// What the budget is computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BudgetInput {
    /// Corner-sensor frame rate, Hz (by default the control rate).
    pub sensor_rate_hz: f64,
    /// Control rate, Hz: one valve command per cycle.
    pub control_rate_hz: f64,
    /// Controller-status frame rate, Hz.
    pub status_rate_hz: f64,
    /// Bus bitrate, bit/s.
    pub bitrate_bps: u32,
    /// Load (fraction of the bitrate, worst case) above which to warn, (0, 1].
    pub warn_fraction: f64,
}

/// One message's share of the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BudgetRow {
    /// Which message.
    pub kind: MessageKind,
    /// Frames per second, Hz.
    pub rate_hz: f64,
    /// Bits per frame, nominal (no stuffing).
    pub bits_nominal: u32,
    /// Bits per frame, worst-case stuffing.
    pub bits_worst: u32,
    /// Worst-case bits per second, bit/s.
    pub bit_rate_bps: f64,
    /// Share of the bitrate, fraction (worst case).
    pub share: f64,
}

/// The bus budget of one quarter car.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Corner sensors, valve command, strut pressures, status, ride request.
    pub rows: [BudgetRow; 5],
    /// Bus bitrate, bit/s.
    pub bitrate_bps: u32,
    /// Total load with worst-case stuffing, fraction of the bitrate.
    pub load_worst: f64,
    /// Total load without stuffing, fraction of the bitrate.
    pub load_nominal: f64,
    /// Warning limit, fraction.
    pub warn_fraction: f64,
}

impl Budget {
    /// The frames per second of every message, from the DBC's lengths and,
    /// for the messages whose rate the daemon does not set (strut pressures,
    /// ride request), the DBC's cycle times (10 ms → 100 Hz, 100 ms → 10 Hz).
    pub fn compute(input: &BudgetInput) -> Budget {
        let fixed = |k: MessageKind| 1000.0 / message_spec(k).cycle_time_ms as f64;
        let rates = [
            (MessageKind::CornerSensors, input.sensor_rate_hz),
            (MessageKind::ValveCommand, input.control_rate_hz),
            (
                MessageKind::StrutPressures,
                fixed(MessageKind::StrutPressures),
            ),
            (MessageKind::ControllerStatus, input.status_rate_hz),
            (MessageKind::RideRequest, fixed(MessageKind::RideRequest)),
        ];
        let bitrate = input.bitrate_bps as f64;
        let row = |(kind, rate_hz): (MessageKind, f64)| {
            let n = message_spec(kind).dlc as u32;
            let bits_worst = frame_bits_worst(n);
            let bit_rate_bps = rate_hz * bits_worst as f64;
            BudgetRow {
                kind,
                rate_hz,
                bits_nominal: frame_bits_nominal(n),
                bits_worst,
                bit_rate_bps,
                share: bit_rate_bps / bitrate,
            }
        };
        let rows = rates.map(row);
        let load_worst = rows.iter().map(|r| r.share).sum();
        let load_nominal = rows
            .iter()
            .map(|r| r.rate_hz * r.bits_nominal as f64)
            .sum::<f64>()
            / bitrate;
        Budget {
            rows,
            bitrate_bps: input.bitrate_bps,
            load_worst,
            load_nominal,
            warn_fraction: input.warn_fraction,
        }
    }

    /// Whether the worst-case load is above the warning limit.
    pub fn over_limit(&self) -> bool {
        self.load_worst > self.warn_fraction
    }
}

/// The table, as `#` comment lines (so `--check-config` output stays TOML):
/// one row per message, the total, and a warning line when over the limit.
impl fmt::Display for Budget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "# bus budget (classic CAN, worst-case stuffing; nominal without):"
        )?;
        writeln!(
            f,
            "# {:<18} {:>9} {:>13} {:>10} {:>7}",
            "message", "rate/Hz", "bits/frame", "bit/s", "share"
        )?;
        for r in &self.rows {
            let bits = format!("{} ({})", r.bits_worst, r.bits_nominal);
            writeln!(
                f,
                "# {:<18} {:>9.1} {:>13} {:>10.0} {:>6.1}%",
                format!("{:?}", r.kind),
                r.rate_hz,
                bits,
                r.bit_rate_bps,
                100.0 * r.share
            )?;
        }
        writeln!(
            f,
            "# bus load: {:.1} % of {} bit/s worst case ({:.1} % nominal), limit {:.1} %",
            100.0 * self.load_worst,
            self.bitrate_bps,
            100.0 * self.load_nominal,
            100.0 * self.warn_fraction
        )?;
        if self.over_limit() {
            writeln!(
                f,
                "# warning: bus load {:.1} % is over can.bus_load_warn = {:.1} %: \
                 lower cycle.rate_hz or status.rate_hz, or raise can.bitrate_bps",
                100.0 * self.load_worst,
                100.0 * self.warn_fraction
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quarter_car(bitrate_bps: u32) -> Budget {
        Budget::compute(&BudgetInput {
            sensor_rate_hz: 1000.0,
            control_rate_hz: 1000.0,
            status_rate_hz: 10.0,
            bitrate_bps,
            warn_fraction: 0.6,
        })
    }

    #[test]
    fn eight_byte_frame_is_111_bits_nominal_and_135_worst() {
        assert_eq!(frame_bits_nominal(8), 111);
        assert_eq!(stuff_bits_worst(8), 24);
        assert_eq!(frame_bits_worst(8), 135);
        // Empty frame: 47 bits, ⌊33/4⌋ = 8 stuff bits.
        assert_eq!(frame_bits_worst(0), 55);
    }

    #[test]
    fn quarter_car_at_1_khz_matches_the_protocol_figures() {
        let b = quarter_car(500_000);
        let frames: f64 = b.rows.iter().map(|r| r.rate_hz).sum();
        assert_eq!(frames, 2120.0);
        // protocol.md: ≈ 57 % of 500 kbit/s, 28 % of 1 Mbit/s.
        assert!((100.0 * b.load_worst - 57.0).abs() < 2.0, "{b}");
        assert!((b.load_worst - 2120.0 * 135.0 / 500_000.0).abs() < 1e-12);
        assert!((b.load_nominal - 2120.0 * 111.0 / 500_000.0).abs() < 1e-12);
        assert!(!b.over_limit());
        let b = quarter_car(1_000_000);
        assert!((100.0 * b.load_worst - 28.0).abs() < 2.0, "{b}");
        let pressures = b.rows[2];
        assert_eq!(pressures.kind, MessageKind::StrutPressures);
        assert_eq!(pressures.rate_hz, 100.0);
        assert_eq!(b.rows[4].rate_hz, 10.0);
    }

    #[test]
    fn warning_appears_only_above_the_limit() {
        let ok = quarter_car(500_000).to_string();
        assert!(ok.contains("# bus load: 57.2 % of 500000 bit/s worst case (47.1 % nominal)"));
        assert!(!ok.contains("warning"), "{ok}");
        let b = Budget::compute(&BudgetInput {
            sensor_rate_hz: 2000.0,
            control_rate_hz: 2000.0,
            status_rate_hz: 10.0,
            bitrate_bps: 500_000,
            warn_fraction: 0.6,
        });
        assert!(b.over_limit());
        assert!((b.load_worst - 4120.0 * 135.0 / 500_000.0).abs() < 1e-12);
        let text = b.to_string();
        assert!(
            text.contains("# warning: bus load 111.2 % is over can.bus_load_warn = 60.0 %"),
            "{text}"
        );
        for line in text.lines() {
            assert!(line.starts_with('#'), "{line}");
        }
    }
}
