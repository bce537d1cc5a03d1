//! Replaying a recorded bus log (`candump -L`, classic and CAN FD) through
//! hpsd's controller core, offline and deterministically (`hps-replay`).
//!
//! # Which frames are what
//! Taken from the protocol, not from a list of ids here: the core built from
//! the configuration (the one-corner `Core` or, with `[can] corners =
//! [0, 1, 2, 3]`, the four-corner `CarCore`, as hpsd builds it) says which ids
//! it receives ([`CycleCore::rx_ids`], hpsd's receive filter), and one probe
//! tick of a second core built the same way says the ids of its valve command
//! and status frames. A frame is one of hpsd's outputs when its DBC sender
//! ([`protocol::message_spec`]) is the node that sends that valve command.
//! The inputs are the frames of the receive filter that hpsd does not send
//! (sensors, pressures, vehicle dynamics, ride request); the protocol's other
//! frames (another corner's, the other car's) are left out as hpsd's filter
//! leaves them out. A recorded valve command of our own id is taken to be
//! hpsd's (a log cannot tell another sender's apart; hpsd never receives its
//! own frames, so none is fed back).
//!
//! # How the cycle timing is reconstructed
//! hpsd's cycle (`hps::rt::daemon`) drains its socket, ticks the core and
//! sends the valve command (then the status frame, when due). The tick time
//! itself is not on the bus, but each cycle leaves exactly one valve command,
//! so **each recorded valve command marks one cycle**: every input frame
//! logged before that command (in log order, which is kernel receive order)
//! is delivered to the core with its log timestamp as receive time, then the
//! core ticks at the command's timestamp. The core's clock starts one and a
//! half periods before the first command (hpsd's clock is zero one period
//! before its first deadline, and a tick comes a fraction of a period after
//! its deadline), so the status schedule, every `status_period_s` of the
//! core's clock, falls on hpsd's cycles.
//! The status frame recorded after a command gives that cycle's overrun
//! count and worst lateness (which hpsd's shell passes the core with
//! [`CycleCore::set_cycle_stats`]); a recorded status in `Stopping` after the
//! last command says that hpsd's last cycle was its stop tick
//! ([`CycleCore::stop`]).
//!
//! (Ticks on a fixed grid of periods through the first command instead do
//! worse: the whole four-corner HIL session then has 141 frames one step or
//! two off, against 48 one step off from the command times.)
//!
//! What this cannot see, and what it costs:
//! - The tick time is the command's send time, some microseconds (the
//!   tick's own compute and the send) after hpsd read its clock; the PID's dt is the
//!   difference of two such times, so the variation of that latency from
//!   cycle to cycle (not the latency itself) is error in dt.
//! - candump's stamps have 1 µs resolution; times are taken to the whole
//!   microsecond (exact arithmetic on the 1.7e9 s epoch values).
//! - An input frame that arrived in the few microseconds between hpsd's last
//!   read and its send would be replayed one cycle early. The HIL plant keeps
//!   its frames half a period from hpsd's ticks, so that does not happen on
//!   the bench; on a car whose sensors drift in phase it can.
//! - A cycle whose command did not reach the bus (transmit queue full, the
//!   bus lost) leaves no mark: the replay runs one tick fewer, with the
//!   next dt spanning both, and the bus fault hpsd's shell saw is not known.
//! - Input frames more than a period before the first command came before
//!   hpsd's first cycle and are left out ([`ReplayStats::early_inputs`]).
//! - A log that starts after hpsd did misses the state before it (PID
//!   integrator, filters, counters): the replay is then only a
//!   start-from-Init approximation.
//!
//! # Problems in the log
//! Garbled lines, frames of another interface, ids the protocol does not
//! define, and frames that are not data frames with an 11-bit id are each a
//! [`Problem`] with its line number; the rest replays. Frames of our ids with
//! a bad CRC, counter, length or format are *not* problems here: they go to
//! the core, whose receive path rejects them as hpsd's does (and counts them
//! in [`ReplayStats::rx`]).
use hps::config::Config;
use hps::control::{CycleCore, CycleOut, RxCounters};
use hps::protocol::{
    self, candump, ControllerState, Faults, Frame, Message, ValveCommand, ValveMode,
};
use std::fmt;
use std::fmt::Write as _;

/// The spool command's wire resolution (full scale ±1 is ±32767 raw): the
/// smallest difference two decoded commands can have.
pub const SPOOL_LSB: f64 = 1.0 / 32767.0;

/// `hps-replay --compare`'s default tolerance on the spool: one wire step,
/// with room for the float rounding of decoding (1.5 steps: one step
/// passes, two fail). A replay of a log of the same core with the same tick
/// times is bit for bit (the same code on the same inputs). What a real log
/// adds is the tick times, which are not on the bus (see the module doc);
/// the core counts the time between ticks in whole control periods
/// (`Supervisor::in_whole_periods_s`), so their jitter of a few microseconds
/// does not reach the commands: the HIL logs in `tests/data/` replay with no
/// frame different (2883 one-corner commands, 1300 four-corner frames).
/// The step of room is for a log where a sensor frame meets a tick (its
/// place in the log's order against hpsd's read), and for logs of an hpsd
/// that used the measured interval: there the jitter moved a result near a
/// rounding boundary of the wire format by one step (1 of 2879 commands and
/// 37 of 1300 four-corner frames, never two).
pub const DEFAULT_TOL: f64 = 1.5 * SPOOL_LSB;

/// Why a replay could not run at all.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The configuration's core could not be built.
    #[error("cannot build the controller core of this configuration: {0}")]
    Core(String),
    /// Not one valve command of this configuration's core in the log.
    #[error(
        "the log has no valve command of this configuration's core (id 0x{id:03X}) on \
         {iface:?}{}: a log of another car or corner, of another interface, or not of hpsd",
        others_note(.other_ifaces)
    )]
    NoCommands {
        /// The valve command id the core sends.
        id: u32,
        /// The interface replayed.
        iface: String,
        /// The other interfaces the log has frames of.
        other_ifaces: Vec<String>,
        /// The log's problems (as [`Replay::problems`]).
        problems: Vec<Problem>,
    },
}

fn others_note(others: &[String]) -> String {
    if others.is_empty() {
        String::new()
    } else {
        format!(
            " (the log has frames on {}: --iface chooses)",
            others.join(", ")
        )
    }
}

/// What is wrong with one line of the log (which is then left out).
#[derive(Debug, Clone, PartialEq)]
pub enum ProblemKind {
    /// Not a `candump -L` line.
    Garbled(candump::CandumpError),
    /// A frame of another interface than the one replayed.
    WrongInterface {
        /// The line's interface.
        got: String,
        /// The interface replayed.
        expected: String,
    },
    /// An 11-bit id the protocol does not define.
    UnknownId(u32),
    /// A remote frame, an error frame or a 29-bit id (no protocol frame).
    NotProtocolFrame(String),
}

/// One problem of the log.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Line number, from 1.
    pub line: usize,
    /// What is wrong.
    pub kind: ProblemKind,
}

impl Problem {
    /// What groups like problems in a summary: the kind and the id or
    /// interface (every garbled line is its own).
    pub fn group(&self) -> String {
        match &self.kind {
            ProblemKind::Garbled(_) => format!("garbled line {}", self.line),
            ProblemKind::WrongInterface { got, .. } => format!("interface {got}"),
            ProblemKind::UnknownId(id) => format!("unknown id 0x{id:03X}"),
            ProblemKind::NotProtocolFrame(f) => format!("frame {f}"),
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: ", self.line)?;
        match &self.kind {
            ProblemKind::Garbled(e) => write!(f, "not a candump -L line, skipped: {e}"),
            ProblemKind::WrongInterface { got, expected } => write!(
                f,
                "frame on interface {got:?}, not the replayed {expected:?}: skipped"
            ),
            ProblemKind::UnknownId(id) => write!(
                f,
                "id 0x{id:03X} is not in the protocol (config/hps.dbc): skipped"
            ),
            ProblemKind::NotProtocolFrame(what) => {
                write!(f, "{what} is not a protocol frame: skipped")
            }
        }
    }
}

/// How to replay.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// The interface whose frames are replayed; `None`: the first frame's.
    pub iface: Option<String>,
}

/// One corner's command of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerCommand {
    /// Spool command, −1..=1 (as decoded from the frame).
    pub spool: f64,
    /// Valve mode.
    pub mode: ValveMode,
}

impl From<ValveCommand> for CornerCommand {
    fn from(c: ValveCommand) -> Self {
        Self {
            spool: c.spool,
            mode: c.mode,
        }
    }
}

/// The state and faults a status frame carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatusInfo {
    /// Supervisor state.
    pub state: ControllerState,
    /// Latched faults.
    pub faults: Faults,
    /// Overruns reported.
    pub overruns: u16,
    /// Worst lateness reported, s.
    pub worst_period_error_s: f64,
}

/// One replayed cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle {
    /// Log line of the recorded command that marks the cycle, from 1.
    pub line: usize,
    /// Log timestamp of that command, s (epoch as in the log).
    pub log_time_s: f64,
    /// The core's time of the tick, s.
    pub core_time_s: f64,
    /// Whether the tick was hpsd's stop tick.
    pub stop: bool,
    /// The core's output.
    pub out: CycleOut,
    /// The replay's command per served corner (the configuration's order).
    pub commands: Vec<CornerCommand>,
    /// The recorded command frame.
    pub recorded_frame: Frame,
    /// The recorded command per served corner, if it decoded.
    pub recorded: Option<Vec<CornerCommand>>,
    /// The replay's status, when it sent one.
    pub status: Option<StatusInfo>,
    /// The status hpsd recorded after this command, if any.
    pub recorded_status: Option<StatusInfo>,
}

/// Counts of the replay.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplayStats {
    /// Lines read (blank lines not counted).
    pub lines: usize,
    /// Input frames delivered to the core.
    pub inputs: usize,
    /// Protocol frames outside the core's receive filter (other corners,
    /// the other car's frames, hpsd's other outputs), left out.
    pub filtered: usize,
    /// Input frames after the last command (no cycle to deliver them to).
    pub trailing_inputs: usize,
    /// Input frames more than a period before the first command (before
    /// hpsd's first cycle), left out.
    pub early_inputs: usize,
    /// Recorded commands that did not decode (CRC or length wrong).
    pub undecodable_commands: usize,
    /// The core's receive counters at the end.
    pub rx: RxCounters,
}

/// The result of a replay.
#[derive(Debug, Clone)]
pub struct Replay {
    /// The interface replayed.
    pub iface: String,
    /// The corners served, in the order of [`Cycle::commands`].
    pub corners: Vec<usize>,
    /// The cycles, in order.
    pub cycles: Vec<Cycle>,
    /// The log's problems, in line order.
    pub problems: Vec<Problem>,
    /// Counts.
    pub stats: ReplayStats,
}

/// The core hpsd runs for `cfg` (as `hpsd`'s `main` builds it).
pub fn build_core(cfg: &Config) -> Result<Box<dyn CycleCore>, ReplayError> {
    let core: Box<dyn CycleCore> =
        hps::control::core_of(cfg).map_err(|e| ReplayError::Core(e.to_string()))?;
    Ok(core)
}

/// The commands of a valve frame, per corner (`None` if it is not one).
pub fn frame_commands(frame: &Frame) -> Option<Vec<CornerCommand>> {
    match protocol::decode(frame).ok()?.msg {
        Message::ValveCommand(_, c) => Some(vec![c.into()]),
        Message::ValveCommands(cs) => Some(cs.iter().map(|&c| c.into()).collect()),
        _ => None,
    }
}

/// The state and faults of a status frame (`None` if it is not one).
pub fn frame_status(frame: &Frame) -> Option<StatusInfo> {
    match protocol::decode(frame).ok()?.msg {
        Message::ControllerStatus(s) => Some(StatusInfo {
            state: s.state,
            faults: s.faults,
            overruns: s.overruns,
            worst_period_error_s: s.worst_period_error_s,
        }),
        Message::FullCarStatus(s) => Some(StatusInfo {
            state: s.state,
            faults: s.faults,
            overruns: s.overruns,
            worst_period_error_s: s.worst_period_error_s,
        }),
        _ => None,
    }
}

/// What one usable log line is to the replay.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    Input,
    Command,
    Status,
    Filtered,
}

#[derive(Debug, Clone, Copy)]
struct Event {
    line: usize,
    time_us: i64,
    frame: Frame,
    role: Role,
}

/// The ids of what a core sends: `(valve command, status)`.
fn output_ids(cfg: &Config) -> Result<(u32, Option<u32>), ReplayError> {
    let mut probe = build_core(cfg)?;
    // The first tick sends the status frame too (it is due from the start).
    let out = probe.tick(0.0);
    Ok((out.valve_frame.id, out.status_frame.map(|f| f.id)))
}

/// Classify and time the log's lines; problems into `problems`.
fn read_events(
    log: &str,
    cfg: &Config,
    opts: &ReplayOptions,
    problems: &mut Vec<Problem>,
) -> Result<(String, Vec<Event>, usize, u32), ReplayError> {
    let rx_ids = build_core(cfg)?.rx_ids();
    let (valve_id, status_id) = output_ids(cfg)?;
    let hpsd = protocol::identify(valve_id).map(|(k, _)| protocol::message_spec(k).sender);
    let mut iface = opts.iface.clone();
    let mut events = Vec::new();
    let mut lines = 0;
    for (i, text) in log.lines().enumerate() {
        let line = i + 1;
        if text.trim().is_empty() {
            continue;
        }
        lines += 1;
        let mut problem = |kind| problems.push(Problem { line, kind });
        let l = match candump::parse_line(text) {
            Ok(l) => l,
            Err(e) => {
                problem(ProblemKind::Garbled(e));
                continue;
            }
        };
        let expected = iface.get_or_insert_with(|| l.iface.clone());
        if l.iface != *expected {
            problem(ProblemKind::WrongInterface {
                got: l.iface.clone(),
                expected: expected.clone(),
            });
            continue;
        }
        let Some(frame) = l.frame.to_frame() else {
            let what = match l.frame.kind {
                candump::FrameKind::Remote { .. } => "a remote frame",
                candump::FrameKind::Error => "an error frame",
                candump::FrameKind::Data => "a 29-bit id",
            };
            let text_frame = text.split_whitespace().nth(2).unwrap_or_default();
            problem(ProblemKind::NotProtocolFrame(format!(
                "{text_frame} ({what})"
            )));
            continue;
        };
        let Some((kind, _)) = protocol::identify(frame.id) else {
            problem(ProblemKind::UnknownId(frame.id));
            continue;
        };
        let ours = Some(protocol::message_spec(kind).sender) == hpsd;
        let role = if frame.id == valve_id {
            Role::Command
        } else if Some(frame.id) == status_id {
            Role::Status
        } else if !ours && rx_ids.contains(&frame.id) {
            Role::Input
        } else {
            Role::Filtered
        };
        events.push(Event {
            line,
            time_us: (l.time_s * 1e6).round() as i64,
            frame,
            role,
        });
    }
    Ok((iface.unwrap_or_default(), events, lines, valve_id))
}

/// Replay `log` (the text of a `candump -L` file) through the core of `cfg`.
pub fn replay(cfg: &Config, log: &str, opts: &ReplayOptions) -> Result<Replay, ReplayError> {
    let mut problems = Vec::new();
    let (iface, events, lines, valve_id) = read_events(log, cfg, opts, &mut problems)?;
    let commands: Vec<usize> = (0..events.len())
        .filter(|&i| events[i].role == Role::Command)
        .collect();
    let (Some(&first), Some(&last)) = (commands.first(), commands.last()) else {
        let mut other_ifaces: Vec<String> = problems
            .iter()
            .filter_map(|p| match &p.kind {
                ProblemKind::WrongInterface { got, .. } => Some(got.clone()),
                _ => None,
            })
            .collect();
        other_ifaces.sort();
        other_ifaces.dedup();
        return Err(ReplayError::NoCommands {
            id: valve_id,
            iface,
            other_ifaces,
            problems,
        });
    };
    // hpsd's clock is zero one period before its first deadline, and each
    // tick comes a little after its deadline (wake-up lateness, the socket
    // drain: well under a period). Half a period is the middle of that, so
    // the status schedule (every `status_period_s` of the core's clock from
    // zero) falls on hpsd's cycles.
    let period_us = (1e6 / cfg.rate_hz).round() as i64;
    let first_us = events[first].time_us;
    let origin_us = first_us - period_us - period_us / 2;
    let core_s = |t_us: i64| (t_us - origin_us) as f64 * 1e-6;
    // The status hpsd sent after each command (before the next one).
    let mut recorded_status = vec![None; events.len()];
    let mut current = None;
    for (i, e) in events.iter().enumerate() {
        match e.role {
            Role::Command => current = Some(i),
            Role::Status => {
                if let (Some(c), Some(s)) = (current, frame_status(&e.frame)) {
                    recorded_status[c].get_or_insert(s);
                }
            }
            Role::Input | Role::Filtered => {}
        }
    }
    let stopped = recorded_status[last].is_some_and(|s| s.state == ControllerState::Stopping);
    let corners = if cfg.four_corners {
        vec![0, 1, 2, 3]
    } else {
        vec![cfg.core.corner.index()]
    };
    let mut core = build_core(cfg)?;
    let mut stats = ReplayStats {
        lines,
        ..ReplayStats::default()
    };
    let mut cycles = Vec::with_capacity(commands.len());
    let (mut overruns, mut worst_s) = (0u32, 0.0f64);
    for (i, e) in events.iter().enumerate() {
        match e.role {
            Role::Input if i > last => stats.trailing_inputs += 1,
            // Older than hpsd's first period: its socket (drained each
            // cycle) did not exist yet, or the frame was drained by a cycle
            // the log does not hold.
            Role::Input if e.time_us < first_us - period_us => stats.early_inputs += 1,
            Role::Input => {
                stats.inputs += 1;
                core.on_frame(core_s(e.time_us), &e.frame);
            }
            Role::Filtered => stats.filtered += 1,
            Role::Status => {}
            Role::Command => {
                let now_s = core_s(e.time_us);
                let rec_status = recorded_status[i];
                if let Some(s) = rec_status {
                    overruns = u32::from(s.overruns);
                    worst_s = s.worst_period_error_s;
                }
                core.set_cycle_stats(overruns, worst_s);
                let stop = stopped && i == last;
                let out = if stop {
                    core.stop(now_s)
                } else {
                    core.tick(now_s)
                };
                // hpsd logs fault events; the replay has no use for them.
                while core.pop_fault_event().is_some() {}
                let recorded = frame_commands(&e.frame);
                if recorded.is_none() {
                    stats.undecodable_commands += 1;
                }
                cycles.push(Cycle {
                    line: e.line,
                    log_time_s: e.time_us as f64 * 1e-6,
                    core_time_s: now_s,
                    stop,
                    commands: frame_commands(&out.valve_frame).unwrap_or_default(),
                    status: out.status_frame.as_ref().and_then(frame_status),
                    out,
                    recorded,
                    recorded_frame: e.frame,
                    recorded_status: rec_status,
                });
            }
        }
    }
    stats.rx = *core.counters();
    Ok(Replay {
        iface,
        corners,
        cycles,
        problems,
        stats,
    })
}

/// The largest difference of one signal, and where.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalDiff {
    /// Largest absolute difference.
    pub max_abs: f64,
    /// Index of the cycle where it is (first of equals).
    pub cycle: usize,
    /// Its log line.
    pub line: usize,
    /// Its log time, s.
    pub log_time_s: f64,
    /// Replayed value there.
    pub replayed: f64,
    /// Recorded value there.
    pub recorded: f64,
}

/// The first cycle where a discrete field differs, and how often.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mismatch {
    /// Cycles that differ.
    pub count: usize,
    /// Log line of the first.
    pub first_line: usize,
    /// Its log time, s.
    pub first_log_time_s: f64,
}

/// Replay against recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Cycles compared (those whose recorded command decoded).
    pub cycles: usize,
    /// Per served corner: the spool's largest difference.
    pub spool: Vec<(usize, SignalDiff)>,
    /// Per served corner: cycles whose valve mode differs.
    pub mode: Vec<(usize, Option<Mismatch>)>,
    /// Status frames: sent by one side only (not within a cycle of the
    /// other's), or with another state or other faults.
    pub status: Option<Mismatch>,
    /// Status frames paired one cycle apart (see [`compare`]).
    pub status_shifted: usize,
    /// Cycles whose command frame differs in any byte (counter, CRC too).
    pub frames_differ: usize,
}

impl Comparison {
    /// The largest spool difference over the corners.
    pub fn max_spool_diff(&self) -> f64 {
        self.spool
            .iter()
            .map(|(_, d)| d.max_abs)
            .fold(0.0, f64::max)
    }

    /// Whether the replay reproduces the recording: every spool within
    /// `tol`, every mode and status the same.
    pub fn passes(&self, tol: f64) -> bool {
        self.max_spool_diff() <= tol
            && self.mode.iter().all(|(_, m)| m.is_none())
            && self.status.is_none()
    }
}

fn note(m: &mut Option<Mismatch>, c: &Cycle) {
    match m {
        Some(m) => m.count += 1,
        None => {
            *m = Some(Mismatch {
                count: 1,
                first_line: c.line,
                first_log_time_s: c.log_time_s,
            })
        }
    }
}

/// Compare the replayed commands with the recorded ones.
pub fn compare(r: &Replay) -> Comparison {
    let n = r.corners.len();
    let mut spool: Vec<Option<SignalDiff>> = vec![None; n];
    let mut mode: Vec<Option<Mismatch>> = vec![None; n];
    let mut status = None;
    let mut compared = 0;
    let mut frames_differ = 0;
    for (k, c) in r.cycles.iter().enumerate() {
        let Some(rec) = &c.recorded else { continue };
        compared += 1;
        for j in 0..n {
            let (Some(a), Some(b)) = (c.commands.get(j), rec.get(j)) else {
                continue;
            };
            let d = (a.spool - b.spool).abs();
            if spool[j].is_none_or(|s| d > s.max_abs) {
                spool[j] = Some(SignalDiff {
                    max_abs: d,
                    cycle: k,
                    line: c.line,
                    log_time_s: c.log_time_s,
                    replayed: a.spool,
                    recorded: b.spool,
                });
            }
            if a.mode != b.mode {
                note(&mut mode[j], c);
            }
        }
        if c.out.valve_frame != c.recorded_frame {
            frames_differ += 1;
        }
    }
    // Status frames, paired within one cycle: hpsd sends one when its clock
    // has passed the next multiple of the status period, and the period is
    // a whole number of cycles, so that tick is within the send-time jitter
    // of the threshold; which of two cycles gets it is not in the log.
    let sent: Vec<(usize, StatusInfo)> = r
        .cycles
        .iter()
        .enumerate()
        .filter_map(|(k, c)| c.status.map(|s| (k, s)))
        .collect();
    let rec: Vec<(usize, StatusInfo)> = r
        .cycles
        .iter()
        .enumerate()
        .filter_map(|(k, c)| c.recorded_status.map(|s| (k, s)))
        .collect();
    let (mut i, mut j, mut status_shifted) = (0, 0, 0);
    while i < sent.len() || j < rec.len() {
        match (sent.get(i), rec.get(j)) {
            (Some(&(ka, a)), Some(&(kb, b))) if ka.abs_diff(kb) <= 1 => {
                if a.state != b.state || a.faults != b.faults {
                    note(&mut status, &r.cycles[ka.min(kb)]);
                }
                if ka != kb {
                    status_shifted += 1;
                }
                i += 1;
                j += 1;
            }
            (Some(&(ka, _)), Some(&(kb, _))) => {
                // Sent by one side only: the earlier one.
                note(&mut status, &r.cycles[ka.min(kb)]);
                if ka < kb {
                    i += 1;
                } else {
                    j += 1;
                }
            }
            (Some(&(k, _)), None) => {
                note(&mut status, &r.cycles[k]);
                i += 1;
            }
            (None, Some(&(k, _))) => {
                note(&mut status, &r.cycles[k]);
                j += 1;
            }
            (None, None) => break,
        }
    }
    Comparison {
        cycles: compared,
        status_shifted,
        spool: r
            .corners
            .iter()
            .zip(spool)
            .filter_map(|(&c, d)| d.map(|d| (c, d)))
            .collect(),
        mode: r.corners.iter().copied().zip(mode).collect(),
        status,
        frames_differ,
    }
}

/// `replay.csv`: one row per cycle.
pub fn csv(r: &Replay) -> String {
    let mut s = String::from("log_time_s,core_time_s,line,state,faults");
    for c in &r.corners {
        let _ = write!(s, ",spool{c},mode{c},recorded_spool{c},recorded_mode{c}");
    }
    s.push_str(",status_sent\n");
    for c in &r.cycles {
        let _ = write!(
            s,
            "{:.6},{:.6},{},{:?},{}",
            c.log_time_s, c.core_time_s, c.line, c.out.state, c.out.faults.0
        );
        for j in 0..r.corners.len() {
            let a = c.commands.get(j);
            let b = c.recorded.as_ref().and_then(|v| v.get(j));
            let spool = |x: Option<&CornerCommand>| x.map(|x| format!("{:e}", x.spool));
            let mode = |x: Option<&CornerCommand>| x.map(|x| format!("{:?}", x.mode));
            let _ = write!(
                s,
                ",{},{},{},{}",
                spool(a).unwrap_or_default(),
                mode(a).unwrap_or_default(),
                spool(b).unwrap_or_default(),
                mode(b).unwrap_or_default()
            );
        }
        let _ = writeln!(s, ",{}", u8::from(c.out.status_frame.is_some()));
    }
    s
}

/// `replay.log`: the frames the replay would have sent, as `candump -L`,
/// at the recorded commands' times, on `iface`.
pub fn candump_log(r: &Replay, iface: &str) -> String {
    let mut s = String::new();
    for c in &r.cycles {
        for f in std::iter::once(&c.out.valve_frame).chain(c.out.status_frame.as_ref()) {
            s.push_str(&candump::format_line(c.log_time_s, iface, f));
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use hps::protocol::{AliveCounter, Corner, CornerSensors, StrutPressures};
    use std::path::Path;

    fn config(name: &str) -> Config {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config")
            .join(name);
        Config::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    const T0_US: i64 = 1_700_000_000_000_000;

    /// A one-corner log as hpsd would record it: a sensor and a pressure
    /// frame half a period before each command, the core (built from `cfg`)
    /// ticking at the command's time on the clock the replay reconstructs.
    fn synthetic_log(cfg: &Config, cycles: usize) -> String {
        let mut core = build_core(cfg).unwrap();
        let corner = cfg.core.corner;
        let (mut stx, mut ptx) = (AliveCounter::default(), AliveCounter::default());
        let first_cmd_us = T0_US + 700;
        let origin_us = first_cmd_us - 1500;
        let core_s = |t_us: i64| (t_us - origin_us) as f64 * 1e-6;
        let mut log = String::new();
        let mut line = |t_us: i64, f: &Frame| {
            log.push_str(&candump::format_line(t_us as f64 * 1e-6, "vcan0", f));
            log.push('\n');
        };
        for k in 0..cycles {
            // Jitter of the send time, as on the bench: a few microseconds.
            let cmd_us = first_cmd_us + 1000 * k as i64 + [0, 3, -2, 1][k % 4];
            if k >= 5 {
                let rx_us = cmd_us - 480;
                let stroke_m = 0.02 * (k as f64 * 0.01).sin();
                let s = protocol::encode(
                    &Message::CornerSensors(
                        corner,
                        CornerSensors {
                            body_accel_m_s2: 0.3 * (k as f64 * 0.07).cos(),
                            wheel_accel_m_s2: 0.0,
                            stroke_m,
                            body_accel_valid: true,
                            wheel_accel_valid: true,
                            stroke_valid: true,
                        },
                    ),
                    stx.next(),
                );
                let p = protocol::encode(
                    &Message::StrutPressures(
                        corner,
                        StrutPressures {
                            p_b_pa: 68e5,
                            p_a_pa: 15e5,
                            p_b_valid: true,
                            p_a_valid: true,
                        },
                    ),
                    ptx.next(),
                );
                for f in [s, p] {
                    core.on_frame(core_s(rx_us), &f);
                    line(rx_us, &f);
                }
            }
            let out = core.tick(core_s(cmd_us));
            line(cmd_us, &out.valve_frame);
            if let Some(f) = out.status_frame {
                line(cmd_us + 9, &f);
            }
        }
        log
    }

    #[test]
    fn a_log_of_the_same_core_replays_bit_for_bit() {
        let cfg = config("hpsd.toml");
        let log = synthetic_log(&cfg, 600);
        let r = replay(&cfg, &log, &ReplayOptions::default()).unwrap();
        assert_eq!(r.cycles.len(), 600);
        assert!(r.problems.is_empty(), "{:?}", r.problems);
        assert_eq!(r.stats.inputs, 2 * 595);
        assert_eq!(r.stats.rx.ok, 2 * 595);
        let active = r
            .cycles
            .iter()
            .filter(|c| c.out.state == ControllerState::Active)
            .count();
        assert!(active > 400, "the core went active: {active} cycles");
        let c = compare(&r);
        assert_eq!(c.frames_differ, 0);
        assert_eq!(c.max_spool_diff(), 0.0);
        assert_eq!((c.status, c.status_shifted), (None, 0));
        assert!(c.passes(0.0));
        // The first tick is 1.5 periods into the core's clock.
        assert_eq!(r.cycles[0].core_time_s, 1.5e-3);
        // replay.log is the recorded commands and statuses, line for line.
        let ours: String = log
            .lines()
            .filter(|l| l.contains(" 0A0#") || l.contains(" 300#"))
            .map(|l| format!("{}\n", &l[l.find(' ').unwrap()..]))
            .collect();
        let replayed: String = candump_log(&r, "vcan0")
            .lines()
            .map(|l| format!("{}\n", &l[l.find(' ').unwrap()..]))
            .collect();
        assert_eq!(replayed, ours);
        let csv = csv(&r);
        assert_eq!(csv.lines().count(), 601);
        assert!(csv.starts_with("log_time_s,core_time_s,line,state,faults,spool0,mode0,"));
    }

    #[test]
    fn an_input_is_delivered_to_the_cycle_of_the_next_command_in_the_log() {
        let cfg = config("hpsd.toml");
        let log = synthetic_log(&cfg, 300);
        // Move one sensor frame from before its command to after it: the
        // replay delivers it a cycle late, and that cycle's command differs.
        let mut lines: Vec<&str> = log.lines().collect();
        let k = lines
            .iter()
            .enumerate()
            .filter(|(_, l)| l.contains(" 100#"))
            .nth(250)
            .map(|(i, _)| i)
            .unwrap();
        let cmd = (k..).find(|&i| lines[i].contains(" 0A0#")).unwrap();
        let moved = lines.remove(k);
        lines.insert(cmd, moved);
        let r = replay(&cfg, &(lines.join("\n") + "\n"), &ReplayOptions::default()).unwrap();
        let c = compare(&r);
        assert!(c.frames_differ >= 1, "{c:?}");
        assert!(c.max_spool_diff() > 0.0);
    }

    #[test]
    fn bad_lines_are_reported_with_their_number_and_the_rest_replays() {
        let cfg = config("hpsd.toml");
        let log = synthetic_log(&cfg, 400);
        let clean = replay(&cfg, &log, &ReplayOptions::default()).unwrap();
        let mut lines: Vec<String> = log.lines().map(String::from).collect();
        let bad = [
            (10, "this is not candump".to_string()),
            (20, "(1700000000.020000) vcan0 7E5#0011".to_string()),
            (
                30,
                "(1700000000.030000) can1 100#0011223344556677".to_string(),
            ),
            (40, "(1700000000.040000) vcan0 18DAF110#00".to_string()),
            (50, "(1700000000.050000) vcan0 100#R8".to_string()),
            (60, "(1700000000.060000) vcan0 100#0011223".to_string()),
        ];
        for (at, text) in &bad {
            lines.insert(at - 1, text.clone());
        }
        let r = replay(&cfg, &lines.join("\n"), &ReplayOptions::default()).unwrap();
        let got: Vec<usize> = r.problems.iter().map(|p| p.line).collect();
        assert_eq!(got, [10, 20, 30, 40, 50, 60]);
        assert!(matches!(r.problems[0].kind, ProblemKind::Garbled(_)));
        assert_eq!(r.problems[1].kind, ProblemKind::UnknownId(0x7E5));
        assert!(matches!(
            &r.problems[2].kind,
            ProblemKind::WrongInterface { got, expected } if got == "can1" && expected == "vcan0"
        ));
        assert!(matches!(
            r.problems[3].kind,
            ProblemKind::NotProtocolFrame(_)
        ));
        assert!(matches!(
            r.problems[4].kind,
            ProblemKind::NotProtocolFrame(_)
        ));
        assert!(matches!(r.problems[5].kind, ProblemKind::Garbled(_)));
        assert!(r.problems[2].to_string().starts_with("line 30: "));
        // Everything else replays as before.
        let a: Vec<_> = clean.cycles.iter().map(|c| c.out.valve_frame).collect();
        let b: Vec<_> = r.cycles.iter().map(|c| c.out.valve_frame).collect();
        assert_eq!(a, b);
        assert!(compare(&r).passes(0.0));
    }

    #[test]
    fn a_wrong_interface_name_is_one_problem_per_line_and_nothing_replays() {
        let cfg = config("hpsd.toml");
        let log = synthetic_log(&cfg, 50);
        let opts = ReplayOptions {
            iface: Some("can0".into()),
        };
        match replay(&cfg, &log, &opts) {
            Err(e @ ReplayError::NoCommands { id: 0x0A0, .. }) => {
                assert_eq!(
                    e.to_string(),
                    "the log has no valve command of this configuration's core (id 0x0A0) on \
                     \"can0\" (the log has frames on vcan0: --iface chooses): a log of another \
                     car or corner, of another interface, or not of hpsd"
                );
            }
            other => panic!("{other:?}"),
        }
        let opts = ReplayOptions {
            iface: Some("vcan0".into()),
        };
        assert!(replay(&cfg, &log, &opts).unwrap().problems.is_empty());
    }

    #[test]
    fn frames_failing_e2e_go_to_the_core_and_are_rejected_there() {
        let cfg = config("hpsd.toml");
        let log = synthetic_log(&cfg, 300);
        // Flip the CRC byte of one sensor frame and repeat another's counter.
        let mut lines: Vec<String> = log.lines().map(String::from).collect();
        let sensors: Vec<usize> = (0..lines.len())
            .filter(|&i| lines[i].contains(" 100#"))
            .collect();
        let l = &mut lines[sensors[200]];
        let last = l.pop().unwrap();
        l.push(if last == '0' { '1' } else { '0' });
        let repeat = lines[sensors[100]].clone();
        lines.insert(sensors[100] + 1, repeat);
        let r = replay(&cfg, &lines.join("\n"), &ReplayOptions::default()).unwrap();
        assert!(
            r.problems.is_empty(),
            "not the tool's to judge: {:?}",
            r.problems
        );
        assert_eq!(r.stats.rx.crc_errors, 1);
        assert_eq!(r.stats.rx.counter_repeats, 1);
    }

    #[test]
    fn another_cars_log_has_no_commands_of_this_core() {
        let log = synthetic_log(&config("hpsd.toml"), 20);
        let car = config("hpsd-fullcar.toml");
        match replay(&car, &log, &ReplayOptions::default()) {
            Err(e @ ReplayError::NoCommands { id: 0x0B0, .. }) => {
                assert!(e.to_string().contains("0x0B0"), "{e}")
            }
            other => panic!("{other:?}"),
        }
        // The one-corner frames are known to the protocol: filtered, not
        // problems (hpsd's receive filter drops them the same way).
        let mut log = log;
        log.push_str(&candump::format_line(
            1_700_000_000.5,
            "vcan0",
            &protocol::encode(
                &Message::ValveCommands(
                    [ValveCommand {
                        spool: 0.0,
                        mode: ValveMode::Neutral,
                    }; 4],
                ),
                0,
            ),
        ));
        log.push('\n');
        let r = replay(&car, &log, &ReplayOptions::default()).unwrap();
        assert!(r.problems.is_empty());
        assert_eq!(r.cycles.len(), 1);
        assert!(r.stats.filtered > 20);
        assert_eq!(r.corners, [0, 1, 2, 3]);
        let _ = Corner::ALL;
    }

    #[test]
    fn inputs_before_the_first_cycle_are_left_out() {
        let cfg = config("hpsd.toml");
        let log = synthetic_log(&cfg, 100);
        let f = protocol::encode(
            &Message::StrutPressures(
                cfg.core.corner,
                StrutPressures {
                    p_b_pa: 1e5,
                    p_a_pa: 1e5,
                    p_b_valid: true,
                    p_a_valid: true,
                },
            ),
            // The counter before the log's first (0): a step of one.
            14,
        );
        // 1.001 periods and 0.999 periods before the first command.
        let early = candump::format_line((T0_US + 700 - 1001) as f64 * 1e-6, "vcan0", &f);
        let late = candump::format_line((T0_US + 700 - 999) as f64 * 1e-6, "vcan0", &f);
        let r = replay(&cfg, &format!("{early}\n{log}"), &ReplayOptions::default()).unwrap();
        assert_eq!((r.stats.early_inputs, r.stats.rx.ok), (1, 2 * 95));
        let r = replay(&cfg, &format!("{late}\n{log}"), &ReplayOptions::default()).unwrap();
        assert_eq!((r.stats.early_inputs, r.stats.rx.ok), (0, 2 * 95 + 1));
    }

    #[test]
    fn a_changed_gain_fails_the_comparison() {
        let cfg = config("hpsd.toml");
        let log = synthetic_log(&cfg, 600);
        let mut changed = cfg.clone();
        changed.core.pid.kp *= 1.05;
        let c = compare(&replay(&changed, &log, &ReplayOptions::default()).unwrap());
        assert!(!c.passes(DEFAULT_TOL), "{c:?}");
        assert!(c.max_spool_diff() > 10.0 * SPOOL_LSB, "{c:?}");
    }
}
