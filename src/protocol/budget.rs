//! The bus budget: how much of the CAN bus the traffic takes, for one
//! quarter car on classic CAN ([`Budget`]) and for the full car on CAN FD
//! ([`FdBudget`], which also compares the frame layouts considered).
//!
//! Pure arithmetic for `hpsd --check-config`: frames per second of each
//! message this controller puts on the bus (or reads from it), bits per
//! frame, and the load as a fraction of the bitrate (for FD: of the time,
//! the two phases at their rates). Must not: do I/O or read the
//! configuration file (it takes plain rates; `config` fills them in).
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
//!
//! # Bits per CAN FD frame (ISO 11898-1:2015 FBFF, 11-bit identifier, bit-rate switch, `n` data bytes)
//! A CAN FD frame is sent at two rates: the *arbitration phase* at the
//! nominal bit rate up to the sample point of BRS and again from the CRC
//! delimiter on, the *data phase* at the data bit rate in between.
//! - Arbitration phase, nominal rate: SOF 1, base identifier 11, RRS
//!   (remote request substitution) 1, IDE 1, FDF (FD format) 1, res 1,
//!   BRS (bit-rate switch) 1 = 17 bits; after the data phase CRC delimiter 1,
//!   ACK slot 1, ACK delimiter 1, EOF 7 and the 3-bit intermission (IFS)
//!   = 13 bits: **30 bits** ([`FD_ARBITRATION_BITS`]).
//! - Data phase, data rate: ESI (error state indicator) 1, DLC 4, the data
//!   field 8·n, then the CRC field: the stuff count (3-bit Gray-coded count
//!   of the dynamic stuff bits modulo 8 and its parity bit) 4, the CRC
//!   sequence 17 bits for n ≤ 16 (CRC-17) or 21 bits for n > 16 (CRC-21), and
//!   the fixed stuff bits of the CRC field: one before the stuff count and
//!   one after every 4 bits of stuff count and CRC sequence, 6 with CRC-17
//!   (21 bits) and 7 with CRC-21 (25 bits): **32 + 8·n** bits for n ≤ 16,
//!   **37 + 8·n** for n > 16 ([`fd_data_bits_nominal`]).
//! - Dynamic stuffing applies from SOF to the end of the data field,
//!   22 + 8·n bits (17 in the arbitration phase, ESI, DLC and data after
//!   it); as for classic frames at most ⌊(22 + 8·n − 1)/4⌋ stuff bits
//!   ([`fd_stuff_bits_worst`]). Of those at most 3 fall before BRS (after the
//!   5th, 9th and 13th bit) and are sent at the nominal rate; the worst case
//!   counts 3 there and the rest in the data phase, the most time any
//!   placement can take.
//!
//! "Nominal" below is the frame with its fixed stuff bits and no dynamic
//! ones; "worst case" adds the largest number of dynamic stuff bits.
//!
//! # The full car's layout
//! [`FdLayout`] lists the ways the four corners' sensor data (stroke, body
//! and wheel acceleration, both pressures, valid bits, 12 bits of E2E per
//! frame) can travel; each comes with the same 1 kHz `ValveCommands` frame,
//! the 100 Hz `VehicleDynamics`, the status at its rate and the 10 Hz
//! classic `RideRequest`. Worst case at 500 kbit/s arbitration, load in %
//! (nominal in brackets), at 2 and 5 Mbit/s data:
//!
//! | layout | 2 Mbit/s | 5 Mbit/s |
//! |---|---|---|
//! | a: one 12-byte frame per corner, 1 kHz | 73.3 (63.6) | 49.7 (44.0) |
//! | b: per corner 8 bytes without pressures, 1 kHz, + 6-byte pressure frames, 100 Hz | 69.9 (61.2) | 49.9 (44.4) |
//! | c: one 24-byte frame per axle | 57.2 (48.9) | 35.4 (30.9) |
//! | **d: one 48-byte frame for the car** | **48.7 (41.0)** | **28.0 (24.1)** |
//!
//! About 66 µs of every frame are at the nominal rate whatever its length,
//! so the number of frames a millisecond decides the load; (b) also gives
//! up the pressures at the control rate. The default is **(d) at 500 kbit/s
//! with a 5 Mbit/s data phase**: the only layout under 50 % even at
//! 2 Mbit/s, and 28 % at 5 Mbit/s leaves room for retransmissions and other
//! ECUs; one frame also samples all four corners at the same instant and
//! reaches the controller sooner than two or four. [`FdBudget::compute`]
//! reports every layout at 2 and 5 Mbit/s and the configured data rate.
use super::frame::fd_dlc;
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

/// Bits of a CAN FD frame at the nominal (arbitration) rate, dynamic stuff
/// bits aside: SOF, ID, RRS, IDE, FDF, res, BRS; CRC delimiter, ACK, ACK
/// delimiter, EOF, IFS.
pub const FD_ARBITRATION_BITS: u32 = 17 + 13;

/// Most dynamic stuff bits before BRS, sent at the nominal rate.
pub const FD_ARBITRATION_STUFF_WORST: u32 = 3;

/// Bits of a CAN FD frame with `data_bytes` at the data rate, without
/// dynamic stuff bits: ESI, DLC, data, stuff count, CRC-17/21 and the fixed
/// stuff bits.
pub const fn fd_data_bits_nominal(data_bytes: u32) -> u32 {
    let (crc, fixed_stuff) = if data_bytes <= 16 { (17, 6) } else { (21, 7) };
    1 + 4 + 8 * data_bytes + 4 + crc + fixed_stuff
}

/// Largest number of dynamic stuff bits in a CAN FD frame: ⌊(22 + 8·n − 1)/4⌋.
pub const fn fd_stuff_bits_worst(data_bytes: u32) -> u32 {
    (22 + 8 * data_bytes - 1) / 4
}

/// The bits of one CAN FD frame in each phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FdBits {
    /// Bits at the nominal (arbitration) rate.
    pub arbitration: u32,
    /// Bits at the data rate.
    pub data: u32,
}

impl FdBits {
    /// Without dynamic stuff bits.
    pub const fn nominal(data_bytes: u32) -> FdBits {
        FdBits {
            arbitration: FD_ARBITRATION_BITS,
            data: fd_data_bits_nominal(data_bytes),
        }
    }

    /// With the most dynamic stuff bits, as many of them at the nominal rate
    /// as can be.
    pub const fn worst(data_bytes: u32) -> FdBits {
        let stuff = fd_stuff_bits_worst(data_bytes);
        FdBits {
            arbitration: FD_ARBITRATION_BITS + FD_ARBITRATION_STUFF_WORST,
            data: fd_data_bits_nominal(data_bytes) + stuff - FD_ARBITRATION_STUFF_WORST,
        }
    }

    /// Time on the bus, s.
    pub fn time_s(self, rates: FdRates) -> f64 {
        f64::from(self.arbitration) / f64::from(rates.nominal_bps)
            + f64::from(self.data) / f64::from(rates.data_bps)
    }
}

/// The two bit rates of a CAN FD bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FdRates {
    /// Arbitration (nominal) bit rate, bit/s.
    pub nominal_bps: u32,
    /// Data-phase bit rate, bit/s.
    pub data_bps: u32,
}

/// The smallest FD payload length that holds `bits`, bytes; `None` beyond
/// 64 bytes.
pub const fn fd_len_for_bits(bits: u32) -> Option<u32> {
    let mut len = bits.div_ceil(8);
    while len <= 64 {
        if fd_dlc(len as usize).is_some() {
            return Some(len);
        }
        len += 1;
    }
    None
}

/// The payload length of a frame with `payload_bits` and the E2E bits (all
/// the layouts' frames fit in 64 bytes; checked at compile time).
const fn layout_len(payload_bits: u32) -> u32 {
    match fd_len_for_bits(payload_bits + E2E_BITS) {
        Some(len) => len,
        None => panic!("a layout frame over 64 bytes"),
    }
}

/// E2E bits per frame: the counter and the CRC.
const E2E_BITS: u32 = 4 + 8;
/// One corner's sensor bits without pressures: stroke, body and wheel
/// acceleration (16 each) and their three valid bits.
const CORNER_BITS: u32 = 3 * 16 + 3;
/// One corner's pressure bits: p_A, p_B (16 each) and their valid bit.
const PRESSURE_BITS: u32 = 2 * 16 + 1;

/// The ways the full car's sensor data can be framed (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FdLayout {
    /// (a) One frame per corner with its pressures, at the control rate.
    PerCorner,
    /// (b) One frame per corner without pressures at the control rate, and
    /// one pressure frame per corner at 100 Hz.
    PerCornerSlowPressures,
    /// (c) One frame per axle (both corners), at the control rate.
    PerAxle,
    /// (d) One frame for all four corners, at the control rate: `FdSensors`,
    /// the protocol's layout.
    Packed,
}

/// One stream of frames of a layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FdStream {
    /// What it carries.
    pub what: &'static str,
    /// Frames per second, Hz.
    pub rate_hz: f64,
    /// Payload, bytes.
    pub data_bytes: u32,
    /// Classic CAN rather than FD (the ride request).
    pub classic: bool,
}

impl FdLayout {
    /// Every layout considered, (a) to (d).
    pub const ALL: [FdLayout; 4] = [
        FdLayout::PerCorner,
        FdLayout::PerCornerSlowPressures,
        FdLayout::PerAxle,
        FdLayout::Packed,
    ];

    /// The layout the protocol implements (`FdSensors`).
    pub const CHOSEN: FdLayout = FdLayout::Packed;

    /// Short label.
    pub const fn label(self) -> &'static str {
        match self {
            FdLayout::PerCorner => "a: frame per corner",
            FdLayout::PerCornerSlowPressures => "b: per corner, p slow",
            FdLayout::PerAxle => "c: frame per axle",
            FdLayout::Packed => "d: one frame, 4 corners",
        }
    }

    /// The sensor frames of this layout at `control_rate_hz` (pressure
    /// frames of (b) at the classic `StrutPressures` rate).
    pub fn sensor_streams(self, control_rate_hz: f64) -> [Option<FdStream>; 2] {
        let stream = |what, rate_hz, data_bytes| FdStream {
            what,
            rate_hz,
            data_bytes,
            classic: false,
        };
        const CORNER: u32 = CORNER_BITS + PRESSURE_BITS;
        const PER_CORNER: u32 = layout_len(CORNER);
        const WITHOUT_PRESSURES: u32 = layout_len(CORNER_BITS);
        const PRESSURES: u32 = layout_len(PRESSURE_BITS);
        const PER_AXLE: u32 = layout_len(2 * CORNER);
        const PACKED: u32 = layout_len(4 * CORNER);
        match self {
            FdLayout::PerCorner => [
                Some(stream("sensors x4", 4.0 * control_rate_hz, PER_CORNER)),
                None,
            ],
            FdLayout::PerCornerSlowPressures => {
                let p_hz =
                    1000.0 / f64::from(message_spec(MessageKind::StrutPressures).cycle_time_ms);
                [
                    Some(stream(
                        "sensors x4",
                        4.0 * control_rate_hz,
                        WITHOUT_PRESSURES,
                    )),
                    Some(stream("pressures x4", 4.0 * p_hz, PRESSURES)),
                ]
            }
            FdLayout::PerAxle => [
                Some(stream("sensors x2", 2.0 * control_rate_hz, PER_AXLE)),
                None,
            ],
            FdLayout::Packed => [Some(stream("FdSensors", control_rate_hz, PACKED)), None],
        }
    }
}

/// What the full car's budget is computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FdBudgetInput {
    /// Control rate, Hz: sensor data and one `ValveCommands` frame per cycle.
    pub control_rate_hz: f64,
    /// `FullCarStatus` rate, Hz.
    pub status_rate_hz: f64,
    /// The configured bus.
    pub rates: FdRates,
    /// Load (worst case) above which to warn, (0, 1].
    pub warn_fraction: f64,
}

/// One layout's load at one pair of bit rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FdLoad {
    /// Which layout.
    pub layout: FdLayout,
    /// At which rates.
    pub rates: FdRates,
    /// Fraction of the time the bus is busy, worst-case stuffing.
    pub worst: f64,
    /// The same without dynamic stuff bits.
    pub nominal: f64,
}

/// The data rates every layout is reported at, besides the configured one.
pub const FD_DATA_RATES_REPORTED_BPS: [u32; 2] = [2_000_000, 5_000_000];

/// The full car's bus budget on CAN FD.
#[derive(Debug, Clone, PartialEq)]
pub struct FdBudget {
    /// What it was computed from.
    pub input: FdBudgetInput,
    /// The streams of the chosen layout, with their bits per frame.
    pub streams: Vec<FdStream>,
    /// Every layout at every reported data rate (2 and 5 Mbit/s and the
    /// configured one), the configured nominal rate.
    pub layouts: Vec<FdLoad>,
    /// The chosen layout at the configured rates.
    pub load: FdLoad,
}

/// Busy fraction of `streams` at `rates`: (worst, nominal).
fn load_of(streams: &[FdStream], rates: FdRates) -> (f64, f64) {
    let mut worst = 0.0;
    let mut nominal = 0.0;
    for s in streams {
        let (w, n) = if s.classic {
            let b = f64::from(rates.nominal_bps);
            (
                f64::from(frame_bits_worst(s.data_bytes)) / b,
                f64::from(frame_bits_nominal(s.data_bytes)) / b,
            )
        } else {
            (
                FdBits::worst(s.data_bytes).time_s(rates),
                FdBits::nominal(s.data_bytes).time_s(rates),
            )
        };
        worst += s.rate_hz * w;
        nominal += s.rate_hz * n;
    }
    (worst, nominal)
}

impl FdBudget {
    /// The frames of `layout` and the ones every layout shares.
    pub fn streams(layout: FdLayout, input: &FdBudgetInput) -> Vec<FdStream> {
        let spec = |k: MessageKind| message_spec(k);
        let fixed_hz = |k: MessageKind| 1000.0 / f64::from(spec(k).cycle_time_ms);
        let fd = |what, k: MessageKind, rate_hz| FdStream {
            what,
            rate_hz,
            data_bytes: u32::from(spec(k).dlc),
            classic: false,
        };
        let mut v: Vec<FdStream> = layout
            .sensor_streams(input.control_rate_hz)
            .into_iter()
            .flatten()
            .collect();
        v.push(fd(
            "ValveCommands",
            MessageKind::ValveCommands,
            input.control_rate_hz,
        ));
        v.push(fd(
            "VehicleDynamics",
            MessageKind::VehicleDynamics,
            fixed_hz(MessageKind::VehicleDynamics),
        ));
        v.push(fd(
            "FullCarStatus",
            MessageKind::FullCarStatus,
            input.status_rate_hz,
        ));
        v.push(FdStream {
            classic: true,
            ..fd(
                "RideRequest",
                MessageKind::RideRequest,
                fixed_hz(MessageKind::RideRequest),
            )
        });
        v
    }

    /// Every layout's load, and the chosen one's at the configured rates.
    pub fn compute(input: &FdBudgetInput) -> FdBudget {
        let mut data_rates = FD_DATA_RATES_REPORTED_BPS.to_vec();
        if !data_rates.contains(&input.rates.data_bps) {
            data_rates.push(input.rates.data_bps);
        }
        let at = |layout, rates| {
            let (worst, nominal) = load_of(&Self::streams(layout, input), rates);
            FdLoad {
                layout,
                rates,
                worst,
                nominal,
            }
        };
        let mut layouts = Vec::new();
        for layout in FdLayout::ALL {
            for &data_bps in &data_rates {
                layouts.push(at(
                    layout,
                    FdRates {
                        data_bps,
                        ..input.rates
                    },
                ));
            }
        }
        FdBudget {
            input: *input,
            streams: Self::streams(FdLayout::CHOSEN, input),
            layouts,
            load: at(FdLayout::CHOSEN, input.rates),
        }
    }

    /// Whether the chosen layout's worst-case load is above the limit.
    pub fn over_limit(&self) -> bool {
        self.load.worst > self.input.warn_fraction
    }
}

/// The table, as `#` comment lines: the chosen layout's frames, every
/// layout's load, the total and a warning line when over the limit.
impl fmt::Display for FdBudget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.input.rates;
        writeln!(
            f,
            "# bus budget (full car, CAN FD {} / {} bit/s, layout {}; worst-case stuffing, nominal without):",
            r.nominal_bps,
            r.data_bps,
            FdLayout::CHOSEN.label()
        )?;
        writeln!(
            f,
            "# {:<18} {:>9} {:>6} {:>14} {:>7}",
            "frame", "rate/Hz", "bytes", "us/frame", "share"
        )?;
        for s in &self.streams {
            let (w, n) = load_of(&[FdStream { rate_hz: 1.0, ..*s }], r);
            writeln!(
                f,
                "# {:<18} {:>9.1} {:>6} {:>14} {:>6.1}%",
                s.what,
                s.rate_hz,
                s.data_bytes,
                format!("{:.1} ({:.1})", 1e6 * w, 1e6 * n),
                100.0 * s.rate_hz * w
            )?;
        }
        writeln!(
            f,
            "# layouts considered (load worst case, nominal in brackets):"
        )?;
        for l in &self.layouts {
            let mark = if l.layout == FdLayout::CHOSEN {
                "  <- chosen"
            } else {
                ""
            };
            writeln!(
                f,
                "#   {:<24} {}k/{}M: {:5.1} % ({:.1} %){mark}",
                l.layout.label(),
                l.rates.nominal_bps / 1000,
                f64::from(l.rates.data_bps) / 1e6,
                100.0 * l.worst,
                100.0 * l.nominal
            )?;
        }
        writeln!(
            f,
            "# bus load: {:.1} % worst case ({:.1} % nominal), limit {:.1} %",
            100.0 * self.load.worst,
            100.0 * self.load.nominal,
            100.0 * self.input.warn_fraction
        )?;
        if self.over_limit() {
            writeln!(
                f,
                "# warning: bus load {:.1} % is over can.bus_load_warn = {:.1} %: \
                 raise can.data_bitrate_bps or can.bitrate_bps, or lower cycle.rate_hz",
                100.0 * self.load.worst,
                100.0 * self.input.warn_fraction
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

    fn full_car(data_bps: u32) -> FdBudget {
        FdBudget::compute(&FdBudgetInput {
            control_rate_hz: 1000.0,
            status_rate_hz: 10.0,
            rates: FdRates {
                nominal_bps: 500_000,
                data_bps,
            },
            warn_fraction: 0.5,
        })
    }

    /// The frame bits counted field by field, as ISO 11898-1 lists them.
    fn fd_fields(n: u32) -> (u32, u32) {
        let arbitration = [1, 11, 1, 1, 1, 1, 1].iter().sum::<u32>() // SOF ID RRS IDE FDF res BRS
            + [1, 1, 1, 7, 3].iter().sum::<u32>(); // CRC del, ACK, ACK del, EOF, IFS
        let crc: u32 = if n <= 16 { 17 } else { 21 };
        let fixed_stuff = (4 + crc).div_ceil(4);
        (arbitration, 1 + 4 + 8 * n + 4 + crc + fixed_stuff)
    }

    #[test]
    fn fd_frame_bits_field_by_field() {
        for &n in &crate::protocol::frame::FD_LENGTHS {
            let n = u32::from(n);
            let (a, d) = fd_fields(n);
            assert_eq!(
                FdBits::nominal(n),
                FdBits {
                    arbitration: a,
                    data: d
                },
                "{n} bytes"
            );
            let w = FdBits::worst(n);
            assert_eq!(w.arbitration + w.data, a + d + (22 + 8 * n - 1) / 4, "{n}");
            assert_eq!(w.arbitration, a + 3);
        }
        // Known figures: 12 bytes 30 + 128 nominal, 29 stuff bits worst;
        // 48 bytes 30 + 421 nominal, 101 stuff bits.
        assert_eq!(
            FdBits::nominal(12),
            FdBits {
                arbitration: 30,
                data: 128
            }
        );
        assert_eq!(
            FdBits::worst(12),
            FdBits {
                arbitration: 33,
                data: 154
            }
        );
        assert_eq!(
            FdBits::worst(48),
            FdBits {
                arbitration: 33,
                data: 519
            }
        );
        // 6 and 7 fixed stuff bits for CRC-17 and CRC-21.
        assert_eq!(fd_data_bits_nominal(16) - 8 * 16, 32);
        assert_eq!(fd_data_bits_nominal(20) - 8 * 20, 37);
        let r = FdRates {
            nominal_bps: 500_000,
            data_bps: 2_000_000,
        };
        assert!((FdBits::worst(12).time_s(r) - 143e-6).abs() < 1e-12);
        // A 500k/2M packed frame: 66 us at the nominal rate, 259.5 us of data.
        assert!((FdBits::worst(48).time_s(r) - 325.5e-6).abs() < 1e-12);
    }

    #[test]
    fn layout_lengths_follow_from_their_content() {
        let len = |l: FdLayout| l.sensor_streams(1000.0).map(|s| s.map(|s| s.data_bytes));
        assert_eq!(len(FdLayout::PerCorner), [Some(12), None]);
        assert_eq!(len(FdLayout::PerCornerSlowPressures), [Some(8), Some(6)]);
        assert_eq!(len(FdLayout::PerAxle), [Some(24), None]);
        // The chosen layout is the protocol's FdSensors frame.
        let packed = len(FdLayout::Packed)[0].unwrap();
        assert_eq!(packed, u32::from(message_spec(MessageKind::FdSensors).dlc));
        assert_eq!(packed, 48);
        assert_eq!(fd_len_for_bits(97), Some(16));
        assert_eq!(fd_len_for_bits(8 * 64), Some(64));
        assert_eq!(fd_len_for_bits(8 * 64 + 1), None);
    }

    #[test]
    fn every_layout_matches_the_module_table() {
        // (layout, worst and nominal % at 2 Mbit/s, at 5 Mbit/s).
        let table = [
            (FdLayout::PerCorner, (73.3, 63.6), (49.7, 44.0)),
            (FdLayout::PerCornerSlowPressures, (69.9, 61.2), (49.9, 44.4)),
            (FdLayout::PerAxle, (57.2, 48.9), (35.4, 30.9)),
            (FdLayout::Packed, (48.7, 41.0), (28.0, 24.1)),
        ];
        let b = full_car(5_000_000);
        assert_eq!(b.layouts.len(), 8);
        for (layout, at2, at5) in table {
            for (data_bps, (w, n)) in [(2_000_000, at2), (5_000_000, at5)] {
                let l = b
                    .layouts
                    .iter()
                    .find(|l| l.layout == layout && l.rates.data_bps == data_bps)
                    .unwrap();
                assert!(
                    (100.0 * l.worst - w).abs() < 0.05,
                    "{layout:?} {data_bps}: {l:?}"
                );
                assert!(
                    (100.0 * l.nominal - n).abs() < 0.05,
                    "{layout:?} {data_bps}: {l:?}"
                );
            }
        }
        // The chosen layout is the least loaded at every rate, and the only
        // one under 50 % at 2 Mbit/s.
        for data_bps in FD_DATA_RATES_REPORTED_BPS {
            let at: Vec<&FdLoad> = b
                .layouts
                .iter()
                .filter(|l| l.rates.data_bps == data_bps)
                .collect();
            let best = at
                .iter()
                .min_by(|x, y| x.worst.total_cmp(&y.worst))
                .unwrap();
            assert_eq!(best.layout, FdLayout::CHOSEN);
        }
        let under_half_at_2m: Vec<FdLayout> = b
            .layouts
            .iter()
            .filter(|l| l.rates.data_bps == 2_000_000 && l.worst < 0.5)
            .map(|l| l.layout)
            .collect();
        assert_eq!(under_half_at_2m, [FdLayout::CHOSEN]);
        assert_eq!(b.load.layout, FdLayout::CHOSEN);
        assert!((100.0 * b.load.worst - 28.0).abs() < 0.05);
    }

    #[test]
    fn fd_report_lists_every_layout_and_warns_over_the_limit() {
        let text = full_car(5_000_000).to_string();
        assert!(
            text.contains("# bus load: 28.0 % worst case (24.1 % nominal), limit 50.0 %"),
            "{text}"
        );
        assert_eq!(text.matches("<- chosen").count(), 2, "{text}");
        assert!(text.contains("a: frame per corner"), "{text}");
        assert!(text.contains("500k/2M:  73.3 % (63.6 %)"), "{text}");
        assert!(!text.contains("warning"), "{text}");
        for line in text.lines() {
            assert!(line.starts_with('#'), "{line}");
        }
        // A configured 1 Mbit/s data phase is reported too, and is too slow.
        let b = full_car(1_000_000);
        assert_eq!(b.layouts.len(), 12);
        assert!(b.over_limit());
        let text = b.to_string();
        assert!(text.contains("500k/1M:"), "{text}");
        assert!(text.contains("# warning: bus load"), "{text}");
        assert!(text.contains("over can.bus_load_warn = 50.0 %"), "{text}");
    }
}
