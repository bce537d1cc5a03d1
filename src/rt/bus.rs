//! A SocketCAN socket for the cycle: non-blocking, kernel receive timestamps,
//! and errors that say what to do.
//!
//! Thin over the `socketcan` crate's blocking `CanSocket` (classic frames,
//! the one-corner setup: [`CanBus::open`]) or `CanFdSocket` (classic and
//! CAN FD frames, the full car: [`CanBus::open_fd`], which needs an
//! interface with the CAN FD MTU of 72 bytes, e.g. `ip link set vcan0 mtu
//! 72`). Frames come and go as [`Frame`]s with their format. Receiving never
//! blocks the cycle: [`CanBus::recv`] returns `Ok(None)` when nothing is queued,
//! and [`CanBus::recv_queued`] hands out every frame queued now.
//!
//! Frames are read by `recvmmsg(2)`, up to [`RX_BATCH`] per call with their
//! kernel receive timestamps (SO_TIMESTAMPNS), into buffers the bus owns (no
//! allocation). A batch shorter than [`RX_BATCH`] means the queue was empty
//! when it was read, so [`CanBus::recv_queued`] needs no further read that
//! fails with EAGAIN: the sensor-triggered cycle's frame costs one system
//! call, as a blocking `read` would.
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

/// Frames one `recvmmsg(2)` takes at most.
pub const RX_BATCH: usize = 8;

/// Room for one frame's control messages: SO_TIMESTAMPNS's `timespec` takes
/// `CMSG_SPACE(16)` = 32 bytes on 64-bit Linux; a larger message would be
/// cut (MSG_CTRUNC) and the frame refused.
const RX_CTRL_BYTES: usize = 64;

/// A control-message buffer, aligned for `cmsghdr`.
#[repr(C, align(8))]
#[derive(Clone, Copy)]
struct CtrlBuf([u8; RX_CTRL_BYTES]);

/// The frames of the last `recvmmsg` not yet handed out, in the bus's own
/// buffers (a classic frame fills the first `CAN_MTU` bytes of its slot).
struct RxQueue {
    raw: [libc::canfd_frame; RX_BATCH],
    ctrl: [CtrlBuf; RX_BATCH],
    /// Bytes the kernel delivered (the frame's real size, MSG_TRUNC).
    len: [usize; RX_BATCH],
    /// The message's flags (MSG_CTRUNC).
    flags: [i32; RX_BATCH],
    /// Bytes of control messages.
    ctrl_len: [usize; RX_BATCH],
    /// Slots the last read filled.
    filled: usize,
    /// The next slot to hand out.
    next: usize,
}

impl std::fmt::Debug for RxQueue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RxQueue")
            .field("filled", &self.filled)
            .field("next", &self.next)
            .finish()
    }
}

impl RxQueue {
    fn new() -> Box<Self> {
        // SAFETY: every field is plain data (integers and byte arrays), for
        // which all zeroes is a valid value.
        Box::new(unsafe { std::mem::zeroed() })
    }

    /// Read up to [`RX_BATCH`] frames without blocking into the slots:
    /// how many (> 0), or the error (WouldBlock: none queued).
    fn fill(&mut self, fd: std::os::fd::RawFd) -> io::Result<usize> {
        // SAFETY (both): iovec and mmsghdr are plain data; all zeroes is valid.
        let mut iov: [libc::iovec; RX_BATCH] = unsafe { std::mem::zeroed() };
        let mut hdr: [libc::mmsghdr; RX_BATCH] = unsafe { std::mem::zeroed() };
        for i in 0..RX_BATCH {
            iov[i] = libc::iovec {
                iov_base: (&mut self.raw[i] as *mut libc::canfd_frame).cast(),
                iov_len: std::mem::size_of::<libc::canfd_frame>(),
            };
            let m = &mut hdr[i].msg_hdr;
            m.msg_iov = &mut iov[i];
            m.msg_iovlen = 1;
            m.msg_control = self.ctrl[i].0.as_mut_ptr().cast();
            m.msg_controllen = RX_CTRL_BYTES as _;
        }
        let n = loop {
            // SAFETY: `hdr` holds RX_BATCH valid message headers, each with
            // one iovec over its own slot and its own control buffer, all of
            // which outlive the call; no timeout.
            let n = unsafe {
                libc::recvmmsg(
                    fd,
                    hdr.as_mut_ptr(),
                    RX_BATCH as libc::c_uint,
                    libc::MSG_DONTWAIT | libc::MSG_TRUNC,
                    std::ptr::null_mut(),
                )
            };
            if n >= 0 {
                break n as usize;
            }
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(e);
            }
        };
        for (i, h) in hdr.iter().enumerate().take(n) {
            self.len[i] = h.msg_len as usize;
            self.flags[i] = h.msg_hdr.msg_flags;
            self.ctrl_len[i] = h.msg_hdr.msg_controllen as _;
        }
        (self.filled, self.next) = (n, 0);
        Ok(n)
    }

    /// Slot `i`'s kernel receive time (SO_TIMESTAMPNS, CLOCK_REALTIME), ns
    /// since the epoch, if it carries one.
    fn stamp_ns(&self, i: usize) -> Option<i64> {
        // SAFETY: msghdr is plain data; only its control fields are used.
        let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
        msg.msg_control = self.ctrl[i].0.as_ptr() as *mut libc::c_void;
        msg.msg_controllen = self.ctrl_len[i] as _;
        // SAFETY: `msg` describes the slot's control buffer as the kernel
        // filled it (`ctrl_len` bytes); CMSG_FIRSTHDR/NXTHDR stay inside it.
        let mut c = unsafe { libc::CMSG_FIRSTHDR(&msg) };
        // SAFETY: a constant computation on a size.
        let min_len = unsafe { libc::CMSG_LEN(std::mem::size_of::<libc::timespec>() as u32) };
        while !c.is_null() {
            // SAFETY: `c` points at a complete cmsghdr inside the buffer.
            let h = unsafe { &*c };
            if h.cmsg_level == libc::SOL_SOCKET
                && h.cmsg_type == libc::SCM_TIMESTAMPNS
                && h.cmsg_len as usize >= min_len as usize
            {
                // SAFETY: the message holds a whole timespec (cmsg_len).
                let ts: libc::timespec =
                    unsafe { std::ptr::read_unaligned(libc::CMSG_DATA(c).cast()) };
                let ns = ts.tv_sec * 1_000_000_000 + ts.tv_nsec;
                return (ns >= 0).then_some(ns);
            }
            // SAFETY: as for CMSG_FIRSTHDR.
            c = unsafe { libc::CMSG_NXTHDR(&msg, c) };
        }
        None
    }

    /// Slot `i` as the socket's frame type: classic (`CAN_MTU` bytes) or, on
    /// an FD socket, FD (`CANFD_MTU`); any other size is refused.
    fn frame(&self, i: usize, fd_socket: bool) -> Option<CanAnyFrame> {
        let raw = &self.raw[i];
        match self.len[i] {
            libc::CAN_MTU => {
                // SAFETY: a classic frame is the first CAN_MTU bytes of the
                // slot, laid out as can_frame (the kernel ABI), all written.
                let classic: libc::can_frame =
                    unsafe { std::ptr::read_unaligned((raw as *const libc::canfd_frame).cast()) };
                Some(CanFrame::from(classic).into())
            }
            libc::CANFD_MTU if fd_socket => Some(CanFdFrame::from(*raw).into()),
            _ => None,
        }
    }
}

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
    rx: Box<RxQueue>,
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
            rx: RxQueue::new(),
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
            if let Some(f) = self.next_buffered()? {
                return Ok(Some(f));
            }
            match self.rx.fill(self.raw_fd()) {
                Ok(_) => {}
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) => return Err(LinkFault::from_io(&e)),
            }
        }
    }

    /// Every data frame queued now, in order, to `each`: the frames
    /// [`recv`](Self::recv) would return until `None`, in as few reads as
    /// that takes (a batch shorter than [`RX_BATCH`] ends it, without a read
    /// that fails with EAGAIN). On an error the frames after it stay queued
    /// for the next call.
    pub fn recv_queued(&mut self, mut each: impl FnMut(RxFrame)) -> Result<(), LinkFault> {
        // Left over from `recv` or an error: handed out first.
        while let Some(f) = self.next_buffered()? {
            each(f);
        }
        loop {
            let n = match self.rx.fill(self.raw_fd()) {
                Ok(n) => n,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) => return Err(LinkFault::from_io(&e)),
            };
            while let Some(f) = self.next_buffered()? {
                each(f);
            }
            if n < RX_BATCH {
                return Ok(());
            }
        }
    }

    /// The next data frame of the last read, if any is left: error frames
    /// are counted (a bus-off one returned as [`LinkFault::BusOff`]), remote
    /// frames and lengths the format does not have skipped.
    fn next_buffered(&mut self) -> Result<Option<RxFrame>, LinkFault> {
        while self.rx.next < self.rx.filled {
            let i = self.rx.next;
            self.rx.next += 1;
            // A frame whose control messages were cut, or of a size the
            // socket does not carry: refused, as the kernel never sends one.
            if self.rx.flags[i] & libc::MSG_CTRUNC != 0 {
                return Err(LinkFault::Os(libc::EIO));
            }
            let Some(frame) = self.rx.frame(i, self.is_fd()) else {
                return Err(LinkFault::Os(libc::EIO));
            };
            let rx_realtime_ns = self
                .rx
                .stamp_ns(i)
                .unwrap_or_else(super::clock::realtime_ns);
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
        Ok(None)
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

    /// A queue slot as the kernel fills it: `len` bytes of `raw`, with a
    /// SO_TIMESTAMPNS message of `stamp` if given.
    fn slot(
        q: &mut RxQueue,
        i: usize,
        raw: libc::canfd_frame,
        len: usize,
        stamp: Option<(i64, i64)>,
    ) {
        q.raw[i] = raw;
        q.len[i] = len;
        q.flags[i] = 0;
        q.ctrl[i] = CtrlBuf([0; RX_CTRL_BYTES]);
        q.ctrl_len[i] = 0;
        if let Some((sec, nsec)) = stamp {
            // SAFETY: as in `stamp_ns`: a msghdr over the slot's buffer,
            // which has room for one timespec message (CMSG_SPACE(16) = 32).
            unsafe {
                let mut msg: libc::msghdr = std::mem::zeroed();
                msg.msg_control = q.ctrl[i].0.as_mut_ptr().cast();
                msg.msg_controllen = RX_CTRL_BYTES as _;
                let c = libc::CMSG_FIRSTHDR(&msg);
                (*c).cmsg_level = libc::SOL_SOCKET;
                (*c).cmsg_type = libc::SCM_TIMESTAMPNS;
                (*c).cmsg_len = libc::CMSG_LEN(16) as _;
                let ts = libc::timespec {
                    tv_sec: sec,
                    tv_nsec: nsec,
                };
                std::ptr::write_unaligned(libc::CMSG_DATA(c).cast(), ts);
                q.ctrl_len[i] = libc::CMSG_SPACE(16) as usize;
            }
        }
    }

    fn raw(can_id: u32, data: &[u8]) -> libc::canfd_frame {
        // SAFETY: plain data.
        let mut f: libc::canfd_frame = unsafe { std::mem::zeroed() };
        f.can_id = can_id;
        f.len = data.len() as u8;
        f.data[..data.len()].copy_from_slice(data);
        f
    }

    #[test]
    fn received_slots_give_their_frame_and_kernel_time() {
        let mut q = RxQueue::new();
        slot(
            &mut q,
            0,
            raw(0x100, &[1, 2, 3, 4, 5, 6, 7, 8]),
            libc::CAN_MTU,
            Some((1_700_000_000, 123_456_789)),
        );
        assert_eq!(q.stamp_ns(0), Some(1_700_000_000_123_456_789));
        match q.frame(0, false) {
            Some(CanAnyFrame::Normal(d)) => {
                assert_eq!(
                    (d.raw_id(), d.data()),
                    (0x100, &[1, 2, 3, 4, 5, 6, 7, 8][..])
                )
            }
            f => panic!("{f:?}"),
        }
        // Without a timestamp message: none (the caller reads the clock).
        slot(&mut q, 1, raw(0x0A0, &[0; 8]), libc::CAN_MTU, None);
        assert_eq!(q.stamp_ns(1), None);
        // An FD frame only on an FD socket; other sizes never.
        slot(
            &mut q,
            2,
            raw(0x110, &[9; 48]),
            libc::CANFD_MTU,
            Some((1, 2)),
        );
        assert!(matches!(q.frame(2, true), Some(CanAnyFrame::Fd(d)) if d.data() == [9; 48]));
        assert!(q.frame(2, false).is_none());
        slot(&mut q, 3, raw(0x100, &[0; 8]), 20, None);
        assert!(q.frame(3, true).is_none());
        // Error and remote frames keep their kind.
        slot(
            &mut q,
            4,
            raw(libc::CAN_ERR_FLAG | CAN_ERR_BUSOFF, &[0; 8]),
            libc::CAN_MTU,
            None,
        );
        assert!(
            matches!(q.frame(4, false), Some(CanAnyFrame::Error(e)) if ErrorClass::of(e.error_bits()) == ErrorClass::BusOff)
        );
        slot(
            &mut q,
            5,
            raw(0x100 | libc::CAN_RTR_FLAG, &[]),
            libc::CAN_MTU,
            None,
        );
        assert!(matches!(q.frame(5, false), Some(CanAnyFrame::Remote(_))));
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
