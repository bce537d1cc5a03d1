//! Real-time shell (placeholder).
