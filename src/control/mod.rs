//! Controller core (placeholder).
