//! systemd service notification (`sd_notify`) and the liveness watchdog.
//!
//! Under `Type=notify` systemd passes `$NOTIFY_SOCKET`, a Unix datagram socket
//! (a filesystem path, or an abstract name written with a leading `@`), and,
//! with `WatchdogSec=`, `$WATCHDOG_USEC`. [`Notifier`] sends the protocol's
//! newline-separated `KEY=VALUE` datagrams to it; without `$NOTIFY_SOCKET`
//! (started by hand, under a test) it is a no-op.
//!
//! What hpsd tells systemd:
//!
//! - `READY=1` once the CAN socket is open and the cycle thread has run its
//!   first cycle ([`Liveness::heartbeat`] > 0; looked for every
//!   [`READY_POLL_PERIOD`]), with the supervisor state as `STATUS=`;
//! - `STATUS=<state>` whenever the supervisor state changes;
//! - `WATCHDOG=1` every half watchdog interval, **only if the heartbeat
//!   advanced since the previous poll** ([`watchdog_due`]), i.e. the cycle
//!   ran within the last [`POLL_PERIOD`]: a stalled cycle thread stops the
//!   pings, systemd declares the watchdog failed, kills the service and
//!   (`Restart=on-failure`) starts it again. A ping vouches for the cycle as
//!   it is now, so no ping goes out after a stall began more than one poll
//!   period ago. systemd acts between `WatchdogSec` less the ping period
//!   and `WatchdogSec` plus one poll period after the stall, plus up to
//!   250 ms by which its event loop may defer a timer (sd-event's default
//!   accuracy): 0.9–2.35 s for `WatchdogSec=2s`, measured 1.16–2.32 s in the
//!   VM by `tests/systemd_vm.sh`;
//! - `STOPPING=1` after the cycle has sent neutral and returned.
//!
//! The cycle thread publishes its progress through the process-wide
//! [`LIVENESS`] (two atomics, no lock, nothing that can block the cycle); the
//! tokio side polls it at [`POLL_PERIOD`] in [`Notifier::supervise`]. The decisions are
//! made by the pure [`Plan::poll`], so they are tested without a clock or a
//! socket.
//!
//! **Why not the `sd-notify` crate.** The datagrams are the sd_notify(3)
//! protocol, which the `sd-notify` crate (0.5.0, the current release) also
//! sends; it is not used because it does not do all of the protocol:
//! - it cannot reach an abstract-namespace socket: a `$NOTIFY_SOCKET` of
//!   `@name`, which sd_notify(3) defines and systemd may pass, is connected
//!   to as a file called `@name` and fails (`NotFound`);
//! - its `watchdog_enabled()` takes `WATCHDOG_USEC=0` as a watchdog of 0 s
//!   (pings at every poll) and an unparsable `$WATCHDOG_PID` as none, where
//!   libsystemd's `sd_watchdog_enabled` refuses both ([`watchdog_interval`]);
//! - it reads `$NOTIFY_SOCKET` and opens and connects a socket for every
//!   datagram, where [`Notifier`] opens one at start.
//!
//! `tests/sd_notify_crate.rs` shows the first two against the crate itself
//! (and fails once a release sends to an abstract socket: then the swap is
//! due). The code it would replace is the socket address and one
//! `send_to_addr`; the liveness rule ([`Plan`], [`watchdog_due`]) is the
//! project's either way. Allocation is not a reason: datagrams are sent
//! from the tokio side, the cycle thread only stores two atomics.
use crate::protocol::ControllerState;
use std::ffi::OsStr;
use std::io;
use std::os::linux::net::SocketAddrExt;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::time::{Duration, Instant};

/// How often the tokio side looks at [`LIVENESS`].
pub const POLL_PERIOD: Duration = Duration::from_millis(100);

/// How often it looks before the first cycle ran, so that `READY=1` follows
/// the first cycle within a millisecond, not within a [`POLL_PERIOD`].
pub const READY_POLL_PERIOD: Duration = Duration::from_millis(1);

/// Progress of the cycle thread, shared with the notifier without locks.
#[derive(Debug)]
pub struct Liveness {
    heartbeat: AtomicU64,
    state: AtomicU8,
}

impl Liveness {
    /// No cycle run yet, state `Init`.
    pub const fn new() -> Self {
        Self {
            heartbeat: AtomicU64::new(0),
            state: AtomicU8::new(ControllerState::Init as u8),
        }
    }

    /// Called by the cycle thread at the end of every cycle: publishes the
    /// supervisor state and bumps the heartbeat.
    pub fn beat(&self, state: ControllerState) {
        self.state.store(state as u8, Ordering::Relaxed);
        self.heartbeat.fetch_add(1, Ordering::Release);
    }

    /// Cycles completed so far.
    pub fn heartbeat(&self) -> u64 {
        self.heartbeat.load(Ordering::Acquire)
    }

    /// The supervisor state of the last completed cycle (wire value).
    pub fn state(&self) -> u8 {
        self.state.load(Ordering::Relaxed)
    }
}

impl Default for Liveness {
    fn default() -> Self {
        Self::new()
    }
}

/// The cycle thread's liveness, process-wide (one cycle per daemon).
pub static LIVENESS: Liveness = Liveness::new();

/// The `STATUS=` text for a supervisor state wire value.
pub fn state_name(raw: u8) -> String {
    match ControllerState::from_raw(u64::from(raw)) {
        Some(s) => format!("{s:?}"),
        None => format!("unknown state {raw}"),
    }
}

/// The socket address named by a `$NOTIFY_SOCKET` value: an absolute path,
/// or `@name` for the abstract namespace.
pub fn parse_socket_addr(value: &OsStr) -> io::Result<SocketAddr> {
    let bytes = value.as_bytes();
    match bytes.first() {
        Some(b'@') => SocketAddr::from_abstract_name(&bytes[1..]),
        Some(b'/') => SocketAddr::from_pathname(value),
        _ => Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!(
                "NOTIFY_SOCKET={:?} is neither an absolute path nor an @abstract name",
                value
            ),
        )),
    }
}

/// The watchdog interval systemd asks for: `$WATCHDOG_USEC` (µs, > 0), unless
/// `$WATCHDOG_PID` is set and names another process.
pub fn watchdog_interval(usec: Option<&str>, pid: Option<&str>, my_pid: u32) -> Option<Duration> {
    if let Some(pid) = pid {
        if pid.trim().parse::<u32>().ok() != Some(my_pid) {
            return None;
        }
    }
    match usec?.trim().parse::<u64>() {
        Ok(us) if us > 0 => Some(Duration::from_micros(us)),
        _ => None,
    }
}

/// The watchdog rule: ping when half the interval (`ping_period`) has passed
/// since the last ping **and** the heartbeat moved since the previous poll
/// (one [`POLL_PERIOD`] ago). A heartbeat that stands still withholds the
/// ping, however long it has been; one that moved only before the previous
/// poll does too (the cycle may have stalled since).
pub fn watchdog_due(
    since_last_ping: Duration,
    ping_period: Duration,
    heartbeat: u64,
    heartbeat_at_previous_poll: u64,
) -> bool {
    since_last_ping >= ping_period && heartbeat != heartbeat_at_previous_poll
}

/// What to tell systemd, decided from the liveness samples (pure).
#[derive(Debug, Clone)]
pub struct Plan {
    ping_period: Option<Duration>,
    ready: bool,
    last_state: u8,
    last_ping: Option<Instant>,
    previous_heartbeat: u64,
}

impl Plan {
    /// A plan for a watchdog `interval` (None: no watchdog); pings go out at
    /// half of it.
    pub fn new(interval: Option<Duration>) -> Self {
        Self {
            ping_period: interval.map(|i| i / 2),
            ready: false,
            last_state: 0,
            last_ping: None,
            previous_heartbeat: 0,
        }
    }

    /// The messages due at `now` given the cycle's `heartbeat` and supervisor
    /// `state` (wire value), in the order to send them.
    pub fn poll(&mut self, now: Instant, heartbeat: u64, state: u8) -> Vec<String> {
        let mut out = Vec::new();
        let previous = std::mem::replace(&mut self.previous_heartbeat, heartbeat);
        if heartbeat == 0 {
            return out;
        }
        if !self.ready {
            self.ready = true;
            self.last_state = state;
            out.push("READY=1".to_owned());
            out.push(format!("STATUS={}", state_name(state)));
        } else if state != self.last_state {
            self.last_state = state;
            out.push(format!("STATUS={}", state_name(state)));
        }
        if let Some(period) = self.ping_period {
            let due = match self.last_ping {
                None => true,
                Some(at) => watchdog_due(now.duration_since(at), period, heartbeat, previous),
            };
            if due {
                self.last_ping = Some(now);
                out.push("WATCHDOG=1".to_owned());
            }
        }
        out
    }
}

/// A sender of notification datagrams, or a no-op.
#[derive(Debug)]
pub struct Notifier {
    target: Option<(UnixDatagram, SocketAddr)>,
    watchdog: Option<Duration>,
}

impl Notifier {
    /// From the environment systemd sets: `$NOTIFY_SOCKET` (unset or empty: a
    /// no-op notifier), `$WATCHDOG_USEC` and `$WATCHDOG_PID`.
    pub fn from_env() -> io::Result<Self> {
        let Some(socket) = std::env::var_os("NOTIFY_SOCKET").filter(|s| !s.is_empty()) else {
            return Ok(Self::disabled());
        };
        let usec = std::env::var("WATCHDOG_USEC").ok();
        let pid = std::env::var("WATCHDOG_PID").ok();
        let interval = watchdog_interval(usec.as_deref(), pid.as_deref(), std::process::id());
        Self::new(&socket, interval)
    }

    /// Sending to the socket named by `socket` (a `$NOTIFY_SOCKET` value),
    /// with a watchdog `interval` (None: no pings).
    pub fn new(socket: &OsStr, interval: Option<Duration>) -> io::Result<Self> {
        let addr = parse_socket_addr(socket)?;
        let sock = UnixDatagram::unbound()?;
        Ok(Self {
            target: Some((sock, addr)),
            watchdog: interval,
        })
    }

    /// A notifier that sends nothing.
    pub fn disabled() -> Self {
        Self {
            target: None,
            watchdog: None,
        }
    }

    /// Whether datagrams are sent at all.
    pub fn is_enabled(&self) -> bool {
        self.target.is_some()
    }

    /// The watchdog interval systemd asked for.
    pub fn watchdog_interval(&self) -> Option<Duration> {
        self.watchdog
    }

    /// Send one datagram (`KEY=VALUE` lines); a no-op when disabled.
    pub fn notify(&self, message: &str) -> io::Result<()> {
        match &self.target {
            Some((sock, addr)) => sock.send_to_addr(message.as_bytes(), addr).map(|_| ()),
            None => Ok(()),
        }
    }

    /// `READY=1`.
    pub fn ready(&self) -> io::Result<()> {
        self.notify("READY=1")
    }

    /// `STATUS=text`.
    pub fn status(&self, text: &str) -> io::Result<()> {
        self.notify(&format!("STATUS={text}"))
    }

    /// `WATCHDOG=1`.
    pub fn watchdog(&self) -> io::Result<()> {
        self.notify("WATCHDOG=1")
    }

    /// `STOPPING=1`.
    pub fn stopping(&self) -> io::Result<()> {
        self.notify("STOPPING=1")
    }

    /// Poll `live` every [`POLL_PERIOD`] and send what [`Plan::poll`] says,
    /// forever; pends forever at once when disabled. Send errors are logged
    /// (the first of a run, then every power of two), never fatal.
    pub async fn supervise(&self, live: &Liveness) {
        if !self.is_enabled() {
            return std::future::pending().await;
        }
        let mut plan = Plan::new(self.watchdog);
        let mut errors = 0u64;
        while live.heartbeat() == 0 {
            tokio::time::sleep(READY_POLL_PERIOD).await;
        }
        // The interval's first tick is at once: READY=1 goes out now.
        let mut tick = tokio::time::interval(POLL_PERIOD);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            for msg in plan.poll(Instant::now(), live.heartbeat(), live.state()) {
                if let Err(e) = self.notify(&msg) {
                    errors += 1;
                    if errors.is_power_of_two() {
                        tracing::warn!(error = %e, count = errors, message = %msg, "sd_notify failed");
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hps-notify-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn recv_all(sock: &UnixDatagram) -> Vec<String> {
        sock.set_nonblocking(true).unwrap();
        let mut out = Vec::new();
        let mut buf = [0u8; 512];
        while let Ok(n) = sock.recv(&mut buf) {
            out.push(String::from_utf8(buf[..n].to_vec()).unwrap());
        }
        out
    }

    #[test]
    fn sends_exact_datagrams_to_a_path_socket() {
        let dir = temp_dir("path");
        let path = dir.join("notify.sock");
        let server = UnixDatagram::bind(&path).unwrap();
        let n = Notifier::new(path.as_os_str(), Some(Duration::from_secs(2))).unwrap();
        assert!(n.is_enabled());
        assert_eq!(n.watchdog_interval(), Some(Duration::from_secs(2)));
        n.ready().unwrap();
        n.status("Active").unwrap();
        n.watchdog().unwrap();
        n.stopping().unwrap();
        assert_eq!(
            recv_all(&server),
            ["READY=1", "STATUS=Active", "WATCHDOG=1", "STOPPING=1"]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sends_to_an_abstract_socket() {
        let name = format!("hps-notify-test-{}", std::process::id());
        let server =
            UnixDatagram::bind_addr(&SocketAddr::from_abstract_name(name.as_bytes()).unwrap())
                .unwrap();
        let n = Notifier::new(OsStr::new(&format!("@{name}")), None).unwrap();
        n.status("FailSafe").unwrap();
        assert_eq!(recv_all(&server), ["STATUS=FailSafe"]);
    }

    #[test]
    fn a_missing_listener_is_an_error_and_disabled_is_a_no_op() {
        let dir = temp_dir("absent");
        let n = Notifier::new(dir.join("nobody").as_os_str(), None).unwrap();
        assert!(n.ready().is_err());
        let d = Notifier::disabled();
        assert!(!d.is_enabled());
        d.ready().unwrap();
        d.watchdog().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn socket_values_must_be_absolute_or_abstract() {
        assert!(parse_socket_addr(OsStr::new("run/notify")).is_err());
        assert!(parse_socket_addr(OsStr::new("")).is_err());
        let a = parse_socket_addr(OsStr::new("/run/systemd/notify")).unwrap();
        assert_eq!(
            a.as_pathname(),
            Some(std::path::Path::new("/run/systemd/notify"))
        );
        let b = parse_socket_addr(OsStr::new("@abc")).unwrap();
        assert_eq!(b.as_abstract_name(), Some(&b"abc"[..]));
    }

    #[test]
    fn watchdog_usec_and_pid() {
        let two_s = Some(Duration::from_secs(2));
        assert_eq!(watchdog_interval(Some("2000000"), None, 7), two_s);
        assert_eq!(watchdog_interval(Some("2000000"), Some("7"), 7), two_s);
        assert_eq!(watchdog_interval(Some("2000000"), Some("8"), 7), None);
        assert_eq!(watchdog_interval(Some("0"), None, 7), None);
        assert_eq!(watchdog_interval(Some("2s"), None, 7), None);
        assert_eq!(watchdog_interval(None, Some("7"), 7), None);
    }

    #[test]
    fn watchdog_pings_only_when_the_heartbeat_advanced() {
        let p = Duration::from_secs(1);
        assert!(watchdog_due(p, p, 11, 10));
        assert!(!watchdog_due(p, p, 10, 10), "stalled heartbeat: no ping");
        assert!(!watchdog_due(Duration::from_secs(60), p, 10, 10));
        assert!(!watchdog_due(p / 2, p, 11, 10), "too early");
    }

    #[test]
    fn plan_ready_after_first_cycle_status_on_change_and_stall_stops_pings() {
        let t0 = Instant::now();
        let at = |ms: u64| t0 + Duration::from_millis(ms);
        let (init, active, failsafe) = (
            ControllerState::Init as u8,
            ControllerState::Active as u8,
            ControllerState::FailSafe as u8,
        );
        let mut plan = Plan::new(Some(Duration::from_secs(2)));
        assert!(plan.poll(at(0), 0, init).is_empty(), "no cycle yet");
        assert_eq!(
            plan.poll(at(100), 5, init),
            ["READY=1", "STATUS=Init", "WATCHDOG=1"]
        );
        assert!(plan.poll(at(200), 100, init).is_empty(), "ping not due");
        assert_eq!(plan.poll(at(300), 200, active), ["STATUS=Active"]);
        assert_eq!(plan.poll(at(1100), 1000, active), ["WATCHDOG=1"]);
        // The cycle stalls at 1000: no ping however long it stays stalled.
        for ms in (1200..10_000).step_by(100) {
            assert!(plan.poll(at(ms), 1000, active).is_empty(), "at {ms} ms");
        }
        // It resumes: the ping comes at once, with the new state.
        assert_eq!(
            plan.poll(at(10_000), 1001, failsafe),
            ["STATUS=FailSafe", "WATCHDOG=1"]
        );
    }

    #[test]
    fn no_ping_vouches_for_a_cycle_that_stalled_before_the_previous_poll() {
        let t0 = Instant::now();
        let at = |ms: u64| t0 + Duration::from_millis(ms);
        let active = ControllerState::Active as u8;
        let mut plan = Plan::new(Some(Duration::from_secs(2)));
        assert_eq!(
            plan.poll(at(0), 1, active),
            ["READY=1", "STATUS=Active", "WATCHDOG=1"]
        );
        // Beats until 400 ms, then the cycle stalls at heartbeat 400.
        for ms in (100..=400).step_by(100) {
            assert!(plan.poll(at(ms), ms, active).is_empty());
        }
        // 1 s after the last ping the heartbeat is ahead of that ping's, but
        // it has not moved since the previous poll: no ping.
        for ms in (500..5_000).step_by(100) {
            assert!(plan.poll(at(ms), 400, active).is_empty(), "at {ms} ms");
        }
    }

    #[test]
    fn plan_without_watchdog_never_pings() {
        let t0 = Instant::now();
        let mut plan = Plan::new(None);
        assert_eq!(plan.poll(t0, 1, 1), ["READY=1", "STATUS=Active"]);
        assert!(plan.poll(t0 + Duration::from_secs(5), 5000, 1).is_empty());
    }

    #[test]
    fn liveness_counts_beats_and_keeps_the_last_state() {
        let l = Liveness::new();
        assert_eq!((l.heartbeat(), l.state()), (0, 0));
        l.beat(ControllerState::Active);
        l.beat(ControllerState::FailSafe);
        assert_eq!(l.heartbeat(), 2);
        assert_eq!(state_name(l.state()), "FailSafe");
        assert_eq!(state_name(9), "unknown state 9");
    }

    #[test]
    fn supervise_sends_ready_status_and_pings_over_a_socket() {
        let dir = temp_dir("supervise");
        let path = dir.join("notify.sock");
        let server = UnixDatagram::bind(&path).unwrap();
        let n = Notifier::new(path.as_os_str(), Some(Duration::from_millis(400))).unwrap();
        let live = Liveness::new();
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let beats = async {
                for _ in 0..8 {
                    live.beat(ControllerState::Active);
                    tokio::time::sleep(POLL_PERIOD).await;
                }
            };
            tokio::select! {
                _ = n.supervise(&live) => unreachable!("supervise returned"),
                _ = beats => {}
            }
        });
        let got = recv_all(&server);
        assert_eq!(got[..3], ["READY=1", "STATUS=Active", "WATCHDOG=1"]);
        let pings = got.iter().filter(|m| *m == "WATCHDOG=1").count();
        assert!((2..=5).contains(&pings), "{got:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
