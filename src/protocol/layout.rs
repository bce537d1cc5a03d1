//! Signal layout of every message, and the little-endian bit packing that the
//! codec uses to apply it.
//!
//! The tables here are the code's copy of `config/hps.dbc`; the test
//! `tests/protocol_dbc.rs` checks them against the DBC signal by signal, and
//! the codec reads and writes frames only through them. Each table ends with
//! the two E2E signals [`COUNTER`] and [`CRC`].
//!
//! All signals are little-endian (Intel, DBC `@1`) in an 8-byte frame, so a
//! frame is handled as one `u64` built with `u64::from_le_bytes`, in which DBC
//! start bit `n` is bit `n`. No function here allocates or panics.

use super::messages::MessageKind;

/// Payload length of every frame of the protocol (classic CAN, DLC 8).
pub const FRAME_LEN: usize = 8;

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
    /// Payload length, bytes.
    pub dlc: u8,
    /// Signal layout; the last two entries are [`COUNTER`] and [`CRC`].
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

/// E2E alive counter, bits 52..56 of every frame.
pub const COUNTER: SignalSpec = sig("Counter", 52, 4, false, 1.0);
/// E2E CRC-8, byte 7 of every frame.
pub const CRC: SignalSpec = sig("Crc", 56, 8, false, 1.0);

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

/// Layout of `ControllerStatus`. Fault bit `k` of
/// [`Faults`](super::Faults) is entry `1 + k`.
pub static CONTROLLER_STATUS: [SignalSpec; 12] = [
    sig("State", 0, 3, false, 1.0),
    flag("FaultSensorTimeout", 8),
    flag("FaultSensorInvalid", 9),
    flag("FaultPressureTimeout", 10),
    flag("FaultOverrun", 11),
    flag("FaultForeignSender", 12),
    flag("FaultBusError", 13),
    flag("FaultE2E", 14),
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

static SPECS: [MessageSpec; 5] = [
    MessageSpec {
        kind: MessageKind::CornerSensors,
        name: "CornerSensors",
        sender: "SENSOR_ECU",
        cycle_time_ms: 1,
        dlc: 8,
        signals: &CORNER_SENSORS,
    },
    MessageSpec {
        kind: MessageKind::StrutPressures,
        name: "StrutPressures",
        sender: "SENSOR_ECU",
        cycle_time_ms: 10,
        dlc: 8,
        signals: &STRUT_PRESSURES,
    },
    MessageSpec {
        kind: MessageKind::ValveCommand,
        name: "ValveCommand",
        sender: "HPSD",
        cycle_time_ms: 1,
        dlc: 8,
        signals: &VALVE_COMMAND,
    },
    MessageSpec {
        kind: MessageKind::ControllerStatus,
        name: "ControllerStatus",
        sender: "HPSD",
        cycle_time_ms: 100,
        dlc: 8,
        signals: &CONTROLLER_STATUS,
    },
    MessageSpec {
        kind: MessageKind::RideRequest,
        name: "RideRequest",
        sender: "VEHICLE",
        cycle_time_ms: 100,
        dlc: 8,
        signals: &RIDE_REQUEST,
    },
];

/// The static description of `kind`.
pub fn message_spec(kind: MessageKind) -> &'static MessageSpec {
    match kind {
        MessageKind::CornerSensors => &SPECS[0],
        MessageKind::StrutPressures => &SPECS[1],
        MessageKind::ValveCommand => &SPECS[2],
        MessageKind::ControllerStatus => &SPECS[3],
        MessageKind::RideRequest => &SPECS[4],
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

    /// Writes `raw` (saturated to the raw range) into `word`.
    pub fn insert(&self, word: &mut u64, raw: i64) {
        let raw = raw.clamp(self.raw_min(), self.raw_max());
        let mask = self.mask();
        let shift = u32::from(self.start_bit);
        let (Some(field), Some(bits)) = (
            mask.checked_shl(shift),
            ((raw as u64) & mask).checked_shl(shift),
        ) else {
            return;
        };
        *word = (*word & !field) | bits;
    }

    /// Reads the raw value from `word`, sign-extended if signed.
    pub fn extract(&self, word: u64) -> i64 {
        let bits = word.checked_shr(u32::from(self.start_bit)).unwrap_or(0) & self.mask();
        if self.signed && self.length > 0 && self.length < 64 && bits >> (self.length - 1) != 0 {
            (bits | !self.mask()) as i64
        } else {
            bits as i64
        }
    }
}

/// Packs `physical` values (in table order) into a frame word. Entries of
/// `table` without a value (the trailing Counter and Crc) are left zero.
pub(crate) fn pack(table: &[SignalSpec], physical: &[f64]) -> u64 {
    let mut word = 0;
    for (spec, &value) in table.iter().zip(physical) {
        spec.insert(&mut word, spec.to_raw(value));
    }
    word
}

/// Reads every raw value of `table` from `word`, in table order.
pub(crate) fn unpack<const N: usize>(table: &[SignalSpec; N], word: u64) -> [i64; N] {
    let mut raw = [0; N];
    for (r, spec) in raw.iter_mut().zip(table) {
        *r = spec.extract(word);
    }
    raw
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_end_with_e2e_and_do_not_overlap() {
        for kind in MessageKind::ALL {
            let spec = message_spec(kind);
            assert_eq!(spec.kind, kind);
            let sigs = spec.signals;
            assert!(sigs.len() >= 3);
            assert_eq!(sigs[sigs.len() - 2], COUNTER, "{}", spec.name);
            assert_eq!(sigs[sigs.len() - 1], CRC, "{}", spec.name);
            let mut used = 0u64;
            for s in sigs {
                assert!(s.length >= 1 && u32::from(s.start_bit) + u32::from(s.length) <= 64);
                let field = s.mask() << s.start_bit;
                assert_eq!(used & field, 0, "{} overlaps in {}", s.name, spec.name);
                used |= field;
            }
        }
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

    #[test]
    fn insert_extract_little_endian() {
        let s = sig("x", 4, 12, true, 1.0);
        let mut w = u64::MAX;
        s.insert(&mut w, -2);
        // Field bits 4..16 now hold 0xFFE; the rest is untouched.
        assert_eq!(w, 0xFFFF_FFFF_FFFF_FFEF);
        assert_eq!(s.extract(w), -2);
        let mut w = 0;
        s.insert(&mut w, 0x123);
        assert_eq!(w.to_le_bytes()[..2], [0x30, 0x12]);
        assert_eq!(s.extract(w), 0x123);
        // Saturated on insert.
        s.insert(&mut w, 5000);
        assert_eq!(s.extract(w), 2047);
        // A start bit beyond the word neither panics nor writes.
        let bad = sig("bad", 200, 8, false, 1.0);
        let mut w = 7;
        bad.insert(&mut w, 3);
        assert_eq!((w, bad.extract(w)), (7, 0));
    }
}
