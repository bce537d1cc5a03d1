//! The imperative shell: clocks, the fixed-rate cycle and the CAN bus.
//!
//! Only this module (and the binaries) read a clock, sleep or touch a socket.
//! [`clock`] wraps CLOCK_MONOTONIC and absolute-deadline sleeps, [`cycle`] keeps
//! a fixed rate on absolute deadlines (`next += period`, overruns counted and
//! skipped, never drifting), [`bus`] is a non-blocking SocketCAN socket with
//! kernel receive timestamps and errors that tell the user what to do.
//! [`notify`] tells systemd (`Type=notify`) readiness, state and liveness;
//! [`journal`] logs to journald without blocking the thread that logs.
pub mod bus;
pub mod clock;
pub mod cycle;
pub mod daemon;
pub mod journal;
pub mod notify;
pub mod realtime;
pub mod stats;
