//! Why `src/rt/notify.rs` sends its own datagrams rather than through the
//! `sd-notify` crate (0.5): what this test finds is the evidence its module
//! doc cites. When a later sd-notify sends to an abstract socket, this test
//! fails and the swap is due.
//!
//! One test function: it sets `$NOTIFY_SOCKET` and `$WATCHDOG_*`, which are
//! process-wide.
use hps::rt::notify::{watchdog_interval, Notifier};
use sd_notify::NotifyState;
use std::ffi::OsStr;
use std::os::linux::net::SocketAddrExt;
use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::time::Duration;

fn recv(sock: &UnixDatagram) -> Option<String> {
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let mut buf = [0u8; 512];
    let n = sock.recv(&mut buf).ok()?;
    Some(String::from_utf8(buf[..n].to_vec()).unwrap())
}

#[test]
fn sd_notify_cannot_reach_an_abstract_socket_and_takes_a_zero_watchdog() {
    // A path socket: the crate and hpsd's notifier both reach it.
    let dir = std::env::temp_dir().join(format!("hps-sd-notify-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("notify.sock");
    let server = UnixDatagram::bind(&path).unwrap();
    std::env::set_var("NOTIFY_SOCKET", &path);
    sd_notify::notify(&[NotifyState::Ready]).unwrap();
    assert_eq!(recv(&server).as_deref(), Some("READY=1\n"));

    // An abstract socket (`@name`, which sd_notify(3) allows and systemd
    // may pass): the crate connects to a file called `@name` and fails;
    // hpsd's notifier reaches it.
    let name = format!("hps-sd-notify-{}", std::process::id());
    let server =
        UnixDatagram::bind_addr(&SocketAddr::from_abstract_name(name.as_bytes()).unwrap()).unwrap();
    let value = format!("@{name}");
    std::env::set_var("NOTIFY_SOCKET", &value);
    let e = sd_notify::notify(&[NotifyState::Ready]).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::NotFound, "{e}");
    assert_eq!(recv(&server), None);
    Notifier::new(OsStr::new(&value), None)
        .unwrap()
        .ready()
        .unwrap();
    assert_eq!(recv(&server).as_deref(), Some("READY=1"));

    // WATCHDOG_USEC=0 is no watchdog (libsystemd's sd_watchdog_enabled
    // refuses it); the crate makes it a watchdog of 0 s, which would ping
    // at every poll. An unparsable WATCHDOG_PID: the crate ignores it.
    std::env::remove_var("WATCHDOG_PID");
    std::env::set_var("WATCHDOG_USEC", "0");
    assert_eq!(sd_notify::watchdog_enabled(), Some(Duration::ZERO));
    assert_eq!(watchdog_interval(Some("0"), None, std::process::id()), None);
    std::env::set_var("WATCHDOG_USEC", "2000000");
    std::env::set_var("WATCHDOG_PID", "not-a-pid");
    assert_eq!(sd_notify::watchdog_enabled(), Some(Duration::from_secs(2)));
    assert_eq!(
        watchdog_interval(Some("2000000"), Some("not-a-pid"), std::process::id()),
        None
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
