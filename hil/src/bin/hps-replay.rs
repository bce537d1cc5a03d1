//! `hps-replay`: feed a recorded bus log (`candump -L`, classic and CAN FD)
//! through hpsd's controller core in the log's timing, offline, and write the
//! commands it would have sent; with `--compare`, match them against the
//! valve commands recorded in the same log.
//!
//! Writes `OUT/replay.csv` (one row per cycle: times, state, faults, per
//! corner the replayed and the recorded spool and mode) and `OUT/replay.log`
//! (`candump -L` of the replayed valve and status frames), prints one line
//! per problem of the log (grouped: a repeated one once, with its count) and
//! a summary. `--compare` prints the largest spool difference per corner and
//! where it is, the mode and status mismatches, and exits 1 beyond `--tol`
//! (2 when the replay cannot run: no config, no log, no command of the
//! config's core in it). How the cycles are reconstructed: `hps_hil::replay`.
use anyhow::{Context, Result};
use clap::Parser;
use hps::config::Config;
use hps_hil::replay::{self, Problem, ReplayError, ReplayOptions, DEFAULT_TOL};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Problem lines printed in full; the rest only counted.
const MAX_PROBLEM_LINES: usize = 50;

#[derive(Parser, Debug)]
#[command(about = "Replay a recorded candump -L log through hpsd's controller core")]
struct Args {
    /// The log (candump -L).
    log: PathBuf,
    /// hpsd's configuration (one corner classic, or the full car on CAN FD).
    #[arg(long, default_value = "config/hpsd.toml")]
    config: PathBuf,
    /// Output directory (replay.csv, replay.log).
    #[arg(long, default_value = "out/replay")]
    out: PathBuf,
    /// Replay the frames of this interface; others are problems. Default:
    /// the first frame's.
    #[arg(long)]
    iface: Option<String>,
    /// Interface name in replay.log (default: the replayed one).
    #[arg(long)]
    out_iface: Option<String>,
    /// Compare with the valve commands recorded in the log; exit 1 when a
    /// spool differs by more than --tol, or a mode or a status differs.
    #[arg(long)]
    compare: bool,
    /// Largest accepted spool difference (normalised, −1..=1). Default: one
    /// step of the wire's resolution (1/32767) with room for the rounding of
    /// decoding, 1.5/32767: room for a sensor frame that meets a tick in
    /// the log's order, and for logs of an hpsd that took the measured time
    /// between ticks (`hps_hil::replay::DEFAULT_TOL`).
    #[arg(long, default_value_t = DEFAULT_TOL)]
    tol: f64,
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("hps-replay: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(args: Args) -> Result<bool> {
    let cfg = Config::load(&args.config)?;
    let log = std::fs::read_to_string(&args.log)
        .with_context(|| format!("cannot read {}", args.log.display()))?;
    let opts = ReplayOptions {
        iface: args.iface.clone(),
    };
    let r = match replay::replay(&cfg, &log, &opts) {
        Ok(r) => r,
        Err(e) => {
            if let ReplayError::NoCommands { problems, .. } = &e {
                print_problems(&args.log, problems);
            }
            return Err(e.into());
        }
    };
    print_problems(&args.log, &r.problems);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let csv = args.out.join("replay.csv");
    std::fs::write(&csv, replay::csv(&r)).with_context(|| format!("writing {}", csv.display()))?;
    let out_iface = args.out_iface.as_deref().unwrap_or(&r.iface);
    let dump = args.out.join("replay.log");
    std::fs::write(&dump, replay::candump_log(&r, out_iface))
        .with_context(|| format!("writing {}", dump.display()))?;
    let s = &r.stats;
    let rx = &s.rx;
    println!(
        "hps-replay: {} lines on {}: {} cycles, {} input frames ({} before the first cycle, {} after the last left out), {} filtered, {} problems; \
         core rx ok {} crc {} counter {}+{} length {} invalid {} implausible {}; wrote {} and {}",
        s.lines,
        r.iface,
        r.cycles.len(),
        s.inputs,
        s.early_inputs,
        s.trailing_inputs,
        s.filtered,
        r.problems.len(),
        rx.ok,
        rx.crc_errors,
        rx.counter_repeats,
        rx.counter_jumps,
        rx.length_errors,
        rx.invalid_signals,
        rx.implausible,
        csv.display(),
        dump.display()
    );
    if !args.compare {
        return Ok(true);
    }
    let c = replay::compare(&r);
    if s.undecodable_commands > 0 {
        println!(
            "compare: {} recorded commands do not decode (CRC or length): not compared",
            s.undecodable_commands
        );
    }
    for (corner, d) in &c.spool {
        println!(
            "compare: corner {corner} spool: max |diff| {:.3e} at line {} (t {:.6} s): replayed {:.6}, recorded {:.6}",
            d.max_abs, d.line, d.log_time_s, d.replayed, d.recorded
        );
    }
    for (corner, m) in &c.mode {
        if let Some(m) = m {
            println!(
                "compare: corner {corner} mode differs in {} cycles, first at line {} (t {:.6} s)",
                m.count, m.first_line, m.first_log_time_s
            );
        }
    }
    if let Some(m) = &c.status {
        println!(
            "compare: status (sent, state or faults) differs in {} cycles, first at line {} (t {:.6} s)",
            m.count, m.first_line, m.first_log_time_s
        );
    }
    if c.status_shifted > 0 {
        println!(
            "compare: {} status frames sent one cycle apart (the status period is a whole number of cycles; which one is not in the log)",
            c.status_shifted
        );
    }
    let pass = c.passes(args.tol);
    println!(
        "compare: {} cycles, max spool |diff| {:.3e} (tol {:.3e}), {} command frames differ in some byte: {}",
        c.cycles,
        c.max_spool_diff(),
        args.tol,
        c.frames_differ,
        if pass { "PASS" } else { "FAIL" }
    );
    Ok(pass)
}

/// Each group of problems: its first occurrence in full (up to
/// [`MAX_PROBLEM_LINES`] groups), then the count of a repeated one.
fn print_problems(log: &Path, problems: &[Problem]) {
    let mut groups: BTreeMap<String, usize> = BTreeMap::new();
    let mut printed = 0;
    for p in problems {
        let n = groups.entry(p.group()).or_insert(0);
        *n += 1;
        if *n == 1 {
            printed += 1;
            if printed <= MAX_PROBLEM_LINES {
                eprintln!("hps-replay: {}: {p}", log.display());
            }
        }
    }
    for (g, n) in &groups {
        if *n > 1 {
            eprintln!("hps-replay: {g}: {n} lines in all");
        }
    }
    if printed > MAX_PROBLEM_LINES {
        eprintln!(
            "hps-replay: {} more problems not shown",
            printed - MAX_PROBLEM_LINES
        );
    }
}
