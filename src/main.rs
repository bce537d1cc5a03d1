//! `hpsd` (placeholder).
fn main() {}
