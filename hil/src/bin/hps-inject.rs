//! `hps-inject`: put faulty frames on the bus, for the fault-injection tests.
//!
//! Each injection waits for the next corner-0 sensor frame of the plant, reads
//! its alive counter `c`, and at once sends a frame carrying an implausible
//! stroke (0.25 m, which would saturate the PID were it accepted) that the
//! receiver must reject:
//!
//! - `bad-crc`: counter `c+1`, the CRC byte flipped;
//! - `repeat-counter`: counter `c` again, CRC valid (stale data);
//! - `counter-jump`: counter `c+5`, CRC valid (frames lost);
//! - `wrong-length`: the frame cut to 7 bytes;
//! - `foreign-command`: not a sensor frame but a valve command for corner 0
//!   (spool 0.5, active) from a second sender.
//!
//! The full car's (on a CAN FD socket; the interface needs MTU 72): each
//! waits for the plant's next FD sensor frame (`FdSensors`), reads its
//! counter `c` and sends, with counter `c+1`, all four corners at the
//! implausible stroke:
//!
//! - `fd-bad-crc`: the FD frame with its CRC byte flipped;
//! - `classic-on-fd`: a classic 8-byte frame on the FD frame's ID (its
//!   first 7 bytes and a CRC valid for them): the wrong format.
//!
//! And `flood`: unrelated 8-byte frames (ID `--flood-id`) at the full frame
//! rate of a bus of `--bitrate-bps` (one frame per 111-bit frame time, 100 %
//! load) for `--seconds`, on absolute deadlines: a late wake-up sends every
//! frame that fell due, so the mean rate holds under emulation, where a
//! relative sleep per frame (cangen -g) falls short.
//!
//! Prints one JSON line: the case and how many frames were injected.
use anyhow::{bail, Context, Result};
use clap::Parser;
use hps::protocol::{
    self, e2e::COUNTER_MODULUS, Corner, CornerSample, CornerSensors, Frame, FrameFormat, Message,
    SensorGroup, ValveCommand, ValveMode, ID_CORNER_SENSORS_BASE, ID_FD_SENSORS,
};
use hps::rt::bus::CanBus;
use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Frame as _, Socket, StandardId};
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(about = "Inject faulty frames for the fault-injection tests")]
struct Args {
    /// What to inject.
    #[arg(value_enum)]
    case: Case,
    /// CAN interface.
    #[arg(long, default_value = "vcan0")]
    interface: String,
    /// Frames to inject.
    #[arg(long, default_value_t = 10)]
    count: u32,
    /// Pause between injections, ms.
    #[arg(long, default_value_t = 50)]
    interval_ms: u64,
    /// flood: the nominal bitrate of the bus whose full rate is flooded.
    #[arg(long, default_value_t = 500_000)]
    bitrate_bps: u32,
    /// flood: how long, s.
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
    /// flood: the CAN ID of the frames (one the protocol does not use).
    #[arg(long, default_value = "0x555", value_parser = parse_id)]
    flood_id: u32,
    /// Run at this SCHED_FIFO priority, so the reply to a sensor frame goes
    /// out before the plant's next one (1..=99; needs CAP_SYS_NICE).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    rt_priority: Option<i32>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Case {
    BadCrc,
    RepeatCounter,
    CounterJump,
    WrongLength,
    ForeignCommand,
    Flood,
    FdBadCrc,
    ClassicOnFd,
}

/// Bits of a classic 8-byte data frame with a standard ID, without stuffing.
const FRAME_BITS: f64 = 111.0;

fn parse_id(s: &str) -> Result<u32, String> {
    let v = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(h) => u32::from_str_radix(h, 16),
        None => s.parse(),
    }
    .map_err(|e| format!("{s}: {e}"))?;
    if v > 0x7FF {
        return Err(format!("{s}: not a standard (11-bit) CAN ID"));
    }
    Ok(v)
}

/// The flood case: see the module doc. Returns (frames sent, send errors).
fn flood(sock: &CanSocket, args: &Args) -> Result<(u64, u64)> {
    if args.bitrate_bps == 0 || args.seconds.is_nan() || args.seconds <= 0.0 {
        bail!("flood needs --bitrate-bps > 0 and --seconds > 0");
    }
    let period_ns = (FRAME_BITS / args.bitrate_bps as f64 * 1e9).round() as i64;
    let n = (args.seconds * 1e9 / period_ns as f64).round() as u64;
    let mut ticker = hps::rt::cycle::Ticker::new(period_ns, u64::MAX / 2);
    let (mut sent, mut errors) = (0u64, 0u64);
    for k in 0..n {
        ticker.wait();
        let data = k.to_le_bytes();
        match send(sock, args.flood_id, &data) {
            Ok(()) => sent += 1,
            Err(_) => errors += 1,
        }
    }
    Ok((sent, errors))
}

fn send(sock: &CanSocket, id: u32, data: &[u8]) -> Result<()> {
    let sid = StandardId::new(id as u16).context("standard id")?;
    let f = CanFrame::new(sid, data).context("frame")?;
    sock.write_frame(&f).context("send")?;
    Ok(())
}

/// The counter of the newest corner-0 sensor frame: the socket's queue is
/// drained first (it fills between injections), then the next frame waited
/// for, so the reply refers to the plant's latest counter, not a stale one.
fn next_sensor_counter(sock: &CanSocket) -> Result<u8> {
    let sensor_counter = |f: &CanFrame| match f {
        CanFrame::Data(d) if d.raw_id() == ID_CORNER_SENSORS_BASE => {
            Frame::new(d.raw_id(), FrameFormat::Classic, d.data())
                .and_then(|f| protocol::decode(&f).ok())
                .map(|d| d.counter)
        }
        _ => None,
    };
    sock.set_nonblocking(true).context("non-blocking")?;
    while sock.read_frame().is_ok() {}
    sock.set_nonblocking(false).context("blocking")?;
    let deadline = Instant::now() + Duration::from_secs(2);
    while Instant::now() < deadline {
        let Ok(f) = sock.read_frame_timeout(Duration::from_millis(200)) else {
            continue;
        };
        let Some(mut c) = sensor_counter(&f) else {
            continue;
        };
        // Anything newer already queued?
        sock.set_nonblocking(true).context("non-blocking")?;
        while let Ok(f) = sock.read_frame() {
            c = sensor_counter(&f).unwrap_or(c);
        }
        sock.set_nonblocking(false).context("blocking")?;
        return Ok(c);
    }
    bail!("no sensor frame on the bus within 2 s (is hps-plant running?)")
}

/// The counter of the plant's newest FD sensor frame (as
/// [`next_sensor_counter`], on the FD socket).
fn next_fd_sensor_counter(bus: &mut CanBus) -> Result<u8> {
    let counter = |f: &Frame| {
        (f.id == ID_FD_SENSORS && f.format == FrameFormat::Fd)
            .then(|| protocol::decode(f).ok().map(|d| d.counter))
            .flatten()
    };
    while bus.recv().ok().flatten().is_some() {}
    let deadline = Instant::now() + Duration::from_secs(2);
    while Instant::now() < deadline {
        match bus.recv() {
            Ok(Some(f)) => {
                if let Some(mut c) = counter(&f.frame) {
                    while let Ok(Some(f)) = bus.recv() {
                        c = counter(&f.frame).unwrap_or(c);
                    }
                    return Ok(c);
                }
            }
            _ => std::thread::sleep(Duration::from_micros(100)),
        }
    }
    bail!("no FD sensor frame on the bus within 2 s (is the full car's hps-plant running?)")
}

/// The full car's cases: see the module doc.
fn inject_fd(args: &Args) -> Result<()> {
    let mut bus = CanBus::open_fd(&args.interface)?;
    bus.accept_only(&[ID_FD_SENSORS])
        .context("setting the CAN receive filter")?;
    let corner = CornerSample {
        stroke_m: 0.25,
        stroke_valid: true,
        body_accel_valid: true,
        wheel_accel_valid: true,
        pressures_valid: true,
        p_a_pa: 15e5,
        p_b_pa: 68e5,
        ..Default::default()
    };
    let bogus = Message::FdSensors(SensorGroup::all([corner; 4]));
    for _ in 0..args.count {
        let c = next_fd_sensor_counter(&mut bus)?;
        let mut f = protocol::encode(&bogus, (c + 1) % COUNTER_MODULUS);
        let f = match args.case {
            Case::FdBadCrc => {
                let n = f.payload().len();
                f.payload_mut()[n - 1] ^= 0x5A;
                f
            }
            _ => {
                let mut d = [0u8; 8];
                d[..7].copy_from_slice(&f.payload()[..7]);
                d[7] = protocol::frame_crc(ID_FD_SENSORS, &d);
                Frame::classic(ID_FD_SENSORS, d)
            }
        };
        bus.send(&f)
            .map_err(|e| anyhow::anyhow!("sending on {}: {e}", args.interface))?;
        std::thread::sleep(Duration::from_millis(args.interval_ms));
    }
    println!(
        "{{\"case\": \"{:?}\", \"injected\": {}}}",
        args.case, args.count
    );
    Ok(())
}

fn main() -> Result<()> {
    let args = Args::parse();
    let rt = hps::rt::realtime::RtSettings {
        fifo_priority: args.rt_priority,
        ..Default::default()
    };
    for w in hps::rt::realtime::apply(&rt) {
        eprintln!("hps-inject: warning: {w}");
    }
    if matches!(args.case, Case::FdBadCrc | Case::ClassicOnFd) {
        return inject_fd(&args);
    }
    let sock =
        CanSocket::open(&args.interface).with_context(|| format!("opening {}", args.interface))?;
    let bogus = Message::CornerSensors(
        Corner::FrontLeft,
        CornerSensors {
            body_accel_m_s2: 0.0,
            wheel_accel_m_s2: 0.0,
            stroke_m: 0.25,
            body_accel_valid: true,
            wheel_accel_valid: true,
            stroke_valid: true,
        },
    );
    if args.case == Case::Flood {
        let (sent, errors) = flood(&sock, &args)?;
        println!(
            "{{\"case\": \"Flood\", \"injected\": {sent}, \"send_errors\": {errors}, \"seconds\": {}, \"rate_hz\": {}}}",
            args.seconds,
            args.bitrate_bps as f64 / FRAME_BITS
        );
        return Ok(());
    }
    for _ in 0..args.count {
        match args.case {
            Case::ForeignCommand => {
                let cmd = ValveCommand {
                    spool: 0.5,
                    mode: ValveMode::Active,
                };
                let f = protocol::encode(&Message::ValveCommand(Corner::FrontLeft, cmd), 0);
                send(&sock, f.id, f.payload())?;
            }
            case => {
                let c = next_sensor_counter(&sock)?;
                let next = |k: u8| (c + k) % COUNTER_MODULUS;
                let (counter, len, flip_crc) = match case {
                    Case::BadCrc => (next(1), 8, true),
                    Case::RepeatCounter => (c, 8, false),
                    Case::CounterJump => (next(5), 8, false),
                    Case::WrongLength => (next(1), 7, false),
                    Case::ForeignCommand | Case::Flood | Case::FdBadCrc | Case::ClassicOnFd => {
                        unreachable!()
                    }
                };
                let mut f = protocol::encode(&bogus, counter);
                if flip_crc {
                    f.payload_mut()[7] ^= 0x5A;
                }
                send(&sock, f.id, &f.payload()[..len])?;
            }
        }
        std::thread::sleep(Duration::from_millis(args.interval_ms));
    }
    println!(
        "{{\"case\": \"{:?}\", \"injected\": {}}}",
        args.case, args.count
    );
    Ok(())
}
