//! # hps-hil — the bench for hpsd
//!
//! The hydropneumatic quarter-car plant ([`model`]), the roads that excite it
//! ([`road`]), the ride metrics of ISO 2631-1 ([`metrics`]), the scenarios
//! ([`scenario`]), and the two processes built on them: `hps-plant` (the plant
//! in real time on a CAN bus) and `hps-sim` (plant and controller in lockstep,
//! offline). A full-car scenario's manoeuvre (a_y, a_x over time) is data in
//! its file ([`scenario::manoeuvre`]). [`fullsim`] runs the full
//! car offline. [`plots`] draws the figures of a scenario's runs as SVG;
//! [`phase`] puts the HIL plant's samples half a period before the
//! controller's ticks; [`rtplant`] is the HIL plant's real-time loop on a
//! CAN socket, for either car. [`bound`] computes the best ride/road-holding
//! trade-off of an ideal force actuator on an ISO 8608 road (H2 norms, LQR).
//! [`tune`] searches a controller family's weights on the simulation over a
//! training set and keeps the Pareto set (`hps-tune`, sharded for a batch
//! scheduler). [`replay`] feeds a recorded bus log through the controller
//! core and compares its commands with the recorded ones (`hps-replay`: a
//! car's log made a regression test). [`roads`] runs a quarter-car ISO 8608
//! scenario over many road realisations (seeds) and judges each variant
//! against the passive car over the ensemble (`hps-sim roads`).
pub mod bench;
pub mod bound;
pub mod cli;
pub mod fullsim;
pub mod lqg;
pub mod metrics;
pub mod model;
pub mod output;
pub mod phase;
pub mod plants;
pub mod plots;
pub mod reach;
pub mod replay;
pub mod road;
pub mod roads;
pub mod rtplant;
pub mod scenario;
pub mod sim;
pub mod tune;
