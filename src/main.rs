//! `hpsd`: the suspension controller daemon.
//!
//! Reads corner-sensor frames from SocketCAN, runs the controller core at a
//! fixed rate on absolute deadlines in a dedicated thread, sends valve commands
//! and a status frame. SIGINT/SIGTERM: neutral is sent, then exit 0. A bad
//! config or a missing interface: one line on stderr and a nonzero exit.
use anyhow::Result;
use clap::Parser;
use hps::config::Config;
use hps::control::Core;
use hps::protocol::ControllerState;
use hps::rt::bus::CanBus;
use hps::rt::clock;
use hps::rt::cycle::Ticker;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Active hydropneumatic suspension controller (SocketCAN).
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// Configuration file (TOML).
    #[arg(long, default_value = "/etc/hps/hpsd.toml")]
    config: PathBuf,
    /// Validate FILE, print the resolved configuration and exit.
    #[arg(long, value_name = "FILE")]
    check_config: Option<PathBuf>,
    /// Override the CAN interface of the config file.
    #[arg(long)]
    interface: Option<String>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("hpsd: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(args: Args) -> Result<ExitCode> {
    if let Some(path) = &args.check_config {
        let cfg = Config::load(path)?;
        println!("# {}: valid; resolved configuration:", path.display());
        print!("{}", toml::to_string_pretty(&cfg.raw)?);
        return Ok(ExitCode::SUCCESS);
    }
    let mut cfg = Config::load(&args.config)?;
    if let Some(iface) = args.interface {
        cfg.interface = iface;
    }
    init_tracing(&cfg.log_level);
    let bus = CanBus::open(&cfg.interface)?;
    tracing::info!(
        interface = %cfg.interface,
        rate_hz = cfg.rate_hz,
        corner = cfg.core.corner.index(),
        kp = cfg.core.pid.kp,
        ki = cfg.core.pid.ki,
        kd = cfg.core.pid.kd,
        sensor_timeout_s = cfg.core.supervisor.sensor_timeout_s,
        "hpsd starting"
    );

    let stop = Arc::new(AtomicBool::new(false));
    let cycle = {
        let stop = stop.clone();
        let cfg = cfg.clone();
        std::thread::Builder::new()
            .name("hpsd-cycle".into())
            .spawn(move || run_cycle(cfg, bus, &stop))?
    };

    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(async {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = signal(SignalKind::terminate())?;
        let mut int = signal(SignalKind::interrupt())?;
        let name = tokio::select! {
            _ = term.recv() => "SIGTERM",
            _ = int.recv() => "SIGINT",
        };
        tracing::info!(signal = name, "stopping");
        anyhow::Ok(())
    })?;
    stop.store(true, Ordering::SeqCst);
    match cycle.join() {
        Ok(r) => r?,
        Err(_) => anyhow::bail!("the cycle thread panicked"),
    }
    tracing::info!("hpsd stopped; valve neutral");
    Ok(ExitCode::SUCCESS)
}

fn init_tracing(level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

/// The real-time cycle: drain the socket, tick the core, send.
fn run_cycle(cfg: Config, mut bus: CanBus, stop: &AtomicBool) -> Result<()> {
    let mut core = Core::new(cfg.core);
    let period_ns = (1e9 / cfg.rate_hz).round() as i64;
    let mut ticker = Ticker::new(period_ns);
    let t0 = clock::monotonic_ns();
    let to_s = |mono_ns: i64| (mono_ns - t0) as f64 * 1e-9;
    let mut last_state = ControllerState::Init;
    let mut worst_late_ns: i64 = 0;
    let mut window_start = t0;
    let mut send_errors: u64 = 0;
    let mut recv_errors: u64 = 0;
    let mut cycles: u64 = 0;
    loop {
        let wake = ticker.wait();
        cycles += 1;
        // Kernel receive timestamps are CLOCK_REALTIME: map them onto the
        // monotonic time base of the core.
        let mono = clock::monotonic_ns();
        let real_minus_mono = clock::realtime_ns() - mono;
        loop {
            match bus.recv() {
                Ok(Some(f)) => {
                    let rx_mono = (f.rx_realtime_ns - real_minus_mono).min(mono);
                    core.on_frame(to_s(rx_mono), f.id, f.payload());
                }
                Ok(None) => break,
                Err(e) => {
                    recv_errors += 1;
                    if recv_errors.is_power_of_two() {
                        tracing::warn!(error = %e, count = recv_errors, "CAN receive error");
                    }
                    break;
                }
            }
        }
        worst_late_ns = worst_late_ns.max(wake.late_ns());
        core.set_cycle_stats(
            ticker.overruns().min(u32::MAX as u64) as u32,
            worst_late_ns as f64 * 1e-9,
        );
        let now_s = to_s(clock::monotonic_ns());
        let stopping = stop.load(Ordering::SeqCst);
        let tick = if stopping {
            core.stop(now_s)
        } else {
            core.tick(now_s)
        };
        for f in std::iter::once(&tick.valve_frame).chain(tick.status_frame.as_ref()) {
            if let Err(e) = bus.send(f) {
                send_errors += 1;
                if send_errors.is_power_of_two() {
                    tracing::warn!(error = %e, count = send_errors, "CAN send error");
                }
            }
        }
        if tick.state != last_state {
            tracing::info!(from = ?last_state, to = ?tick.state, faults = tick.faults.0, t_s = now_s, "supervisor state");
            last_state = tick.state;
        }
        if stopping {
            let c = core.counters();
            tracing::info!(
                cycles,
                overruns = ticker.overruns(),
                rx_ok = c.ok,
                crc_errors = c.crc_errors,
                counter_repeats = c.counter_repeats,
                counter_jumps = c.counter_jumps,
                length_errors = c.length_errors,
                foreign_commands = c.foreign_commands,
                "neutral sent"
            );
            return Ok(());
        }
        if wake.woke_ns - window_start >= 10_000_000_000 {
            let c = core.counters();
            tracing::info!(
                cycles,
                overruns = ticker.overruns(),
                worst_late_us = worst_late_ns / 1000,
                rx_ok = c.ok,
                e2e_errors = c.crc_errors + c.counter_repeats + c.counter_jumps + c.length_errors,
                state = ?tick.state,
                "cycle summary"
            );
            window_start = wake.woke_ns;
            worst_late_ns = 0;
        }
    }
}
