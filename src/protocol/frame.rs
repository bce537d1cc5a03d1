//! One CAN data frame, classic or FD, as a `Copy` value without allocation.
//!
//! [`Frame`] holds up to 64 payload bytes inline; [`Frame::payload`] is the
//! first `len` of them. A classic frame (ISO 11898-1 CBFF) carries 0..=8
//! bytes; a CAN FD frame (FBFF) one of the sixteen lengths its 4-bit DLC can
//! code ([`FD_LENGTHS`]: 0..=8, 12, 16, 20, 24, 32, 48, 64). The protocol's
//! frames all have standard 11-bit identifiers.
//!
//! Must not: allocate or panic (a hand-built frame with `len > 64` reads as
//! 64 bytes).

use std::fmt;
use std::hash::{Hash, Hasher};

/// Largest payload of any frame (CAN FD), bytes.
pub const MAX_PAYLOAD: usize = 64;

/// Payload length of each CAN FD DLC value 0..=15, bytes.
pub const FD_LENGTHS: [u8; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// The DLC that codes an FD payload of `len` bytes, if one does.
pub const fn fd_dlc(len: usize) -> Option<u8> {
    let mut dlc = 0;
    while dlc < FD_LENGTHS.len() {
        if FD_LENGTHS[dlc] as usize == len {
            return Some(dlc as u8);
        }
        dlc += 1;
    }
    None
}

/// Classic CAN or CAN FD.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrameFormat {
    /// Classic CAN data frame, 0..=8 bytes.
    Classic,
    /// CAN FD data frame (with bit-rate switch on the bus), a length of
    /// [`FD_LENGTHS`].
    Fd,
}

impl FrameFormat {
    /// Whether a payload of `len` bytes exists in this format.
    pub const fn valid_len(self, len: usize) -> bool {
        match self {
            FrameFormat::Classic => len <= 8,
            FrameFormat::Fd => fd_dlc(len).is_some(),
        }
    }
}

impl fmt::Display for FrameFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FrameFormat::Classic => "classic CAN",
            FrameFormat::Fd => "CAN FD",
        })
    }
}

/// A data frame with a standard 11-bit identifier, classic or FD.
///
/// Equality, hashing and `Debug` look at the identifier, the format and the
/// payload only, not at the bytes after `len`.
#[derive(Clone, Copy)]
pub struct Frame {
    /// 11-bit identifier.
    pub id: u32,
    /// Classic or FD.
    pub format: FrameFormat,
    /// Payload length, bytes (a length valid for `format`).
    pub len: u8,
    /// Payload in the first `len` bytes; the rest is zero.
    pub data: [u8; MAX_PAYLOAD],
}

impl Frame {
    /// A frame with `payload`, or `None` if `format` has no such length.
    pub fn new(id: u32, format: FrameFormat, payload: &[u8]) -> Option<Frame> {
        if !format.valid_len(payload.len()) {
            return None;
        }
        let mut data = [0; MAX_PAYLOAD];
        data[..payload.len()].copy_from_slice(payload);
        Some(Frame {
            id,
            format,
            // valid_len bounds the length by 64.
            len: payload.len() as u8,
            data,
        })
    }

    /// A classic 8-byte frame (the one-corner protocol's frames).
    pub fn classic(id: u32, payload: [u8; 8]) -> Frame {
        let mut data = [0; MAX_PAYLOAD];
        data[..8].copy_from_slice(&payload);
        Frame {
            id,
            format: FrameFormat::Classic,
            len: 8,
            data,
        }
    }

    /// The payload: the first `len` bytes (at most 64).
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len).min(MAX_PAYLOAD)]
    }

    /// The payload, writable.
    pub fn payload_mut(&mut self) -> &mut [u8] {
        &mut self.data[..usize::from(self.len).min(MAX_PAYLOAD)]
    }
}

impl PartialEq for Frame {
    fn eq(&self, other: &Self) -> bool {
        self.id == other.id && self.format == other.format && self.payload() == other.payload()
    }
}

impl Eq for Frame {}

impl Hash for Frame {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.id.hash(state);
        self.format.hash(state);
        self.payload().hash(state);
    }
}

impl fmt::Debug for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Frame")
            .field("id", &format_args!("{:#05x}", self.id))
            .field("format", &self.format)
            .field("payload", &format_args!("{:02X?}", self.payload()))
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fd_lengths_and_dlcs() {
        for (dlc, &len) in FD_LENGTHS.iter().enumerate() {
            assert_eq!(fd_dlc(len.into()), Some(dlc as u8));
        }
        for len in [9, 11, 13, 47, 63, 65, 1000] {
            assert_eq!(fd_dlc(len), None, "{len}");
            assert!(!FrameFormat::Fd.valid_len(len));
        }
        assert!(FrameFormat::Classic.valid_len(8));
        assert!(!FrameFormat::Classic.valid_len(9));
        assert!(!FrameFormat::Classic.valid_len(12));
        assert!(FrameFormat::Fd.valid_len(48));
    }

    #[test]
    fn constructors_and_payload() {
        let f = Frame::classic(0x100, [1, 2, 3, 4, 5, 6, 7, 8]);
        assert_eq!(f.payload(), [1, 2, 3, 4, 5, 6, 7, 8]);
        assert_eq!(
            Frame::new(0x100, FrameFormat::Classic, f.payload()),
            Some(f)
        );
        assert_eq!(Frame::new(0x100, FrameFormat::Classic, &[0; 9]), None);
        assert_eq!(Frame::new(0x110, FrameFormat::Fd, &[0; 13]), None);
        let fd = Frame::new(0x110, FrameFormat::Fd, &[0xAB; 48]).unwrap();
        assert_eq!(fd.payload().len(), 48);
        assert!(fd.data[48..].iter().all(|&b| b == 0));
        // Same bytes, other format: another frame.
        let short = Frame::new(0x100, FrameFormat::Fd, f.payload()).unwrap();
        assert_ne!(short, f);
        // Bytes after len do not count; a bogus len does not panic.
        let mut g = f;
        g.data[20] = 9;
        assert_eq!(g, f);
        g.len = 200;
        assert_eq!(g.payload().len(), 64);
        assert!(format!("{f:?}").contains("0x100"));
    }
}
