//! `hps-plant`: the quarter car or the full car in real time on a CAN bus
//! (HIL plant).
//!
//! Steps the plant one sensor period per wall-clock period on absolute
//! deadlines (`hps_hil::rtplant`, the loop both cars share), applies the
//! valve commands it receives (through the same E2E checks as a valve
//! driver), and at the end (or on SIGINT/SIGTERM) writes its ground truth to
//! `OUT/plant.csv` (one row per period, `hps_hil::output`'s columns) and its
//! metrics to `OUT/plant-metrics.json` (the full car's with its `geometry`:
//! g and the tracks, which `hps-report`'s figures need).
//!
//! The quarter car (a scenario without `car = "full"`) sends its corner's
//! sensor frame every period and its strut pressures at their rate, on a
//! classic socket. The full car (`car = "full"`, `hps_hil::fullsim::FullBench`)
//! sends the four corners' CAN FD sensor frame (`FdSensors`) every period and
//! the vehicle-dynamics frame at 100 Hz on a CAN FD socket (the interface
//! needs MTU 72), and takes the FD valve frame (`ValveCommands`); its
//! metrics are the full car's vehicle metrics, as hps-sim reports them.
//! For the fault session it can clear one corner's valid bits
//! (`--corner-invalid`), leave the vehicle-dynamics frame out
//! (`--vehicle-lost`) or send it implausible (`--vehicle-implausible`), each
//! over a window of simulated time; the report counts the frames altered
//! (`frame_faults`).
//!
//! Before its first step it listens to the controller's valve commands for
//! a moment and puts its own deadlines half a period after their phase
//! (`hps_hil::phase`), so that the controller ticks between each sample and
//! the plant's next step, as in the offline lockstep; `--free-running`
//! starts at once on an arbitrary phase instead.
use anyhow::{Context, Result};
use clap::Parser;
use hps::rt::bus::CanBus;
use hps_hil::bench::Bench;
use hps_hil::fullsim::{self, FrameFaults, FullBench, VehicleMetrics, Window};
use hps_hil::model::params::PlantParams;
use hps_hil::output::{self, MetricsContext};
use hps_hil::plants;
use hps_hil::rtplant::{self, LoopOptions, RtBench};
use hps_hil::scenario::{Car, Scenario, Variant};
use serde_json::json;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

#[derive(Parser, Debug)]
#[command(about = "HIL plant: the quarter car or the full car in real time on SocketCAN")]
struct Args {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Plant parameters.
    #[arg(long, default_value = "config/plant.toml")]
    config: PathBuf,
    /// hpsd's configuration: the stroke setpoint the ride metrics measure
    /// against, as hps-sim does (without it the setpoint is taken as 0 and
    /// the report says so). A full car needs `[can] fd = true` in it.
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
    /// Full car, fault session: clear corner C's valid bits in the FD sensor
    /// frame from FROM_S for FOR_S of simulated time (`C:FROM_S:FOR_S`,
    /// C 0 front-left .. 3 rear-right).
    #[arg(long, value_name = "C:FROM_S:FOR_S", value_parser = parse_corner_window)]
    corner_invalid: Option<(usize, Window)>,
    /// Full car, fault session: leave the vehicle-dynamics frame out from
    /// FROM_S for FOR_S (`FROM_S:FOR_S`).
    #[arg(long, value_name = "FROM_S:FOR_S", value_parser = parse_window)]
    vehicle_lost: Option<Window>,
    /// Full car, fault session: send the vehicle-dynamics frame with an
    /// implausible a_y (20 m/s²) from FROM_S for FOR_S (`FROM_S:FOR_S`).
    #[arg(long, value_name = "FROM_S:FOR_S", value_parser = parse_window)]
    vehicle_implausible: Option<Window>,
}

/// `FROM_S:FOR_S`, both finite, FOR_S > 0.
fn parse_window(s: &str) -> Result<Window, String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("{s}: expected FROM_S:FOR_S"))?;
    let num = |x: &str| x.parse::<f64>().map_err(|e| format!("{s}: {x}: {e}"));
    let (from_s, for_s) = (num(a)?, num(b)?);
    if !(from_s.is_finite() && from_s >= 0.0 && for_s.is_finite() && for_s > 0.0) {
        return Err(format!("{s}: FROM_S >= 0 and FOR_S > 0 (seconds)"));
    }
    Ok(Window { from_s, for_s })
}

/// `C:FROM_S:FOR_S`, C a corner index 0..=3.
fn parse_corner_window(s: &str) -> Result<(usize, Window), String> {
    let (c, w) = s
        .split_once(':')
        .ok_or_else(|| format!("{s}: expected C:FROM_S:FOR_S"))?;
    let c: usize = c
        .parse()
        .ok()
        .filter(|&c| c < 4)
        .ok_or_else(|| format!("{s}: corner {c} is not 0..=3"))?;
    Ok((c, parse_window(w)?))
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum Model {
    /// The hydropneumatic strut with its servo valve (model.md), at every
    /// corner of a full car.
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
    let controller = match &args.controller {
        Some(path) => Some(hps::config::Config::load(path)?),
        None => None,
    };
    if scenario.car == Car::Full {
        if let Some(c) = controller.as_ref().filter(|c| !c.fd()) {
            anyhow::bail!(
                "{}: a full-car scenario runs on CAN FD, but the controller's configuration has [can] fd = false{}",
                args.scenario.display(),
                if c.four_corners { "" } else { " and no corners = [0, 1, 2, 3]" }
            );
        }
    }
    let faults = FrameFaults {
        corner_invalid: args.corner_invalid,
        vehicle_lost: args.vehicle_lost,
        vehicle_implausible: args.vehicle_implausible,
    };
    if scenario.car != Car::Full && faults != FrameFaults::default() {
        anyhow::bail!(
            "{}: --corner-invalid, --vehicle-lost and --vehicle-implausible are the full car's (car = \"full\")",
            args.scenario.display()
        );
    }
    let setpoint_m = controller.as_ref().map(|c| c.core.setpoint_m);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let full = scenario.car == Car::Full;
    let mut bus = CanBus::open_with(&args.interface, full)?;
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let opts = LoopOptions {
        period_ns: (pc.bench.sensor_period_s * 1e9).round() as i64,
        free_running: args.free_running,
        align_timeout_s: args.align_timeout_s,
    };
    let rt = hps::rt::realtime::RtSettings {
        fifo_priority: args.rt_priority,
        lock_memory: args.lock_memory,
        ..Default::default()
    };
    let (variant, full_variant) = match args.model {
        Model::Hydro => (Variant::HydroPid, Variant::Active),
        Model::Passive => (Variant::Passive, Variant::Passive),
    };
    let common = Common {
        args: &args,
        scenario: &scenario,
        setpoint_m,
        rt: &rt,
    };
    if full {
        let f = &pc.fullcar;
        let road = scenario.two_track_road(pc.tyre.radius_m, f.track_front_m, f.a_m + f.b_m)?;
        let plant = plants::build_full(full_variant, &pc)?;
        let static_state = plant.static_state();
        let mut bench = FullBench::new(
            plant,
            road,
            scenario.clone(),
            pc.vehicle.g_m_s2,
            pc.bench,
            pc.sensors,
        )
        .with_faults(faults);
        let out = common.run_loop(&mut bus, &mut bench, &opts)?;
        let ctx = fullsim::metrics::Context::new(&scenario, &pc);
        let metrics = VehicleMetrics::compute(bench.records(), &ctx);
        let csv = args.out.join("plant.csv");
        output::write_full_csv(&csv, bench.records())
            .with_context(|| format!("writing {}", csv.display()))?;
        let mut report = common.report(&bench, &out, json!(metrics), json!(static_state));
        report["car"] = json!("full");
        // What hps-report's figures need besides plant.csv.
        report["geometry"] = json!({
            "g_m_s2": pc.vehicle.g_m_s2,
            "track_front_m": f.track_front_m,
            "track_rear_m": f.track_rear_m,
        });
        report["final"] = json!(bench.records().last().map(|r| r.truth));
        report["vehicle_frames"] = json!(bench.vehicle_frames());
        if faults != FrameFaults::default() {
            let w = |w: Option<Window>| w.map(|w| json!({"from_s": w.from_s, "for_s": w.for_s}));
            let mut f = json!(bench.fault_counts());
            f["corner_invalid"] = json!(faults
                .corner_invalid
                .map(|(c, win)| json!({"corner": c, "window": w(Some(win))})));
            f["vehicle_lost"] = json!(w(faults.vehicle_lost));
            f["vehicle_implausible"] = json!(w(faults.vehicle_implausible));
            report["frame_faults"] = f;
        }
        common.write_report(&report)
    } else {
        let road = scenario.road(pc.tyre.radius_m)?;
        let plant = plants::build(variant, &pc, scenario.initial.body_offset_m)?;
        let static_state = plant.static_state();
        let mut bench = Bench::new(
            plant,
            road,
            scenario.clone(),
            pc.vehicle.g_m_s2,
            pc.bench,
            pc.sensors,
        );
        let out = common.run_loop(&mut bus, &mut bench, &opts)?;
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
        let mut report = common.report(&bench, &out, json!(metrics), json!(static_state));
        report["final"] = json!(bench.records().last().map(|r| r.truth));
        common.write_report(&report)
    }
}

/// What the two cars' runs share: the arguments, the scenario, the
/// setpoint and the real-time settings.
struct Common<'a> {
    args: &'a Args,
    scenario: &'a Scenario,
    setpoint_m: Option<f64>,
    rt: &'a hps::rt::realtime::RtSettings,
}

/// What the real-time loop gave back.
struct LoopOut {
    phase: Option<rtplant::Alignment>,
    timing: rtplant::Timing,
}

impl Common<'_> {
    /// Take the bench's command ID only, apply the real-time settings, run
    /// the loop.
    fn run_loop(
        &self,
        bus: &mut CanBus,
        bench: &mut dyn RtBench,
        opts: &LoopOptions,
    ) -> Result<LoopOut> {
        // The plant's valve driver listens to its valve command only.
        bus.accept_only(&[bench.command_id()])
            .context("setting the CAN receive filter")?;
        // The socket was opened before the road and the plant were built
        // (the two-track road of a class C run takes seconds in the VM): its
        // queue holds the frames of that time, old, up to where it filled
        // and dropped the rest. Read after them, the next command's alive
        // counter jumps and the valve driver rejects it. Start from an
        // empty queue.
        let mut stale = 0u64;
        if let Err(e) = bus.recv_queued(|_| stale += 1) {
            // The loop meets the same link fault and handles it.
            tracing::warn!(error = %e, "while discarding the frames queued at start");
        }
        tracing::info!(
            frames = stale,
            "discarded the frames queued while the plant was being built"
        );
        for w in hps::rt::realtime::apply(self.rt) {
            tracing::warn!("{w}");
        }
        tracing::info!(scenario = %self.scenario.name, car = ?self.scenario.car, model = ?self.args.model,
            interface = %self.args.interface, can_fd = bus.is_fd(), duration_s = self.scenario.duration_s, "plant running");
        let (phase, timing) = rtplant::run(bus, bench, opts, &STOP);
        Ok(LoopOut { phase, timing })
    }

    /// The report both cars write (the caller adds `final` and the car's own).
    fn report(
        &self,
        bench: &dyn RtBench,
        out: &LoopOut,
        metrics: serde_json::Value,
        static_state: serde_json::Value,
    ) -> serde_json::Value {
        json!({
            "scenario": self.scenario.name,
            "model": format!("{:?}", self.args.model).to_lowercase(),
            "simulated_s": bench.time_s(),
            "completed": bench.done(),
            "metrics": metrics,
            "setpoint": {
                "s_ref_m": self.setpoint_m.unwrap_or(0.0),
                "from": self.args.controller.as_ref().map_or("none (0 assumed; --controller FILE gives hpsd's)".to_string(), |p| p.display().to_string()),
            },
            "static": static_state,
            "bench": bench.stats(),
            "phase": out.phase.as_ref().map(|p| json!({
                "what": "the plant's deadlines half a period after the phase of the controller's valve commands",
                "controller_phase_s": p.controller_phase_ns as f64 * 1e-9,
                "spread_s": p.spread_ns as f64 * 1e-9,
                "commands": p.commands,
            })),
            "timing": out.timing,
        })
    }

    fn write_report(&self, report: &serde_json::Value) -> Result<()> {
        let path = self.args.out.join("plant-metrics.json");
        std::fs::write(&path, serde_json::to_string_pretty(report)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
        tracing::info!(
            simulated_s = report["simulated_s"].as_f64(),
            overruns = report["timing"]["overruns"].as_u64(),
            "plant done"
        );
        Ok(())
    }
}
