//! `hps-sim` (placeholder).
fn main() {}
