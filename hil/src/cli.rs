//! What the bench's binaries share at their edge: turning `run()`'s result
//! into an exit code, with an error printed as one line (`name: error: …`).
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
