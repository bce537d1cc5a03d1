//! CAN protocol: frames ↔ typed messages in SI units, with E2E protection.
//!
//! The frames are defined once, in `config/hps.dbc` (embedded as [`HPS_DBC`]).
//! The code's copy of that layout is the signal tables in [`layout`]; the
//! integration test `tests/protocol_dbc.rs` parses the DBC with [`dbc`] and
//! fails if the two differ in any identifier, length, start bit, size, byte
//! order, signedness, factor or offset, or if either has a signal the other
//! lacks. `tests/cantools_crosscheck.sh` additionally checks the codec
//! against python `cantools`.
//!
//! # Using it
//! - Sending: `encode(&msg, counter.next())` with one
//!   [`AliveCounter`] per message identifier, then put [`Frame`] on the bus.
//! - Receiving: [`decode`] checks identifier, format, length and CRC; then feed
//!   [`Decoded::counter`] to the [`E2eRx`] of that identifier, and use the
//!   message only if both succeed.
//! - Identifiers: the `ID_*` constants (per-corner kinds add
//!   [`Corner::index`]), [`Message::id`], and [`identify`] for the reverse.
//!
//! The one-corner frames are classic CAN, 8 bytes; the full car's are CAN FD
//! ([`FrameFormat::Fd`], 12 or 48 bytes), marked in the DBC with the
//! `VFrameFormat` attribute. All signals are little-endian. The last byte
//! of every frame is a CRC-8 SAE J1850 over the identifier and all bytes
//! before it, the high nibble of the byte before it an alive counter 0..=14
//! (for 8 bytes: byte 7, bits 52..56; see [`e2e`]). A frame of the wrong
//! format or length for its identifier is rejected ([`DecodeError::Format`],
//! [`DecodeError::Length`]).
//!
//! Must not: allocate or panic in [`encode`]/[`decode`] (they run in the
//! 1 kHz cycle), read clocks, or do I/O. Offline tooling ([`dbc`],
//! [`candump`]) may allocate.

pub mod budget;
pub mod candump;
pub mod codec;
pub mod dbc;
pub mod e2e;
pub mod frame;
pub mod layout;
pub mod messages;

pub use codec::{decode, encode, frame_crc, DecodeError, Decoded, PA_PER_BAR};
pub use e2e::{crc8_j1850, crc8_j1850_bytes, AliveCounter, E2eError, E2eRx};
pub use frame::{Frame, FrameFormat};
pub use layout::{message_spec, signals, MessageSpec, SignalSpec};
pub use messages::*;

/// The protocol's DBC file, `config/hps.dbc`.
pub const HPS_DBC: &str = include_str!("../../config/hps.dbc");
