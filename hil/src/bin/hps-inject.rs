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
//! Prints one JSON line: the case and how many frames were injected.
use anyhow::{bail, Context, Result};
use clap::Parser;
use hps::protocol::{
    self, e2e::COUNTER_MODULUS, Corner, CornerSensors, Message, ValveCommand, ValveMode,
    ID_CORNER_SENSORS_BASE,
};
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
            protocol::decode(d.raw_id(), d.data())
                .ok()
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

fn main() -> Result<()> {
    let args = Args::parse();
    let rt = hps::rt::realtime::RtSettings {
        fifo_priority: args.rt_priority,
        ..Default::default()
    };
    for w in hps::rt::realtime::apply(&rt) {
        eprintln!("hps-inject: warning: {w}");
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
    for _ in 0..args.count {
        match args.case {
            Case::ForeignCommand => {
                let cmd = ValveCommand {
                    spool: 0.5,
                    mode: ValveMode::Active,
                };
                let f = protocol::encode(&Message::ValveCommand(Corner::FrontLeft, cmd), 0);
                send(&sock, f.id, &f.data)?;
            }
            case => {
                let c = next_sensor_counter(&sock)?;
                let next = |k: u8| (c + k) % COUNTER_MODULUS;
                let (counter, len, flip_crc) = match case {
                    Case::BadCrc => (next(1), 8, true),
                    Case::RepeatCounter => (c, 8, false),
                    Case::CounterJump => (next(5), 8, false),
                    Case::WrongLength => (next(1), 7, false),
                    Case::ForeignCommand => unreachable!(),
                };
                let mut f = protocol::encode(&bogus, counter);
                if flip_crc {
                    f.data[7] ^= 0x5A;
                }
                send(&sock, f.id, &f.data[..len])?;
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
