//! A SocketCAN socket for the cycle: non-blocking, kernel receive timestamps,
//! and errors that say what to do.
//!
//! Thin over the `socketcan` crate's blocking `CanSocket`. Receiving never
//! blocks the cycle: [`CanBus::recv`] returns `Ok(None)` when nothing is queued.
use crate::protocol::Frame;
use socketcan::{
    CanFrame, CanSocket, EmbeddedFrame, Frame as _, Socket, SocketOptions, StandardId,
};
use std::io;
use std::time::UNIX_EPOCH;

/// Bus errors.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The interface does not exist (ENODEV).
    #[error(
        "CAN interface `{iface}` does not exist (No such device); create it with: \
         sudo modprobe vcan && sudo ip link add dev {iface} type vcan && sudo ip link set {iface} up \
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
    /// Any other failure to open or configure the socket.
    #[error("cannot open CAN interface `{iface}`: {error}")]
    Open {
        /// Interface name.
        iface: String,
        /// The OS error (in the message, not chained).
        error: io::Error,
    },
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
    /// CAN identifier (11 or 29 bit).
    pub id: u32,
    /// Payload length, bytes.
    pub len: usize,
    /// Payload (first `len` bytes meaningful).
    pub data: [u8; 8],
    /// Kernel receive time (SO_TIMESTAMPNS, CLOCK_REALTIME), ns since the epoch.
    pub rx_realtime_ns: i64,
}

impl RxFrame {
    /// The payload.
    pub fn payload(&self) -> &[u8] {
        &self.data[..self.len]
    }
}

/// A non-blocking CAN socket.
#[derive(Debug)]
pub struct CanBus {
    sock: CanSocket,
    iface: String,
    /// Error frames seen (ignored beyond counting here).
    pub error_frames: u64,
}

impl CanBus {
    /// Open `iface` non-blocking with kernel receive timestamps.
    pub fn open(iface: &str) -> Result<Self, BusError> {
        let sock = CanSocket::open(iface).map_err(|error| {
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
            sock.set_nonblocking(true)?;
            sock.set_recv_timestamp(true)?;
            Ok(())
        };
        setup().map_err(|error| BusError::Open {
            iface: iface.to_string(),
            error,
        })?;
        Ok(Self {
            sock,
            iface: iface.to_string(),
            error_frames: 0,
        })
    }

    /// Interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// The next queued data frame, or `None` when the queue is empty.
    pub fn recv(&mut self) -> io::Result<Option<RxFrame>> {
        loop {
            let (frame, ts) = match self.sock.read_frame_with_timestamps() {
                Ok(x) => x,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) => return Err(e),
            };
            let rx_realtime_ns = ts
                .socket
                .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
                .map_or_else(super::clock::realtime_ns, |d| d.as_nanos() as i64);
            match frame {
                CanFrame::Data(d) => {
                    let payload = d.data();
                    let mut data = [0u8; 8];
                    let len = payload.len().min(8);
                    data[..len].copy_from_slice(&payload[..len]);
                    return Ok(Some(RxFrame {
                        id: d.raw_id(),
                        len,
                        data,
                        rx_realtime_ns,
                    }));
                }
                CanFrame::Error(_) => self.error_frames += 1,
                CanFrame::Remote(_) => {}
            }
        }
    }

    /// Send one frame (standard 11-bit ID).
    pub fn send(&self, frame: &Frame) -> io::Result<()> {
        let id = StandardId::new(frame.id as u16)
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "CAN id above 0x7FF"))?;
        let f = CanFrame::new(id, &frame.data)
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "bad CAN frame"))?;
        self.sock.write_frame(&f)
    }
}
