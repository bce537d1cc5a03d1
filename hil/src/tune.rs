//! The tuner behind `hps-tune`: a search of a controller family's design
//! weights on the nonlinear lockstep simulation ([`crate::sim`]), over a
//! training set of roads, speeds and payloads, keeping the Pareto set.
//!
//! - [`plan`]: the plan file (family, search axes, training cases), its
//!   candidates in a fixed order with stable indices, and its identity (a
//!   hash of everything that decides the results).
//! - [`family`]: what a controller family is ([`family::Family`]) and the
//!   registry ([`family::family`]); `skyhook` is the first.
//! - [`eval`]: every (candidate, case) pair run in parallel (rayon), the
//!   passive car once per case as the reference of the ratios; one shard
//!   (`index % count == k`) of the candidates at a time.
//! - [`result`]: shard and result files, [`result::merge`], the Pareto set
//!   and the chosen candidate, the CSV and the figure.
//! - [`check`]: the robustness check of a chosen design (sprung mass ±20 %,
//!   gas precharges ±15 %).
//!
//! The documentation for users is `docs/tuning.md`.
pub mod check;
pub mod eval;
pub mod family;
pub mod plan;
pub mod result;

use std::path::PathBuf;

// The errors' messages hold their causes, and no variant names a `source`:
// `hps_hil::cli::exit_code` prints an error's source chain after it, which
// would repeat them.

/// Why the tuner could not do what it was asked.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// A file could not be read or written.
    #[error("{}: {what}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        what: &'static str,
        /// What the file system said.
        error: std::io::Error,
    },
    /// Bad TOML or an unknown key in a plan file.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A value of a plan file out of range.
    #[error("{}: {key} = {value} is not allowed: {allowed}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The key (dotted, e.g. `axes.accel_gain_s2_m`, `cases[1].speed_m_s`).
        key: String,
        /// The value found.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A scenario of the training set.
    #[error("{0}")]
    Scenario(crate::scenario::ScenarioError),
    /// Plant parameters (the plan's, a case's or a perturbed set).
    #[error("{context}: {error}")]
    Params {
        /// Which parameter set.
        context: String,
        /// What is wrong with it.
        error: crate::model::params::ParamError,
    },
    /// A case's road.
    #[error("{context}: {error}")]
    Road {
        /// Which case.
        context: String,
        /// What is wrong with the road.
        error: crate::road::RoadError,
    },
    /// The controller configuration (the plan's base or a candidate's).
    #[error("{context}: {error}")]
    Config {
        /// Which configuration.
        context: String,
        /// What is wrong with it.
        error: hps::config::ConfigError,
    },
    /// A weight a family does not have, or a value it cannot use.
    #[error("family `{family}`: {message}")]
    Family {
        /// The family.
        family: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A `--shard K/N` that is not one.
    #[error("--shard {value}: {allowed}")]
    Shard {
        /// The argument as given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The simulation refused a run (its plant or its controller).
    #[error("case `{case}`: the run cannot start: {message}")]
    Run {
        /// The case.
        case: String,
        /// What the simulation said.
        message: String,
    },
    /// A passive baseline that cannot be the reference of a ratio.
    #[error("case `{case}`: {message}")]
    Baseline {
        /// The case.
        case: String,
        /// What is wrong.
        message: String,
    },
    /// A shard or result file that is not one, or does not fit the others.
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Shards that do not make a whole plan.
    #[error("merge: {0}")]
    Merge(String),
    /// A result and a plan that do not belong together, or a result
    /// without the design asked for.
    #[error("{0}")]
    Mismatch(String),
    /// A candidate whose controller the family cannot build.
    #[error("candidate {index} ({weights}) of {}: {error}", plan.display())]
    Controller {
        /// The candidate's index.
        index: usize,
        /// Its weights, `name=value, ...`.
        weights: String,
        /// The plan file.
        plan: PathBuf,
        /// What the family said.
        error: Box<TuneError>,
    },
    /// A candidate index that is not in the plan or the result.
    #[error("candidate {index}: {message}")]
    Candidate {
        /// The index asked for.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// The figure could not be drawn.
    #[error("{0}")]
    Plot(crate::plots::PlotError),
}

impl From<crate::scenario::ScenarioError> for TuneError {
    fn from(e: crate::scenario::ScenarioError) -> Self {
        TuneError::Scenario(e)
    }
}

impl From<crate::plots::PlotError> for TuneError {
    fn from(e: crate::plots::PlotError) -> Self {
        TuneError::Plot(e)
    }
}
