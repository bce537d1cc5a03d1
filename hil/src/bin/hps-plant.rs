//! `hps-plant`: the quarter car in real time on a CAN bus (HIL plant).
//!
//! Steps the plant one sensor period per wall-clock period on absolute
//! deadlines, sends corner-sensor frames every period and strut pressures at
//! their rate, applies the valve commands it receives (through the same E2E
//! checks as a valve driver), and at the end (or on SIGINT/SIGTERM) writes its
//! ground truth to `OUT/plant.csv` and its metrics to `OUT/plant-metrics.json`.
//!
//! Before its first step it listens to the controller's valve commands for
//! a moment and puts its own deadlines half a period after their phase
//! (`hps_hil::phase`), so that the controller ticks between each sample and
//! the plant's next step, as in the offline lockstep; `--free-running`
//! starts at once on an arbitrary phase instead.
use anyhow::{Context, Result};
use clap::Parser;
use hps::rt::bus::CanBus;
use hps::rt::cycle::Ticker;
use hps_hil::bench::Bench;
use hps_hil::model::params::PlantParams;
use hps_hil::output::{self, MetricsContext};
use hps_hil::plants;
use hps_hil::scenario::{Car, Scenario, Variant};
use serde_json::json;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

#[derive(Parser, Debug)]
#[command(about = "HIL plant: the quarter car in real time on SocketCAN")]
struct Args {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Plant parameters.
    #[arg(long, default_value = "config/plant.toml")]
    config: PathBuf,
    /// hpsd's configuration: the stroke setpoint the ride metrics measure
    /// against, as hps-sim does (without it the setpoint is taken as 0 and
    /// the report says so).
    #[arg(long)]
    controller: Option<PathBuf>,
    /// CAN interface.
    #[arg(long, default_value = "vcan0")]
    interface: String,
    /// Plant model.
    #[arg(long, value_enum, default_value = "hydro")]
    model: Model,
    /// Output directory.
    #[arg(long, default_value = "out/plant")]
    out: PathBuf,
    /// Start at once on an arbitrary phase, without aligning to the
    /// controller's valve commands.
    #[arg(long)]
    free_running: bool,
    /// How long to wait for the controller's commands to align to, s
    /// (without them the plant starts free-running and says so).
    #[arg(long, default_value_t = 2.0)]
    align_timeout_s: f64,
    /// Run the plant loop at this SCHED_FIFO priority (1..=99; needs CAP_SYS_NICE).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    rt_priority: Option<i32>,
    /// mlockall before the loop: every page of the program (its code
    /// included) is in memory before the first step, so no step waits on a
    /// page fault (needs CAP_IPC_LOCK or a high enough RLIMIT_MEMLOCK).
    #[arg(long)]
    lock_memory: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum Model {
    /// The hydropneumatic strut with its servo valve (model.md).
    Hydro,
    /// The conventional passive car (the valve does nothing).
    Passive,
}

fn main() -> std::process::ExitCode {
    hps_hil::cli::exit_code("hps-plant", run())
}

fn run() -> Result<()> {
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let scenario = Scenario::load(&args.scenario)?;
    if scenario.car == Car::Full {
        anyhow::bail!(
            "{}: a full-car scenario (car = \"full\"); hps-plant runs the quarter car, hps-sim runs the full car",
            args.scenario.display()
        );
    }
    let pc = PlantParams::load(&args.config)?;
    let setpoint_m = match &args.controller {
        Some(path) => Some(hps::config::Config::load(path)?.core.setpoint_m),
        None => None,
    };
    let variant = match args.model {
        Model::Hydro => Variant::HydroPid,
        Model::Passive => Variant::Passive,
    };
    let road = scenario.road(pc.tyre.radius_m)?;
    let plant = plants::build(variant, &pc, scenario.initial.body_offset_m)?;
    let static_state = plant.static_state();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut bus = CanBus::open(&args.interface)?;
    // The plant's valve driver listens to its valve command only.
    let cmd_id = hps::protocol::ID_VALVE_COMMAND_BASE + pc.bench.corner as u32;
    bus.accept_only(&[cmd_id])
        .context("setting the CAN receive filter")?;
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let rt = hps::rt::realtime::RtSettings {
        fifo_priority: args.rt_priority,
        lock_memory: args.lock_memory,
        ..Default::default()
    };
    for w in hps::rt::realtime::apply(&rt) {
        tracing::warn!("{w}");
    }
    let mut bench = Bench::new(
        plant,
        road,
        scenario.clone(),
        pc.vehicle.g_m_s2,
        pc.bench,
        pc.sensors,
    );
    let period_ns = (pc.bench.sensor_period_s * 1e9).round() as i64;
    tracing::info!(scenario = %scenario.name, model = ?args.model, interface = %args.interface, duration_s = scenario.duration_s, "plant running");

    let phase = if args.free_running {
        None
    } else {
        align(
            &mut bus,
            &mut bench,
            cmd_id,
            period_ns,
            args.align_timeout_s,
        )
    };
    match &phase {
        Some(p) => tracing::info!(
            controller_phase_us = p.controller_phase_ns as f64 / 1e3,
            spread_us = p.spread_ns as f64 / 1e3,
            commands = p.commands,
            "aligned: sampling half a period before the controller's tick"
        ),
        None if !args.free_running => tracing::warn!(
            timeout_s = args.align_timeout_s,
            "no valve commands to align to; free-running on an arbitrary phase"
        ),
        None => {}
    }
    // A plant simulates every period: late wake-ups are caught up (up to
    // 200 ms behind), so simulated time keeps pace with the wall clock.
    // The first deadline from a clock read after the log lines above (a
    // write to a slow log file must not eat into the first period).
    let mut ticker = match &phase {
        Some(p) => Ticker::starting_at(
            hps_hil::phase::first_deadline(
                hps::rt::clock::monotonic_ns(),
                period_ns,
                p.controller_phase_ns,
                period_ns / 2,
            ),
            period_ns,
            200,
        ),
        None => Ticker::new(period_ns, 200),
    };
    let mut worst_late_ns = 0i64;
    let mut send_errors = 0u64;
    let mut periods = 0u64;
    let (mut step_sum_ns, mut step_max_ns) = (0i64, 0i64);
    // A warm-up period: the process's first timed wake-up came up to 0.7 ms
    // late in the VM (the first step then ran on the controller's previous
    // tick), the second one is on time. Its lateness is reported.
    let warm_up = ticker.wait();
    let first = ticker.wait();
    let mut wake = first;
    // The lockstep seen from the plant: the newest valve command a step
    // applies must have arrived after the plant's previous sample went out,
    // or it answers an older sample and the loop runs a period behind the
    // offline simulation (a command that arrives after the wake-up it was
    // meant for shows only here: on the bus it is still before the next
    // sample).
    let mut newest_cmd_ns: Option<i64> = None;
    let mut sample_sent_ns: Option<i64> = None;
    let mut stale_command_steps = 0u64;
    loop {
        let real_minus_mono = hps::rt::clock::realtime_minus_monotonic_ns();
        while let Some(f) = bus.recv().unwrap_or(None) {
            if f.frame.id == cmd_id {
                newest_cmd_ns = Some(f.rx_monotonic_ns(real_minus_mono));
            }
            bench.on_frame(&f.frame);
        }
        if let (Some(sent), Some(cmd)) = (sample_sent_ns, newest_cmd_ns) {
            if cmd < sent {
                stale_command_steps += 1;
            }
        }
        let t_step = hps::rt::clock::monotonic_ns();
        let out = bench.advance();
        let step_ns = hps::rt::clock::monotonic_ns() - t_step;
        step_sum_ns += step_ns;
        step_max_ns = step_max_ns.max(step_ns);
        periods += 1;
        sample_sent_ns = Some(hps::rt::clock::monotonic_ns());
        for f in std::iter::once(&out.sensors).chain(out.pressures.as_ref()) {
            if bus.send(f).is_err() {
                send_errors += 1;
            }
        }
        if bench.done() || STOP.load(Ordering::SeqCst) {
            break;
        }
        wake = ticker.wait();
        worst_late_ns = worst_late_ns.max(wake.late_ns());
    }
    let wall_s = (wake.woke_ns - first.woke_ns) as f64 * 1e-9;
    let ctx = MetricsContext {
        s_ref_m: setpoint_m.unwrap_or(0.0),
        s_min_m: pc.stops.s_min_m,
        s_max_m: pc.stops.s_max_m,
        settle_from_s: scenario.payload.as_ref().map(|p| p.start_s),
    };
    let metrics = output::ride_metrics(bench.records(), pc.bench.sensor_period_s, &ctx);
    let csv = args.out.join("plant.csv");
    output::write_csv(&csv, bench.records())
        .with_context(|| format!("writing {}", csv.display()))?;
    let last = bench.records().last().map(|r| r.truth);
    let report = json!({
        "scenario": scenario.name,
        "model": format!("{:?}", args.model).to_lowercase(),
        "simulated_s": bench.time_s(),
        "completed": bench.done(),
        "metrics": metrics,
        "setpoint": {
            "s_ref_m": setpoint_m.unwrap_or(0.0),
            "from": args.controller.as_ref().map_or("none (0 assumed; --controller FILE gives hpsd's)".to_string(), |p| p.display().to_string()),
        },
        "static": static_state,
        "final": last,
        "bench": bench.stats(),
        "phase": phase.as_ref().map(|p| json!({
            "what": "the plant's deadlines half a period after the phase of the controller's valve commands",
            "controller_phase_s": p.controller_phase_ns as f64 * 1e-9,
            "spread_s": p.spread_ns as f64 * 1e-9,
            "commands": p.commands,
        })),
        "timing": {
            "periods": periods,
            "overruns": ticker.overruns(),
            "skipped": ticker.skipped(),
            "worst_late_s": worst_late_ns as f64 * 1e-9,
            "warm_up_late_s": warm_up.late_ns() as f64 * 1e-9,
            "stale_command_steps": stale_command_steps,
            "wall_s": wall_s,
            "rate_hz": if wall_s > 0.0 { (periods - 1) as f64 / wall_s } else { 0.0 },
            "send_errors": send_errors,
            "step_mean_s": step_sum_ns as f64 * 1e-9 / periods.max(1) as f64,
            "step_max_s": step_max_ns as f64 * 1e-9,
        },
    });
    let path = args.out.join("plant-metrics.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    tracing::info!(
        simulated_s = bench.time_s(),
        overruns = ticker.overruns(),
        "plant done"
    );
    Ok(())
}

/// The plant's alignment to the controller (see the module doc).
struct Alignment {
    /// Phase of the controller's commands on the period grid, ns.
    controller_phase_ns: i64,
    /// Largest distance of one command's phase from it, ns.
    spread_ns: i64,
    /// Commands it was measured on.
    commands: usize,
}

/// Commands measured for the phase.
const ALIGN_COMMANDS: usize = 32;

/// Listen to the controller's valve commands (handing each to the bench's
/// valve driver) until [`ALIGN_COMMANDS`] arrived or `timeout_s` passed,
/// and measure their phase.
fn align(
    bus: &mut CanBus,
    bench: &mut Bench,
    cmd_id: u32,
    period_ns: i64,
    timeout_s: f64,
) -> Option<Alignment> {
    use hps::rt::clock;
    let end_ns = clock::monotonic_ns() + (timeout_s * 1e9) as i64;
    let mut times = Vec::with_capacity(ALIGN_COMMANDS);
    while times.len() < ALIGN_COMMANDS && clock::monotonic_ns() < end_ns {
        let real_minus_mono = clock::realtime_minus_monotonic_ns();
        match bus.recv() {
            Ok(Some(f)) => {
                bench.on_frame(&f.frame);
                if f.frame.id == cmd_id {
                    times.push(f.rx_monotonic_ns(real_minus_mono));
                }
            }
            _ => clock::sleep_until_ns(clock::monotonic_ns() + 100_000),
        }
    }
    if times.len() < 4 {
        return None;
    }
    let controller_phase_ns = hps_hil::phase::phase_of(&times, period_ns)?;
    Some(Alignment {
        controller_phase_ns,
        spread_ns: hps_hil::phase::phase_spread_ns(&times, period_ns)?,
        commands: times.len(),
    })
}
