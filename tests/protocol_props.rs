//! Property tests of the codec: `decode` never panics on any input, and
//! `encode` → `decode` round-trips any finite value within half an LSB (after
//! saturation to the signal's wire range).

use hps::protocol::{
    decode, encode, ControllerState, ControllerStatus, Corner, CornerSensors, Faults, Message,
    RideMode, RideRequest, StrutPressures, ValveCommand, ValveMode, PA_PER_BAR,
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
        _ => false,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn decode_never_panics(
        id in prop_oneof![0u32..0x400, any::<u32>()],
        data in proptest::collection::vec(any::<u8>(), 0..=16),
    ) {
        let _ = decode(id, &data);
    }

    #[test]
    fn decode_never_panics_on_valid_crc(
        id in prop_oneof![0x0A0u32..0x0A4, 0x100u32..0x104, 0x120u32..0x124, Just(0x200u32), Just(0x300u32)],
        mut data in any::<[u8; 8]>(),
    ) {
        // Fix the CRC so decoding gets past it to the signal values.
        data[7] = hps::protocol::frame_crc(id, &data);
        let _ = decode(id, &data);
    }

    #[test]
    fn encode_decode_round_trip(msg in message(), counter in 0u8..15) {
        let frame = encode(&msg, counter);
        let d = decode(frame.id, &frame.data);
        prop_assert!(d.is_ok(), "{:?}", d);
        let d = d.unwrap();
        prop_assert_eq!(d.counter, counter);
        prop_assert!(round_trips(&msg, &d.msg), "{:?} -> {:?}", msg, d.msg);
    }
}
