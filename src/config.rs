//! Daemon configuration (placeholder).
