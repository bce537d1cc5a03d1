//! A SocketCAN socket for the cycle: non-blocking, kernel receive timestamps,
//! and errors that say what to do.
//!
//! Thin over the `socketcan` crate's blocking `CanSocket` (classic frames,
//! the one-corner setup: [`CanBus::open`]) or `CanFdSocket` (classic and
//! CAN FD frames, the full car: [`CanBus::open_fd`], which needs an
//! interface with the CAN FD MTU of 72 bytes, e.g. `ip link set vcan0 mtu
//! 72`). Frames come and go as [`Frame`]s with their format. Receiving never
//! blocks the cycle: [`CanBus::recv`] returns `Ok(None)` when nothing is queued.
//!
//! The socket subscribes to every CAN error frame. They are counted by class
//! ([`ErrorFrameCounts`]: bus-off, controller problems such as error-passive,
//! other); a bus-off is reported as [`LinkFault::BusOff`]. Failures of the
//! running socket come back as a [`LinkFault`] (a `Copy` value, so the hot
//! path never allocates for them) that says whether the socket must be
//! reopened ([`LinkFault::needs_reopen`]). [`Reopen`] is the pure rule for how
//! often the cycle may try. Nothing here logs or retries by itself.
use crate::protocol::{Frame, FrameFormat};
use socketcan::{
    id::FdFlags, CanAnyFrame, CanFdFrame, CanFdSocket, CanFrame, CanSocket, EmbeddedFrame,
    Frame as _, Socket, SocketOptions, StandardId,
};
use std::io;
use std::time::UNIX_EPOCH;

/// Bus errors.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The interface does not exist (ENODEV).
    #[error(
        "CAN interface `{iface}` does not exist (No such device); create it with: \
         sudo modprobe vcan && sudo ip link add dev {iface} type vcan && sudo ip link set {iface} mtu 72 && sudo ip link set {iface} up \
         (for real hardware: sudo ip link set {iface} up type can bitrate 500000 restart-ms 100)"
    )]
    NoSuchInterface {
        /// Interface name.
        iface: String,
    },
    /// The kernel has no SocketCAN (EAFNOSUPPORT / EPROTONOSUPPORT).
    #[error("cannot open CAN interface `{iface}`: this kernel has no SocketCAN support ({error}); load the `can` and `can_raw` modules or use a kernel with CONFIG_CAN (see hil/vm for a VM that has it)")]
    NoCanSupport {
        /// Interface name.
        iface: String,
        /// The OS error (in the message, not chained).
        error: io::Error,
    },
    /// CAN FD was asked for, but the interface cannot carry FD frames.
    #[error(
        "CAN interface `{iface}` has MTU {mtu} and cannot carry CAN FD frames (can.fd = true needs MTU 72): \
         sudo ip link set {iface} down && sudo ip link set {iface} mtu 72 && sudo ip link set {iface} up \
         (for real hardware: sudo ip link set {iface} up type can bitrate 500000 dbitrate 5000000 fd on)"
    )]
    NotFd {
        /// Interface name.
        iface: String,
        /// The interface's MTU, bytes (16 for classic CAN only).
        mtu: i32,
    },
    /// Any other failure to open or configure the socket.
    #[error("cannot open CAN interface `{iface}`: {error}")]
    Open {
        /// Interface name.
        iface: String,
        /// The OS error (in the message, not chained).
        error: io::Error,
    },
}

/// Error class bits of a CAN error frame (`linux/can/error.h`, kernel ABI).
const CAN_ERR_CRTL: u32 = 0x0000_0004;
/// Bus-off.
const CAN_ERR_BUSOFF: u32 = 0x0000_0040;

/// What an error frame reports, coarsely.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorClass {
    /// The controller went bus-off.
    BusOff,
    /// A controller problem: error-warning, error-passive, RX/TX overflow.
    Controller,
    /// Anything else (protocol violation, no ACK, lost arbitration, ...).
    Other,
}

impl ErrorClass {
    /// The class of an error frame from its error class bits.
    pub fn of(bits: u32) -> Self {
        if bits & CAN_ERR_BUSOFF != 0 {
            ErrorClass::BusOff
        } else if bits & CAN_ERR_CRTL != 0 {
            ErrorClass::Controller
        } else {
            ErrorClass::Other
        }
    }
}

/// Error frames received, by class, since the bus was opened.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ErrorFrameCounts {
    /// Bus-off reports.
    pub bus_off: u64,
    /// Controller problems (error-warning, error-passive, overflow).
    pub controller: u64,
    /// Every other error frame.
    pub other: u64,
}

impl ErrorFrameCounts {
    /// Count one error frame.
    pub fn record(&mut self, class: ErrorClass) {
        match class {
            ErrorClass::BusOff => self.bus_off += 1,
            ErrorClass::Controller => self.controller += 1,
            ErrorClass::Other => self.other += 1,
        }
    }

    /// Accumulate `other` into `self` (counts survive a reopen).
    pub fn add(&mut self, other: &ErrorFrameCounts) {
        self.bus_off += other.bus_off;
        self.controller += other.controller;
        self.other += other.other;
    }
}

/// A failure of a running socket.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LinkFault {
    /// The interface is down (ENETDOWN) or has no carrier.
    #[error("CAN interface is down")]
    Down,
    /// The interface is gone (ENODEV / ENXIO).
    #[error("CAN interface is gone")]
    Gone,
    /// The controller reported bus-off.
    #[error("CAN controller is bus-off")]
    BusOff,
    /// The transmit queue is full (ENOBUFS): the frame was dropped.
    #[error("CAN transmit queue full, frame dropped")]
    NoBuffers,
    /// Any other OS error (errno).
    #[error("CAN socket error: {}", io::Error::from_raw_os_error(*.0))]
    Os(i32),
}

impl LinkFault {
    /// Classify an OS error of a read or write.
    pub fn from_io(e: &io::Error) -> Self {
        match e.raw_os_error() {
            Some(libc::ENETDOWN) => LinkFault::Down,
            Some(libc::ENODEV) | Some(libc::ENXIO) => LinkFault::Gone,
            Some(libc::ENOBUFS) => LinkFault::NoBuffers,
            Some(n) => LinkFault::Os(n),
            None => LinkFault::Os(libc::EIO),
        }
    }

    /// Whether the socket is useless until it is reopened.
    pub fn needs_reopen(self) -> bool {
        matches!(self, LinkFault::Down | LinkFault::Gone | LinkFault::BusOff)
    }
}

/// When to try reopening a lost bus: at most once per `interval_ns`, on the
/// caller's monotonic clock. Pure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reopen {
    interval_ns: i64,
    next_ns: i64,
    attempts: u64,
}

impl Reopen {
    /// A rule that allows one attempt per `interval_ns` (> 0).
    pub fn new(interval_ns: i64) -> Self {
        assert!(interval_ns > 0, "reopen interval must be positive");
        Self {
            interval_ns,
            next_ns: i64::MIN,
            attempts: 0,
        }
    }

    /// The bus was lost at `now_ns`: the first attempt is one interval later.
    pub fn lost(&mut self, now_ns: i64) {
        self.next_ns = now_ns.saturating_add(self.interval_ns);
        self.attempts = 0;
    }

    /// Whether an attempt is allowed at `now_ns`; if so it is counted and the
    /// next one scheduled an interval later.
    pub fn try_now(&mut self, now_ns: i64) -> bool {
        if now_ns < self.next_ns {
            return false;
        }
        self.attempts += 1;
        self.next_ns = now_ns.saturating_add(self.interval_ns);
        true
    }

    /// Attempts since the bus was lost.
    pub fn attempts(&self) -> u64 {
        self.attempts
    }
}

/// Whether the kernel can open a raw CAN socket at all.
fn kernel_has_can() -> io::Result<()> {
    // SAFETY: plain socket(2) call; the descriptor is closed at once.
    let fd = unsafe { libc::socket(libc::AF_CAN, libc::SOCK_RAW, libc::CAN_RAW) };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `fd` is a descriptor this function owns.
    unsafe { libc::close(fd) };
    Ok(())
}

/// A received data frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RxFrame {
    /// The frame (identifier 11 or 29 bit, format, payload).
    pub frame: Frame,
    /// Kernel receive time (SO_TIMESTAMPNS, CLOCK_REALTIME), ns since the epoch.
    pub rx_realtime_ns: i64,
}

impl RxFrame {
    /// The kernel receive time on CLOCK_MONOTONIC, ns, given the offset
    /// between the clocks (`clock::realtime_minus_monotonic_ns`).
    pub fn rx_monotonic_ns(&self, realtime_minus_monotonic_ns: i64) -> i64 {
        self.rx_realtime_ns - realtime_minus_monotonic_ns
    }
}

/// The MTU of an interface that carries CAN FD frames (`sizeof(struct
/// canfd_frame)`).
pub const CANFD_MTU: i32 = 72;

/// The socket: classic frames only, or classic and FD.
#[derive(Debug)]
enum Sock {
    Classic(CanSocket),
    Fd(CanFdSocket),
}

/// Applies `$body` to the socket, whichever kind it is.
macro_rules! with_sock {
    ($sock:expr, $s:ident => $body:expr) => {
        match $sock {
            Sock::Classic($s) => $body,
            Sock::Fd($s) => $body,
        }
    };
}

/// A non-blocking CAN socket.
#[derive(Debug)]
pub struct CanBus {
    sock: Sock,
    iface: String,
    /// Error frames seen on this socket, by class.
    pub error_frames: ErrorFrameCounts,
}

impl CanBus {
    /// Open `iface` for classic frames, non-blocking with kernel receive
    /// timestamps.
    pub fn open(iface: &str) -> Result<Self, BusError> {
        Self::open_with(iface, false)
    }

    /// Open `iface` for classic and CAN FD frames (the interface must have
    /// MTU 72, [`BusError::NotFd`] otherwise), like [`open`](Self::open).
    pub fn open_fd(iface: &str) -> Result<Self, BusError> {
        Self::open_with(iface, true)
    }

    /// [`open_fd`](Self::open_fd) if `fd`, else [`open`](Self::open).
    pub fn open_with(iface: &str, fd: bool) -> Result<Self, BusError> {
        let opened = if fd {
            CanFdSocket::open(iface).map(Sock::Fd)
        } else {
            CanSocket::open(iface).map(Sock::Classic)
        };
        let sock = opened.map_err(|error| {
            let iface = iface.to_string();
            match error.raw_os_error() {
                Some(libc::ENODEV) => match kernel_has_can() {
                    Err(error) => BusError::NoCanSupport { iface, error },
                    Ok(()) => BusError::NoSuchInterface { iface },
                },
                Some(libc::EAFNOSUPPORT) | Some(libc::EPROTONOSUPPORT) => {
                    BusError::NoCanSupport { iface, error }
                }
                _ => BusError::Open { iface, error },
            }
        })?;
        let setup = || -> io::Result<()> {
            with_sock!(&sock, s => {
                s.set_nonblocking(true)?;
                s.set_recv_timestamp(true)?;
                s.set_error_filter_accept_all()?;
            });
            Ok(())
        };
        setup().map_err(|error| BusError::Open {
            iface: iface.to_string(),
            error,
        })?;
        let bus = Self {
            sock,
            iface: iface.to_string(),
            error_frames: ErrorFrameCounts::default(),
        };
        if fd {
            let mtu = bus.mtu().map_err(|error| BusError::Open {
                iface: iface.to_string(),
                error,
            })?;
            if mtu < CANFD_MTU {
                return Err(BusError::NotFd {
                    iface: iface.to_string(),
                    mtu,
                });
            }
        }
        Ok(bus)
    }

    /// Whether the socket carries CAN FD frames ([`open_fd`](Self::open_fd)).
    pub fn is_fd(&self) -> bool {
        matches!(self.sock, Sock::Fd(_))
    }

    /// The socket's descriptor (to wait on it, e.g. with
    /// [`super::clock::wait_readable_until_ns`]); owned by `self`.
    pub fn raw_fd(&self) -> std::os::fd::RawFd {
        use std::os::fd::AsRawFd;
        with_sock!(&self.sock, s => s.as_raw_fd())
    }

    /// An `ifreq` naming this interface, for the SIOCGIF* requests.
    fn ifreq(&self) -> io::Result<libc::ifreq> {
        // SAFETY: ifreq is plain data; all zeroes is a valid value.
        let mut req: libc::ifreq = unsafe { std::mem::zeroed() };
        let name = self.iface.as_bytes();
        if name.len() >= req.ifr_name.len() {
            return Err(io::Error::from_raw_os_error(libc::ENAMETOOLONG));
        }
        for (d, &s) in req.ifr_name.iter_mut().zip(name) {
            *d = s as libc::c_char;
        }
        Ok(req)
    }

    /// The interface's MTU, bytes (16: classic CAN only; 72: CAN FD), by
    /// SIOCGIFMTU on this socket.
    pub fn mtu(&self) -> io::Result<i32> {
        let mut req = self.ifreq()?;
        // SAFETY: the descriptor is open for the life of `self`; `req` is a
        // valid ifreq with a NUL-terminated name, which SIOCGIFMTU fills.
        let rc = unsafe { libc::ioctl(self.raw_fd(), libc::SIOCGIFMTU, &mut req) };
        if rc < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: SIOCGIFMTU wrote the mtu member of the union.
        Ok(unsafe { req.ifr_ifru.ifru_mtu })
    }

    /// Let the kernel deliver only data frames with these standard IDs to
    /// this socket (CAN_RAW_FILTER; error frames still come through their own
    /// filter). Unrelated traffic — a flood, other ECUs — then costs the
    /// cycle nothing: the kernel drops it before the socket queue.
    pub fn accept_only(&self, ids: &[u32]) -> io::Result<()> {
        let mask = libc::CAN_SFF_MASK | libc::CAN_EFF_FLAG | libc::CAN_RTR_FLAG;
        let filters: Vec<socketcan::CanFilter> = ids
            .iter()
            .map(|&id| socketcan::CanFilter::new(id, mask))
            .collect();
        with_sock!(&self.sock, s => s.set_filters(&filters))
    }

    /// Whether the interface is up and running (has its carrier: a CAN
    /// controller that is bus-off has none), by SIOCGIFFLAGS on this socket.
    pub fn link_up(&self) -> io::Result<bool> {
        let mut req = self.ifreq()?;
        // SAFETY: the descriptor is open for the life of `self`; `req` is a
        // valid ifreq with a NUL-terminated name, which SIOCGIFFLAGS fills.
        let rc = unsafe { libc::ioctl(self.raw_fd(), libc::SIOCGIFFLAGS, &mut req) };
        if rc < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: SIOCGIFFLAGS wrote the flags member of the union.
        let flags = i32::from(unsafe { req.ifr_ifru.ifru_flags });
        Ok(flags & libc::IFF_UP != 0 && flags & libc::IFF_RUNNING != 0)
    }

    /// Interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// The next queued data frame, classic or (on an FD socket) FD, or
    /// `None` when the queue is empty. Error frames are counted; a bus-off
    /// one is returned as [`LinkFault::BusOff`].
    pub fn recv(&mut self) -> Result<Option<RxFrame>, LinkFault> {
        loop {
            let read = match &self.sock {
                Sock::Classic(s) => s
                    .read_frame_with_timestamps()
                    .map(|(f, ts)| (CanAnyFrame::from(f), ts)),
                Sock::Fd(s) => s.read_frame_with_timestamps(),
            };
            let (frame, ts) = match read {
                Ok(x) => x,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(LinkFault::from_io(&e)),
            };
            let rx_realtime_ns = ts
                .socket
                .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
                .map_or_else(super::clock::realtime_ns, |d| d.as_nanos() as i64);
            let frame = match frame {
                CanAnyFrame::Normal(d) => Frame::new(d.raw_id(), FrameFormat::Classic, d.data()),
                CanAnyFrame::Fd(d) => Frame::new(d.raw_id(), FrameFormat::Fd, d.data()),
                CanAnyFrame::Error(e) => {
                    let class = ErrorClass::of(e.error_bits());
                    self.error_frames.record(class);
                    if class == ErrorClass::BusOff {
                        return Err(LinkFault::BusOff);
                    }
                    None
                }
                CanAnyFrame::Remote(_) => None,
            };
            // The kernel delivers only lengths the format has.
            if let Some(frame) = frame {
                return Ok(Some(RxFrame {
                    frame,
                    rx_realtime_ns,
                }));
            }
        }
    }

    /// Send one frame (standard 11-bit ID): classic, or FD with bit-rate
    /// switch. An FD frame on a classic socket fails with EINVAL, as the
    /// kernel would answer.
    pub fn send(&self, frame: &Frame) -> Result<(), LinkFault> {
        let einval = LinkFault::Os(libc::EINVAL);
        let id = StandardId::new(frame.id as u16).ok_or(einval)?;
        let written = match (frame.format, &self.sock) {
            (FrameFormat::Classic, sock) => {
                let f = CanFrame::new(id, frame.payload()).ok_or(einval)?;
                with_sock!(sock, s => s.write_frame(&f))
            }
            (FrameFormat::Fd, Sock::Fd(s)) => {
                let f = CanFdFrame::with_flags(id, frame.payload(), FdFlags::BRS).ok_or(einval)?;
                s.write_frame(&f)
            }
            (FrameFormat::Fd, Sock::Classic(_)) => return Err(einval),
        };
        written.map_err(|e| LinkFault::from_io(&e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_frames_are_classed_bus_off_first() {
        assert_eq!(ErrorClass::of(CAN_ERR_BUSOFF), ErrorClass::BusOff);
        assert_eq!(
            ErrorClass::of(CAN_ERR_BUSOFF | CAN_ERR_CRTL),
            ErrorClass::BusOff
        );
        assert_eq!(ErrorClass::of(CAN_ERR_CRTL), ErrorClass::Controller);
        // No ACK (0x20), restarted (0x100).
        assert_eq!(ErrorClass::of(0x20), ErrorClass::Other);
        assert_eq!(ErrorClass::of(0x100), ErrorClass::Other);
        let mut c = ErrorFrameCounts::default();
        for b in [CAN_ERR_BUSOFF, CAN_ERR_CRTL, CAN_ERR_CRTL, 0x20] {
            c.record(ErrorClass::of(b));
        }
        assert_eq!(
            c,
            ErrorFrameCounts {
                bus_off: 1,
                controller: 2,
                other: 1
            }
        );
    }

    #[test]
    fn os_errors_map_to_what_the_cycle_must_do() {
        let f = |n| LinkFault::from_io(&io::Error::from_raw_os_error(n));
        assert_eq!(f(libc::ENETDOWN), LinkFault::Down);
        assert_eq!(f(libc::ENODEV), LinkFault::Gone);
        assert_eq!(f(libc::ENXIO), LinkFault::Gone);
        assert_eq!(f(libc::ENOBUFS), LinkFault::NoBuffers);
        assert_eq!(f(libc::EIO), LinkFault::Os(libc::EIO));
        assert!(f(libc::ENETDOWN).needs_reopen());
        assert!(f(libc::ENODEV).needs_reopen());
        assert!(LinkFault::BusOff.needs_reopen());
        assert!(!f(libc::ENOBUFS).needs_reopen());
        assert!(!f(libc::EIO).needs_reopen());
        assert!(LinkFault::Os(libc::EIO).to_string().contains("os error 5"));
    }

    #[test]
    fn reopen_is_tried_at_most_once_per_interval() {
        let mut r = Reopen::new(100);
        r.lost(1_000);
        // Every 10 ns for 1 µs: attempts at 1100, 1200, ... 2000.
        let tries: Vec<i64> = (1_000..=2_000)
            .step_by(10)
            .filter(|&t| r.try_now(t))
            .collect();
        assert_eq!(tries, (1_100..=2_000).step_by(100).collect::<Vec<_>>());
        assert_eq!(r.attempts(), 10);
        // A new loss restarts the count and the wait.
        r.lost(5_000);
        assert_eq!(r.attempts(), 0);
        assert!(!r.try_now(5_050));
        assert!(r.try_now(5_100));
    }
}
