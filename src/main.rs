//! `hpsd`: the suspension controller daemon.
//!
//! Reads corner-sensor frames from SocketCAN, runs the controller core at a
//! fixed rate on absolute deadlines in a dedicated thread, sends valve commands
//! and a status frame. SIGINT/SIGTERM: neutral is sent, then exit 0. A bad
//! config or a missing interface: one line on stderr and a nonzero exit.
//! Under systemd (`Type=notify`) it reports READY, STATUS, WATCHDOG and
//! STOPPING through `$NOTIFY_SOCKET` (see `hps::rt::notify`).
use anyhow::Result;
use clap::Parser;
use hps::config::Config;
use hps::rt::bus::CanBus;
use hps::rt::notify::{Notifier, LIVENESS};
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
    /// Validate FILE, print the resolved configuration and the bus budget
    /// (with a warning above `can.bus_load_warn`), and exit.
    #[arg(long, value_name = "FILE")]
    check_config: Option<PathBuf>,
    /// Override the CAN interface of the config file.
    #[arg(long)]
    interface: Option<String>,
    /// Override `cycle.sched_fifo_priority` of the config file (1..=99).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    rt_priority: Option<i32>,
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
        print!("{}", cfg.bus_budget());
        return Ok(ExitCode::SUCCESS);
    }
    let mut cfg = Config::load(&args.config)?;
    if let Some(iface) = args.interface {
        cfg.interface = iface;
    }
    if let Some(p) = args.rt_priority {
        cfg.realtime.fifo_priority = Some(p);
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
            .spawn(move || hps::rt::daemon::run_cycle(&cfg, bus, &stop))?
    };

    let notifier = Notifier::from_env().unwrap_or_else(|e| {
        tracing::warn!(error = %e, "sd_notify disabled");
        Notifier::disabled()
    });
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
            _ = notifier.supervise(&LIVENESS) => unreachable!("supervise never returns"),
        };
        tracing::info!(signal = name, "stopping");
        anyhow::Ok(())
    })?;
    stop.store(true, Ordering::SeqCst);
    if cycle.join().is_err() {
        anyhow::bail!("the cycle thread panicked");
    }
    if let Err(e) = notifier.stopping() {
        tracing::warn!(error = %e, "sd_notify STOPPING=1 failed");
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
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
}
