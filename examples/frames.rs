//! Frames for the cantools cross-check (`tests/cantools_crosscheck.sh`).
//!
//! `frames encode` prints a fixed set of sample messages, classic and CAN FD,
//! encoded by `hps::protocol::encode`, one JSON object per line:
//! `{"id":256,"fd":false,"data":"<hex>","name":"CornerSensors0","signals":{…}}`
//! with the *input* values in DBC units (bar, not Pa; enums and flags as
//! integers).
//!
//! `frames decode` reads `ID#HEX` and `ID##<flags>HEX` lines (the `cansend`
//! format, classic and FD) on stdin and prints, per line, the values decoded
//! by `hps::protocol::decode` in DBC units, or `{"error":"…"}`.
//!
//! The DBC signal names here are written out by hand on purpose, so the
//! cross-check also catches a naming mismatch with the DBC.

use std::io::{self, BufRead, Write};
use std::process::ExitCode;

use hps::protocol::candump::parse_frame;
use hps::protocol::dbc::message_name;
use hps::protocol::{
    decode, encode, AliveCounter, ControllerState, ControllerStatus, Corner, CornerFaults,
    CornerSample, CornerSensors, Faults, Frame, FrameFormat, FullCarStatus, Message, RideMode,
    RideRequest, SensorGroup, StrutPressures, ValveCommand, ValveMode, VehicleDynamics, PA_PER_BAR,
};

fn b(v: bool) -> f64 {
    if v {
        1.0
    } else {
        0.0
    }
}

/// The message's values in DBC units, keyed by DBC signal name.
fn dbc_signals(msg: &Message, counter: u8, crc: u8) -> Vec<(String, f64)> {
    let v = match msg {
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
            let mut v = vec![("State".to_owned(), f64::from(m.state as u8))];
            v.extend(fault_signals(m.faults));
            v.push(("Overruns".into(), f64::from(m.overruns)));
            v.push(("WorstPeriodError".into(), m.worst_period_error_s));
            return with_e2e(v, counter, crc);
        }
        Message::RideRequest(m) => vec![
            ("RideHeightOffset", m.ride_height_offset_m),
            ("RideMode", f64::from(m.mode as u8)),
        ],
        Message::FdSensors(g) => return fd_sensor_signals(g, counter, crc),
        Message::ValveCommands(cmds) => {
            let mut v = Vec::new();
            for (k, c) in cmds.iter().enumerate() {
                v.push((format!("SpoolCmd{k}"), c.spool));
                v.push((format!("Mode{k}"), f64::from(c.mode as u8)));
            }
            return with_e2e(v, counter, crc);
        }
        Message::VehicleDynamics(m) => vec![
            ("AccelX", m.a_x_m_s2),
            ("AccelY", m.a_y_m_s2),
            ("YawRate", m.yaw_rate_rad_s),
            ("Speed", m.speed_m_s),
            ("AccelXValid", b(m.a_x_valid)),
            ("AccelYValid", b(m.a_y_valid)),
            ("YawRateValid", b(m.yaw_rate_valid)),
            ("SpeedValid", b(m.speed_valid)),
        ],
        Message::FullCarStatus(m) => return full_car_status_signals(m, counter, crc),
    };
    let v = v.into_iter().map(|(k, x)| (k.to_owned(), x)).collect();
    with_e2e(v, counter, crc)
}

fn with_e2e(mut v: Vec<(String, f64)>, counter: u8, crc: u8) -> Vec<(String, f64)> {
    v.push(("Counter".into(), f64::from(counter)));
    v.push(("Crc".into(), f64::from(crc)));
    v
}

/// `FdSensors`: every corner's signals with its index appended.
fn fd_sensor_signals(g: &SensorGroup, counter: u8, crc: u8) -> Vec<(String, f64)> {
    let mut v = Vec::new();
    for c in Corner::ALL {
        let s = g.get(c).copied().unwrap_or_default();
        let k = c.index();
        v.extend([
            (format!("BodyAccel{k}"), s.body_accel_m_s2),
            (format!("WheelAccel{k}"), s.wheel_accel_m_s2),
            (format!("Stroke{k}"), s.stroke_m),
            (format!("PressureA{k}"), s.p_a_pa / PA_PER_BAR),
            (format!("PressureB{k}"), s.p_b_pa / PA_PER_BAR),
            (format!("BodyAccelValid{k}"), b(s.body_accel_valid)),
            (format!("WheelAccelValid{k}"), b(s.wheel_accel_valid)),
            (format!("StrokeValid{k}"), b(s.stroke_valid)),
            (format!("PressuresValid{k}"), b(s.pressures_valid)),
        ]);
    }
    with_e2e(v, counter, crc)
}

/// The seven car-wide fault bits, by DBC name.
fn fault_signals(faults: Faults) -> Vec<(String, f64)> {
    let f = |bit| b(faults.contains(bit));
    vec![
        ("FaultSensorTimeout".into(), f(Faults::SENSOR_TIMEOUT)),
        ("FaultSensorInvalid".into(), f(Faults::SENSOR_INVALID)),
        ("FaultPressureTimeout".into(), f(Faults::PRESSURE_TIMEOUT)),
        ("FaultOverrun".into(), f(Faults::OVERRUN)),
        ("FaultForeignSender".into(), f(Faults::FOREIGN_SENDER)),
        ("FaultBusError".into(), f(Faults::BUS_ERROR)),
        ("FaultE2E".into(), f(Faults::E2E)),
    ]
}

fn full_car_status_signals(m: &FullCarStatus, counter: u8, crc: u8) -> Vec<(String, f64)> {
    let mut v = vec![("State".to_owned(), f64::from(m.state as u8))];
    v.extend(fault_signals(m.faults));
    v.push(("FeedForwardOff".into(), b(m.feed_forward_off)));
    for (k, cf) in m.corner_faults.iter().enumerate() {
        v.push((
            format!("FaultSensorTimeout{k}"),
            b(cf.contains(CornerFaults::SENSOR_TIMEOUT)),
        ));
        v.push((
            format!("FaultSensorInvalid{k}"),
            b(cf.contains(CornerFaults::SENSOR_INVALID)),
        ));
        v.push((
            format!("FaultPressure{k}"),
            b(cf.contains(CornerFaults::PRESSURE)),
        ));
    }
    v.push(("Overruns".into(), f64::from(m.overruns)));
    v.push(("WorstPeriodError".into(), m.worst_period_error_s));
    with_e2e(v, counter, crc)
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

fn json_line(frame: &Frame, msg: &Message, counter: u8) -> String {
    let data = frame.payload();
    let hex: String = data.iter().map(|b| format!("{b:02x}")).collect();
    let crc = data.last().copied().unwrap_or(0);
    let signals: Vec<String> = dbc_signals(msg, counter, crc)
        .into_iter()
        .map(|(k, v)| format!("{}:{v}", json_string(&k)))
        .collect();
    format!(
        "{{\"id\":{},\"fd\":{},\"data\":\"{hex}\",\"name\":{},\"signals\":{{{}}}}}",
        frame.id,
        frame.format == FrameFormat::Fd,
        json_string(&message_name(msg)),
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
    v.extend(fd_samples());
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

/// The full car's FD messages: range ends and values between, every flag.
fn fd_samples() -> Vec<Message> {
    let mut v = Vec::new();
    let corner = |i: usize, k: usize| {
        let x = [(-1.0, 0.0), (1.0, 655.35), (0.3, 180.5), (-0.05, 42.17)][(i + k) % 4];
        CornerSample {
            stroke_m: 0.32767 * x.0 * 0.9 + 1e-5 * k as f64,
            body_accel_m_s2: -32.767 * x.0,
            wheel_accel_m_s2: 300.0 * x.0,
            p_a_pa: x.1 * PA_PER_BAR,
            p_b_pa: (655.35 - x.1) * PA_PER_BAR,
            stroke_valid: (i + k) & 1 != 0,
            body_accel_valid: (i + k) & 2 != 0,
            wheel_accel_valid: (i + k) & 4 != 0,
            pressures_valid: (i + k).is_multiple_of(3),
        }
    };
    for i in 0..6 {
        v.push(Message::FdSensors(SensorGroup::all(
            [0, 1, 2, 3].map(|k| corner(i, k)),
        )));
        let spools = [-1.0, 1.0, 0.0, -0.5, 0.123_456, -32768.0 / 32767.0];
        v.push(Message::ValveCommands([0, 1, 2, 3].map(|k| ValveCommand {
            spool: spools[(i + k) % 6],
            mode: if (i + k) % 2 == 0 {
                ValveMode::Active
            } else {
                ValveMode::Neutral
            },
        })));
        let x = [-32.768, 32.767, 0.0, -7.848, 4.905, 0.001][i];
        v.push(Message::VehicleDynamics(VehicleDynamics {
            a_x_m_s2: x,
            a_y_m_s2: -x * 0.5,
            yaw_rate_rad_s: x / 10.0,
            speed_m_s: [0.0, 655.35, 22.22, 40.0, 0.01, 13.9][i],
            a_x_valid: i & 1 != 0,
            a_y_valid: i & 2 != 0,
            yaw_rate_valid: i & 4 != 0,
            speed_valid: i.is_multiple_of(3),
        }));
    }
    let states = [
        ControllerState::Init,
        ControllerState::Active,
        ControllerState::FailSafe,
        ControllerState::Stopping,
    ];
    for k in 0..8u16 {
        let mut corner_faults = [CornerFaults(0); 4];
        corner_faults[usize::from(k % 4)] = CornerFaults((k % 7 + 1) as u8);
        v.push(Message::FullCarStatus(FullCarStatus {
            state: states[usize::from(k % 4)],
            faults: Faults(if k == 7 { Faults::ALL.0 } else { 1 << k }),
            corner_faults,
            feed_forward_off: k % 2 == 1,
            overruns: [0, 1, 65535, 1234][usize::from(k % 4)],
            worst_period_error_s: [0.0, 0.065535, 0.000_321, 1e-6][usize::from(k % 4)],
        }));
    }
    v
}

fn run_encode(out: &mut impl Write) -> io::Result<()> {
    let mut counter = AliveCounter::new();
    for msg in samples() {
        let c = counter.next();
        let f = encode(&msg, c);
        writeln!(out, "{}", json_line(&f, &msg, c))?;
    }
    Ok(())
}

fn decode_line(line: &str) -> Result<String, String> {
    let text = parse_frame(line.trim()).map_err(|e| e.to_string())?;
    let frame = text
        .to_frame()
        .ok_or_else(|| format!("not a standard data frame: {line:?}"))?;
    let d = decode(&frame).map_err(|e| e.to_string())?;
    Ok(json_line(&frame, &d.msg, d.counter))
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
