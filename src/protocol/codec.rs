//! Frames ↔ typed messages: the codec used in the control cycle.
//!
//! [`encode`] turns a [`Message`] and an alive counter into a [`Frame`] of
//! the message's format (classic 8 bytes, or CAN FD of its length) with the
//! CRC filled in; [`decode`] checks the identifier, the format, the length
//! and the CRC of a received frame and returns the typed message with its
//! counter. Both go through the signal tables of [`super::layout`] only.
//!
//! Must not: allocate, panic (on any input), or judge the alive counter —
//! that is [`E2eRx`](super::E2eRx)'s job, per message, in the receiver.

use thiserror::Error;

use super::e2e::crc8_j1850;
use super::frame::{Frame, FrameFormat, MAX_PAYLOAD};
use super::layout::{
    e2e_counter, e2e_crc, message_spec, pack, unpack, SignalSpec, CONTROLLER_STATUS,
    CORNER_SENSORS, FD_SENSORS, FD_SENSOR_SIGNALS_PER_CORNER, FULL_CAR_STATUS, RIDE_REQUEST,
    STRUT_PRESSURES, VALVE_COMMAND, VALVE_COMMANDS, VEHICLE_DYNAMICS,
};
use super::messages::{
    identify, ControllerState, ControllerStatus, CornerFaults, CornerSample, CornerSensors, Faults,
    FullCarStatus, Message, MessageKind, RideMode, RideRequest, SensorGroup, StrutPressures,
    ValveCommand, ValveMode, VehicleDynamics,
};

/// Pascal per bar: the DBC carries pressures in bar, the code in Pa.
pub const PA_PER_BAR: f64 = 1e5;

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
    /// A classic frame on an FD message's identifier, or an FD frame on a
    /// classic one.
    #[error("CAN id {id:#05x}: {got} frame, expected {expected}")]
    Format {
        /// Identifier.
        id: u32,
        /// The message's format.
        expected: FrameFormat,
        /// The received frame's format.
        got: FrameFormat,
    },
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

/// The CRC of a frame's `payload` (its whole payload, CRC byte included):
/// over the identifier (as data ID) and every byte but the last.
pub fn frame_crc(id: u32, payload: &[u8]) -> u8 {
    let body = payload.split_last().map_or(&[][..], |(_, body)| body);
    // Protocol identifiers are 11-bit, so the truncation to 16 bits is exact.
    crc8_j1850(id as u16, body)
}

fn flag(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// The values of `FdSensors` in table order (DBC units), from a group.
fn fd_sensor_values(g: &SensorGroup) -> [f64; 36] {
    let mut v = [0.0; 36];
    let first = g.first.index();
    for (i, s) in g.samples.iter().take(usize::from(g.count)).enumerate() {
        let Some(corner) = v
            .chunks_exact_mut(FD_SENSOR_SIGNALS_PER_CORNER)
            .nth(first + i)
        else {
            break;
        };
        corner.copy_from_slice(&[
            s.body_accel_m_s2,
            s.wheel_accel_m_s2,
            s.stroke_m,
            s.p_a_pa / PA_PER_BAR,
            s.p_b_pa / PA_PER_BAR,
            flag(s.body_accel_valid),
            flag(s.wheel_accel_valid),
            flag(s.stroke_valid),
            flag(s.pressures_valid),
        ]);
    }
    v
}

/// The values of `ValveCommands` in table order.
fn valve_command_values(cmds: &[ValveCommand; 4]) -> [f64; 8] {
    let mut v = [0.0; 8];
    for (pair, c) in v.chunks_exact_mut(2).zip(cmds) {
        pair.copy_from_slice(&[c.spool, f64::from(c.mode as u8)]);
    }
    v
}

/// The seven fault bits of `faults` as table values.
fn fault_values(faults: Faults) -> [f64; 7] {
    Faults::EACH.map(|bit| flag(faults.contains(bit)))
}

/// The values of `FullCarStatus` in table order.
fn full_car_status_values(m: &FullCarStatus) -> [f64; 23] {
    let mut v = [0.0; 23];
    v[0] = f64::from(m.state as u8);
    v[1..8].copy_from_slice(&fault_values(m.faults));
    v[8] = flag(m.feed_forward_off);
    for (bits, cf) in v[9..21].chunks_exact_mut(3).zip(&m.corner_faults) {
        for (b, each) in bits.iter_mut().zip(CornerFaults::EACH) {
            *b = flag(cf.contains(each));
        }
    }
    v[21] = f64::from(m.overruns);
    v[22] = m.worst_period_error_s;
    v
}

/// Encodes `msg` with alive counter `counter` into a frame with the CRC set.
///
/// Physical values are rounded to the nearest raw value and saturated to the
/// raw range of their signal; NaN encodes as raw 0. `counter` is saturated to
/// 0..=15 (15 is never valid, so an out-of-range counter makes the frame be
/// rejected by the receiver rather than alias a valid one).
pub fn encode(msg: &Message, counter: u8) -> Frame {
    let id = msg.id();
    let spec = message_spec(msg.kind());
    let len = usize::from(spec.dlc).min(MAX_PAYLOAD);
    let mut data = [0u8; MAX_PAYLOAD];
    let buf = &mut data[..len];
    match msg {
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
            buf,
        ),
        Message::StrutPressures(_, m) => pack(
            &STRUT_PRESSURES,
            &[
                m.p_b_pa / PA_PER_BAR,
                m.p_a_pa / PA_PER_BAR,
                flag(m.p_b_valid),
                flag(m.p_a_valid),
            ],
            buf,
        ),
        Message::ValveCommand(_, m) => {
            pack(&VALVE_COMMAND, &[m.spool, f64::from(m.mode as u8)], buf)
        }
        Message::ControllerStatus(m) => {
            let mut v = [0.0; 10];
            v[0] = f64::from(m.state as u8);
            v[1..8].copy_from_slice(&fault_values(m.faults));
            v[8] = f64::from(m.overruns);
            v[9] = m.worst_period_error_s;
            pack(&CONTROLLER_STATUS, &v, buf)
        }
        Message::RideRequest(m) => pack(
            &RIDE_REQUEST,
            &[m.ride_height_offset_m, f64::from(m.mode as u8)],
            buf,
        ),
        Message::FdSensors(g) => pack(&FD_SENSORS, &fd_sensor_values(g), buf),
        Message::ValveCommands(c) => pack(&VALVE_COMMANDS, &valve_command_values(c), buf),
        Message::VehicleDynamics(m) => pack(
            &VEHICLE_DYNAMICS,
            &[
                m.a_x_m_s2,
                m.a_y_m_s2,
                m.yaw_rate_rad_s,
                m.speed_m_s,
                flag(m.a_x_valid),
                flag(m.a_y_valid),
                flag(m.yaw_rate_valid),
                flag(m.speed_valid),
            ],
            buf,
        ),
        Message::FullCarStatus(m) => pack(&FULL_CAR_STATUS, &full_car_status_values(m), buf),
    }
    e2e_counter(len).insert(buf, i64::from(counter));
    let crc = frame_crc(id, buf);
    e2e_crc(len).insert(buf, i64::from(crc));
    Frame {
        id,
        format: spec.format,
        len: len as u8,
        data,
    }
}

/// The seven fault bits from raw table values (entries 1..=7 of both status
/// tables).
fn faults_from(raw: &[i64]) -> Faults {
    let mut faults = Faults::empty();
    for (&r, bit) in raw.iter().zip(Faults::EACH) {
        if r != 0 {
            faults.insert(bit);
        }
    }
    faults
}

/// Decodes a received frame: identifier, format, length and CRC are
/// checked; the alive counter is returned unchecked.
pub fn decode(frame: &Frame) -> Result<Decoded, DecodeError> {
    let id = frame.id;
    let Some((kind, corner)) = identify(id) else {
        return Err(DecodeError::UnknownId(id));
    };
    let spec = message_spec(kind);
    if frame.format != spec.format {
        return Err(DecodeError::Format {
            id,
            expected: spec.format,
            got: frame.format,
        });
    }
    let data = frame.payload();
    let len = usize::from(spec.dlc);
    if data.len() != len {
        return Err(DecodeError::Length {
            id,
            expected: len,
            got: data.len(),
        });
    }
    let got = e2e_crc(len).extract(data) as u8;
    let expected = frame_crc(id, data);
    if got != expected {
        return Err(DecodeError::Crc { id, expected, got });
    }
    let counter = e2e_counter(len).extract(data) as u8;
    let bad_enum = |signal: &SignalSpec, raw: i64| DecodeError::BadEnum {
        id,
        signal: signal.name,
        raw: raw as u64,
    };
    let state = |t: &SignalSpec, raw: i64| {
        ControllerState::from_raw(raw as u64).ok_or_else(|| bad_enum(t, raw))
    };
    let mode =
        |t: &SignalSpec, raw: i64| ValveMode::from_raw(raw as u64).ok_or_else(|| bad_enum(t, raw));
    // `identify` returns a corner exactly for the per-corner kinds.
    let msg = match (kind, corner) {
        (MessageKind::CornerSensors, Some(c)) => {
            let t = &CORNER_SENSORS;
            let r = unpack(t, data);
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
            let r = unpack(t, data);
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
            let r = unpack(t, data);
            Message::ValveCommand(
                c,
                ValveCommand {
                    spool: t[0].to_physical(r[0]),
                    mode: mode(&t[1], r[1])?,
                },
            )
        }
        (MessageKind::ControllerStatus, _) => {
            let t = &CONTROLLER_STATUS;
            let r = unpack(t, data);
            Message::ControllerStatus(ControllerStatus {
                state: state(&t[0], r[0])?,
                faults: faults_from(&r[1..8]),
                overruns: r[8] as u16,
                worst_period_error_s: t[9].to_physical(r[9]),
            })
        }
        (MessageKind::RideRequest, _) => {
            let t = &RIDE_REQUEST;
            let r = unpack(t, data);
            let mode = RideMode::from_raw(r[1] as u64).ok_or_else(|| bad_enum(&t[1], r[1]))?;
            Message::RideRequest(RideRequest {
                ride_height_offset_m: t[0].to_physical(r[0]),
                mode,
            })
        }
        (MessageKind::FdSensors, _) => {
            let t = &FD_SENSORS;
            let r = unpack(t, data);
            let mut samples = [CornerSample::default(); 4];
            let n = FD_SENSOR_SIGNALS_PER_CORNER;
            for (k, s) in samples.iter_mut().enumerate() {
                let (t, r) = (&t[n * k..n * (k + 1)], &r[n * k..n * (k + 1)]);
                *s = CornerSample {
                    body_accel_m_s2: t[0].to_physical(r[0]),
                    wheel_accel_m_s2: t[1].to_physical(r[1]),
                    stroke_m: t[2].to_physical(r[2]),
                    p_a_pa: t[3].to_physical(r[3]) * PA_PER_BAR,
                    p_b_pa: t[4].to_physical(r[4]) * PA_PER_BAR,
                    body_accel_valid: r[5] != 0,
                    wheel_accel_valid: r[6] != 0,
                    stroke_valid: r[7] != 0,
                    pressures_valid: r[8] != 0,
                };
            }
            Message::FdSensors(SensorGroup::all(samples))
        }
        (MessageKind::ValveCommands, _) => {
            let t = &VALVE_COMMANDS;
            let r = unpack(t, data);
            let mut cmds = [ValveCommand {
                spool: 0.0,
                mode: ValveMode::Neutral,
            }; 4];
            for (k, c) in cmds.iter_mut().enumerate() {
                let (spool, m) = (2 * k, 2 * k + 1);
                *c = ValveCommand {
                    spool: t[spool].to_physical(r[spool]),
                    mode: mode(&t[m], r[m])?,
                };
            }
            Message::ValveCommands(cmds)
        }
        (MessageKind::VehicleDynamics, _) => {
            let t = &VEHICLE_DYNAMICS;
            let r = unpack(t, data);
            Message::VehicleDynamics(VehicleDynamics {
                a_x_m_s2: t[0].to_physical(r[0]),
                a_y_m_s2: t[1].to_physical(r[1]),
                yaw_rate_rad_s: t[2].to_physical(r[2]),
                speed_m_s: t[3].to_physical(r[3]),
                a_x_valid: r[4] != 0,
                a_y_valid: r[5] != 0,
                yaw_rate_valid: r[6] != 0,
                speed_valid: r[7] != 0,
            })
        }
        (MessageKind::FullCarStatus, _) => {
            let t = &FULL_CAR_STATUS;
            let r = unpack(t, data);
            let mut corner_faults = [CornerFaults::default(); 4];
            for (cf, bits) in corner_faults.iter_mut().zip(r[9..21].chunks_exact(3)) {
                for (&b, each) in bits.iter().zip(CornerFaults::EACH) {
                    if b != 0 {
                        cf.0 |= each.0;
                    }
                }
            }
            Message::FullCarStatus(FullCarStatus {
                state: state(&t[0], r[0])?,
                faults: faults_from(&r[1..8]),
                corner_faults,
                feed_forward_off: r[8] != 0,
                overruns: r[21] as u16,
                worst_period_error_s: t[22].to_physical(r[22]),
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

    /// `decode` of a frame's identifier with other payload bytes.
    fn decode_bytes(id: u32, format: FrameFormat, payload: &[u8]) -> Result<Decoded, DecodeError> {
        decode(&Frame::new(id, format, payload).expect("a valid length"))
    }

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
        v.extend(fd_samples());
        v
    }

    fn corner_sample(k: usize) -> CornerSample {
        CornerSample {
            stroke_m: -0.012_34 + 0.01 * k as f64,
            body_accel_m_s2: -9.81 + k as f64,
            wheel_accel_m_s2: 123.45 - 7.0 * k as f64,
            p_a_pa: 42.17e5 + 1e5 * k as f64,
            p_b_pa: 180e5 - 3e5 * k as f64,
            stroke_valid: k != 1,
            body_accel_valid: k != 2,
            wheel_accel_valid: k != 3,
            pressures_valid: k != 0,
        }
    }

    /// The full car's FD messages.
    fn fd_samples() -> Vec<Message> {
        let group = SensorGroup::all([0, 1, 2, 3].map(corner_sample));
        let cmds = [0, 1, 2, 3].map(|k| ValveCommand {
            spool: -0.75 + 0.5 * k as f64,
            mode: if k == 2 {
                ValveMode::Neutral
            } else {
                ValveMode::Active
            },
        });
        let vd = VehicleDynamics {
            a_x_m_s2: -7.848,
            a_y_m_s2: 4.905,
            yaw_rate_rad_s: -0.3123,
            speed_m_s: 22.22,
            a_x_valid: true,
            a_y_valid: false,
            yaw_rate_valid: true,
            speed_valid: true,
        };
        let status = FullCarStatus {
            state: ControllerState::FailSafe,
            faults: Faults(Faults::SENSOR_TIMEOUT.0 | Faults::E2E.0),
            corner_faults: [
                CornerFaults(0),
                CornerFaults::SENSOR_TIMEOUT,
                CornerFaults(CornerFaults::SENSOR_INVALID.0 | CornerFaults::PRESSURE.0),
                CornerFaults(7),
            ],
            feed_forward_off: true,
            overruns: 1234,
            worst_period_error_s: 0.000_321,
        };
        vec![
            Message::FdSensors(group),
            Message::ValveCommands(cmds),
            Message::VehicleDynamics(vd),
            Message::FullCarStatus(status),
            Message::FullCarStatus(FullCarStatus {
                state: ControllerState::Active,
                faults: Faults::empty(),
                corner_faults: [CornerFaults(0); 4],
                feed_forward_off: false,
                overruns: 0,
                worst_period_error_s: 0.0,
            }),
        ]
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
            (Message::FdSensors(x), Message::FdSensors(y)) => {
                (x.first, x.count, y.first, y.count) == (Corner::FrontLeft, 4, Corner::FrontLeft, 4)
                    && x.samples.iter().zip(&y.samples).all(|(a, b)| {
                        near(a.stroke_m, b.stroke_m, 1e-5)
                            && near(a.body_accel_m_s2, b.body_accel_m_s2, 0.001)
                            && near(a.wheel_accel_m_s2, b.wheel_accel_m_s2, 0.01)
                            && near(a.p_a_pa, b.p_a_pa, 0.01 * PA_PER_BAR)
                            && near(a.p_b_pa, b.p_b_pa, 0.01 * PA_PER_BAR)
                            && (
                                a.stroke_valid,
                                a.body_accel_valid,
                                a.wheel_accel_valid,
                                a.pressures_valid,
                            ) == (
                                b.stroke_valid,
                                b.body_accel_valid,
                                b.wheel_accel_valid,
                                b.pressures_valid,
                            )
                    })
            }
            (Message::ValveCommands(x), Message::ValveCommands(y)) => x
                .iter()
                .zip(y)
                .all(|(a, b)| near(a.spool, b.spool, 1.0 / 32767.0) && a.mode == b.mode),
            (Message::VehicleDynamics(x), Message::VehicleDynamics(y)) => {
                near(x.a_x_m_s2, y.a_x_m_s2, 0.001)
                    && near(x.a_y_m_s2, y.a_y_m_s2, 0.001)
                    && near(x.yaw_rate_rad_s, y.yaw_rate_rad_s, 1e-4)
                    && near(x.speed_m_s, y.speed_m_s, 0.01)
                    && (x.a_x_valid, x.a_y_valid, x.yaw_rate_valid, x.speed_valid)
                        == (y.a_x_valid, y.a_y_valid, y.yaw_rate_valid, y.speed_valid)
            }
            (Message::FullCarStatus(x), Message::FullCarStatus(y)) => {
                x.state == y.state
                    && x.faults == y.faults
                    && x.corner_faults == y.corner_faults
                    && x.feed_forward_off == y.feed_forward_off
                    && x.overruns == y.overruns
                    && near(x.worst_period_error_s, y.worst_period_error_s, 1e-6)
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
            assert_eq!(f.format, message_spec(msg.kind()).format);
            let d = decode(&f).expect("decodes");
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
        assert_eq!(f.format, FrameFormat::Classic);
        assert_eq!(f.payload()[..7], [0xE8, 0x03, 0x9C, 0xFF, 0x10, 0x27, 0x35]);
        assert_eq!(f.payload()[7], crc8_j1850(0x100, &f.payload()[..7]));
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
        let d = decode(&encode(&msg, 0)).unwrap();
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
        let d = decode(&encode(&msg, 0)).unwrap();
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
        let d = decode(&encode(&msg, 0)).unwrap();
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
        let d = decode(&encode(&msg, 99)).unwrap();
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
            for bit in 0..8 * f.payload().len() {
                let mut g = f;
                g.payload_mut()[bit / 8] ^= 1 << (bit % 8);
                match decode(&g) {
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
            decode(&Frame { id: f.id + 1, ..f }),
            Err(DecodeError::Crc { .. })
        ));
    }

    #[test]
    fn wrong_length_and_unknown_id_rejected() {
        let f = encode(&samples()[0], 0);
        for len in [0, 1, 7] {
            assert_eq!(
                decode_bytes(f.id, FrameFormat::Classic, &f.payload()[..len]),
                Err(DecodeError::Length {
                    id: f.id,
                    expected: 8,
                    got: len
                })
            );
        }
        assert_eq!(
            decode(&Frame { id: 0x7FF, ..f }),
            Err(DecodeError::UnknownId(0x7FF))
        );
    }

    /// Builds a classic frame with a valid CRC around an arbitrary raw
    /// payload.
    fn with_crc(id: u32, mut data: [u8; 8]) -> Frame {
        data[7] = frame_crc(id, &data);
        Frame::classic(id, data)
    }

    #[test]
    fn undefined_enum_values_rejected() {
        // ValveCommand Mode = 2 (bits 16..18).
        let data = with_crc(0x0A1, [0, 0, 0b10, 0, 0, 0, 0, 0]);
        assert_eq!(
            decode(&data),
            Err(DecodeError::BadEnum {
                id: 0x0A1,
                signal: "Mode",
                raw: 2
            })
        );
        // ControllerStatus State = 5.
        let data = with_crc(0x300, [5, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(
            decode(&data),
            Err(DecodeError::BadEnum {
                id: 0x300,
                signal: "State",
                raw: 5
            })
        );
        // RideRequest RideMode = 3.
        let data = with_crc(0x200, [0, 0, 0b11, 0, 0, 0, 0, 0]);
        assert_eq!(
            decode(&data),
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
            let bytes: [u8; 8] = f.payload().try_into().unwrap();
            let word = u64::from_le_bytes(bytes) & !(0xFF << 56);
            assert_eq!(word, 1 << (8 + k));
            assert_eq!(table[1 + usize::from(k)].start_bit, 8 + k);
        }
    }

    #[test]
    fn fd_frames_have_their_format_length_and_e2e_bytes() {
        for (i, msg) in fd_samples().iter().enumerate() {
            let counter = 3 + i as u8;
            let f = encode(msg, counter);
            let spec = message_spec(msg.kind());
            assert_eq!(
                (f.format, f.payload().len()),
                (FrameFormat::Fd, usize::from(spec.dlc))
            );
            let p = f.payload();
            let n = p.len();
            // CRC in the last byte over the ID (low byte first) and the rest;
            // the counter in the high nibble of the byte before it.
            assert_eq!(p[n - 1], crc8_j1850(f.id as u16, &p[..n - 1]), "{msg:?}");
            assert_eq!(p[n - 2] >> 4, counter, "{msg:?}");
            assert_eq!(decode(&f).unwrap().counter, counter);
        }
    }

    #[test]
    fn fd_known_frame_bytes() {
        // Corner 2 only: BodyAccel 1.0 -> 1000 = 0x03E8 at byte 20, PressureB
        // 100 bar -> 10000 = 0x2710 at byte 28, valid bits 0b1001 (body,
        // pressures) at bits 328..332; counter 6.
        let mut samples = [CornerSample::default(); 4];
        samples[2] = CornerSample {
            body_accel_m_s2: 1.0,
            p_b_pa: 100e5,
            body_accel_valid: true,
            pressures_valid: true,
            ..CornerSample::default()
        };
        let f = encode(&Message::FdSensors(SensorGroup::all(samples)), 6);
        assert_eq!(f.id, 0x110);
        let mut want = [0u8; 48];
        want[20..22].copy_from_slice(&[0xE8, 0x03]);
        want[28..30].copy_from_slice(&[0x10, 0x27]);
        want[41] = 0b1001;
        want[46] = 6 << 4;
        want[47] = crc8_j1850(0x110, &want[..47]);
        assert_eq!(f.payload(), want);
        // Commands: corner 3 spool -1 -> -32767 = 0x8001 at bytes 6..8,
        // modes Active (1) at bits 64, 66, 70 and Neutral at 68.
        let mut cmds = [ValveCommand {
            spool: 0.0,
            mode: ValveMode::Active,
        }; 4];
        cmds[2].mode = ValveMode::Neutral;
        cmds[3].spool = -1.0;
        let f = encode(&Message::ValveCommands(cmds), 0);
        assert_eq!(f.id, 0x0B0);
        assert_eq!(
            f.payload()[..9],
            [0, 0, 0, 0, 0, 0, 0x01, 0x80, 0b0100_0101]
        );
    }

    #[test]
    fn a_partial_sensor_group_sends_the_other_corners_invalid() {
        let samples = [0, 1, 2, 3].map(corner_sample).map(|s| CornerSample {
            stroke_valid: true,
            body_accel_valid: true,
            wheel_accel_valid: true,
            pressures_valid: true,
            ..s
        });
        let rear = SensorGroup {
            first: Corner::RearLeft,
            count: 2,
            samples,
        };
        let Message::FdSensors(g) = decode(&encode(&Message::FdSensors(rear), 0)).unwrap().msg
        else {
            panic!("wrong kind")
        };
        assert_eq!((g.first, g.count), (Corner::FrontLeft, 4));
        for k in 0..2 {
            assert_eq!(g.samples[k], CornerSample::default(), "corner {k}");
        }
        assert!((g.samples[2].stroke_m - samples[0].stroke_m).abs() < 1e-5);
        assert!((g.samples[3].p_a_pa - samples[1].p_a_pa).abs() < 1e3);
        assert!(g.samples[3].pressures_valid && g.samples[2].stroke_valid);
        // A count past the last corner is cut there, without a panic.
        let over = SensorGroup { count: 4, ..rear };
        let Message::FdSensors(g) = decode(&encode(&Message::FdSensors(over), 0)).unwrap().msg
        else {
            panic!("wrong kind")
        };
        assert!(g.samples[3].stroke_valid && !g.samples[1].stroke_valid);
    }

    #[test]
    fn wrong_format_or_length_is_rejected_with_its_own_error() {
        for msg in samples() {
            let f = encode(&msg, 1);
            let spec = message_spec(msg.kind());
            let other = match f.format {
                FrameFormat::Classic => FrameFormat::Fd,
                FrameFormat::Fd => FrameFormat::Classic,
            };
            // The same identifier in the other format, with a payload of a
            // length that format has (the first 8 bytes of an FD frame).
            let n = f.payload().len().min(8);
            assert_eq!(
                decode_bytes(f.id, other, &f.payload()[..n]),
                Err(DecodeError::Format {
                    id: f.id,
                    expected: spec.format,
                    got: other
                }),
                "{msg:?}"
            );
        }
        // FD frames of every other FD length on the FD identifiers.
        for msg in fd_samples() {
            let f = encode(&msg, 1);
            for &len in &crate::protocol::frame::FD_LENGTHS {
                let len = usize::from(len);
                if len == f.payload().len() {
                    continue;
                }
                let mut bytes = [0u8; 64];
                bytes[..f.payload().len()].copy_from_slice(f.payload());
                assert_eq!(
                    decode_bytes(f.id, FrameFormat::Fd, &bytes[..len]),
                    Err(DecodeError::Length {
                        id: f.id,
                        expected: f.payload().len(),
                        got: len
                    })
                );
            }
        }
        let e = DecodeError::Format {
            id: 0x110,
            expected: FrameFormat::Fd,
            got: FrameFormat::Classic,
        };
        assert_eq!(
            e.to_string(),
            "CAN id 0x110: classic CAN frame, expected CAN FD"
        );
    }

    #[test]
    fn fd_undefined_enum_values_rejected() {
        // ValveCommands Mode2 = 3 (bits 68..70).
        let mut data = [0u8; 12];
        data[8] = 0b11 << 4;
        data[11] = frame_crc(0x0B0, &data);
        assert_eq!(
            decode_bytes(0x0B0, FrameFormat::Fd, &data),
            Err(DecodeError::BadEnum {
                id: 0x0B0,
                signal: "Mode2",
                raw: 3
            })
        );
        // FullCarStatus State = 7.
        let mut data = [0u8; 12];
        data[0] = 7;
        data[11] = frame_crc(0x310, &data);
        assert_eq!(
            decode_bytes(0x310, FrameFormat::Fd, &data),
            Err(DecodeError::BadEnum {
                id: 0x310,
                signal: "State",
                raw: 7
            })
        );
    }

    #[test]
    fn full_car_status_bits_are_where_the_table_says() {
        let table = signals(MessageKind::FullCarStatus);
        let base = FullCarStatus {
            state: ControllerState::Init,
            faults: Faults::empty(),
            corner_faults: [CornerFaults(0); 4],
            feed_forward_off: false,
            overruns: 0,
            worst_period_error_s: 0.0,
        };
        let bits = |m: FullCarStatus| {
            let f = encode(&Message::FullCarStatus(m), 0);
            let mut b = [0u8; 16];
            b[..12].copy_from_slice(f.payload());
            u128::from_le_bytes(b) & !(0xFFu128 << 88 | 0xF << 84)
        };
        for k in 0..7u16 {
            let f = bits(FullCarStatus {
                faults: Faults(1 << k),
                ..base
            });
            assert_eq!(f, 1 << (8 + k));
            assert_eq!(table[1 + usize::from(k)].start_bit, 8 + k);
        }
        for c in 0..4usize {
            for (j, each) in CornerFaults::EACH.into_iter().enumerate() {
                let mut corner_faults = [CornerFaults(0); 4];
                corner_faults[c] = each;
                let f = bits(FullCarStatus {
                    corner_faults,
                    ..base
                });
                assert_eq!(f, 1 << (16 + 4 * c + j), "corner {c} bit {j}");
                assert_eq!(usize::from(table[9 + 3 * c + j].start_bit), 16 + 4 * c + j);
            }
        }
        let f = bits(FullCarStatus {
            feed_forward_off: true,
            ..base
        });
        assert_eq!(f, 1 << 3);
    }
}
