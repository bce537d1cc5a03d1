//! `hpsd`: the suspension controller daemon.
//!
//! Reads corner-sensor frames from SocketCAN, runs the controller core at a
//! fixed rate on absolute deadlines in a dedicated thread, sends valve commands
//! and a status frame. SIGINT/SIGTERM: neutral is sent, then exit 0. A bad
//! config or a missing interface: one line on stderr and a nonzero exit.
//! SIGHUP: the config file is read again; a valid one's tunables go to the
//! cycle (bumpless), an invalid one is refused with a warning and the running
//! configuration stays. SIGUSR1: the cycle logs its counters since the start
//! (frames accepted and rejected by kind, overruns, sample age) in one
//! `counters` line. Under systemd (`JOURNAL_STREAM` set) logs go to
//! journald with their fields (`hps::rt::journal`), otherwise human-readable
//! to stderr; neither ever blocks the thread that logs.
//! Under systemd (`Type=notify`) it reports READY, STATUS, WATCHDOG and
//! STOPPING through `$NOTIFY_SOCKET` (see `hps::rt::notify`).
use anyhow::{Context, Result};
use clap::Parser;
use hps::config::Config;

use hps::rt::bus::CanBus;
use hps::rt::daemon::Reload;
use hps::rt::notify::{Notifier, LIVENESS};
use std::io::Write;
use std::path::{Path, PathBuf};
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

/// The stack of threads hpsd does not build itself (tracing-appender's
/// stderr writer), bytes, through std's `RUST_MIN_STACK`: with
/// `lock_memory = true` every page of a thread's stack is resident, and the
/// writer, which formats a line at a time, needs far less than std's 2 MiB.
const DEFAULT_THREAD_STACK_BYTES: usize = 64 * 1024;

fn main() -> ExitCode {
    // Read by std at the first thread spawned with the default stack size;
    // no thread exists yet. A value the user set is kept.
    if std::env::var_os("RUST_MIN_STACK").is_none() {
        std::env::set_var("RUST_MIN_STACK", DEFAULT_THREAD_STACK_BYTES.to_string());
    }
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
        let mut text = format!("# {}: valid; resolved configuration:\n", path.display());
        text.push_str(&toml::to_string_pretty(&cfg.raw)?);
        match cfg.full_car_budget() {
            Some(fd) => text.push_str(&fd.to_string()),
            None => text.push_str(&cfg.bus_budget().to_string()),
        }
        // A reader that stops early (`| grep -q`, `| head`) closes the pipe:
        // that ends the listing, it is not an error of the configuration.
        let mut stdout = std::io::stdout().lock();
        return match stdout
            .write_all(text.as_bytes())
            .and_then(|()| stdout.flush())
        {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                Err(e).context("writing the configuration to stdout")
            }
            _ => Ok(ExitCode::SUCCESS),
        };
    }
    let mut cfg = load(&args)?;
    let _log_flush = init_tracing(&cfg.log_level);
    let bus = CanBus::open_with(&cfg.interface, cfg.fd())?;
    // `[can] corners = [0, 1, 2, 3]`: the whole car in one cycle; else one corner.
    let core = hps::control::core_of(&cfg)?;
    tracing::info!(
        interface = %cfg.interface,
        can_fd = cfg.fd(),
        rate_hz = cfg.rate_hz,
        corner = cfg.core.corner.index(),
        corners = if cfg.four_corners { 4 } else { 1 },
        kp = cfg.core.pid.kp,
        ki = cfg.core.pid.ki,
        kd = cfg.core.pid.kd,
        sensor_timeout_s = cfg.core.supervisor.sensor_timeout_s,
        "hpsd starting"
    );
    if let Some(g) = &cfg.lqg {
        // What the journal should show of the gains file: the schedule's
        // size and whether the lift-off reflex, its overload floor and its
        // guards are in it.
        let floor = g.reflex.filter(|r| r.overload_load_share.is_finite());
        tracing::info!(
            regulators = g.schedule.as_ref().map_or(1, |s| s.len),
            reflex_spool = g.reflex.map(|r| r.spool),
            reflex_liftoff_load_share = g.reflex.map(|r| r.liftoff_load_share),
            reflex_max_wheel_accel_rms_m_s2 = g.reflex.map(|r| r.max_wheel_accel_rms_m_s2),
            reflex_overload_load_share = floor.map(|r| r.overload_load_share),
            reflex_overload_spool_min = floor.map(|r| r.overload_spool_min),
            reflex_overload_max_wheel_accel_rms_m_s2 =
                floor.map(|r| r.overload_max_wheel_accel_rms_m_s2),
            reflex_rebound_stop_stroke_m = g
                .reflex
                .map(|r| r.rebound_stop_stroke_m)
                .filter(|x| x.is_finite()),
            reflex_peak_body_accel_m_s2 = g
                .reflex
                .map(|r| r.peak_body_accel_m_s2)
                .filter(|x| x.is_finite()),
            "LQG gains loaded"
        );
    }

    let stop = Arc::new(AtomicBool::new(false));
    let dump = Arc::new(AtomicBool::new(false));
    let (reload_tx, reload_rx) = std::sync::mpsc::sync_channel(1);
    let cycle = {
        let stop = stop.clone();
        let dump = dump.clone();
        let cfg = cfg.clone();
        std::thread::Builder::new()
            .name("hpsd-cycle".into())
            .stack_size(hps::rt::daemon::CYCLE_STACK_BYTES)
            .spawn(move || hps::rt::daemon::run_cycle(&cfg, core, bus, &stop, &dump, &reload_rx))?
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
        let mut hup = signal(SignalKind::hangup())?;
        let mut usr1 = signal(SignalKind::user_defined1())?;
        // One supervisor for the whole run (it keeps its watchdog state).
        let supervise = notifier.supervise(&LIVENESS);
        tokio::pin!(supervise);
        let name = loop {
            tokio::select! {
                _ = term.recv() => break "SIGTERM",
                _ = int.recv() => break "SIGINT",
                _ = hup.recv() => reload(&args, &mut cfg, &reload_tx),
                _ = usr1.recv() => dump.store(true, Ordering::Relaxed),
                _ = &mut supervise => unreachable!("supervise never returns"),
            }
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

/// The config file with the command-line overrides applied.
fn load(args: &Args) -> Result<Config, hps::config::ConfigError> {
    let mut cfg = Config::load(&args.config)?;
    if let Some(iface) = &args.interface {
        cfg.interface = iface.clone();
    }
    if let Some(p) = args.rt_priority {
        cfg.realtime.fifo_priority = Some(p);
    }
    Ok(cfg)
}

/// SIGHUP: re-read the config file and hand its tunables to the cycle.
fn reload(
    args: &Args,
    running: &mut Config,
    to_cycle: &std::sync::mpsc::SyncSender<hps::rt::daemon::Tunables>,
) {
    let path: &Path = &args.config;
    let new = match load(args) {
        Ok(c) => c,
        Err(e) => {
            tracing::warn!(path = %path.display(), "SIGHUP: configuration refused, keeping the running one: {e}");
            return;
        }
    };
    let plan = Reload::plan(running, &new);
    if !plan.needs_restart.is_empty() {
        tracing::warn!(
            path = %path.display(),
            settings = ?plan.needs_restart,
            "SIGHUP: these settings need a restart; keeping their running values"
        );
    }
    if plan.changed.is_empty() {
        tracing::info!(path = %path.display(), "SIGHUP: no tunable changed");
        return;
    }
    let tunables = hps::rt::daemon::Tunables {
        core: plan.core,
        lqg: plan.lqg.clone(),
    };
    match to_cycle.try_send(tunables) {
        Ok(()) => {
            tracing::info!(path = %path.display(), changed = ?plan.changed, "SIGHUP: new tunables handed to the cycle");
            running.core = plan.core;
            running.lqg = plan.lqg;
        }
        Err(e) => {
            tracing::warn!(path = %path.display(), "SIGHUP: the cycle has not taken the previous configuration yet ({e}); send SIGHUP again");
        }
    }
}

/// What keeps the log's writer thread draining until exit (held, never read).
enum LogGuard {
    Stderr {
        _guard: tracing_appender::non_blocking::WorkerGuard,
    },
    Journal {
        _guard: hps::rt::journal::JournalGuard,
    },
}

/// The log sink: journald under systemd (JOURNAL_STREAM set), else stderr.
/// Both are non-blocking: a line goes through a bounded queue to a writer
/// thread, and is dropped (and counted), not waited for, when the queue is
/// full. So a log line from the real-time cycle (a state change, a fault, a
/// summary) never waits on journald (`hps::rt::journal`) or on the pipe or
/// file behind stderr (tracing-appender). In the VM, where stderr is a file
/// on the 9p share, a blocking write once stalled the cycle for 224 ms. The
/// returned guard drains the queue at exit. Both queues hold
/// [`hps::rt::journal::QUEUE_LEN`] lines.
fn init_tracing(level: &str) -> LogGuard {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    let registry = tracing_subscriber::registry().with(filter);
    let journal_error = if std::env::var_os("JOURNAL_STREAM").is_some() {
        let socket = Path::new(hps::rt::journal::JOURNAL_SOCKET);
        match hps::rt::journal::layer(socket, "hpsd") {
            Ok((journald, guard)) => {
                registry.with(journald).init();
                return LogGuard::Journal { _guard: guard };
            }
            Err(e) => Some(e),
        }
    } else {
        None
    };
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    // A queue as long as the journal's: tracing-appender's default of
    // 128 000 lines is a channel whose slots are written at creation, 4 MiB
    // resident, half of hpsd's footprint for a log of a few lines a second.
    let (writer, guard) = tracing_appender::non_blocking::NonBlockingBuilder::default()
        .buffered_lines_limit(hps::rt::journal::QUEUE_LEN)
        .lossy(true)
        .finish(std::io::stderr());
    registry
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(writer)
                .with_ansi(ansi),
        )
        .init();
    if let Some(e) = journal_error {
        tracing::warn!(
            "JOURNAL_STREAM is set but journald cannot be reached ({e}); logging to stderr"
        );
    }
    LogGuard::Stderr { _guard: guard }
}
