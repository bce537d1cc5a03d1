//! `hps-report`: turn a HIL run's directory into `report.json` and a summary.
//!
//! Reads `DIR/candump.log` (candump -L), decodes every frame with the
//! protocol's DBC-checked codec, checks CRC and alive counters per message
//! (strictly: any lost frame counts), measures the rate of each message, follows
//! the controller's state from its status frames, merges the plant's
//! `plant-metrics.json`, and, when the plant was killed, measures how long hpsd
//! took to send neutral after the last sensor frame (kernel timestamps of
//! candump).
//!
//! The full car's CAN FD frames (`##` lines) are read the same way: its
//! sensor frame (`FdSensors`) stands for corner 0's, its valve frame
//! (`ValveCommands`) for corner 0's command (Active if any corner is,
//! neutral when all four are), its `FullCarStatus` for the status.
//!
//! Lockstep: while the plant runs, hpsd must send exactly one valve command
//! between two of the plant's sensor frames, computed from the first of
//! them, so the plant applies it at its next step as the offline simulator
//! does. `lockstep` in the report counts the sensor intervals (from the
//! plant's second period on) without a command or with more than one, and gives the age of the newest sample at
//! each command (kernel timestamps): above one period, hpsd's phase slipped
//! and the HIL loop has a period more delay than the simulation.
//!
//! Bus stalls: an interval longer than [`STALL_S`] with no frame of any ID
//! means that neither the plant nor hpsd (two independent senders at 1 kHz)
//! ran: under emulation, the VM not running the guest. The report counts them
//! (`bus.stalls`), which tells a rate lost to the machine from one lost by the
//! code.
//!
//! Figures: into the directory it draws hps-sim's figures of the plant's
//! ground truth, `DIR/plant.csv` (the quarter car's
//! [`hps_hil::plots::TRACE_FIGURES`], or the full car's
//! [`hps_hil::plots::FULL_TRACE_FIGURES`], with its roll gradients and
//! geometry from `plant-metrics.json`), and the bus's
//! ([`hps_hil::plots::BUS_FIGURES`]: each message's rate over time, the
//! histogram of the lockstep's sample ages). It reads nothing else, so run
//! again on a directory it redraws them from its files. A missing or
//! unreadable `plant.csv` is said in one line (its stale figures removed) and
//! the rest is still drawn and reported; the figures written are named in the
//! summary and in `report.json` (`figures`, and `figure_problems`).
use anyhow::{Context, Result};
use clap::Parser;
use hps::protocol::{
    self, candump, ControllerState, DecodeError, E2eRx, Faults, Message, ValveMode,
};
use hps_hil::output::{self, CsvError, PlantTrace};
use hps_hil::plots;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A silence on the whole bus longer than this is a stall (4 periods of the
/// 1 kHz senders).
const STALL_S: f64 = 0.004;

#[derive(Parser, Debug)]
#[command(about = "Summarise a HIL run directory into report.json")]
struct Args {
    /// The run directory (holds candump.log and plant-metrics.json).
    #[arg(long)]
    dir: PathBuf,
    /// The scenario file that was run.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// host or vm (recorded in the report).
    #[arg(long, default_value = "host")]
    mode: String,
    /// The time base of the run: `virtual` (the VM's instruction-counted
    /// clock) or `host` (the wall clock). Recorded in the report.
    #[arg(long, default_value = "host")]
    clock: String,
    /// The VM's kernel (`rt` or `stock`), recorded in the report.
    #[arg(long)]
    kernel: Option<String>,
    /// The plant was killed this many seconds in: measure the fail-safe.
    #[arg(long)]
    kill_plant_at: Option<f64>,
    /// Sensor timeout of hpsd's config, s (the limit the fail-safe is judged by).
    #[arg(long, default_value_t = 0.020)]
    sensor_timeout_s: f64,
}

#[derive(Default)]
struct MsgStats {
    id: u32,
    count: u64,
    first_s: f64,
    last_s: f64,
    crc_errors: u64,
    length_errors: u64,
    decode_errors: u64,
    counter_repeats: u64,
    counter_jumps: u64,
    e2e: Option<E2eRx>,
    /// Time of each frame, s from the log's first.
    times_s: Vec<f64>,
}

/// The gaps longer than [`STALL_S`] between consecutive frames of any ID:
/// `(count, total, longest)`, s.
fn bus_stalls(all_s: &[f64]) -> (usize, f64, f64) {
    all_s
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|&g| g > STALL_S)
        .fold((0, 0.0, 0.0), |(n, sum, max), g| {
            (n + 1, sum + g, f64::max(max, g))
        })
}

fn main() -> Result<()> {
    let args = Args::parse();
    let plant: Value = std::fs::read_to_string(args.dir.join("plant-metrics.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    let title = figure_title(&args, &plant);
    // The plant's figures need no bus log: drawn first, so that a run
    // without one still has them.
    let mut figures = plant_figures(&args.dir, &title, &plant);
    let log_path = args.dir.join("candump.log");
    let text = match std::fs::read_to_string(&log_path) {
        Ok(t) => t,
        Err(e) => {
            figures.print(&args.dir);
            return Err(e).with_context(|| format!("reading {}", log_path.display()));
        }
    };

    let mut stats: BTreeMap<String, MsgStats> = BTreeMap::new();
    let mut unknown = 0u64;
    let mut unparsable = 0u64;
    let mut total = 0u64;
    let mut t_first = f64::NAN;
    let mut all_s: Vec<f64> = Vec::new();
    let mut last_sensor_s = f64::NAN;
    // Times of the corner-0 sensor frames.
    let mut sensor_s: Vec<f64> = Vec::new();
    // (time, state, faults) of every status frame.
    let mut status: Vec<(f64, ControllerState, Faults)> = Vec::new();
    // (time, mode, spool) of every valve command for corner 0.
    let mut commands: Vec<(f64, ValveMode, f64)> = Vec::new();

    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let Ok(l) = candump::parse_line(line) else {
            unparsable += 1;
            continue;
        };
        total += 1;
        if t_first.is_nan() {
            t_first = l.time_s;
        }
        let t = l.time_s - t_first;
        all_s.push(t);
        let l = l.frame;
        // Remote, error and extended-id frames are none of the protocol's.
        let Some(frame) = l.to_frame() else {
            unknown += 1;
            continue;
        };
        match protocol::decode(&frame) {
            Ok(d) => {
                let name = protocol::dbc::message_name(&d.msg);
                let s = stats.entry(name).or_insert_with(|| MsgStats {
                    id: l.id,
                    first_s: t,
                    e2e: Some(E2eRx::new(1)),
                    ..Default::default()
                });
                s.count += 1;
                s.last_s = t;
                s.times_s.push(t);
                if let Some(e2e) = s.e2e.as_mut() {
                    match e2e.check(d.counter) {
                        Ok(()) => {}
                        Err(protocol::E2eError::Repeated { .. }) => s.counter_repeats += 1,
                        Err(_) => s.counter_jumps += 1,
                    }
                }
                match d.msg {
                    Message::CornerSensors(c, _) if c.index() == 0 => {
                        last_sensor_s = t;
                        sensor_s.push(t);
                    }
                    Message::FdSensors(_) => {
                        last_sensor_s = t;
                        sensor_s.push(t);
                    }
                    Message::ValveCommand(c, v) if c.index() == 0 => {
                        commands.push((t, v.mode, v.spool))
                    }
                    Message::ValveCommands(v) => {
                        let (mode, spool) = four_as_one(&v);
                        commands.push((t, mode, spool))
                    }
                    Message::ControllerStatus(st) => status.push((t, st.state, st.faults)),
                    Message::FullCarStatus(st) => status.push((t, st.state, st.faults)),
                    _ => {}
                }
            }
            Err(DecodeError::UnknownId(_)) => unknown += 1,
            Err(e) => {
                let s = stats
                    .entry(format!("0x{:03X}", l.id))
                    .or_insert_with(|| MsgStats {
                        id: l.id,
                        first_s: t,
                        ..Default::default()
                    });
                match e {
                    DecodeError::Crc { .. } => s.crc_errors += 1,
                    DecodeError::Length { .. } => s.length_errors += 1,
                    _ => s.decode_errors += 1,
                }
            }
        }
    }

    let (stall_count, stall_total_s, stall_max_s) = bus_stalls(&all_s);
    let mut messages = serde_json::Map::new();
    let mut crc_total = 0;
    let mut counter_total = 0;
    for (name, s) in &stats {
        let span = s.last_s - s.first_s;
        let rate = if s.count > 1 && span > 0.0 {
            (s.count - 1) as f64 / span
        } else {
            0.0
        };
        crc_total += s.crc_errors;
        counter_total += s.counter_repeats + s.counter_jumps;
        messages.insert(
            name.clone(),
            json!({
                "id": format!("0x{:03X}", s.id),
                "count": s.count,
                "first_s": s.first_s,
                "last_s": s.last_s,
                "span_s": span,
                "rate_hz": rate,
                "crc_errors": s.crc_errors,
                "length_errors": s.length_errors,
                "decode_errors": s.decode_errors,
                "counter_repeats": s.counter_repeats,
                "counter_jumps": s.counter_jumps,
            }),
        );
    }

    let states: Vec<Value> = {
        let mut v = Vec::new();
        let mut prev: Option<ControllerState> = None;
        for (t, st, f) in &status {
            if prev != Some(*st) {
                v.push(json!({"t_s": t, "state": format!("{st:?}"), "faults": f.0}));
                prev = Some(*st);
            }
        }
        v
    };
    let active_commands = commands
        .iter()
        .filter(|c| c.1 == ValveMode::Active && c.2 != 0.0)
        .count();

    let failsafe = if args.kill_plant_at.is_some() && last_sensor_s.is_finite() {
        let first_neutral = commands
            .iter()
            .find(|c| c.0 > last_sensor_s && c.1 == ValveMode::Neutral)
            .map(|c| c.0);
        let driven_after = commands
            .iter()
            .filter(|c| first_neutral.is_some_and(|n| c.0 > n) && c.1 == ValveMode::Active)
            .count();
        let fault_status = status
            .iter()
            .find(|s| {
                s.0 > last_sensor_s
                    && s.1 == ControllerState::FailSafe
                    && s.2.contains(Faults::SENSOR_TIMEOUT)
            })
            .map(|s| s.0);
        let latency = first_neutral.map(|n| n - last_sensor_s);
        json!({
            "last_sensor_frame_s": last_sensor_s,
            "first_neutral_command_s": first_neutral,
            "neutral_latency_s": latency,
            "sensor_timeout_s": args.sensor_timeout_s,
            "within_timeout": latency.is_some_and(|l| l <= args.sensor_timeout_s),
            "first_fault_status_s": fault_status,
            "fault_status_latency_s": fault_status.map(|f| f - last_sensor_s),
            "active_commands_after_neutral": driven_after,
        })
    } else {
        Value::Null
    };

    let (lockstep, sample_ages_s) = lockstep(&sensor_s, &commands);
    let timing_messages: Vec<(String, Vec<f64>)> = stats
        .iter()
        .filter(|(_, s)| !s.times_s.is_empty())
        .map(|(n, s)| (n.clone(), s.times_s.clone()))
        .collect();
    figures.bus(
        &args.dir,
        &title,
        &plots::BusTiming {
            messages: &timing_messages,
            sample_ages_s: &sample_ages_s,
            sensor_period_s: median_interval_s(&sensor_s),
        },
    );

    let baseline = std::fs::read_to_string(args.dir.join("baseline.log"))
        .ok()
        .map(|t| valve_rate(&t));

    let report = json!({
        "scenario": args.scenario.as_ref().map(|p| p.display().to_string()),
        "mode": args.mode,
        "clock": args.clock,
        "kernel": args.kernel,
        "plant": plant,
        "bus": {
            "frames": total,
            "unparsable_lines": unparsable,
            "unknown_id_frames": unknown,
            "crc_errors": crc_total,
            "counter_errors": counter_total,
            "messages": messages,
            "stalls": {
                "what": "intervals with no frame of any ID on the bus longer than this threshold",
                "threshold_s": STALL_S,
                "count": stall_count,
                "total_s": stall_total_s,
                "max_s": stall_max_s,
            },
        },
        "controller": {
            "state_changes": states,
            "active_valve_commands": active_commands,
            "valve_commands": commands.len(),
        },
        "lockstep": lockstep,
        "failsafe": failsafe,
        "baseline": baseline.map(|(n, span, rate)| json!({
            "what": "hpsd alone (no plant) on the same machine, before the run",
            "valve_commands": n,
            "span_s": span,
            "valve_rate_hz": rate,
        })),
        "figures": figures.names(),
        "figure_problems": figures.problems,
    });
    let out = args.dir.join("report.json");
    std::fs::write(&out, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", out.display()))?;

    println!("HIL run ({}) -> {}", args.mode, out.display());
    println!("  frames {total}, CRC errors {crc_total}, counter errors {counter_total}, unknown ids {unknown}, unparsable {unparsable}");
    for (name, m) in &messages {
        println!(
            "  {name:<18} {:>7} frames  {:>8.1} Hz over {:.2} s",
            m["count"],
            m["rate_hz"].as_f64().unwrap_or(0.0),
            m["span_s"].as_f64().unwrap_or(0.0)
        );
    }
    if stall_count > 0 {
        println!(
            "  bus stalls (no frame for > {:.0} ms): {}, {:.3} s in all, longest {:.1} ms",
            STALL_S * 1e3,
            stall_count,
            stall_total_s,
            stall_max_s * 1e3
        );
    }
    let st: Vec<String> = states
        .iter()
        .map(|s| {
            format!(
                "{}@{:.3}s",
                s["state"].as_str().unwrap_or("?"),
                s["t_s"].as_f64().unwrap_or(0.0)
            )
        })
        .collect();
    println!("  controller states: {}", st.join(" -> "));
    println!(
        "  valve commands: {} ({} active, non-zero)",
        commands.len(),
        active_commands
    );
    if let (Some(m), Some("full")) = (plant.get("metrics"), plant["car"].as_str()) {
        let f = |k: &str| m.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
        println!(
            "  plant (full car): roll peak {:.3}°, pitch peak {:.3}°, Wk seat {:.4} m/s², Wk CG {:.4} m/s²",
            f("roll_peak_deg"),
            f("pitch_peak_deg"),
            f("wk_rms_seat_m_s2"),
            f("wk_rms_cg_m_s2")
        );
    } else if let Some(m) = plant.get("metrics") {
        let f = |k: &str| m.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
        println!(
            "  plant: Wk rms {:.4} m/s², peak stroke {:.2} mm, final stroke error {:.3} mm",
            f("wk_rms_m_s2"),
            f("stroke_peak_m") * 1e3,
            f("levelling_error_m") * 1e3
        );
    }
    if let Some(l) = lockstep.as_object() {
        let f = |k: &str| l.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
        println!(
            "  lockstep: {} sensor intervals, {} without a command, {} with more than one; sample age at the command p50 {:.0} us, max {:.0} us",
            l["intervals"], l["intervals_without_command"], l["intervals_with_several_commands"],
            f("sample_age_p50_s") * 1e6,
            f("sample_age_max_s") * 1e6
        );
    }
    if let Some((n, span, rate)) = baseline {
        println!("  baseline: hpsd alone {n} valve commands, {rate:.1} Hz over {span:.2} s");
    }
    if !failsafe.is_null() {
        println!(
            "  fail-safe: neutral {:.2} ms after the last sensor frame (timeout {:.1} ms), fault status after {:.1} ms",
            failsafe["neutral_latency_s"].as_f64().unwrap_or(f64::NAN) * 1e3,
            args.sensor_timeout_s * 1e3,
            failsafe["fault_status_latency_s"].as_f64().unwrap_or(f64::NAN) * 1e3
        );
    }
    figures.print(&args.dir);
    Ok(())
}

/// The figures drawn into the run's directory, and what kept any from
/// being drawn.
#[derive(Default)]
struct Figures {
    written: Vec<PathBuf>,
    problems: Vec<String>,
}

impl Figures {
    /// The files written, by name (they are in the run's directory).
    fn names(&self) -> Vec<String> {
        self.written
            .iter()
            .filter_map(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .collect()
    }

    /// Keep what a figure writer gave.
    fn add(&mut self, what: &str, r: Result<Vec<PathBuf>, plots::PlotError>) {
        match r {
            Ok(w) => self.written.extend(w),
            Err(e) => self.problems.push(format!("{what} not drawn: {e}")),
        }
    }

    fn bus(&mut self, dir: &Path, title: &str, timing: &plots::BusTiming<'_>) {
        self.add("bus figures", plots::write_bus_plots(dir, title, timing));
    }

    fn print(&self, dir: &Path) {
        if self.written.is_empty() {
            println!("  figures: none");
        } else {
            println!(
                "  figures (in {}): {}",
                dir.display(),
                self.names().join(", ")
            );
        }
        for p in &self.problems {
            println!("  {p}");
        }
    }
}

/// What the figures' titles name: the plant's scenario, else the scenario
/// file's name, else the run directory's.
fn figure_title(args: &Args, plant: &Value) -> String {
    let stem = |p: &Path| p.file_stem().map(|s| s.to_string_lossy().into_owned());
    let name = plant["scenario"]
        .as_str()
        .map(str::to_string)
        .or_else(|| args.scenario.as_deref().and_then(stem))
        .or_else(|| {
            std::fs::canonicalize(&args.dir)
                .ok()
                .as_deref()
                .and_then(stem)
        })
        .unwrap_or_else(|| "HIL run".to_string());
    format!("{name} (HIL)")
}

/// Draw the plant's figures of `DIR/plant.csv` (the quarter car's or the
/// full car's, by its header); a missing or unreadable file, or a full car
/// without its geometry, is a problem said in one line, and the stale
/// figures of either car are removed.
fn plant_figures(dir: &Path, title: &str, plant: &Value) -> Figures {
    let mut figs = Figures::default();
    let csv = dir.join("plant.csv");
    let name = match plant["model"].as_str() {
        Some(m) => format!("HIL, {m} plant"),
        None => "HIL".to_string(),
    };
    let trace = match output::read_plant_csv(&csv) {
        Ok(t) => Some(t),
        Err(CsvError::Io { error, .. }) if error.kind() == std::io::ErrorKind::NotFound => {
            figs.problems.push(format!(
                "plant figures not drawn: {} not found (the plant wrote no ground truth: killed, or it did not run)",
                csv.display()
            ));
            None
        }
        Err(e) => {
            figs.problems.push(format!("plant figures not drawn: {e}"));
            None
        }
    };
    let no_full: [plots::FullTrace<'_>; 0] = [];
    match &trace {
        Some(PlantTrace::Quarter(records)) => {
            let runs = [plots::Trace {
                name: &name,
                records,
            }];
            figs.add("plant figures", plots::write_trace_plots(dir, title, &runs));
            figs.add(
                "stale figures",
                plots::write_full_trace_plots(dir, title, &no_full),
            );
        }
        Some(PlantTrace::Full(records)) => {
            figs.add("stale figures", plots::write_trace_plots(dir, title, &[]));
            match full_geometry(dir, plant) {
                Ok((g_m_s2, tracks_m)) => {
                    let m = &plant["metrics"];
                    let gradients = m["roll_gradient_deg_per_g"]
                        .as_f64()
                        .zip(m["roll_gradient_suspension_deg_per_g"].as_f64());
                    let runs = [plots::FullTrace {
                        name: &name,
                        records,
                        g_m_s2,
                        tracks_m,
                        roll_gradients_deg_per_g: gradients,
                    }];
                    figs.add(
                        "plant figures",
                        plots::write_full_trace_plots(dir, title, &runs),
                    );
                }
                Err(e) => {
                    figs.problems
                        .push(format!("plant figures not drawn: {e:#}"));
                    figs.add(
                        "stale figures",
                        plots::write_full_trace_plots(dir, title, &no_full),
                    );
                }
            }
        }
        None => {
            figs.add("stale figures", plots::write_trace_plots(dir, title, &[]));
            figs.add(
                "stale figures",
                plots::write_full_trace_plots(dir, title, &no_full),
            );
        }
    }
    figs
}

/// The full car's gravity (m/s²) and tracks (front, rear, m): from
/// `plant-metrics.json`'s `geometry`, or for a run that predates it the
/// plant parameters staged in `DIR/in/config/plant.toml`.
fn full_geometry(dir: &Path, plant: &Value) -> Result<(f64, (f64, f64))> {
    let g = &plant["geometry"];
    if let (Some(g_m_s2), Some(front), Some(rear)) = (
        g["g_m_s2"].as_f64(),
        g["track_front_m"].as_f64(),
        g["track_rear_m"].as_f64(),
    ) {
        return Ok((g_m_s2, (front, rear)));
    }
    let staged = dir.join("in/config/plant.toml");
    let pc = hps_hil::model::params::PlantParams::load(&staged).with_context(|| {
        format!(
            "the full car's geometry: not in {} and not read from {}",
            dir.join("plant-metrics.json").display(),
            staged.display()
        )
    })?;
    Ok((
        pc.vehicle.g_m_s2,
        (pc.fullcar.track_front_m, pc.fullcar.track_rear_m),
    ))
}

/// The median interval between consecutive times, s (None for fewer than two).
fn median_interval_s(times_s: &[f64]) -> Option<f64> {
    let mut d: Vec<f64> = times_s.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

/// The four corners' valve commands of the full car as one: `Active` if any
/// corner is (else `Neutral`: all four neutral), with the spool of largest
/// magnitude.
fn four_as_one(v: &[hps::protocol::ValveCommand; 4]) -> (ValveMode, f64) {
    let mode = if v.iter().any(|c| c.mode == ValveMode::Active) {
        ValveMode::Active
    } else {
        ValveMode::Neutral
    };
    let spool = v
        .iter()
        .map(|c| c.spool)
        .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
    (mode, spool)
}

/// The lockstep figures of the module doc: over the intervals between
/// consecutive sensor frames, how many hold no valve command and how many
/// more than one, and the age of the newest sensor frame at each command
/// sent while the plant ran; and those ages, s, in time order.
fn lockstep(sensor_s: &[f64], commands: &[(f64, ValveMode, f64)]) -> (Value, Vec<f64>) {
    let (Some(&first), Some(&last)) = (sensor_s.first(), sensor_s.last()) else {
        return (Value::Null, Vec::new());
    };
    let cmd_s: Vec<f64> = commands
        .iter()
        .map(|c| c.0)
        .filter(|&t| t > first && t <= last)
        .collect();
    let (mut without, mut several) = (0u64, 0u64);
    let mut ages: Vec<f64> = Vec::with_capacity(cmd_s.len());
    let mut j = 0;
    // The plant's first period is not a whole one (its first step runs at
    // once, the second on its grid): it is not judged.
    for w in sensor_s.windows(2).skip(1) {
        let mut n = 0;
        while j < cmd_s.len() && cmd_s[j] <= w[1] {
            if cmd_s[j] > w[0] {
                n += 1;
                ages.push(cmd_s[j] - w[0]);
            }
            j += 1;
        }
        match n {
            0 => without += 1,
            1 => {}
            _ => several += 1,
        }
    }
    let in_order = ages.clone();
    ages.sort_by(f64::total_cmp);
    let q =
        |p: f64| (!ages.is_empty()).then(|| ages[((ages.len() - 1) as f64 * p).round() as usize]);
    let v = json!({
        "what": "valve commands per interval between consecutive sensor frames (corner 0's, or the full car's FD frame) while the plant ran, and the age of the newest sensor frame at each command (kernel timestamps)",
        "intervals": sensor_s.len().saturating_sub(2),
        "intervals_without_command": without,
        "intervals_with_several_commands": several,
        "sample_age_p50_s": q(0.5),
        "sample_age_max_s": ages.last(),
    });
    (v, in_order)
}

/// `(frames, span, rate)` of the corner-0 valve commands (or the full car's
/// FD valve frames) in a candump log.
fn valve_rate(text: &str) -> (u64, f64, f64) {
    let times: Vec<f64> = text
        .lines()
        .filter_map(|l| candump::parse_line(l).ok())
        .filter(|l| {
            l.frame.id == protocol::ID_VALVE_COMMAND_BASE
                || l.frame.id == protocol::ID_VALVE_COMMANDS
        })
        .map(|l| l.time_s)
        .collect();
    let n = times.len() as u64;
    let span = match (times.first(), times.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };
    let rate = if n > 1 && span > 0.0 {
        (n - 1) as f64 / span
    } else {
        0.0
    };
    (n, span, rate)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmds(t: &[f64]) -> Vec<(f64, ValveMode, f64)> {
        t.iter().map(|&t| (t, ValveMode::Active, 0.1)).collect()
    }

    #[test]
    fn lockstep_counts_intervals_without_or_with_several_commands() {
        // The first period is short and holds no command: not judged.
        let sensors = [-0.0004, 0.0, 0.001, 0.002, 0.003, 0.004];
        // One command 0.3 ms after each sample: in lockstep.
        let (ok, ages) = lockstep(&sensors, &cmds(&[0.0003, 0.0013, 0.0023, 0.0033, 0.0043]));
        assert_eq!(ages.len(), 4);
        assert!(ages.iter().all(|a| (a - 0.0003).abs() < 1e-9), "{ages:?}");
        assert_eq!(ok["intervals"], 4);
        assert_eq!(ok["intervals_without_command"], 0);
        assert_eq!(ok["intervals_with_several_commands"], 0);
        let max = ok["sample_age_max_s"].as_f64().unwrap();
        assert!((max - 0.0003).abs() < 1e-9, "{max}");
        // A command missing in the second interval, two in the third; the
        // command after the last sample is outside the plant's span.
        let (bad, _) = lockstep(&sensors, &cmds(&[0.0003, 0.0021, 0.0029, 0.0033, 0.0043]));
        assert_eq!(bad["intervals_without_command"], 1);
        assert_eq!(bad["intervals_with_several_commands"], 1);
        let max = bad["sample_age_max_s"].as_f64().unwrap();
        assert!((max - 0.0009).abs() < 1e-9, "{max}");
        assert!(lockstep(&[], &cmds(&[0.1])).0.is_null());
    }

    #[test]
    fn stalls_are_gaps_longer_than_the_threshold() {
        let (n, total, max) = bus_stalls(&[0.0, 0.001, 0.010, 0.011, 0.020]);
        assert_eq!(n, 2);
        assert!((total - 0.018).abs() < 1e-12 && (max - 0.009).abs() < 1e-12);
    }
}
