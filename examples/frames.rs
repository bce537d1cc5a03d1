//! Frames for the cantools cross-check (`tests/cantools_crosscheck.sh`).
//!
//! `frames encode` prints a fixed set of sample messages, encoded by
//! `hps::protocol::encode`, one JSON object per line:
//! `{"id":256,"data":"<16 hex>","name":"CornerSensors0","signals":{…}}` with
//! the *input* values in DBC units (bar, not Pa; enums and flags as integers).
//!
//! `frames decode` reads `ID#HEX` lines (the `cansend` format) on stdin and
//! prints, per line, the values decoded by `hps::protocol::decode` in DBC
//! units, or `{"error":"…"}`.
//!
//! The DBC signal names here are written out by hand on purpose, so the
//! cross-check also catches a naming mismatch with the DBC.

use std::io::{self, BufRead, Write};
use std::process::ExitCode;

use hps::protocol::candump::{parse_frame, FrameKind};
use hps::protocol::{
    decode, encode, message_spec, AliveCounter, ControllerState, ControllerStatus, Corner,
    CornerSensors, Faults, Message, RideMode, RideRequest, StrutPressures, ValveCommand, ValveMode,
    PA_PER_BAR,
};

/// The DBC name of a message: per-corner messages carry the corner index.
fn dbc_name(msg: &Message) -> String {
    let base = message_spec(msg.kind()).name;
    match msg.corner() {
        Some(c) => format!("{base}{}", c.index()),
        None => base.to_owned(),
    }
}

fn b(v: bool) -> f64 {
    if v {
        1.0
    } else {
        0.0
    }
}

/// The message's values in DBC units, keyed by DBC signal name.
fn dbc_signals(msg: &Message, counter: u8, crc: u8) -> Vec<(&'static str, f64)> {
    let mut v = match msg {
        Message::CornerSensors(_, m) => vec![
            ("BodyAccel", m.body_accel_m_s2),
            ("WheelAccel", m.wheel_accel_m_s2),
            ("Stroke", m.stroke_m),
            ("BodyAccelValid", b(m.body_accel_valid)),
            ("WheelAccelValid", b(m.wheel_accel_valid)),
            ("StrokeValid", b(m.stroke_valid)),
        ],
        Message::StrutPressures(_, m) => vec![
            ("PressureB", m.p_b_pa / PA_PER_BAR),
            ("PressureA", m.p_a_pa / PA_PER_BAR),
            ("PressureBValid", b(m.p_b_valid)),
            ("PressureAValid", b(m.p_a_valid)),
        ],
        Message::ValveCommand(_, m) => {
            vec![("SpoolCmd", m.spool), ("Mode", f64::from(m.mode as u8))]
        }
        Message::ControllerStatus(m) => {
            let f = |bit| b(m.faults.contains(bit));
            vec![
                ("State", f64::from(m.state as u8)),
                ("FaultSensorTimeout", f(Faults::SENSOR_TIMEOUT)),
                ("FaultSensorInvalid", f(Faults::SENSOR_INVALID)),
                ("FaultPressureTimeout", f(Faults::PRESSURE_TIMEOUT)),
                ("FaultOverrun", f(Faults::OVERRUN)),
                ("FaultForeignSender", f(Faults::FOREIGN_SENDER)),
                ("FaultBusError", f(Faults::BUS_ERROR)),
                ("FaultE2E", f(Faults::E2E)),
                ("Overruns", f64::from(m.overruns)),
                ("WorstPeriodError", m.worst_period_error_s),
            ]
        }
        Message::RideRequest(m) => vec![
            ("RideHeightOffset", m.ride_height_offset_m),
            ("RideMode", f64::from(m.mode as u8)),
        ],
    };
    v.push(("Counter", f64::from(counter)));
    v.push(("Crc", f64::from(crc)));
    v
}

fn json_string(s: &str) -> String {
    let mut out = String::from("\"");
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn json_line(id: u32, data: &[u8; 8], msg: &Message, counter: u8) -> String {
    let hex: String = data.iter().map(|b| format!("{b:02x}")).collect();
    let signals: Vec<String> = dbc_signals(msg, counter, data[7])
        .into_iter()
        .map(|(k, v)| format!("{}:{v}", json_string(k)))
        .collect();
    format!(
        "{{\"id\":{id},\"data\":\"{hex}\",\"name\":{},\"signals\":{{{}}}}}",
        json_string(&dbc_name(msg)),
        signals.join(",")
    )
}

fn samples() -> Vec<Message> {
    let mut v = Vec::new();
    for c in Corner::ALL {
        let k = c.index();
        let accel = [
            (0.0, 0.0, 0.0),
            (-32.768, 327.67, -0.32768),
            (32.767, -327.68, 0.32767),
            (30.0, -300.0, 0.3),
            (-30.0, 300.0, -0.3),
            (-9.81, 12.34, -0.01234),
            (0.0015, -0.005, 0.000_005),
        ];
        for (i, (body, wheel, stroke)) in accel.into_iter().enumerate() {
            let bits = i + k;
            v.push(Message::CornerSensors(
                c,
                CornerSensors {
                    body_accel_m_s2: body,
                    wheel_accel_m_s2: wheel,
                    stroke_m: stroke,
                    body_accel_valid: bits & 1 != 0,
                    wheel_accel_valid: bits & 2 != 0,
                    stroke_valid: bits & 4 != 0,
                },
            ));
        }
        let pressures = [
            (0.0, 0.0),
            (655.35, 0.0),
            (650.0, 650.0),
            (180.5, 42.17),
            (1.0, 300.01),
        ];
        for (i, (pb, pa)) in pressures.into_iter().enumerate() {
            let bits = i + k;
            v.push(Message::StrutPressures(
                c,
                StrutPressures {
                    p_b_pa: pb * PA_PER_BAR,
                    p_a_pa: pa * PA_PER_BAR,
                    p_b_valid: bits & 1 != 0,
                    p_a_valid: bits & 2 != 0,
                },
            ));
        }
        let spools = [-1.0, 1.0, 0.0, -0.5, 0.123_456, -32768.0 / 32767.0];
        for (i, spool) in spools.into_iter().enumerate() {
            let mode = if (i + k) % 2 == 0 {
                ValveMode::Active
            } else {
                ValveMode::Neutral
            };
            v.push(Message::ValveCommand(c, ValveCommand { spool, mode }));
        }
    }
    let states = [
        ControllerState::Init,
        ControllerState::Active,
        ControllerState::FailSafe,
        ControllerState::Stopping,
    ];
    for (i, state) in states.into_iter().enumerate() {
        v.push(Message::ControllerStatus(ControllerStatus {
            state,
            faults: Faults::empty(),
            overruns: [0, 1, 65535, 1234][i],
            worst_period_error_s: [0.0, 0.065535, 0.000_321, 1e-6][i],
        }));
    }
    for k in 0..7 {
        v.push(Message::ControllerStatus(ControllerStatus {
            state: ControllerState::FailSafe,
            faults: Faults(1 << k),
            overruns: 100 + k,
            worst_period_error_s: 0.000_05,
        }));
    }
    v.push(Message::ControllerStatus(ControllerStatus {
        state: ControllerState::Stopping,
        faults: Faults::ALL,
        overruns: 65535,
        worst_period_error_s: 0.065535,
    }));
    let offsets = [0.0, -0.1, 0.1, -0.32768, 0.32767, -0.012_34];
    let modes = [RideMode::Default, RideMode::Levelling, RideMode::Comfort];
    for (i, offset) in offsets.into_iter().enumerate() {
        v.push(Message::RideRequest(RideRequest {
            ride_height_offset_m: offset,
            mode: modes[i % 3],
        }));
    }
    v
}

fn run_encode(out: &mut impl Write) -> io::Result<()> {
    let mut counter = AliveCounter::new();
    for msg in samples() {
        let c = counter.next();
        let f = encode(&msg, c);
        writeln!(out, "{}", json_line(f.id, &f.data, &msg, c))?;
    }
    Ok(())
}

fn decode_line(line: &str) -> Result<String, String> {
    let frame = parse_frame(line.trim()).map_err(|e| e.to_string())?;
    if frame.kind != FrameKind::Data || frame.extended {
        return Err(format!("not a standard data frame: {line:?}"));
    }
    let d = decode(frame.id, &frame.data).map_err(|e| e.to_string())?;
    // decode checked the length, so there are 8 bytes.
    let data: [u8; 8] = frame.data.as_slice().try_into().map_err(|_| "length")?;
    Ok(json_line(frame.id, &data, &d.msg, d.counter))
}

fn run_decode(input: impl BufRead, out: &mut impl Write) -> io::Result<()> {
    for line in input.lines() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        match decode_line(&line) {
            Ok(json) => writeln!(out, "{json}")?,
            Err(e) => writeln!(out, "{{\"error\":{}}}", json_string(&e))?,
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let mode = std::env::args().nth(1);
    let stdout = io::stdout();
    let mut out = stdout.lock();
    let result = match mode.as_deref() {
        Some("encode") => run_encode(&mut out),
        Some("decode") => run_decode(io::stdin().lock(), &mut out),
        _ => {
            eprintln!("usage: frames encode | frames decode < ID#HEX lines");
            return ExitCode::from(2);
        }
    };
    match result.and_then(|()| out.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("frames: {e}");
            ExitCode::FAILURE
        }
    }
}
