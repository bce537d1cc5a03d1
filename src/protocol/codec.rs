//! Frames ↔ typed messages: the codec used in the control cycle.
//!
//! [`encode`] turns a [`Message`] and an alive counter into an 8-byte
//! [`Frame`] with the CRC filled in; [`decode`] checks the identifier, length
//! and CRC of a received frame and returns the typed message with its
//! counter. Both go through the signal tables of [`super::layout`] only.
//!
//! Must not: allocate, panic (on any input), or judge the alive counter —
//! that is [`E2eRx`](super::E2eRx)'s job, per message, in the receiver.

use thiserror::Error;

use super::e2e::crc8_j1850;
use super::layout::{
    pack, unpack, CONTROLLER_STATUS, CORNER_SENSORS, COUNTER, CRC, FRAME_LEN, RIDE_REQUEST,
    STRUT_PRESSURES, VALVE_COMMAND,
};
use super::messages::{
    identify, ControllerState, ControllerStatus, CornerSensors, Faults, Message, MessageKind,
    RideMode, RideRequest, StrutPressures, ValveCommand, ValveMode,
};

/// Pascal per bar: the DBC carries pressures in bar, the code in Pa.
pub const PA_PER_BAR: f64 = 1e5;

/// A classic CAN data frame with a standard 11-bit identifier and 8 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Frame {
    /// 11-bit identifier.
    pub id: u32,
    /// Payload; byte 7 is the CRC.
    pub data: [u8; 8],
}

/// A successfully decoded frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decoded {
    /// The message.
    pub msg: Message,
    /// The frame's alive counter, 0..=15 as received (not yet checked).
    pub counter: u8,
}

/// Why a frame could not be decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum DecodeError {
    /// The identifier is not part of the protocol.
    #[error("unknown CAN id {0:#05x}")]
    UnknownId(u32),
    /// The payload length is wrong.
    #[error("CAN id {id:#05x}: length {got}, expected {expected}")]
    Length {
        /// Identifier.
        id: u32,
        /// Required length.
        expected: usize,
        /// Received length.
        got: usize,
    },
    /// The CRC byte does not match the payload.
    #[error("CAN id {id:#05x}: CRC {got:#04x}, expected {expected:#04x}")]
    Crc {
        /// Identifier.
        id: u32,
        /// CRC computed over the received payload.
        expected: u8,
        /// CRC byte received.
        got: u8,
    },
    /// An enumerated signal has a value without meaning.
    #[error("CAN id {id:#05x}: signal {signal} has undefined value {raw}")]
    BadEnum {
        /// Identifier.
        id: u32,
        /// DBC signal name.
        signal: &'static str,
        /// Raw value received.
        raw: u64,
    },
}

/// The CRC of a frame: over the identifier (as data ID) and bytes 0..=6.
pub fn frame_crc(id: u32, data: &[u8; 8]) -> u8 {
    // Protocol identifiers are 11-bit, so the truncation to 16 bits is exact.
    crc8_j1850(id as u16, &data[..7])
}

fn flag(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// Encodes `msg` with alive counter `counter` into a frame with the CRC set.
///
/// Physical values are rounded to the nearest raw value and saturated to the
/// raw range of their signal; NaN encodes as raw 0. `counter` is saturated to
/// 0..=15 (15 is never valid, so an out-of-range counter makes the frame be
/// rejected by the receiver rather than alias a valid one).
pub fn encode(msg: &Message, counter: u8) -> Frame {
    let id = msg.id();
    let mut word = match msg {
        Message::CornerSensors(_, m) => pack(
            &CORNER_SENSORS,
            &[
                m.body_accel_m_s2,
                m.wheel_accel_m_s2,
                m.stroke_m,
                flag(m.body_accel_valid),
                flag(m.wheel_accel_valid),
                flag(m.stroke_valid),
            ],
        ),
        Message::StrutPressures(_, m) => pack(
            &STRUT_PRESSURES,
            &[
                m.p_b_pa / PA_PER_BAR,
                m.p_a_pa / PA_PER_BAR,
                flag(m.p_b_valid),
                flag(m.p_a_valid),
            ],
        ),
        Message::ValveCommand(_, m) => pack(&VALVE_COMMAND, &[m.spool, f64::from(m.mode as u8)]),
        Message::ControllerStatus(m) => {
            let f = |bit: Faults| flag(m.faults.contains(bit));
            pack(
                &CONTROLLER_STATUS,
                &[
                    f64::from(m.state as u8),
                    f(Faults::SENSOR_TIMEOUT),
                    f(Faults::SENSOR_INVALID),
                    f(Faults::PRESSURE_TIMEOUT),
                    f(Faults::OVERRUN),
                    f(Faults::FOREIGN_SENDER),
                    f(Faults::BUS_ERROR),
                    f(Faults::E2E),
                    f64::from(m.overruns),
                    m.worst_period_error_s,
                ],
            )
        }
        Message::RideRequest(m) => pack(
            &RIDE_REQUEST,
            &[m.ride_height_offset_m, f64::from(m.mode as u8)],
        ),
    };
    COUNTER.insert(&mut word, i64::from(counter));
    let crc = frame_crc(id, &word.to_le_bytes());
    CRC.insert(&mut word, i64::from(crc));
    Frame {
        id,
        data: word.to_le_bytes(),
    }
}

/// Decodes a received frame: identifier, length (8) and CRC are checked; the
/// alive counter is returned unchecked.
pub fn decode(id: u32, data: &[u8]) -> Result<Decoded, DecodeError> {
    let Some((kind, corner)) = identify(id) else {
        return Err(DecodeError::UnknownId(id));
    };
    let Ok(bytes) = <[u8; FRAME_LEN]>::try_from(data) else {
        return Err(DecodeError::Length {
            id,
            expected: FRAME_LEN,
            got: data.len(),
        });
    };
    let word = u64::from_le_bytes(bytes);
    let got = CRC.extract(word) as u8;
    let expected = frame_crc(id, &bytes);
    if got != expected {
        return Err(DecodeError::Crc { id, expected, got });
    }
    let counter = COUNTER.extract(word) as u8;
    let bad_enum = |signal: &'static str, raw: i64| DecodeError::BadEnum {
        id,
        signal,
        raw: raw as u64,
    };
    // `identify` returns a corner exactly for the per-corner kinds.
    let msg = match (kind, corner) {
        (MessageKind::CornerSensors, Some(c)) => {
            let t = &CORNER_SENSORS;
            let r = unpack(t, word);
            Message::CornerSensors(
                c,
                CornerSensors {
                    body_accel_m_s2: t[0].to_physical(r[0]),
                    wheel_accel_m_s2: t[1].to_physical(r[1]),
                    stroke_m: t[2].to_physical(r[2]),
                    body_accel_valid: r[3] != 0,
                    wheel_accel_valid: r[4] != 0,
                    stroke_valid: r[5] != 0,
                },
            )
        }
        (MessageKind::StrutPressures, Some(c)) => {
            let t = &STRUT_PRESSURES;
            let r = unpack(t, word);
            Message::StrutPressures(
                c,
                StrutPressures {
                    p_b_pa: t[0].to_physical(r[0]) * PA_PER_BAR,
                    p_a_pa: t[1].to_physical(r[1]) * PA_PER_BAR,
                    p_b_valid: r[2] != 0,
                    p_a_valid: r[3] != 0,
                },
            )
        }
        (MessageKind::ValveCommand, Some(c)) => {
            let t = &VALVE_COMMAND;
            let r = unpack(t, word);
            let mode = ValveMode::from_raw(r[1] as u64).ok_or_else(|| bad_enum(t[1].name, r[1]))?;
            Message::ValveCommand(
                c,
                ValveCommand {
                    spool: t[0].to_physical(r[0]),
                    mode,
                },
            )
        }
        (MessageKind::ControllerStatus, _) => {
            let t = &CONTROLLER_STATUS;
            let r = unpack(t, word);
            let state =
                ControllerState::from_raw(r[0] as u64).ok_or_else(|| bad_enum(t[0].name, r[0]))?;
            let mut faults = Faults::empty();
            // Entries 1..=7 are the fault bits 0..=6.
            for (k, &raw) in r[1..8].iter().enumerate() {
                if raw != 0 {
                    faults.insert(Faults(1 << k));
                }
            }
            Message::ControllerStatus(ControllerStatus {
                state,
                faults,
                overruns: r[8] as u16,
                worst_period_error_s: t[9].to_physical(r[9]),
            })
        }
        (MessageKind::RideRequest, _) => {
            let t = &RIDE_REQUEST;
            let r = unpack(t, word);
            let mode = RideMode::from_raw(r[1] as u64).ok_or_else(|| bad_enum(t[1].name, r[1]))?;
            Message::RideRequest(RideRequest {
                ride_height_offset_m: t[0].to_physical(r[0]),
                mode,
            })
        }
        (
            MessageKind::CornerSensors | MessageKind::StrutPressures | MessageKind::ValveCommand,
            None,
        ) => return Err(DecodeError::UnknownId(id)),
    };
    Ok(Decoded { msg, counter })
}

#[cfg(test)]
mod tests {
    use super::super::layout::signals;
    use super::super::messages::Corner;
    use super::*;

    fn samples() -> Vec<Message> {
        let mut v = Vec::new();
        for c in Corner::ALL {
            v.push(Message::CornerSensors(
                c,
                CornerSensors {
                    body_accel_m_s2: -9.81 + c.index() as f64,
                    wheel_accel_m_s2: 123.45,
                    stroke_m: -0.012_34,
                    body_accel_valid: true,
                    wheel_accel_valid: c.index() % 2 == 0,
                    stroke_valid: false,
                },
            ));
            v.push(Message::StrutPressures(
                c,
                StrutPressures {
                    p_b_pa: 180e5,
                    p_a_pa: 42.17e5,
                    p_b_valid: true,
                    p_a_valid: false,
                },
            ));
            v.push(Message::ValveCommand(
                c,
                ValveCommand {
                    spool: -0.25,
                    mode: ValveMode::Active,
                },
            ));
        }
        for state in [
            ControllerState::Init,
            ControllerState::Active,
            ControllerState::FailSafe,
            ControllerState::Stopping,
        ] {
            v.push(Message::ControllerStatus(ControllerStatus {
                state,
                faults: Faults(Faults::OVERRUN.0 | Faults::E2E.0),
                overruns: 65535,
                worst_period_error_s: 0.000_321,
            }));
        }
        for mode in [RideMode::Default, RideMode::Levelling, RideMode::Comfort] {
            v.push(Message::RideRequest(RideRequest {
                ride_height_offset_m: 0.05,
                mode,
            }));
        }
        v
    }

    /// Half an LSB in the message's SI unit, per physical field.
    fn close(a: &Message, b: &Message) -> bool {
        let near = |x: f64, y: f64, lsb: f64| (x - y).abs() <= lsb / 2.0 + 1e-12;
        match (a, b) {
            (Message::CornerSensors(ca, x), Message::CornerSensors(cb, y)) => {
                ca == cb
                    && near(x.body_accel_m_s2, y.body_accel_m_s2, 0.001)
                    && near(x.wheel_accel_m_s2, y.wheel_accel_m_s2, 0.01)
                    && near(x.stroke_m, y.stroke_m, 1e-5)
                    && (x.body_accel_valid, x.wheel_accel_valid, x.stroke_valid)
                        == (y.body_accel_valid, y.wheel_accel_valid, y.stroke_valid)
            }
            (Message::StrutPressures(ca, x), Message::StrutPressures(cb, y)) => {
                ca == cb
                    && near(x.p_b_pa, y.p_b_pa, 0.01 * PA_PER_BAR)
                    && near(x.p_a_pa, y.p_a_pa, 0.01 * PA_PER_BAR)
                    && (x.p_a_valid, x.p_b_valid) == (y.p_a_valid, y.p_b_valid)
            }
            (Message::ValveCommand(ca, x), Message::ValveCommand(cb, y)) => {
                ca == cb && near(x.spool, y.spool, 1.0 / 32767.0) && x.mode == y.mode
            }
            (Message::ControllerStatus(x), Message::ControllerStatus(y)) => {
                x.state == y.state
                    && x.faults == y.faults
                    && x.overruns == y.overruns
                    && near(x.worst_period_error_s, y.worst_period_error_s, 1e-6)
            }
            (Message::RideRequest(x), Message::RideRequest(y)) => {
                near(x.ride_height_offset_m, y.ride_height_offset_m, 1e-5) && x.mode == y.mode
            }
            _ => false,
        }
    }

    #[test]
    fn round_trip_every_kind_and_counter() {
        for (i, msg) in samples().iter().enumerate() {
            let counter = (i % 15) as u8;
            let f = encode(msg, counter);
            assert_eq!(f.id, msg.id());
            let d = decode(f.id, &f.data).expect("decodes");
            assert_eq!(d.counter, counter);
            assert!(close(msg, &d.msg), "{msg:?} -> {:?}", d.msg);
        }
    }

    #[test]
    fn known_frame_bytes() {
        // BodyAccel 1.0 -> 1000 = 0x03E8; WheelAccel -1.0 -> -100 = 0xFF9C;
        // Stroke 0.1 -> 10000 = 0x2710; valid bits 0b101; counter 3.
        let msg = Message::CornerSensors(
            Corner::FrontLeft,
            CornerSensors {
                body_accel_m_s2: 1.0,
                wheel_accel_m_s2: -1.0,
                stroke_m: 0.1,
                body_accel_valid: true,
                wheel_accel_valid: false,
                stroke_valid: true,
            },
        );
        let f = encode(&msg, 3);
        assert_eq!(f.id, 0x100);
        assert_eq!(f.data[..7], [0xE8, 0x03, 0x9C, 0xFF, 0x10, 0x27, 0x35]);
        assert_eq!(f.data[7], crc8_j1850(0x100, &f.data[..7]));
    }

    #[test]
    fn saturation_at_range_ends() {
        let msg = Message::CornerSensors(
            Corner::RearLeft,
            CornerSensors {
                body_accel_m_s2: 1e6,
                wheel_accel_m_s2: -1e6,
                stroke_m: f64::NAN,
                body_accel_valid: true,
                wheel_accel_valid: true,
                stroke_valid: true,
            },
        );
        let d = decode(0x102, &encode(&msg, 0).data).unwrap();
        let Message::CornerSensors(_, m) = d.msg else {
            panic!("wrong kind {d:?}")
        };
        assert!((m.body_accel_m_s2 - 32.767).abs() < 1e-9);
        assert!((m.wheel_accel_m_s2 + 327.68).abs() < 1e-9);
        assert_eq!(m.stroke_m, 0.0);

        let msg = Message::StrutPressures(
            Corner::FrontLeft,
            StrutPressures {
                p_b_pa: -1e5,
                p_a_pa: 1e9,
                p_b_valid: true,
                p_a_valid: true,
            },
        );
        let d = decode(0x120, &encode(&msg, 0).data).unwrap();
        let Message::StrutPressures(_, m) = d.msg else {
            panic!("wrong kind {d:?}")
        };
        assert_eq!(m.p_b_pa, 0.0);
        assert!((m.p_a_pa - 655.35e5).abs() < 1e-3);

        let msg = Message::ValveCommand(
            Corner::FrontLeft,
            ValveCommand {
                spool: 2.0,
                mode: ValveMode::Neutral,
            },
        );
        let d = decode(0x0A0, &encode(&msg, 0).data).unwrap();
        let Message::ValveCommand(_, m) = d.msg else {
            panic!("wrong kind {d:?}")
        };
        assert!((m.spool - 1.0).abs() < 1e-12);

        let msg = Message::ControllerStatus(ControllerStatus {
            state: ControllerState::Active,
            faults: Faults(0xFFFF),
            overruns: 7,
            worst_period_error_s: 1.0,
        });
        let d = decode(0x300, &encode(&msg, 99).data).unwrap();
        let Message::ControllerStatus(m) = d.msg else {
            panic!("wrong kind {d:?}")
        };
        // Undefined fault bits are dropped; the counter saturates to 15.
        assert_eq!(m.faults, Faults::ALL);
        assert!((m.worst_period_error_s - 0.065535).abs() < 1e-12);
        assert_eq!(d.counter, 15);
    }

    #[test]
    fn every_single_bit_flip_is_detected() {
        for msg in samples() {
            let f = encode(&msg, 5);
            for bit in 0..64 {
                let mut data = f.data;
                data[bit / 8] ^= 1 << (bit % 8);
                match decode(f.id, &data) {
                    Err(DecodeError::Crc { id, .. }) => assert_eq!(id, f.id),
                    other => panic!("{msg:?} bit {bit}: {other:?}"),
                }
            }
        }
    }

    #[test]
    fn crc_covers_the_identifier() {
        let msg = samples()[0];
        let f = encode(&msg, 1);
        // Same payload presented under the next corner's identifier.
        assert!(matches!(
            decode(f.id + 1, &f.data),
            Err(DecodeError::Crc { .. })
        ));
    }

    #[test]
    fn wrong_length_and_unknown_id_rejected() {
        let f = encode(&samples()[0], 0);
        for len in [0, 1, 7] {
            assert_eq!(
                decode(f.id, &f.data[..len]),
                Err(DecodeError::Length {
                    id: f.id,
                    expected: 8,
                    got: len
                })
            );
        }
        let mut long = [0u8; 9];
        long[..8].copy_from_slice(&f.data);
        assert_eq!(
            decode(f.id, &long),
            Err(DecodeError::Length {
                id: f.id,
                expected: 8,
                got: 9
            })
        );
        assert_eq!(decode(0x7FF, &f.data), Err(DecodeError::UnknownId(0x7FF)));
    }

    /// Builds a frame with a valid CRC around an arbitrary raw payload.
    fn with_crc(id: u32, mut data: [u8; 8]) -> [u8; 8] {
        data[7] = frame_crc(id, &data);
        data
    }

    #[test]
    fn undefined_enum_values_rejected() {
        // ValveCommand Mode = 2 (bits 16..18).
        let data = with_crc(0x0A1, [0, 0, 0b10, 0, 0, 0, 0, 0]);
        assert_eq!(
            decode(0x0A1, &data),
            Err(DecodeError::BadEnum {
                id: 0x0A1,
                signal: "Mode",
                raw: 2
            })
        );
        // ControllerStatus State = 5.
        let data = with_crc(0x300, [5, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(
            decode(0x300, &data),
            Err(DecodeError::BadEnum {
                id: 0x300,
                signal: "State",
                raw: 5
            })
        );
        // RideRequest RideMode = 3.
        let data = with_crc(0x200, [0, 0, 0b11, 0, 0, 0, 0, 0]);
        assert_eq!(
            decode(0x200, &data),
            Err(DecodeError::BadEnum {
                id: 0x200,
                signal: "RideMode",
                raw: 3
            })
        );
    }

    #[test]
    fn fault_bits_map_to_dbc_bits_8_plus_k() {
        let table = signals(MessageKind::ControllerStatus);
        for k in 0..7u16 {
            let msg = Message::ControllerStatus(ControllerStatus {
                state: ControllerState::Init,
                faults: Faults(1 << k),
                overruns: 0,
                worst_period_error_s: 0.0,
            });
            let f = encode(&msg, 0);
            let word = u64::from_le_bytes(f.data) & !(0xFF << 56);
            assert_eq!(word, 1 << (8 + k));
            assert_eq!(table[1 + usize::from(k)].start_bit, 8 + k);
        }
    }
}
