//! # hps — controller for an active hydropneumatic suspension
//!
//! This crate is what ships to the car: the `hpsd` daemon and the library it is
//! built from. It is laid out as a functional core inside an imperative shell:
//!
//! - [`protocol`]: CAN frames <-> typed messages in SI units, checked against
//!   `config/hps.dbc`, with the E2E protection (CRC-8 SAE J1850 and alive
//!   counter).
//! - [`control`]: pure step functions — the PID on the strut stroke and the
//!   supervisor that owns the fail-safe. No I/O, no clock, no allocation.
//! - [`config`]: the daemon's TOML configuration, parsed and then validated.
//! - [`rt`]: the shell — the fixed-rate cycle on absolute deadlines and the
//!   SocketCAN bus.
//!
//! The HIL bench (`hil/`) uses this library; it never depends on the bench.
pub mod config;
pub mod control;
pub mod protocol;
pub mod rt;
