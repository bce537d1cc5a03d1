//! What the bench's binaries share at their edge: turning `run()`'s result
//! into an exit code, with an error printed as one line (`name: error: …`),
//! and the worker threads of `--jobs N`.
use anyhow::Context;
use std::process::ExitCode;

/// Exit 0 on `Ok`; on `Err`, print `NAME: error: <chain>` on one line to
/// stderr and exit 1.
pub fn exit_code(name: &str, result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// A rayon pool of `jobs` threads (`--jobs N`; None: rayon's default, the
/// CPUs available); `Some(0)` is an error.
pub fn pool(jobs: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    if jobs == Some(0) {
        anyhow::bail!("--jobs 0: at least one thread");
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .context("starting the worker threads")
}
