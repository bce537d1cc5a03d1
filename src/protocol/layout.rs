//! Signal layout of every message, and the little-endian bit packing that the
//! codec uses to apply it.
//!
//! The tables here are the code's copy of `config/hps.dbc`; the test
//! `tests/protocol_dbc.rs` checks them against the DBC signal by signal, and
//! the codec reads and writes frames only through them. Each table ends with
//! the two E2E signals, [`e2e_counter`] and [`e2e_crc`] of its length (for
//! the classic 8-byte frames [`COUNTER`] and [`CRC`]).
//!
//! All signals are little-endian (Intel, DBC `@1`): DBC start bit `n` is bit
//! `n % 8` of payload byte `n / 8`, the signal's least significant bit, and
//! its higher bits follow in increasing bit numbers across byte boundaries.
//! [`SignalSpec::insert`] and [`SignalSpec::extract`] apply that to a byte
//! slice of any length (classic 8 bytes, FD up to 64), signals up to 64 bits.
//! No function here allocates or panics.
//!
//! # The full car's layout (CAN FD)
//! One [`FD_SENSORS`] frame of 48 bytes carries all four corners' sensors
//! (corner `k` in bytes `10k..10k+10`, its valid bits at bits `320+4k..`),
//! chosen by the bus budget ([`super::budget`]): of the layouts considered
//! it loads the bus least and alone stays under 50 % at 500 kbit/s with a
//! 2 Mbit/s data phase; at the default 5 Mbit/s it leaves the most margin.

use super::frame::FrameFormat;
use super::messages::MessageKind;

/// Payload length of every classic frame of the protocol (DLC 8).
pub const FRAME_LEN: usize = 8;
/// Payload length of [`FD_SENSORS`], bytes (FD DLC 14).
pub const FD_SENSORS_LEN: usize = 48;
/// Payload length of [`VALVE_COMMANDS`], [`VEHICLE_DYNAMICS`] and
/// [`FULL_CAR_STATUS`], bytes (FD DLC 9).
pub const FD_SHORT_LEN: usize = 12;
/// Signals per corner in [`FD_SENSORS`]: corner `k`'s are entries
/// `9k..9k+9`.
pub const FD_SENSOR_SIGNALS_PER_CORNER: usize = 9;

/// One signal: where its raw value sits and how it scales.
///
/// `physical = raw * factor + offset`, in the DBC's unit (bar for pressures,
/// not Pa).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignalSpec {
    /// DBC signal name.
    pub name: &'static str,
    /// DBC start bit (little-endian: the least significant bit).
    pub start_bit: u16,
    /// Length in bits.
    pub length: u16,
    /// Two's-complement signed raw value.
    pub signed: bool,
    /// Scale factor.
    pub factor: f64,
    /// Offset.
    pub offset: f64,
}

/// Static description of one message kind.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MessageSpec {
    /// Which kind.
    pub kind: MessageKind,
    /// DBC name; per-corner messages append the corner index
    /// (`CornerSensors0` … `CornerSensors3`).
    pub name: &'static str,
    /// DBC node that sends it.
    pub sender: &'static str,
    /// Nominal period, ms.
    pub cycle_time_ms: u32,
    /// Classic CAN or CAN FD (DBC attribute `VFrameFormat`).
    pub format: FrameFormat,
    /// Payload length, bytes (the DBC's DLC field, in bytes for FD too).
    pub dlc: u8,
    /// Signal layout; the last two entries are [`e2e_counter`] and
    /// [`e2e_crc`] of `dlc`.
    pub signals: &'static [SignalSpec],
}

const fn sig(
    name: &'static str,
    start_bit: u16,
    length: u16,
    signed: bool,
    factor: f64,
) -> SignalSpec {
    SignalSpec {
        name,
        start_bit,
        length,
        signed,
        factor,
        offset: 0.0,
    }
}

const fn flag(name: &'static str, start_bit: u16) -> SignalSpec {
    sig(name, start_bit, 1, false, 1.0)
}

/// The E2E alive counter of a frame of `len` bytes: the high nibble of byte
/// `len - 2`, bits `8·(len−2)+4 .. 8·(len−1)` (52..56 for 8 bytes).
pub const fn e2e_counter(len: usize) -> SignalSpec {
    sig(
        "Counter",
        (8 * len.saturating_sub(2) + 4) as u16,
        4,
        false,
        1.0,
    )
}

/// The E2E CRC-8 of a frame of `len` bytes: its last byte, `len - 1`.
pub const fn e2e_crc(len: usize) -> SignalSpec {
    sig("Crc", (8 * len.saturating_sub(1)) as u16, 8, false, 1.0)
}

/// E2E alive counter of the classic frames, bits 52..56.
pub const COUNTER: SignalSpec = e2e_counter(FRAME_LEN);
/// E2E CRC-8 of the classic frames, byte 7.
pub const CRC: SignalSpec = e2e_crc(FRAME_LEN);

/// Layout of `CornerSensors<c>`.
pub static CORNER_SENSORS: [SignalSpec; 8] = [
    sig("BodyAccel", 0, 16, true, 0.001),
    sig("WheelAccel", 16, 16, true, 0.01),
    sig("Stroke", 32, 16, true, 1e-5),
    flag("BodyAccelValid", 48),
    flag("WheelAccelValid", 49),
    flag("StrokeValid", 50),
    COUNTER,
    CRC,
];

/// Layout of `StrutPressures<c>` (pressures in bar).
pub static STRUT_PRESSURES: [SignalSpec; 6] = [
    sig("PressureB", 0, 16, false, 0.01),
    sig("PressureA", 16, 16, false, 0.01),
    flag("PressureBValid", 32),
    flag("PressureAValid", 33),
    COUNTER,
    CRC,
];

/// Spool command resolution: full scale ±1 is ±32767 raw.
pub const SPOOL_FACTOR: f64 = 1.0 / 32767.0;

/// Layout of `ValveCommand<c>`.
pub static VALVE_COMMAND: [SignalSpec; 4] = [
    sig("SpoolCmd", 0, 16, true, SPOOL_FACTOR),
    sig("Mode", 16, 2, false, 1.0),
    COUNTER,
    CRC,
];

/// A status table: the state and the seven fault bits at DBC bits
/// `8 + k` (entries 0..=7, the same in both status messages), then `$rest`.
macro_rules! status_signals {
    ($($rest:expr),* $(,)?) => {
        [
            sig("State", 0, 3, false, 1.0),
            flag("FaultSensorTimeout", 8),
            flag("FaultSensorInvalid", 9),
            flag("FaultPressureTimeout", 10),
            flag("FaultOverrun", 11),
            flag("FaultForeignSender", 12),
            flag("FaultBusError", 13),
            flag("FaultE2E", 14),
            $($rest),*
        ]
    };
}

/// Layout of `ControllerStatus`. Fault bit `k` of
/// [`Faults`](super::Faults) is entry `1 + k`.
pub static CONTROLLER_STATUS: [SignalSpec; 12] = status_signals![
    sig("Overruns", 16, 16, false, 1.0),
    sig("WorstPeriodError", 32, 16, false, 1e-6),
    COUNTER,
    CRC,
];

/// Layout of `RideRequest`.
pub static RIDE_REQUEST: [SignalSpec; 4] = [
    sig("RideHeightOffset", 0, 16, true, 1e-5),
    sig("RideMode", 16, 2, false, 1.0),
    COUNTER,
    CRC,
];

macro_rules! fd_sensor_signals {
    ($($k:literal)*) => {
        [
            $(
                sig(concat!("BodyAccel", $k), 80 * $k, 16, true, 0.001),
                sig(concat!("WheelAccel", $k), 80 * $k + 16, 16, true, 0.01),
                sig(concat!("Stroke", $k), 80 * $k + 32, 16, true, 1e-5),
                sig(concat!("PressureA", $k), 80 * $k + 48, 16, false, 0.01),
                sig(concat!("PressureB", $k), 80 * $k + 64, 16, false, 0.01),
                flag(concat!("BodyAccelValid", $k), 320 + 4 * $k),
                flag(concat!("WheelAccelValid", $k), 321 + 4 * $k),
                flag(concat!("StrokeValid", $k), 322 + 4 * $k),
                flag(concat!("PressuresValid", $k), 323 + 4 * $k),
            )*
            e2e_counter(FD_SENSORS_LEN),
            e2e_crc(FD_SENSORS_LEN),
        ]
    };
}

/// Layout of `FdSensors` (CAN FD, 48 bytes, all four corners; pressures in
/// bar). Corner `k`: entries `9k..9k+9` in the order BodyAccel, WheelAccel,
/// Stroke, PressureA, PressureB, BodyAccelValid, WheelAccelValid,
/// StrokeValid, PressuresValid; bytes 42..=45 are unused (zero).
pub static FD_SENSORS: [SignalSpec; 38] = fd_sensor_signals!(0 1 2 3);

macro_rules! valve_command_signals {
    ($($k:literal)*) => {
        [
            $(
                sig(concat!("SpoolCmd", $k), 16 * $k, 16, true, SPOOL_FACTOR),
                sig(concat!("Mode", $k), 64 + 2 * $k, 2, false, 1.0),
            )*
            e2e_counter(FD_SHORT_LEN),
            e2e_crc(FD_SHORT_LEN),
        ]
    };
}

/// Layout of `ValveCommands` (CAN FD, 12 bytes): corner `k`'s spool and
/// mode are entries `2k` and `2k + 1`.
pub static VALVE_COMMANDS: [SignalSpec; 10] = valve_command_signals!(0 1 2 3);

/// Layout of `VehicleDynamics` (CAN FD, 12 bytes; ISO 8855 axes).
pub static VEHICLE_DYNAMICS: [SignalSpec; 10] = [
    sig("AccelX", 0, 16, true, 0.001),
    sig("AccelY", 16, 16, true, 0.001),
    sig("YawRate", 32, 16, true, 1e-4),
    sig("Speed", 48, 16, false, 0.01),
    flag("AccelXValid", 64),
    flag("AccelYValid", 65),
    flag("YawRateValid", 66),
    flag("SpeedValid", 67),
    e2e_counter(FD_SHORT_LEN),
    e2e_crc(FD_SHORT_LEN),
];

macro_rules! full_car_status_signals {
    ($($k:literal)*) => {
        status_signals![
            flag("FeedForwardOff", 3),
            $(
                flag(concat!("FaultSensorTimeout", $k), 16 + 4 * $k),
                flag(concat!("FaultSensorInvalid", $k), 17 + 4 * $k),
                flag(concat!("FaultPressure", $k), 18 + 4 * $k),
            )*
            sig("Overruns", 32, 16, false, 1.0),
            sig("WorstPeriodError", 48, 16, false, 1e-6),
            e2e_counter(FD_SHORT_LEN),
            e2e_crc(FD_SHORT_LEN),
        ]
    };
}

/// Layout of `FullCarStatus` (CAN FD, 12 bytes). Fault bit `k` of
/// [`Faults`](super::Faults) is entry `1 + k` (DBC bit `8 + k`, as in
/// `ControllerStatus`); entry 8 is FeedForwardOff; corner `c`'s
/// [`CornerFaults`](super::CornerFaults) bit `j` is entry `9 + 3c + j`
/// (DBC bit `16 + 4c + j`).
pub static FULL_CAR_STATUS: [SignalSpec; 25] = full_car_status_signals!(0 1 2 3);

const fn spec(
    kind: MessageKind,
    name: &'static str,
    sender: &'static str,
    cycle_time_ms: u32,
    (format, len): (FrameFormat, usize),
    signals: &'static [SignalSpec],
) -> MessageSpec {
    MessageSpec {
        kind,
        name,
        sender,
        cycle_time_ms,
        format,
        dlc: len as u8,
        signals,
    }
}

use MessageKind as K;
const CLASSIC: (FrameFormat, usize) = (FrameFormat::Classic, FRAME_LEN);
const FD_48: (FrameFormat, usize) = (FrameFormat::Fd, FD_SENSORS_LEN);
const FD_12: (FrameFormat, usize) = (FrameFormat::Fd, FD_SHORT_LEN);

static SPECS: [MessageSpec; 9] = [
    spec(
        K::CornerSensors,
        "CornerSensors",
        "SENSOR_ECU",
        1,
        CLASSIC,
        &CORNER_SENSORS,
    ),
    spec(
        K::StrutPressures,
        "StrutPressures",
        "SENSOR_ECU",
        10,
        CLASSIC,
        &STRUT_PRESSURES,
    ),
    spec(
        K::ValveCommand,
        "ValveCommand",
        "HPSD",
        1,
        CLASSIC,
        &VALVE_COMMAND,
    ),
    spec(
        K::ControllerStatus,
        "ControllerStatus",
        "HPSD",
        100,
        CLASSIC,
        &CONTROLLER_STATUS,
    ),
    spec(
        K::RideRequest,
        "RideRequest",
        "VEHICLE",
        100,
        CLASSIC,
        &RIDE_REQUEST,
    ),
    spec(
        K::FdSensors,
        "FdSensors",
        "SENSOR_ECU",
        1,
        FD_48,
        &FD_SENSORS,
    ),
    spec(
        K::ValveCommands,
        "ValveCommands",
        "HPSD",
        1,
        FD_12,
        &VALVE_COMMANDS,
    ),
    spec(
        K::VehicleDynamics,
        "VehicleDynamics",
        "VEHICLE",
        10,
        FD_12,
        &VEHICLE_DYNAMICS,
    ),
    spec(
        K::FullCarStatus,
        "FullCarStatus",
        "HPSD",
        100,
        FD_12,
        &FULL_CAR_STATUS,
    ),
];

/// The static description of `kind`.
pub fn message_spec(kind: MessageKind) -> &'static MessageSpec {
    match kind {
        MessageKind::CornerSensors => &SPECS[0],
        MessageKind::StrutPressures => &SPECS[1],
        MessageKind::ValveCommand => &SPECS[2],
        MessageKind::ControllerStatus => &SPECS[3],
        MessageKind::RideRequest => &SPECS[4],
        MessageKind::FdSensors => &SPECS[5],
        MessageKind::ValveCommands => &SPECS[6],
        MessageKind::VehicleDynamics => &SPECS[7],
        MessageKind::FullCarStatus => &SPECS[8],
    }
}

/// The signal layout of `kind` (the table the codec uses).
pub fn signals(kind: MessageKind) -> &'static [SignalSpec] {
    message_spec(kind).signals
}

impl SignalSpec {
    /// Bit mask of the raw value, right-aligned.
    const fn mask(&self) -> u64 {
        if self.length >= 64 {
            u64::MAX
        } else {
            (1u64 << self.length) - 1
        }
    }

    /// Whether the signal lies wholly in a payload of `len` bytes and is at
    /// most 64 bits long.
    pub const fn fits(&self, len: usize) -> bool {
        self.length >= 1
            && self.length <= 64
            && self.start_bit as usize + self.length as usize <= 8 * len
    }

    /// Smallest raw value.
    pub const fn raw_min(&self) -> i64 {
        if self.signed && self.length > 0 {
            -((self.mask() >> 1) as i64) - 1
        } else {
            0
        }
    }

    /// Largest raw value.
    pub const fn raw_max(&self) -> i64 {
        if self.signed {
            (self.mask() >> 1) as i64
        } else if self.mask() > i64::MAX as u64 {
            i64::MAX
        } else {
            self.mask() as i64
        }
    }

    /// Raw value for `physical`: rounded to the nearest raw value, saturated
    /// to the raw range; NaN gives 0.
    pub fn to_raw(&self, physical: f64) -> i64 {
        let scaled = (physical - self.offset) / self.factor;
        if scaled.is_nan() {
            return 0;
        }
        // `as` saturates for out-of-range floats; the clamp does the rest.
        (scaled.round() as i64).clamp(self.raw_min(), self.raw_max())
    }

    /// Physical value of `raw`.
    pub fn to_physical(&self, raw: i64) -> f64 {
        raw as f64 * self.factor + self.offset
    }

    /// Writes `raw` (saturated to the raw range) into `data`, little-endian:
    /// DBC start bit `n` is bit `n % 8` of byte `n / 8`. A signal that does
    /// not fit in `data` ([`fits`](Self::fits)) writes nothing.
    pub fn insert(&self, data: &mut [u8], raw: i64) {
        if !self.fits(data.len()) {
            return;
        }
        let mut bits = (raw.clamp(self.raw_min(), self.raw_max()) as u64) & self.mask();
        let (mut pos, mut left) = (usize::from(self.start_bit), u32::from(self.length));
        while left > 0 {
            let shift = (pos % 8) as u32;
            let take = left.min(8 - shift);
            let field = (((1u16 << take) - 1) << shift) as u8;
            let byte = &mut data[pos / 8];
            *byte = (*byte & !field) | (((bits << shift) as u8) & field);
            bits >>= take;
            left -= take;
            pos += take as usize;
        }
    }

    /// Reads the raw value from `data` (layout as [`insert`](Self::insert)),
    /// sign-extended if signed; 0 if the signal does not fit in `data`.
    pub fn extract(&self, data: &[u8]) -> i64 {
        if !self.fits(data.len()) {
            return 0;
        }
        let (mut value, mut got) = (0u64, 0u32);
        let mut pos = usize::from(self.start_bit);
        let length = u32::from(self.length);
        while got < length {
            let shift = (pos % 8) as u32;
            let take = (length - got).min(8 - shift);
            let bits = (u64::from(data[pos / 8]) >> shift) & ((1u64 << take) - 1);
            value |= bits << got;
            got += take;
            pos += take as usize;
        }
        if self.signed && length < 64 && value >> (length - 1) != 0 {
            (value | !self.mask()) as i64
        } else {
            value as i64
        }
    }
}

/// Packs `physical` values (in table order) into `data`. Entries of `table`
/// without a value (the trailing Counter and Crc) are left as they are.
pub(crate) fn pack(table: &[SignalSpec], physical: &[f64], data: &mut [u8]) {
    for (spec, &value) in table.iter().zip(physical) {
        spec.insert(data, spec.to_raw(value));
    }
}

/// Reads every raw value of `table` from `data`, in table order.
pub(crate) fn unpack<const N: usize>(table: &[SignalSpec; N], data: &[u8]) -> [i64; N] {
    let mut raw = [0; N];
    for (r, spec) in raw.iter_mut().zip(table) {
        *r = spec.extract(data);
    }
    raw
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_end_with_e2e_fit_and_do_not_overlap() {
        for kind in MessageKind::ALL {
            let spec = message_spec(kind);
            assert_eq!(spec.kind, kind);
            let len = usize::from(spec.dlc);
            assert!(spec.format.valid_len(len), "{}", spec.name);
            let sigs = spec.signals;
            assert!(sigs.len() >= 3);
            assert_eq!(sigs[sigs.len() - 2], e2e_counter(len), "{}", spec.name);
            assert_eq!(sigs[sigs.len() - 1], e2e_crc(len), "{}", spec.name);
            let mut used = [false; 512];
            for s in sigs {
                assert!(s.fits(len), "{} in {}", s.name, spec.name);
                for b in s.start_bit..s.start_bit + s.length {
                    let bit = &mut used[usize::from(b)];
                    assert!(!*bit, "{} overlaps in {}", s.name, spec.name);
                    *bit = true;
                }
            }
            let mut names: Vec<_> = sigs.iter().map(|s| s.name).collect();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), sigs.len(), "duplicate name in {}", spec.name);
        }
        // The classic rule is the FD rule at 8 bytes.
        assert_eq!((COUNTER.start_bit, CRC.start_bit), (52, 56));
        assert_eq!(e2e_counter(48).start_bit, 8 * 46 + 4);
        assert_eq!(e2e_crc(12).start_bit, 88);
    }

    #[test]
    fn raw_range() {
        let s = sig("x", 0, 16, true, 1.0);
        assert_eq!((s.raw_min(), s.raw_max()), (-32768, 32767));
        let u = sig("x", 0, 16, false, 1.0);
        assert_eq!((u.raw_min(), u.raw_max()), (0, 65535));
        let b = flag("b", 3);
        assert_eq!((b.raw_min(), b.raw_max()), (0, 1));
    }

    #[test]
    fn to_raw_rounds_saturates_and_maps_nan_to_zero() {
        let s = sig("x", 0, 16, true, 0.001);
        assert_eq!(s.to_raw(1.2344), 1234);
        assert_eq!(s.to_raw(1.2346), 1235);
        assert_eq!(s.to_raw(-1.2346), -1235);
        assert_eq!(s.to_raw(1e9), 32767);
        assert_eq!(s.to_raw(-1e9), -32768);
        assert_eq!(s.to_raw(f64::INFINITY), 32767);
        assert_eq!(s.to_raw(f64::NEG_INFINITY), -32768);
        assert_eq!(s.to_raw(f64::NAN), 0);
        let u = sig("p", 0, 16, false, 0.01);
        assert_eq!(u.to_raw(-5.0), 0);
        assert_eq!(u.to_raw(700.0), 65535);
    }

    /// Bit-by-bit reference of the DBC little-endian rule.
    fn reference_insert(data: &mut [u8], start: usize, length: usize, raw: u64) {
        for i in 0..length {
            let pos = start + i;
            let bit = (raw >> i) & 1 != 0;
            if bit {
                data[pos / 8] |= 1 << (pos % 8);
            } else {
                data[pos / 8] &= !(1 << (pos % 8));
            }
        }
    }

    #[test]
    fn insert_extract_little_endian() {
        let s = sig("x", 4, 12, true, 1.0);
        let mut w = [0xFF; 8];
        s.insert(&mut w, -2);
        // Field bits 4..16 now hold 0xFFE; the rest is untouched.
        assert_eq!(u64::from_le_bytes(w), 0xFFFF_FFFF_FFFF_FFEF);
        assert_eq!(s.extract(&w), -2);
        let mut w = [0; 8];
        s.insert(&mut w, 0x123);
        assert_eq!(w[..2], [0x30, 0x12]);
        assert_eq!(s.extract(&w), 0x123);
        // Saturated on insert.
        s.insert(&mut w, 5000);
        assert_eq!(s.extract(&w), 2047);
        // A signal beyond the payload neither panics nor writes.
        let bad = sig("bad", 200, 8, false, 1.0);
        let mut w = [7; 8];
        bad.insert(&mut w, 3);
        assert_eq!((w, bad.extract(&w)), ([7; 8], 0));
        let straddle = sig("s", 60, 8, false, 1.0);
        straddle.insert(&mut w, 3);
        assert_eq!((w, straddle.extract(&w)), ([7; 8], 0));
        let mut big = [7; 64];
        straddle.insert(&mut big, 0xA5);
        assert_eq!(straddle.extract(&big), 0xA5);
        assert_eq!(big[7..9], [0x57, 0x0A]);
    }

    #[test]
    fn slice_packer_matches_the_bitwise_rule_at_every_position_and_length() {
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for len_bytes in [8usize, 12, 48, 64] {
            for _ in 0..400 {
                let length = 1 + (next() % 64) as usize;
                let start = (next() % (8 * len_bytes - length + 1) as u64) as usize;
                let signed = next() % 2 == 0;
                let s = sig("r", start as u16, length as u16, signed, 1.0);
                let raw = (next() as i64).clamp(s.raw_min(), s.raw_max());
                let mut fill = [0u8; 64];
                for b in fill.iter_mut() {
                    *b = next() as u8;
                }
                let mut got = fill;
                let mut want = fill;
                s.insert(&mut got[..len_bytes], raw);
                reference_insert(&mut want[..len_bytes], start, length, raw as u64);
                assert_eq!(got, want, "start {start} length {length}");
                assert_eq!(
                    s.extract(&got[..len_bytes]),
                    raw,
                    "start {start} length {length}"
                );
            }
        }
    }
}
