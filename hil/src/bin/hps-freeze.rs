//! `hps-freeze`: stop one thread of a running process, for the watchdog test.
//!
//! `hps-freeze --pid PID --thread hpsd-cycle --seconds 10` finds the thread of
//! PID whose name (`/proc/PID/task/TID/comm`) is the one given, attaches to it
//! alone with `PTRACE_SEIZE` and stops it with `PTRACE_INTERRUPT`. The other
//! threads keep running: for hpsd that is the real-time cycle stalled while
//! its notifier still runs, the case the watchdog exists for (a stalled cycle
//! must stop the `WATCHDOG=1` pings). A `SIGSTOP` could not do this: it stops
//! every thread of the process.
//!
//! The thread stays stopped until `--seconds` pass or it ends (systemd killing
//! the service). Its exit is reaped at once, because a traced thread that has
//! exited holds up the exit of its whole process until its tracer waits for
//! it. Then the thread is released (`PTRACE_DETACH`) if it still lives.
//!
//! Prints one JSON line with the thread id and the `CLOCK_MONOTONIC` times
//! (µs, the clock of systemd's `*TimestampMonotonic` properties) of the stop
//! and of its end. Needs `CAP_SYS_PTRACE` over the target (root).
use anyhow::{bail, Context, Result};
use clap::Parser;
use std::path::Path;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    about = "Stop one thread of a process (ptrace) for a while: the watchdog test's stalled cycle"
)]
struct Args {
    /// Process id.
    #[arg(long)]
    pid: i32,
    /// Thread name, as in /proc/PID/task/TID/comm.
    #[arg(long)]
    thread: String,
    /// Longest time to hold the thread stopped, s.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
}

/// CLOCK_MONOTONIC in µs.
fn monotonic_us() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec we pass and nothing else.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000 + ts.tv_nsec as u64 / 1_000
}

/// The id of the thread of `pid` named `name`.
fn find_thread(pid: i32, name: &str) -> Result<i32> {
    let dir = format!("/proc/{pid}/task");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).with_context(|| format!("no process {pid} ({dir})"))? {
        let path = entry?.path();
        let comm = std::fs::read_to_string(path.join("comm")).unwrap_or_default();
        let comm = comm.trim_end();
        let tid: i32 = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.parse().ok())
            .context("task directory name")?;
        if comm == name {
            return Ok(tid);
        }
        names.push(format!("{tid} {comm}"));
    }
    bail!(
        "process {pid} has no thread named {name:?}; its threads: {}",
        names.join(", ")
    )
}

fn ptrace(req: libc::c_uint, tid: i32) -> std::io::Result<()> {
    // SAFETY: PTRACE_SEIZE/INTERRUPT/DETACH with null addr and data touch no memory of ours.
    let rc = unsafe {
        libc::ptrace(
            req,
            tid,
            std::ptr::null_mut::<libc::c_void>(),
            std::ptr::null_mut::<libc::c_void>(),
        )
    };
    if rc == -1 {
        Err(std::io::Error::last_os_error())
    } else {
        Ok(())
    }
}

/// What `waitpid(tid, __WALL | WNOHANG)` saw.
enum Wait {
    Nothing,
    Stopped,
    Ended,
}

fn wait_nohang(tid: i32) -> std::io::Result<Wait> {
    let mut status = 0;
    // SAFETY: waitpid writes only the status integer.
    let rc = unsafe { libc::waitpid(tid, &mut status, libc::__WALL | libc::WNOHANG) };
    match rc {
        -1 => Err(std::io::Error::last_os_error()),
        0 => Ok(Wait::Nothing),
        _ if libc::WIFEXITED(status) || libc::WIFSIGNALED(status) => Ok(Wait::Ended),
        _ => Ok(Wait::Stopped),
    }
}

fn main() -> Result<()> {
    let args = Args::parse();
    if !(args.seconds > 0.0 && args.seconds <= 3600.0) {
        bail!("--seconds {} must be in (0, 3600]", args.seconds);
    }
    let tid = find_thread(args.pid, &args.thread)?;
    ptrace(libc::PTRACE_SEIZE, tid).with_context(|| {
        format!("PTRACE_SEIZE of thread {tid} (needs CAP_SYS_PTRACE, kernel.yama.ptrace_scope)")
    })?;
    ptrace(libc::PTRACE_INTERRUPT, tid).context("PTRACE_INTERRUPT")?;
    // The interrupt stop is reported through waitpid.
    let t_wait = Instant::now();
    let stopped_us = loop {
        match wait_nohang(tid).context("waitpid")? {
            Wait::Stopped => break monotonic_us(),
            Wait::Ended => bail!("thread {tid} ended before it stopped"),
            Wait::Nothing if t_wait.elapsed() > Duration::from_secs(2) => {
                bail!("thread {tid} did not stop within 2 s of PTRACE_INTERRUPT")
            }
            Wait::Nothing => std::thread::sleep(Duration::from_micros(200)),
        }
    };
    let hold = Duration::from_secs_f64(args.seconds);
    let start = Instant::now();
    let mut ended = false;
    while start.elapsed() < hold {
        match wait_nohang(tid) {
            Ok(Wait::Ended) => {
                ended = true;
                break;
            }
            // A signal for the thread (systemd's SIGABRT, say) stops it
            // again under ptrace; keep it stopped until its SIGKILL comes.
            Ok(Wait::Stopped) | Ok(Wait::Nothing) => {}
            Err(e) if e.raw_os_error() == Some(libc::ECHILD) => {
                ended = true;
                break;
            }
            Err(e) => return Err(e).context("waitpid"),
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let end_us = monotonic_us();
    if !ended {
        // Still alive: let it run again.
        if let Err(e) = ptrace(libc::PTRACE_DETACH, tid) {
            if e.raw_os_error() != Some(libc::ESRCH) {
                return Err(e).context("PTRACE_DETACH");
            }
            ended = !Path::new(&format!("/proc/{}/task/{tid}", args.pid)).exists();
        }
    }
    println!(
        "{{\"pid\":{},\"tid\":{tid},\"thread\":{:?},\"stopped_monotonic_us\":{stopped_us},\"end_monotonic_us\":{end_us},\"ended\":{ended}}}",
        args.pid, args.thread
    );
    Ok(())
}
