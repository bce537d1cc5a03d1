//! Property tests of the codec: `decode` never panics on any input, and
//! `encode` → `decode` round-trips any finite value within half an LSB (after
//! saturation to the signal's wire range), classic and FD messages alike.

use hps::protocol::{
    decode, encode, identify, message_spec, ControllerState, ControllerStatus, Corner,
    CornerSample, CornerSensors, Faults, Frame, FrameFormat, Message, RideMode, RideRequest,
    SensorGroup, StrutPressures, ValveCommand, ValveMode, VehicleDynamics, PA_PER_BAR,
};
use proptest::prelude::*;

fn corner() -> impl Strategy<Value = Corner> {
    (0usize..4).prop_map(|i| Corner::from_index(i).expect("0..4"))
}

fn message() -> impl Strategy<Value = Message> {
    let f = || -1e6f64..1e6;
    prop_oneof![
        (corner(), f(), f(), f(), any::<[bool; 3]>()).prop_map(|(c, b, w, s, v)| {
            Message::CornerSensors(
                c,
                CornerSensors {
                    body_accel_m_s2: b / 1e4,
                    wheel_accel_m_s2: w / 1e3,
                    stroke_m: s / 1e6,
                    body_accel_valid: v[0],
                    wheel_accel_valid: v[1],
                    stroke_valid: v[2],
                },
            )
        }),
        (corner(), f(), f(), any::<[bool; 2]>()).prop_map(|(c, a, b, v)| {
            Message::StrutPressures(
                c,
                StrutPressures {
                    p_b_pa: b * 100.0,
                    p_a_pa: a * 100.0,
                    p_b_valid: v[0],
                    p_a_valid: v[1],
                },
            )
        }),
        (corner(), -2.0f64..2.0, any::<bool>()).prop_map(|(c, spool, active)| {
            Message::ValveCommand(
                c,
                ValveCommand {
                    spool,
                    mode: if active {
                        ValveMode::Active
                    } else {
                        ValveMode::Neutral
                    },
                },
            )
        }),
        (0u8..4, 0u16..0x80, any::<u16>(), -0.01f64..0.1).prop_map(|(s, f, o, e)| {
            let state = [
                ControllerState::Init,
                ControllerState::Active,
                ControllerState::FailSafe,
                ControllerState::Stopping,
            ][usize::from(s)];
            Message::ControllerStatus(ControllerStatus {
                state,
                faults: Faults(f),
                overruns: o,
                worst_period_error_s: e,
            })
        }),
        (-0.5f64..0.5, 0u8..3).prop_map(|(h, m)| {
            let mode = [RideMode::Default, RideMode::Levelling, RideMode::Comfort][usize::from(m)];
            Message::RideRequest(RideRequest {
                ride_height_offset_m: h,
                mode,
            })
        }),
        proptest::array::uniform4((f(), f(), f(), f(), f(), any::<[bool; 4]>())).prop_map(|c| {
            Message::FdSensors(SensorGroup::all(c.map(|(s, b, w, a, p, v)| CornerSample {
                stroke_m: s / 1e6,
                body_accel_m_s2: b / 1e4,
                wheel_accel_m_s2: w / 1e3,
                p_a_pa: a * 100.0,
                p_b_pa: p * 100.0,
                stroke_valid: v[0],
                body_accel_valid: v[1],
                wheel_accel_valid: v[2],
                pressures_valid: v[3],
            })))
        }),
        proptest::array::uniform4((-2.0f64..2.0, any::<bool>())).prop_map(|c| {
            Message::ValveCommands(c.map(|(spool, active)| ValveCommand {
                spool,
                mode: if active {
                    ValveMode::Active
                } else {
                    ValveMode::Neutral
                },
            }))
        }),
        (f(), f(), f(), f(), any::<[bool; 4]>()).prop_map(|(x, y, r, v, ok)| {
            Message::VehicleDynamics(VehicleDynamics {
                a_x_m_s2: x / 1e4,
                a_y_m_s2: y / 1e4,
                yaw_rate_rad_s: r / 1e5,
                speed_m_s: v / 1e3,
                a_x_valid: ok[0],
                a_y_valid: ok[1],
                yaw_rate_valid: ok[2],
                speed_valid: ok[3],
            })
        }),
    ]
}

/// `x` saturated to the wire range `[lo, hi]` is within half an LSB of `y`.
fn near(x: f64, y: f64, lsb: f64, lo: f64, hi: f64) -> bool {
    (x.clamp(lo, hi) - y).abs() <= lsb / 2.0 * (1.0 + 1e-9)
}

fn round_trips(a: &Message, b: &Message) -> bool {
    match (a, b) {
        (Message::CornerSensors(ca, x), Message::CornerSensors(cb, y)) => {
            ca == cb
                && near(x.body_accel_m_s2, y.body_accel_m_s2, 1e-3, -32.768, 32.767)
                && near(
                    x.wheel_accel_m_s2,
                    y.wheel_accel_m_s2,
                    1e-2,
                    -327.68,
                    327.67,
                )
                && near(x.stroke_m, y.stroke_m, 1e-5, -0.32768, 0.32767)
                && x.body_accel_valid == y.body_accel_valid
                && x.wheel_accel_valid == y.wheel_accel_valid
                && x.stroke_valid == y.stroke_valid
        }
        (Message::StrutPressures(ca, x), Message::StrutPressures(cb, y)) => {
            let (lsb, hi) = (0.01 * PA_PER_BAR, 655.35 * PA_PER_BAR);
            ca == cb
                && near(x.p_b_pa, y.p_b_pa, lsb, 0.0, hi)
                && near(x.p_a_pa, y.p_a_pa, lsb, 0.0, hi)
                && x.p_b_valid == y.p_b_valid
                && x.p_a_valid == y.p_a_valid
        }
        (Message::ValveCommand(ca, x), Message::ValveCommand(cb, y)) => {
            let lsb = 1.0 / 32767.0;
            ca == cb && near(x.spool, y.spool, lsb, -32768.0 * lsb, 1.0) && x.mode == y.mode
        }
        (Message::ControllerStatus(x), Message::ControllerStatus(y)) => {
            x.state == y.state
                && x.faults.0 & 0x7F == y.faults.0
                && x.overruns == y.overruns
                && near(
                    x.worst_period_error_s,
                    y.worst_period_error_s,
                    1e-6,
                    0.0,
                    0.065535,
                )
        }
        (Message::RideRequest(x), Message::RideRequest(y)) => {
            near(
                x.ride_height_offset_m,
                y.ride_height_offset_m,
                1e-5,
                -0.32768,
                0.32767,
            ) && x.mode == y.mode
        }
        (Message::FdSensors(x), Message::FdSensors(y)) => {
            let (lsb, hi) = (0.01 * PA_PER_BAR, 655.35 * PA_PER_BAR);
            (y.first, y.count) == (Corner::FrontLeft, 4)
                && x.samples.iter().zip(&y.samples).all(|(a, b)| {
                    near(a.stroke_m, b.stroke_m, 1e-5, -0.32768, 0.32767)
                        && near(a.body_accel_m_s2, b.body_accel_m_s2, 1e-3, -32.768, 32.767)
                        && near(
                            a.wheel_accel_m_s2,
                            b.wheel_accel_m_s2,
                            1e-2,
                            -327.68,
                            327.67,
                        )
                        && near(a.p_a_pa, b.p_a_pa, lsb, 0.0, hi)
                        && near(a.p_b_pa, b.p_b_pa, lsb, 0.0, hi)
                        && a.stroke_valid == b.stroke_valid
                        && a.body_accel_valid == b.body_accel_valid
                        && a.wheel_accel_valid == b.wheel_accel_valid
                        && a.pressures_valid == b.pressures_valid
                })
        }
        (Message::ValveCommands(x), Message::ValveCommands(y)) => {
            let lsb = 1.0 / 32767.0;
            x.iter()
                .zip(y)
                .all(|(a, b)| near(a.spool, b.spool, lsb, -32768.0 * lsb, 1.0) && a.mode == b.mode)
        }
        (Message::VehicleDynamics(x), Message::VehicleDynamics(y)) => {
            near(x.a_x_m_s2, y.a_x_m_s2, 1e-3, -32.768, 32.767)
                && near(x.a_y_m_s2, y.a_y_m_s2, 1e-3, -32.768, 32.767)
                && near(x.yaw_rate_rad_s, y.yaw_rate_rad_s, 1e-4, -3.2768, 3.2767)
                && near(x.speed_m_s, y.speed_m_s, 1e-2, 0.0, 655.35)
                && (x.a_x_valid, x.a_y_valid, x.yaw_rate_valid, x.speed_valid)
                    == (y.a_x_valid, y.a_y_valid, y.yaw_rate_valid, y.speed_valid)
        }
        _ => false,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn decode_never_panics(
        id in prop_oneof![0u32..0x400, any::<u32>()],
        fd in any::<bool>(),
        data in proptest::collection::vec(any::<u8>(), 0..=64),
        len in any::<u8>(),
    ) {
        let format = if fd { FrameFormat::Fd } else { FrameFormat::Classic };
        if let Some(f) = Frame::new(id, format, &data) {
            let _ = decode(&f);
        }
        // A hand-built frame whose length field lies.
        let mut bytes = [0u8; 64];
        bytes[..data.len()].copy_from_slice(&data);
        let _ = decode(&Frame { id, format, len, data: bytes });
    }

    #[test]
    fn decode_never_panics_on_valid_crc(
        id in prop_oneof![
            0x0A0u32..0x0A4,
            0x100u32..0x104,
            0x120u32..0x124,
            Just(0x200u32),
            Just(0x300u32),
            Just(0x110u32),
            Just(0x0B0u32),
            Just(0x210u32),
            Just(0x310u32),
        ],
        bytes in proptest::collection::vec(any::<u8>(), 64),
    ) {
        // The message's own format and length, and the CRC fixed so decoding
        // gets past it to the signal values.
        let (kind, _) = identify(id).expect("a protocol id");
        let spec = message_spec(kind);
        let mut f = Frame::new(id, spec.format, &bytes[..usize::from(spec.dlc)]).expect("length");
        let n = f.payload().len();
        f.payload_mut()[n - 1] = hps::protocol::frame_crc(id, f.payload());
        let _ = decode(&f);
    }

    #[test]
    fn encode_decode_round_trip(msg in message(), counter in 0u8..15) {
        let frame = encode(&msg, counter);
        prop_assert_eq!(frame.format, message_spec(msg.kind()).format);
        let d = decode(&frame);
        prop_assert!(d.is_ok(), "{:?}", d);
        let d = d.unwrap();
        prop_assert_eq!(d.counter, counter);
        prop_assert!(round_trips(&msg, &d.msg), "{:?} -> {:?}", msg, d.msg);
    }
}
