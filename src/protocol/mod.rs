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
//! - Receiving: [`decode`] checks identifier, length and CRC; then feed
//!   [`Decoded::counter`] to the [`E2eRx`] of that identifier, and use the
//!   message only if both succeed.
//! - Identifiers: the `ID_*` constants (per-corner kinds add
//!   [`Corner::index`]), [`Message::id`], and [`identify`] for the reverse.
//!
//! Every frame is classic CAN, 8 bytes, little-endian signals; byte 7 is a
//! CRC-8 SAE J1850 over the identifier and bytes 0..=6, bits 52..56 an alive
//! counter 0..=14 (see [`e2e`]).
//!
//! Must not: allocate or panic in [`encode`]/[`decode`] (they run in the
//! 1 kHz cycle), read clocks, or do I/O. Offline tooling ([`dbc`],
//! [`candump`]) may allocate.

pub mod budget;
pub mod candump;
pub mod codec;
pub mod dbc;
pub mod e2e;
pub mod layout;
pub mod messages;

pub use codec::{decode, encode, frame_crc, DecodeError, Decoded, Frame, PA_PER_BAR};
pub use e2e::{crc8_j1850, crc8_j1850_bytes, AliveCounter, E2eError, E2eRx};
pub use layout::{message_spec, signals, MessageSpec, SignalSpec};
pub use messages::*;

/// The protocol's DBC file, `config/hps.dbc`.
pub const HPS_DBC: &str = include_str!("../../config/hps.dbc");
