//! Logging to journald without ever blocking the thread that logs.
//!
//! journald's native protocol is one datagram per entry on
//! `/run/systemd/journal/socket`, each field a `KEY=value` line (or, when the
//! value holds a newline, `KEY`, a newline, the value's length as a 64-bit
//! little-endian integer, the value and a newline). A sender blocks when
//! journald's receive queue is full (journald busy flushing, rotating or
//! rate-limiting), and the real-time cycle logs its state changes, fault
//! latches and summaries itself: writing the datagram there would hand the
//! cycle's timing to journald.
//!
//! [`layer`] therefore splits the work. The [`JournalLayer`] turns an event
//! into its datagram ([`encode`], pure) in the thread that logged it and
//! offers it to a bounded queue ([`QUEUE_LEN`] entries) with `try_send`: a
//! full queue drops the entry and counts it, never waits. A writer thread,
//! `hpsd-journal`, sends the datagrams; the next entry that gets through
//! carries `LOG_DROPPED=<n>` with the count of those lost before it. The
//! [`JournalGuard`] waits (at most [`DRAIN_TIMEOUT`]) for the queue to drain
//! at exit, so the last lines ("hpsd stopped; valve neutral") are kept.
//!
//! Fields: `MESSAGE`, `PRIORITY` (syslog: error 3, warn 4, info 6, debug and
//! trace 7), `SYSLOG_IDENTIFIER`, `TARGET`, `CODE_FILE`, `CODE_LINE`, and every
//! field of the event under its name upper-cased (`rate_hz` is `RATE_HZ`),
//! characters journald does not allow in a name replaced by `_`.
//!
//! **Why not the `tracing-journald` crate.** It is the library this replaces
//! (0.3.2, the current release): a tracing layer writing the same native
//! protocol. It sends each entry from `on_event`, in the thread that logged,
//! with a blocking `send_to` on a socket it keeps private, so the cycle
//! thread would wait whenever journald's queue is full, and it has no way to
//! hand the send to another thread or to count what it had to drop.
//! `tracing-appender`'s `non_blocking` (used here for stderr) queues
//! bytes for a `Write`r, and tracing-journald is a layer, not a writer, so
//! the two do not compose.
use std::fmt::Write as _;
use std::io;
use std::os::unix::net::UnixDatagram;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::Context;

/// journald's socket for native-protocol datagrams.
pub const JOURNAL_SOCKET: &str = "/run/systemd/journal/socket";

/// Entries the queue holds before new ones are dropped.
pub const QUEUE_LEN: usize = 1024;

/// The journal writer thread's stack, bytes: it formats one entry at a time
/// (std's default of 2 MiB would all be resident under mlockall).
pub const WRITER_STACK_BYTES: usize = 64 * 1024;

/// The longest the [`JournalGuard`] waits at exit for the queue to drain.
pub const DRAIN_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(1);

/// The syslog priority of a tracing level.
pub fn priority(level: Level) -> u8 {
    match level {
        Level::ERROR => 3,
        Level::WARN => 4,
        Level::INFO => 6,
        Level::DEBUG | Level::TRACE => 7,
    }
}

/// A journal field name for a tracing field: upper case, `[A-Z0-9_]` only,
/// not starting with `_` (reserved for journald's trusted fields) or a digit,
/// at most 64 characters.
pub fn field_name(name: &str) -> String {
    let mut out: String = name
        .chars()
        .map(|c| match c {
            'a'..='z' => c.to_ascii_uppercase(),
            'A'..='Z' | '0'..='9' => c,
            _ => '_',
        })
        .collect();
    let trimmed = out.trim_start_matches('_').len();
    out.drain(..out.len() - trimmed);
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert_str(0, "F_");
    }
    out.truncate(64);
    out
}

/// Append one field to a native-protocol datagram.
pub fn put_field(buf: &mut Vec<u8>, key: &str, value: &[u8]) {
    buf.extend_from_slice(key.as_bytes());
    if value.contains(&b'\n') {
        buf.push(b'\n');
        buf.extend_from_slice(&(value.len() as u64).to_le_bytes());
    } else {
        buf.push(b'=');
    }
    buf.extend_from_slice(value);
    buf.push(b'\n');
}

/// The datagram of one event: the fixed fields, then the event's own
/// (`message` as `MESSAGE`), then `LOG_DROPPED` if `dropped_before` > 0.
pub fn encode(event: &Event<'_>, identifier: &str, dropped_before: u64) -> Vec<u8> {
    let meta = event.metadata();
    let mut buf = Vec::with_capacity(256);
    put_field(&mut buf, "PRIORITY", &[b'0' + priority(*meta.level())]);
    put_field(&mut buf, "SYSLOG_IDENTIFIER", identifier.as_bytes());
    put_field(&mut buf, "TARGET", meta.target().as_bytes());
    if let Some(file) = meta.file() {
        put_field(&mut buf, "CODE_FILE", file.as_bytes());
    }
    if let Some(line) = meta.line() {
        put_field(&mut buf, "CODE_LINE", line.to_string().as_bytes());
    }
    let mut visitor = FieldVisitor {
        buf: &mut buf,
        text: String::new(),
    };
    event.record(&mut visitor);
    if dropped_before > 0 {
        put_field(
            &mut buf,
            "LOG_DROPPED",
            dropped_before.to_string().as_bytes(),
        );
    }
    buf
}

struct FieldVisitor<'a> {
    buf: &'a mut Vec<u8>,
    text: String,
}

impl FieldVisitor<'_> {
    fn key(field: &Field) -> String {
        match field.name() {
            "message" => "MESSAGE".to_owned(),
            name => field_name(name),
        }
    }
}

impl Visit for FieldVisitor<'_> {
    fn record_str(&mut self, field: &Field, value: &str) {
        put_field(self.buf, &Self::key(field), value.as_bytes());
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        self.text.clear();
        let _ = write!(self.text, "{value:?}");
        put_field(self.buf, &Self::key(field), self.text.as_bytes());
    }
}

/// The tracing layer: encodes in the logging thread, queues without waiting.
pub struct JournalLayer {
    queue: SyncSender<Vec<u8>>,
    identifier: String,
    dropped: Arc<AtomicU64>,
    pending: Arc<AtomicU64>,
}

impl JournalLayer {
    /// Entries dropped so far because the queue was full.
    pub fn dropped(&self) -> Arc<AtomicU64> {
        self.dropped.clone()
    }
}

impl<S: Subscriber> tracing_subscriber::Layer<S> for JournalLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let before = self.dropped.swap(0, Ordering::Relaxed);
        let datagram = encode(event, &self.identifier, before);
        self.pending.fetch_add(1, Ordering::AcqRel);
        match self.queue.try_send(datagram) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                // This one and the ones before it are lost; the next to get
                // through says how many.
                self.pending.fetch_sub(1, Ordering::AcqRel);
                self.dropped.fetch_add(before + 1, Ordering::Relaxed);
            }
        }
    }
}

/// Waits for the queue to drain when dropped (at exit), at most
/// [`DRAIN_TIMEOUT`]: the global subscriber, and with it the writer thread,
/// lives until the process ends.
pub struct JournalGuard {
    pending: Arc<AtomicU64>,
    writer: Option<JoinHandle<()>>,
}

impl Drop for JournalGuard {
    fn drop(&mut self) {
        let deadline = std::time::Instant::now() + DRAIN_TIMEOUT;
        while self.pending.load(Ordering::Acquire) > 0 && std::time::Instant::now() < deadline {
            if self.writer.as_ref().is_some_and(|w| w.is_finished()) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        if let Some(w) = self.writer.take().filter(|w| w.is_finished()) {
            let _ = w.join();
        }
    }
}

/// A layer sending to journald's socket at `socket` (normally
/// [`JOURNAL_SOCKET`]) as `identifier`, and the guard of its writer thread.
/// Fails if the socket cannot be reached (no journald).
pub fn layer(socket: &Path, identifier: &str) -> io::Result<(JournalLayer, JournalGuard)> {
    layer_with_queue(socket, identifier, QUEUE_LEN)
}

/// [`layer`] with a queue of `queue_len` entries.
pub fn layer_with_queue(
    socket: &Path,
    identifier: &str,
    queue_len: usize,
) -> io::Result<(JournalLayer, JournalGuard)> {
    let sock = UnixDatagram::unbound()?;
    sock.connect(socket)?;
    let (tx, rx) = sync_channel(queue_len);
    let pending = Arc::new(AtomicU64::new(0));
    let writer = {
        let pending = pending.clone();
        std::thread::Builder::new()
            .name("hpsd-journal".into())
            .stack_size(WRITER_STACK_BYTES)
            .spawn(move || write_all(&sock, &rx, &pending))?
    };
    Ok((
        JournalLayer {
            queue: tx,
            identifier: identifier.to_owned(),
            dropped: Arc::new(AtomicU64::new(0)),
            pending: pending.clone(),
        },
        JournalGuard {
            pending,
            writer: Some(writer),
        },
    ))
}

/// The writer thread: send every queued datagram; a failed send (journald
/// restarting, an entry too large) loses that entry only.
fn write_all(sock: &UnixDatagram, queue: &Receiver<Vec<u8>>, pending: &AtomicU64) {
    for datagram in queue {
        let _ = sock.send(&datagram);
        pending.fetch_sub(1, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;
    use std::time::{Duration, Instant};
    use tracing_subscriber::layer::SubscriberExt;

    /// Parse a native-protocol datagram into its fields (both forms).
    fn parse(mut d: &[u8]) -> Vec<(String, Vec<u8>)> {
        let mut out = Vec::new();
        while !d.is_empty() {
            let nl = d.iter().position(|&b| b == b'\n').unwrap();
            let line = &d[..nl];
            if let Some(eq) = line.iter().position(|&b| b == b'=') {
                out.push((
                    String::from_utf8(line[..eq].to_vec()).unwrap(),
                    line[eq + 1..].to_vec(),
                ));
                d = &d[nl + 1..];
            } else {
                let key = String::from_utf8(line.to_vec()).unwrap();
                let len = u64::from_le_bytes(d[nl + 1..nl + 9].try_into().unwrap()) as usize;
                out.push((key, d[nl + 9..nl + 9 + len].to_vec()));
                assert_eq!(d[nl + 9 + len], b'\n');
                d = &d[nl + 10 + len..];
            }
        }
        out
    }

    /// The fields of the next datagram on `rx` (waits up to 5 s).
    fn recv_fields(rx: &UnixDatagram) -> HashMap<String, Vec<u8>> {
        rx.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut buf = vec![0u8; 4096];
        let n = rx.recv(&mut buf).unwrap();
        parse(&buf[..n]).into_iter().collect()
    }

    fn socket_pair(tag: &str) -> (std::path::PathBuf, UnixDatagram) {
        let dir = std::env::temp_dir().join(format!("hps-journal-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("socket");
        let rx = UnixDatagram::bind(&path).unwrap();
        (path, rx)
    }

    #[test]
    fn field_names_follow_journald_rules() {
        assert_eq!(field_name("rate_hz"), "RATE_HZ");
        assert_eq!(field_name("fault.kind"), "FAULT_KIND");
        assert_eq!(field_name("_uid"), "UID");
        assert_eq!(field_name("9lives"), "F_9LIVES");
        assert_eq!(field_name("__"), "F_");
        assert_eq!(field_name(&"x".repeat(80)).len(), 64);
    }

    #[test]
    fn values_with_newlines_use_the_binary_form() {
        let mut b = Vec::new();
        put_field(&mut b, "A", b"one");
        put_field(&mut b, "B", b"two\nlines");
        let mut want = b"A=one\nB\n".to_vec();
        want.extend_from_slice(&9u64.to_le_bytes());
        want.extend_from_slice(b"two\nlines\n");
        assert_eq!(b, want);
        assert_eq!(parse(&b)[1], ("B".into(), b"two\nlines".to_vec()));
    }

    #[test]
    fn events_arrive_as_datagrams_with_their_fields() {
        let (path, rx) = socket_pair("fields");
        let (layer, guard) = layer(&path, "hpsd-test").unwrap();
        let subscriber = tracing_subscriber::registry().with(layer);
        tracing::subscriber::with_default(subscriber, || {
            tracing::info!(
                interface = "vcan0",
                rate_hz = 1000.0,
                kp = 4.6,
                "hpsd starting"
            );
            tracing::warn!(reason = ?Some(3), "fault\nlatched");
        });
        drop(guard); // the subscriber (and the queue's sender) is gone: drained
        let f = recv_fields(&rx);
        let s = |k: &str| String::from_utf8(f[k].clone()).unwrap();
        assert_eq!(s("MESSAGE"), "hpsd starting");
        assert_eq!(s("PRIORITY"), "6");
        assert_eq!(s("SYSLOG_IDENTIFIER"), "hpsd-test");
        assert_eq!(s("INTERFACE"), "vcan0");
        assert_eq!(s("RATE_HZ"), "1000.0");
        assert_eq!(s("KP"), "4.6");
        assert_eq!(s("TARGET"), module_path!());
        assert!(s("CODE_FILE").ends_with("journal.rs"));
        assert!(s("CODE_LINE").parse::<u32>().is_ok());
        let f = recv_fields(&rx);
        assert_eq!(f["MESSAGE"], b"fault\nlatched");
        assert_eq!(f["PRIORITY"], b"4");
        assert_eq!(f["REASON"], b"Some(3)");
    }

    #[test]
    fn a_journal_that_does_not_read_never_blocks_the_logger() {
        // Nobody reads `rx`: its queue fills, the writer thread blocks in
        // send, the layer's queue fills, and from then on events are dropped
        // and counted. The logging thread must go through all of them.
        let (path, rx) = socket_pair("stuck");
        let (layer, _guard) = layer_with_queue(&path, "hpsd-test", 8).unwrap();
        let dropped = layer.dropped();
        let subscriber = tracing_subscriber::registry().with(layer);
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        let logger = std::thread::spawn(move || {
            tracing::subscriber::with_default(subscriber, || {
                let t0 = Instant::now();
                for i in 0..20_000 {
                    tracing::info!(i, "line");
                }
                done_tx.send(t0.elapsed()).unwrap();
            });
        });
        let took = done_rx
            .recv_timeout(Duration::from_secs(30))
            .expect("the logging thread blocked on a journal that does not read");
        logger.join().unwrap();
        assert!(
            dropped.load(Ordering::Relaxed) > 0,
            "nothing dropped in {took:?}"
        );
        // Now read: the first entries are there, in order.
        assert_eq!(recv_fields(&rx)["I"], b"0");
    }

    #[test]
    fn the_next_entry_after_a_loss_says_how_many_were_lost() {
        let (path, rx) = socket_pair("count");
        let (layer, guard) = layer_with_queue(&path, "hpsd-test", 1).unwrap();
        // Stand in for a full queue: three events lost.
        layer.dropped.store(3, Ordering::Relaxed);
        let subscriber = tracing_subscriber::registry().with(layer);
        tracing::subscriber::with_default(subscriber, || tracing::info!("after the loss"));
        drop(guard);
        assert_eq!(recv_fields(&rx)["LOG_DROPPED"], b"3");
    }

    #[test]
    fn no_journal_is_an_error() {
        let r = layer(Path::new("/nonexistent/journal/socket"), "hpsd-test");
        assert!(r.is_err());
    }
}
