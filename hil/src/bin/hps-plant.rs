//! `hps-plant` (placeholder).
fn main() {}
