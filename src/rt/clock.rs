//! CLOCK_MONOTONIC and CLOCK_REALTIME in nanoseconds, and sleeping until an
//! absolute monotonic deadline (`clock_nanosleep(TIMER_ABSTIME)`), which cannot
//! drift the way relative sleeps do.
//!
//! [`wait_readable_until_ns`] waits for a descriptor to become readable, at
//! most until an absolute monotonic deadline (ppoll with the remaining time,
//! re-armed after early returns), for the sensor-triggered cycle.
//!
//! std has no sleep to an absolute deadline; `nix::time::clock_nanosleep`
//! would stand in for the one unsafe call with a dependency, so libc's is
//! used directly.

fn now_ns(clock: libc::clockid_t) -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock ids used are
    // always supported on Linux.
    unsafe { libc::clock_gettime(clock, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

/// CLOCK_MONOTONIC, ns.
pub fn monotonic_ns() -> i64 {
    now_ns(libc::CLOCK_MONOTONIC)
}

/// CLOCK_REALTIME (the clock of SocketCAN's SO_TIMESTAMPNS), ns since the epoch.
pub fn realtime_ns() -> i64 {
    now_ns(libc::CLOCK_REALTIME)
}

/// CLOCK_REALTIME minus CLOCK_MONOTONIC, ns: maps SocketCAN's realtime
/// receive timestamps onto the monotonic clock. The realtime read is
/// bracketed by two monotonic reads and retried (up to 4 times) while they lie
/// more than 20 µs apart, so a preemption between the reads (an interrupt
/// storm, say) cannot skew the offset; the tightest bracket's midpoint is used.
pub fn realtime_minus_monotonic_ns() -> i64 {
    let mut best = (i64::MAX, 0);
    for _ in 0..4 {
        let m0 = monotonic_ns();
        let r = realtime_ns();
        let m1 = monotonic_ns();
        let width = m1 - m0;
        if width < best.0 {
            best = (width, r - (m0 + width / 2));
        }
        if width <= 20_000 {
            break;
        }
    }
    best.1
}

/// Sleep until CLOCK_MONOTONIC reaches `deadline_ns` (returns at once if it has).
pub fn sleep_until_ns(deadline_ns: i64) {
    let ts = libc::timespec {
        tv_sec: deadline_ns.div_euclid(1_000_000_000),
        tv_nsec: deadline_ns.rem_euclid(1_000_000_000),
    };
    loop {
        // SAFETY: `ts` is a valid timespec; a null remainder is allowed with
        // TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Wait until `fd` is readable (or has an error or hang-up pending) or
/// CLOCK_MONOTONIC reaches `deadline_ns`, whichever comes first: `Ok(true)`
/// when the descriptor is ready, `Ok(false)` at the deadline (at once if it
/// has passed). ppoll with the remaining time, re-armed after a signal or an
/// early return, so it never returns `false` before the deadline; no
/// allocation.
pub fn wait_readable_until_ns(fd: std::os::fd::RawFd, deadline_ns: i64) -> std::io::Result<bool> {
    loop {
        let left_ns = deadline_ns - monotonic_ns();
        if left_ns <= 0 {
            return Ok(false);
        }
        let ts = libc::timespec {
            tv_sec: left_ns / 1_000_000_000,
            tv_nsec: left_ns % 1_000_000_000,
        };
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
        let rc = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        if rc > 0 {
            return Ok(true);
        }
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn realtime_offset_is_consistent_with_both_clocks() {
        let off = realtime_minus_monotonic_ns();
        let direct = realtime_ns() - monotonic_ns();
        assert!((off - direct).abs() < 5_000_000, "{off} vs {direct}");
    }

    fn pipe() -> (std::os::fd::OwnedFd, std::os::fd::OwnedFd) {
        use std::os::fd::FromRawFd;
        let mut fds = [0; 2];
        // SAFETY: `fds` has room for the two descriptors pipe(2) writes.
        assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
        // SAFETY: pipe(2) just opened both; each is owned once.
        unsafe {
            (
                std::os::fd::OwnedFd::from_raw_fd(fds[0]),
                std::os::fd::OwnedFd::from_raw_fd(fds[1]),
            )
        }
    }

    #[test]
    fn waits_for_readable_or_the_deadline() {
        use std::os::fd::AsRawFd;
        let (r, w) = pipe();
        // Nothing to read: returns false, not before the deadline.
        let t0 = monotonic_ns();
        assert!(!wait_readable_until_ns(r.as_raw_fd(), t0 + 3_000_000).unwrap());
        assert!(monotonic_ns() >= t0 + 3_000_000);
        // A deadline in the past: at once.
        assert!(!wait_readable_until_ns(r.as_raw_fd(), t0).unwrap());
        // Readable: true well before a far deadline.
        // SAFETY: writes one byte from a valid buffer to the pipe's write end.
        assert_eq!(
            unsafe { libc::write(w.as_raw_fd(), b"x".as_ptr().cast(), 1) },
            1
        );
        let t1 = monotonic_ns();
        assert!(wait_readable_until_ns(r.as_raw_fd(), t1 + 5_000_000_000).unwrap());
        assert!(monotonic_ns() - t1 < 1_000_000_000);
    }

    #[test]
    fn sleeps_until_the_deadline_not_before() {
        let t0 = monotonic_ns();
        sleep_until_ns(t0 + 2_000_000);
        assert!(monotonic_ns() >= t0 + 2_000_000);
        // A deadline in the past returns at once.
        let t1 = monotonic_ns();
        sleep_until_ns(t1 - 1_000_000_000);
        assert!(monotonic_ns() - t1 < 500_000_000);
    }
}
