//! Reading and writing `candump -L` log lines, e.g.
//! `(1700000000.123456) vcan0 100#0011223344556677` (classic) or
//! `(1700000000.123456) vcan0 110##1<96 hex digits>` (CAN FD).
//!
//! The frame part (`ID#DATA`, `ID##<flags>DATA`) is the format `cansend`
//! takes as well, and [`parse_frame`] accepts it on its own:
//! - 3 hex digits: standard id; 8 hex digits: extended id (29 bits);
//! - `ID#R` or `ID#R<len>`: remote frame;
//! - an 8-digit id with the error flag `0x20000000` set: error frame (the id
//!   keeps the error class bits, the data the error details);
//! - data bytes may be separated by `.` (cansend style);
//! - a trailing `_<dlc>` (len8_dlc of classic frames) is accepted and
//!   ignored;
//! - CAN FD: `##`, then one hex digit of flags ([`CANFD_BRS`] bit-rate
//!   switch, [`CANFD_ESI`] error state, [`CANFD_FDF`]; candump prints the low
//!   nibble of `canfd_frame.flags`), then 0 to
//!   64 data bytes of a length an FD DLC can code (candump prints the frame
//!   padded to its DLC's length, so any other length is an error).
//!
//! Offline tooling for logs and replays: allocates, not for the control cycle.
//!
//! # Why not `socketcan::dump`
//! The socketcan crate (already a dependency, for the sockets) has a candump
//! reader behind its `dump` feature, with CAN FD, error and remote frames
//! since 3.5, and a writer (`CanDumpRecord`'s `Display`). It does not fit
//! here:
//! - it reads a stream ([`std::io::BufRead`]) and has no entry for one line
//!   ([`parse_line`], which hps-replay and hps-report call per line of a log
//!   they read whole) or for the bare `ID#DATA` of `cansend` ([`parse_frame`]);
//! - its errors are kinds without the text at fault (`InvalidCanFrame`,
//!   `InvalidTimestamp`), while hps-replay prints one line per bad log line
//!   saying which field is wrong ([`CandumpError`] carries it) and replays
//!   the rest;
//! - it turns frames into socketcan's frame types; the protocol layer
//!   decodes its own [`Frame`] (with its E2E), so every use would convert;
//! - it rejects the `.` byte separators `cansend` accepts.

use std::fmt::Write as _;

use thiserror::Error;

use super::frame::{Frame, FrameFormat, MAX_PAYLOAD};

/// SocketCAN error-frame flag in the identifier.
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// Largest 29-bit identifier.
pub const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
/// CAN FD flag: the data phase was sent at the data bit rate (`linux/can.h`).
pub const CANFD_BRS: u8 = 0x01;
/// CAN FD flag: the sender is error passive (`linux/can.h`).
pub const CANFD_ESI: u8 = 0x02;
/// CAN FD flag: marks the frame as FD (`linux/can.h`, Linux 6.1 on); newer
/// kernels may report it, so candump can print `##5` for BRS.
pub const CANFD_FDF: u8 = 0x04;

/// What kind of frame a line holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// Data frame.
    Data,
    /// Remote transmission request with the requested length.
    Remote {
        /// Requested data length.
        len: u8,
    },
    /// Error frame (the identifier carries the error class).
    Error,
}

/// One parsed frame (`ID#DATA` or `ID##<flags>DATA`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TextFrame {
    /// Identifier without flags (for error frames: the error class bits).
    pub id: u32,
    /// Written with 8 hex digits (29-bit identifier).
    pub extended: bool,
    /// Data, remote or error frame (FD frames are always data frames).
    pub kind: FrameKind,
    /// Classic (`#`) or FD (`##`).
    pub format: FrameFormat,
    /// The FD flags digit ([`CANFD_BRS`], [`CANFD_ESI`]); 0 for classic.
    pub fd_flags: u8,
    /// Payload (empty for remote frames).
    pub data: Vec<u8>,
}

impl TextFrame {
    /// The protocol [`Frame`] of a data frame with a standard identifier,
    /// `None` for anything else.
    pub fn to_frame(&self) -> Option<Frame> {
        if self.kind != FrameKind::Data || self.extended {
            return None;
        }
        Frame::new(self.id, self.format, &self.data)
    }
}

/// One parsed `candump -L` line.
#[derive(Clone, Debug, PartialEq)]
pub struct LogLine {
    /// Reception time, s since the Unix epoch.
    pub time_s: f64,
    /// Interface name.
    pub iface: String,
    /// The frame.
    pub frame: TextFrame,
}

/// Why a line could not be parsed.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum CandumpError {
    /// The line does not have the three fields `(time) iface frame`.
    #[error("expected `(time) iface ID#DATA`, got {0:?}")]
    Shape(String),
    /// The timestamp is not `(seconds.fraction)`.
    #[error("bad timestamp {0:?}")]
    Time(String),
    /// The frame has no `#`.
    #[error("frame {0:?} has no '#'")]
    NoHash(String),
    /// The identifier is not 3 or 8 hex digits in range.
    #[error("bad CAN id {0:?} (3 hex digits standard, 8 extended)")]
    Id(String),
    /// The payload is not pairs of hex digits, or longer than 8 bytes.
    #[error("bad data {0:?} (up to 8 bytes as hex pairs)")]
    Data(String),
    /// A remote frame with a bad length.
    #[error("bad remote frame {0:?}")]
    Remote(String),
    /// A CAN FD frame without its flags digit, or with data not of an FD
    /// length (0..=8, 12, 16, 20, 24, 32, 48 or 64 bytes as hex pairs).
    #[error(
        "bad CAN FD frame {0:?} (ID##<flags digit><0..8, 12, 16, 20, 24, 32, 48 or 64 bytes>)"
    )]
    CanFd(String),
}

fn hex_byte(pair: &[u8]) -> Option<u8> {
    let s = std::str::from_utf8(pair).ok()?;
    u8::from_str_radix(s, 16).ok()
}

/// Hex pairs (`.` separators allowed) as bytes, if they are that and at
/// most `max` bytes.
fn hex_bytes(text: &str, max: usize) -> Option<Vec<u8>> {
    let digits: Vec<u8> = text.bytes().filter(|&b| b != b'.').collect();
    if !digits.len().is_multiple_of(2) || digits.len() > 2 * max {
        return None;
    }
    digits.chunks(2).map(hex_byte).collect()
}

/// Parses the `ID#DATA` or `ID##<flags>DATA` part (the `cansend` format).
pub fn parse_frame(s: &str) -> Result<TextFrame, CandumpError> {
    let Some((id_text, rest)) = s.split_once('#') else {
        return Err(CandumpError::NoHash(s.into()));
    };
    let hex_id = !id_text.is_empty() && id_text.bytes().all(|b| b.is_ascii_hexdigit());
    let raw_id = match (hex_id, id_text.len()) {
        (true, 3 | 8) => u32::from_str_radix(id_text, 16).ok(),
        _ => None,
    };
    let Some(raw_id) = raw_id else {
        return Err(CandumpError::Id(id_text.into()));
    };
    let extended = id_text.len() == 8;
    let error = extended && raw_id & CAN_ERR_FLAG != 0;
    let id = if error {
        raw_id & !CAN_ERR_FLAG
    } else {
        raw_id
    };
    if (!extended && id > 0x7FF) || id > CAN_EFF_MASK {
        return Err(CandumpError::Id(id_text.into()));
    }
    if let Some(fd) = rest.strip_prefix('#') {
        let fd_err = || CandumpError::CanFd(s.into());
        let mut chars = fd.chars();
        let flags = chars
            .next()
            .and_then(|c| c.to_digit(16))
            .ok_or_else(fd_err)?;
        let data = hex_bytes(chars.as_str(), MAX_PAYLOAD)
            .filter(|d| FrameFormat::Fd.valid_len(d.len()))
            .ok_or_else(fd_err)?;
        if error {
            return Err(fd_err());
        }
        return Ok(TextFrame {
            id,
            extended,
            kind: FrameKind::Data,
            format: FrameFormat::Fd,
            fd_flags: flags as u8,
            data,
        });
    }
    if let Some(len) = rest.strip_prefix(['R', 'r']) {
        let len = match len {
            "" => 0,
            l => match l.parse::<u8>() {
                Ok(n) if n <= 8 && l.len() == 1 => n,
                _ => return Err(CandumpError::Remote(s.into())),
            },
        };
        return Ok(TextFrame {
            id,
            extended,
            kind: FrameKind::Remote { len },
            format: FrameFormat::Classic,
            fd_flags: 0,
            data: Vec::new(),
        });
    }
    // A classic frame's DLC beyond its length: "_<hex digit>".
    let payload = match rest.split_once('_') {
        Some((p, dlc)) if dlc.len() == 1 && dlc.bytes().all(|b| b.is_ascii_hexdigit()) => p,
        Some(_) => return Err(CandumpError::Data(rest.into())),
        None => rest,
    };
    let data = hex_bytes(payload, 8).ok_or_else(|| CandumpError::Data(rest.into()))?;
    Ok(TextFrame {
        id,
        extended,
        kind: if error {
            FrameKind::Error
        } else {
            FrameKind::Data
        },
        format: FrameFormat::Classic,
        fd_flags: 0,
        data,
    })
}

/// Parses one `candump -L` line.
pub fn parse_line(line: &str) -> Result<LogLine, CandumpError> {
    let mut fields = line.split_whitespace();
    let (Some(time), Some(iface), Some(frame), None) =
        (fields.next(), fields.next(), fields.next(), fields.next())
    else {
        return Err(CandumpError::Shape(line.into()));
    };
    let time_s = time
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .filter(|t| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit() || b == b'.'))
        .and_then(|t| t.parse::<f64>().ok())
        .ok_or_else(|| CandumpError::Time(time.into()))?;
    Ok(LogLine {
        time_s,
        iface: iface.into(),
        frame: parse_frame(frame)?,
    })
}

/// Formats a data frame as a `candump -L` line: 6 decimals of seconds, the
/// id as 3 hex digits if it fits in 11 bits and 8 otherwise, uppercase hex;
/// an FD frame as `##` with the flags digit [`CANFD_BRS`] (the protocol's FD
/// frames are sent with bit-rate switch), as candump prints them.
pub fn format_line(time_s: f64, iface: &str, frame: &Frame) -> String {
    let data = frame.payload();
    let id = frame.id;
    let mut s = String::with_capacity(40 + 2 * data.len());
    // Writing into a String cannot fail.
    let _ = if id <= 0x7FF {
        write!(s, "({time_s:.6}) {iface} {id:03X}#")
    } else {
        write!(s, "({time_s:.6}) {iface} {id:08X}#")
    };
    if frame.format == FrameFormat::Fd {
        let _ = write!(s, "#{CANFD_BRS:X}");
    }
    for b in data {
        let _ = write!(s, "{b:02X}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_standard_data_frame() {
        let l = parse_line("(1700000000.123456) vcan0 100#0011223344556677").unwrap();
        assert!((l.time_s - 1_700_000_000.123456).abs() < 1e-6);
        assert_eq!(l.iface, "vcan0");
        let l = l.frame;
        assert_eq!((l.format, l.fd_flags), (FrameFormat::Classic, 0));
        assert_eq!(l.id, 0x100);
        assert_eq!(l.data, [0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77]);
        assert!(!l.extended);
        assert_eq!(l.kind, FrameKind::Data);
    }

    #[test]
    fn parses_extended_remote_error_and_empty() {
        let p = |s: &str| parse_line(s).map(|l| l.frame);
        let l = p("(0.5) can1 1ABCDEF0#ff").unwrap();
        assert_eq!(
            (l.id, l.extended, l.data.clone()),
            (0x1ABC_DEF0, true, vec![0xFF])
        );
        let l = p("(1.000000) vcan0 123#R").unwrap();
        assert_eq!(l.kind, FrameKind::Remote { len: 0 });
        let l = p("(1.000000) vcan0 123#R8").unwrap();
        assert_eq!(l.kind, FrameKind::Remote { len: 8 });
        assert!(l.data.is_empty());
        let l = p("(1.0) vcan0 20000004#0004000000000000").unwrap();
        assert_eq!((l.kind, l.id), (FrameKind::Error, 4));
        let l = p("(1.0) vcan0 7FF#").unwrap();
        assert!(l.data.is_empty());
        let f = parse_frame("0A0#11.22.33").unwrap();
        assert_eq!((f.id, f.data), (0xA0, vec![0x11, 0x22, 0x33]));
        let f = parse_frame("123#1122_9").unwrap();
        assert_eq!(f.data, [0x11, 0x22]);
    }

    #[test]
    fn rejects_malformed_lines() {
        let bad = [
            ("", CandumpError::Shape(String::new())),
            ("(1.0) vcan0", CandumpError::Shape("(1.0) vcan0".into())),
            ("1.0 vcan0 100#00", CandumpError::Time("1.0".into())),
            ("(x) vcan0 100#00", CandumpError::Time("(x)".into())),
            ("(1.0) vcan0 10000", CandumpError::NoHash("10000".into())),
            ("(1.0) vcan0 800#00", CandumpError::Id("800".into())),
            ("(1.0) vcan0 1000#00", CandumpError::Id("1000".into())),
            ("(1.0) vcan0 G00#00", CandumpError::Id("G00".into())),
            (
                "(1.0) vcan0 FFFFFFFF#00",
                CandumpError::Id("FFFFFFFF".into()),
            ),
            ("(1.0) vcan0 100#001", CandumpError::Data("001".into())),
            ("(1.0) vcan0 100#0g", CandumpError::Data("0g".into())),
            (
                "(1.0) vcan0 100#001122334455667788",
                CandumpError::Data("001122334455667788".into()),
            ),
            ("(1.0) vcan0 100#R9", CandumpError::Remote("100#R9".into())),
            ("(1.0) vcan0 100##", CandumpError::CanFd("100##".into())),
            (
                "(1.0) vcan0 100##G00",
                CandumpError::CanFd("100##G00".into()),
            ),
            // 9 bytes: no FD length.
            (
                "(1.0) vcan0 100##1001122334455667788",
                CandumpError::CanFd("100##1001122334455667788".into()),
            ),
            (
                "(1.0) vcan0 100##100a",
                CandumpError::CanFd("100##100a".into()),
            ),
        ];
        for (line, want) in bad {
            assert_eq!(parse_line(line), Err(want), "{line:?}");
        }
    }

    #[test]
    fn format_then_parse_round_trips() {
        let f = Frame::new(0x0A3, FrameFormat::Classic, &[0xDE, 0xAD, 0x01]).unwrap();
        let s = format_line(1_700_000_000.123456, "vcan0", &f);
        assert_eq!(s, "(1700000000.123456) vcan0 0A3#DEAD01");
        let l = parse_line(&s).unwrap().frame;
        assert_eq!((l.id, l.data.clone()), (0x0A3, vec![0xDE, 0xAD, 0x01]));
        assert_eq!(l.to_frame(), Some(f));
        let e = Frame::new(0x18DA_F110, FrameFormat::Classic, &[]).unwrap();
        let s = format_line(2.5, "can0", &e);
        assert_eq!(s, "(2.500000) can0 18DAF110#");
        let l = parse_line(&s).unwrap().frame;
        assert_eq!(l.id, 0x18DA_F110);
        assert_eq!(l.to_frame(), None, "extended ids are not protocol frames");
        let fd = Frame::new(0x110, FrameFormat::Fd, &[0xA5; 12]).unwrap();
        let s = format_line(3.0, "vcan0", &fd);
        assert_eq!(s, format!("(3.000000) vcan0 110##1{}", "A5".repeat(12)));
        assert_eq!(parse_line(&s).unwrap().frame.to_frame(), Some(fd));
    }

    #[test]
    fn parses_fd_lines_as_candump_prints_them() {
        // Lines as candump -L prints FD frames (can-utils lib.c
        // sprint_canframe: `##`, the low nibble of canfd_frame.flags, the
        // data padded to its DLC's length): a 48-byte frame with BRS, a
        // 12-byte one without, 3 bytes with BRS and ESI, and BRS with the
        // kernel's FDF mark.
        let sensors = "(1765872000.000123) vcan0 110##1\
                       000102030405060708090A0B0C0D0E0F101112131415161718191A1B1C1D1E1F\
                       202122232425262728292A2B2C2D2E2F";
        let l = parse_line(sensors).unwrap_or_else(|e| panic!("{e}"));
        let want: Vec<u8> = (0..48).collect();
        assert_eq!(l.frame.format, FrameFormat::Fd);
        assert_eq!((l.frame.id, l.frame.fd_flags), (0x110, CANFD_BRS));
        assert_eq!(l.frame.data, want);
        let f = l.frame.to_frame().unwrap();
        assert_eq!((f.format, f.payload()), (FrameFormat::Fd, &want[..]));
        let l = parse_line("(1765872000.001000) vcan0 0B0##0112233445566778899AABBCC").unwrap();
        assert_eq!((l.frame.fd_flags, l.frame.data.len()), (0, 12));
        let l = parse_line("(1765872000.002000) vcan0 123##3112233").unwrap();
        assert_eq!(l.frame.fd_flags, CANFD_BRS | CANFD_ESI);
        assert_eq!(l.frame.data, [0x11, 0x22, 0x33]);
        let l = parse_line("(1765872000.003000) vcan0 310##5000102030405060708090A0B").unwrap();
        assert_eq!(l.frame.fd_flags, CANFD_FDF | CANFD_BRS);
        assert_eq!(l.frame.to_frame().map(|f| f.payload().len()), Some(12));
        // An FD frame without data, and with cansend's dots.
        assert!(parse_frame("110##1").unwrap().data.is_empty());
        assert_eq!(parse_frame("110##1.11.22").unwrap().data, [0x11, 0x22]);
    }
}
