//! CAN protocol (placeholder until the protocol module lands).
