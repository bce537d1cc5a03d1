//! End-to-end protection: CRC-8 SAE J1850 and the 4-bit alive counter.
//!
//! Every frame of the protocol, classic or CAN FD, of `len` payload bytes
//! carries a CRC in its last byte, `len - 1`, and an alive counter in the
//! high nibble of byte `len - 2` (AUTOSAR E2E Profile-1 style). For the
//! classic 8-byte frames that is byte 7 and bits 52..56; for the full car's
//! 12-byte FD frames byte 11 and bits 84..88, for the 48-byte one byte 47 and
//! bits 372..376.
//!
//! - [`crc8_j1850`]: polynomial 0x1D, init 0xFF, final XOR 0xFF, over the
//!   2-byte data ID (the CAN identifier, **low byte first**) followed by the
//!   payload bytes `0..len-1`, i.e. everything except the CRC byte itself.
//! - [`AliveCounter`]: the sender side; yields 0, 1, …, 14, 0, … (15 is never
//!   sent).
//! - [`E2eRx`]: the receiver side; classifies each received counter as fresh,
//!   invalid (15), repeated (stale) or a jump (frames lost).
//!
//! This module only computes and classifies; it keeps no clock and does no
//! I/O. Timeouts (a run of missing or invalid frames) belong to the caller.

use thiserror::Error;

/// Polynomial of CRC-8 SAE J1850 (x^8 + x^4 + x^3 + x^2 + 1).
pub const CRC8_J1850_POLY: u8 = 0x1D;
/// Initial value of the CRC register.
pub const CRC8_J1850_INIT: u8 = 0xFF;
/// Value XORed into the register at the end.
pub const CRC8_J1850_XOR_OUT: u8 = 0xFF;

/// The largest counter value ever sent; counters wrap from here to 0.
pub const COUNTER_MAX: u8 = 14;
/// Number of distinct valid counter values (0..=14).
pub const COUNTER_MODULUS: u8 = COUNTER_MAX + 1;

/// Lookup table for CRC-8 SAE J1850, computed at compile time.
const CRC8_TABLE: [u8; 256] = build_table();

const fn build_table() -> [u8; 256] {
    let mut table = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = i as u8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ CRC8_J1850_POLY
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

/// Plain CRC-8 SAE J1850 over `bytes` (no data ID).
///
/// The standard check value holds: `crc8_j1850_bytes(b"123456789") == 0x4B`.
pub fn crc8_j1850_bytes(bytes: &[u8]) -> u8 {
    crc8_update(CRC8_J1850_INIT, bytes) ^ CRC8_J1850_XOR_OUT
}

fn crc8_update(mut crc: u8, bytes: &[u8]) -> u8 {
    for &b in bytes {
        crc = CRC8_TABLE[usize::from(crc ^ b)];
    }
    crc
}

/// CRC-8 SAE J1850 of a frame: over the data ID (`data_id` low byte, then
/// high byte) followed by all of `payload`.
///
/// `payload` is the frame's data **without** the CRC byte: for a frame of
/// `len` bytes pass `&data[..len - 1]` (`&data[..7]` for the classic ones).
pub fn crc8_j1850(data_id: u16, payload: &[u8]) -> u8 {
    let crc = crc8_update(CRC8_J1850_INIT, &data_id.to_le_bytes());
    crc8_update(crc, payload) ^ CRC8_J1850_XOR_OUT
}

/// Sender-side alive counter: 0, 1, …, 14, 0, …; 15 is never produced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AliveCounter {
    next: u8,
}

impl AliveCounter {
    /// A counter whose first value is 0.
    pub const fn new() -> Self {
        Self { next: 0 }
    }

    /// The counter value for the next frame; advances the counter.
    ///
    /// The counter never ends, so this is deliberately not an `Iterator`.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> u8 {
        let value = self.next;
        self.next = if value >= COUNTER_MAX { 0 } else { value + 1 };
        value
    }
}

/// Why a received counter was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum E2eError {
    /// The counter is outside 0..=14 (15 is never sent).
    #[error("invalid alive counter {0} (valid: 0..=14)")]
    InvalidCounter(u8),
    /// The same counter as the last accepted frame: the sender is stuck or
    /// the frame was repeated.
    #[error("repeated alive counter {0} (stale frame)")]
    Repeated(u8),
    /// The counter advanced by more than the allowed maximum: frames were
    /// lost (or arrived out of order).
    #[error("alive counter jumped from {last} to {got} (delta {delta} > max {max_jump})")]
    Jump {
        /// Last accepted counter.
        last: u8,
        /// Counter just received.
        got: u8,
        /// `(got - last) mod 15`, in 1..=14.
        delta: u8,
        /// The configured maximum accepted delta.
        max_jump: u8,
    },
}

/// Receiver-side counter check for one message (one CAN ID).
///
/// The rule, with `delta = (counter - last) mod 15` and `last` the counter of
/// the last accepted frame:
///
/// - `counter > 14` → [`E2eError::InvalidCounter`]; the state is unchanged.
/// - the first counter after [`new`](Self::new) or [`reset`](Self::reset) is
///   accepted and becomes `last`.
/// - `delta == 0` → [`E2eError::Repeated`] (stale); the state is unchanged.
/// - `1 <= delta <= max_jump` → accepted; `last = counter`.
/// - `delta > max_jump` → [`E2eError::Jump`], the frame is rejected, and its
///   counter is kept as a *candidate*; `last` stays. The next frame is
///   accepted if it follows `last` (the jumped frame was a stray one: a
///   spoofed, replayed or out-of-order copy, so one stray frame costs exactly
///   one rejection and no genuine frame), or if it follows the candidate (the
///   sender really moved on: frames were lost, and the receiver
///   resynchronises to it). Either way a jump costs one rejected frame.
///
/// `max_jump == 1` accepts only consecutive counters (no frame may be lost);
/// `max_jump == 3` tolerates two lost frames in a row. `max_jump` is clamped
/// to 1..=14.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct E2eRx {
    max_jump: u8,
    last: Option<u8>,
    candidate: Option<u8>,
}

impl E2eRx {
    /// A checker accepting counter deltas up to `max_jump` (clamped to 1..=14).
    pub fn new(max_jump: u8) -> Self {
        Self {
            max_jump: max_jump.clamp(1, COUNTER_MAX),
            last: None,
            candidate: None,
        }
    }

    /// The effective maximum accepted delta.
    pub fn max_jump(&self) -> u8 {
        self.max_jump
    }

    /// The counter of the last accepted frame (`None` after a reset).
    pub fn last(&self) -> Option<u8> {
        self.last
    }

    /// Forgets the last counter; the next valid counter is accepted.
    pub fn reset(&mut self) {
        self.last = None;
        self.candidate = None;
    }

    /// Classifies `counter` according to the rule in the type documentation.
    pub fn check(&mut self, counter: u8) -> Result<(), E2eError> {
        if counter > COUNTER_MAX {
            return Err(E2eError::InvalidCounter(counter));
        }
        let Some(last) = self.last else {
            self.last = Some(counter);
            return Ok(());
        };
        let delta = (counter + COUNTER_MODULUS - last) % COUNTER_MODULUS;
        if delta == 0 {
            return Err(E2eError::Repeated(counter));
        }
        let follows = |from: u8| {
            let d = (counter + COUNTER_MODULUS - from) % COUNTER_MODULUS;
            d != 0 && d <= self.max_jump
        };
        if delta <= self.max_jump || self.candidate.is_some_and(follows) {
            self.last = Some(counter);
            self.candidate = None;
            return Ok(());
        }
        self.candidate = Some(counter);
        Err(E2eError::Jump {
            last,
            got: counter,
            delta,
            max_jump: self.max_jump,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bit-by-bit reference, independent of the table.
    fn crc_bitwise(bytes: &[u8]) -> u8 {
        let mut crc: u8 = 0xFF;
        for &b in bytes {
            crc ^= b;
            for _ in 0..8 {
                crc = if crc & 0x80 != 0 {
                    (crc << 1) ^ 0x1D
                } else {
                    crc << 1
                };
            }
        }
        crc ^ 0xFF
    }

    #[test]
    fn j1850_check_value() {
        assert_eq!(crc8_j1850_bytes(b"123456789"), 0x4B);
    }

    #[test]
    fn j1850_autosar_known_answers() {
        // Test vectors of the AUTOSAR CRC library specification (SAE J1850).
        let cases: [(&[u8], u8); 7] = [
            (&[0x00, 0x00, 0x00, 0x00], 0x59),
            (&[0xF2, 0x01, 0x83], 0x37),
            (&[0x0F, 0xAA, 0x00, 0x55], 0x79),
            (&[0x00, 0xFF, 0x55, 0x11], 0xB8),
            (
                &[0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF],
                0xCB,
            ),
            (&[0x92, 0x6B, 0x55], 0x8C),
            (&[0xFF, 0xFF, 0xFF, 0xFF], 0x74),
        ];
        for (data, want) in cases {
            assert_eq!(crc8_j1850_bytes(data), want, "data {data:02X?}");
        }
    }

    #[test]
    fn table_matches_bitwise_reference() {
        let data: Vec<u8> = (0..=255u8).collect();
        for len in [0, 1, 2, 7, 9, 256] {
            assert_eq!(crc8_j1850_bytes(&data[..len]), crc_bitwise(&data[..len]));
        }
    }

    #[test]
    fn data_id_is_prepended_low_byte_first() {
        let payload = [0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77];
        let mut joined = vec![0x20, 0x01];
        joined.extend_from_slice(&payload);
        assert_eq!(crc8_j1850(0x120, &payload), crc_bitwise(&joined));
        // The byte order of the data ID matters.
        assert_ne!(crc8_j1850(0x120, &payload), crc8_j1850(0x2001, &payload));
    }

    #[test]
    fn alive_counter_wraps_at_14() {
        let mut c = AliveCounter::new();
        let seq: Vec<u8> = (0..32).map(|_| c.next()).collect();
        let want: Vec<u8> = (0..32).map(|i| (i % 15) as u8).collect();
        assert_eq!(seq, want);
        assert!(!seq.contains(&15));
    }

    #[test]
    fn rx_accepts_sequence_across_wrap() {
        let mut rx = E2eRx::new(1);
        let mut tx = AliveCounter::new();
        for _ in 0..40 {
            assert_eq!(rx.check(tx.next()), Ok(()));
        }
    }

    #[test]
    fn rx_first_frame_after_reset_is_accepted() {
        let mut rx = E2eRx::new(1);
        assert_eq!(rx.check(9), Ok(()));
        rx.reset();
        assert_eq!(rx.last(), None);
        assert_eq!(rx.check(3), Ok(()));
        assert_eq!(rx.check(4), Ok(()));
    }

    #[test]
    fn rx_rejects_counter_15_without_state_change() {
        let mut rx = E2eRx::new(2);
        assert_eq!(rx.check(15), Err(E2eError::InvalidCounter(15)));
        assert_eq!(rx.last(), None);
        assert_eq!(rx.check(5), Ok(()));
        assert_eq!(rx.check(15), Err(E2eError::InvalidCounter(15)));
        assert_eq!(rx.check(6), Ok(()));
    }

    #[test]
    fn rx_rejects_repeat() {
        let mut rx = E2eRx::new(3);
        assert_eq!(rx.check(7), Ok(()));
        assert_eq!(rx.check(7), Err(E2eError::Repeated(7)));
        assert_eq!(rx.check(8), Ok(()));
    }

    #[test]
    fn rx_jump_classification_and_resync() {
        let mut rx = E2eRx::new(2);
        assert_eq!(rx.check(13), Ok(()));
        // 13 -> 1 is delta 3 modulo 15 (13, 14, 0, 1): two frames lost.
        assert_eq!(
            rx.check(1),
            Err(E2eError::Jump {
                last: 13,
                got: 1,
                delta: 3,
                max_jump: 2
            })
        );
        assert_eq!(rx.last(), Some(13), "a rejected frame is not accepted");
        // The sender moved on: the frame after the jumped one follows it and
        // is accepted; the receiver is resynchronised.
        assert_eq!(rx.check(2), Ok(()));
        assert_eq!(rx.last(), Some(2));
        // One lost frame is tolerated with max_jump 2, across the wrap too.
        assert_eq!(rx.check(4), Ok(()));
        let mut rx = E2eRx::new(2);
        assert_eq!(rx.check(14), Ok(()));
        assert_eq!(rx.check(1), Ok(()));
        assert_eq!(rx.last(), Some(1));
    }

    #[test]
    fn rx_a_stray_jumped_frame_costs_one_rejection_and_no_genuine_frame() {
        // A spoofed frame with a counter far ahead (the fault test's
        // counter jump) between two frames of the real sender.
        let mut rx = E2eRx::new(2);
        assert_eq!(rx.check(3), Ok(()));
        assert!(matches!(rx.check(8), Err(E2eError::Jump { .. })));
        // The real sender's next frame follows the last accepted one.
        assert_eq!(rx.check(4), Ok(()));
        assert_eq!(rx.last(), Some(4));
        assert_eq!(rx.check(5), Ok(()));
        // The candidate was dropped: a frame following the stray one is a
        // jump again, not a resynchronisation.
        assert!(matches!(rx.check(9), Err(E2eError::Jump { .. })));
        // A late copy of an older frame (one behind: delta 14) is rejected
        // once, and the sequence goes on.
        let mut rx = E2eRx::new(2);
        for c in 0..=6 {
            assert_eq!(rx.check(c), Ok(()));
        }
        assert!(matches!(rx.check(5), Err(E2eError::Jump { delta: 14, .. })));
        assert_eq!(rx.check(7), Ok(()));
    }

    #[test]
    fn rx_resynchronises_only_to_a_sender_that_stays_in_sequence() {
        let mut rx = E2eRx::new(1);
        assert_eq!(rx.check(0), Ok(()));
        // Two strays far from each other: neither follows the other.
        assert!(rx.check(5).is_err());
        assert!(rx.check(10).is_err());
        assert_eq!(rx.last(), Some(0));
        // A restarted sender: 10 was its first frame, 11 follows it.
        assert_eq!(rx.check(11), Ok(()));
        assert_eq!(rx.check(12), Ok(()));
        // A repeat of the candidate is no resynchronisation.
        let mut rx = E2eRx::new(1);
        assert_eq!(rx.check(0), Ok(()));
        assert!(rx.check(7).is_err());
        assert!(rx.check(7).is_err());
        assert_eq!(rx.check(1), Ok(()));
        // A reset drops the candidate too.
        let mut rx = E2eRx::new(1);
        assert_eq!(rx.check(0), Ok(()));
        assert!(rx.check(7).is_err());
        rx.reset();
        assert_eq!(rx.check(3), Ok(()));
        assert!(
            rx.check(8).is_err(),
            "8 follows the dropped candidate 7 only"
        );
    }

    #[test]
    fn rx_max_jump_is_clamped() {
        assert_eq!(E2eRx::new(0).max_jump(), 1);
        assert_eq!(E2eRx::new(200).max_jump(), 14);
        let mut rx = E2eRx::new(200);
        assert_eq!(rx.check(0), Ok(()));
        assert_eq!(rx.check(14), Ok(()));
        assert_eq!(rx.check(14), Err(E2eError::Repeated(14)));
    }
}
