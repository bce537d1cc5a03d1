//! Ride metrics (placeholder until the metrics module lands).
