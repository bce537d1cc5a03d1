//! `hps-plant`: the quarter car in real time on a CAN bus (HIL plant).
//!
//! Steps the plant one sensor period per wall-clock period on absolute
//! deadlines, sends corner-sensor frames every period and strut pressures at
//! their rate, applies the valve commands it receives (through the same E2E
//! checks as a valve driver), and at the end (or on SIGINT/SIGTERM) writes its
//! ground truth to `OUT/plant.csv` and its metrics to `OUT/plant-metrics.json`.
use anyhow::{Context, Result};
use clap::Parser;
use hps::rt::bus::CanBus;
use hps::rt::cycle::Ticker;
use hps_hil::bench::Bench;
use hps_hil::model::params::PlantParams;
use hps_hil::output::{self, MetricsContext};
use hps_hil::plants;
use hps_hil::scenario::{Scenario, Variant};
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
    /// Run the plant loop at this SCHED_FIFO priority (1..=99; needs CAP_SYS_NICE).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    rt_priority: Option<i32>,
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
    let corner = pc.bench.corner as u32;
    bus.accept_only(&[hps::protocol::ID_VALVE_COMMAND_BASE + corner])
        .context("setting the CAN receive filter")?;
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let rt = hps::rt::realtime::RtSettings {
        fifo_priority: args.rt_priority,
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

    // A plant simulates every period: late wake-ups are caught up (up to
    // 200 ms behind), so simulated time keeps pace with the wall clock.
    let mut ticker = Ticker::new(period_ns, 200);
    let mut worst_late_ns = 0i64;
    let mut send_errors = 0u64;
    let mut periods = 0u64;
    let (mut step_sum_ns, mut step_max_ns) = (0i64, 0i64);
    let first = ticker.wait();
    let mut wake = first;
    loop {
        while let Some(f) = bus.recv().unwrap_or(None) {
            bench.on_frame(f.id, f.payload());
        }
        let t_step = hps::rt::clock::monotonic_ns();
        let out = bench.advance();
        let step_ns = hps::rt::clock::monotonic_ns() - t_step;
        step_sum_ns += step_ns;
        step_max_ns = step_max_ns.max(step_ns);
        periods += 1;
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
        "timing": {
            "periods": periods,
            "overruns": ticker.overruns(),
            "skipped": ticker.skipped(),
            "worst_late_s": worst_late_ns as f64 * 1e-9,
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
