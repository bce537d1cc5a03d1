//! hpsd's command line on bad input: one clear line on stderr, a nonzero
//! exit, never a panic.
use std::io::Write;
use std::process::Command;

fn hpsd(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hpsd"))
        .args(args)
        .output()
        .expect("run hpsd");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn config_file(text: &str) -> tempfile_lite::TempFile {
    tempfile_lite::TempFile::with(text)
}

/// A tiny temp-file helper (no extra crates).
mod tempfile_lite {
    use std::path::PathBuf;
    pub struct TempFile(pub PathBuf);
    impl TempFile {
        pub fn with(text: &str) -> Self {
            use std::sync::atomic::{AtomicU32, Ordering};
            static N: AtomicU32 = AtomicU32::new(0);
            let p = std::env::temp_dir().join(format!(
                "hpsd-cli-{}-{}.toml",
                std::process::id(),
                N.fetch_add(1, Ordering::SeqCst)
            ));
            let mut f = std::fs::File::create(&p).unwrap();
            super::Write::write_all(&mut f, text.as_bytes()).unwrap();
            TempFile(p)
        }
        pub fn path(&self) -> &str {
            self.0.to_str().unwrap()
        }
    }
    impl Drop for TempFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
}

fn assert_one_line(stderr: &str) {
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "not one line: {stderr:?}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn unknown_key_is_one_line_naming_the_key() {
    let f = config_file("[cycle]\nrate_hz = 1000.0\nrate = 5\n");
    let (code, err) = hpsd(&["--config", f.path()]);
    assert_ne!(code, 0);
    assert_one_line(&err);
    assert!(err.contains("unknown key `cycle.rate`"), "{err}");
    assert!(err.contains(":3:1:"), "{err}");
    assert!(err.contains("rate_hz"), "{err}");
}

#[test]
fn out_of_range_value_is_one_line_with_the_allowed_range() {
    let f = config_file("[control.pid]\noutput_limit = 2.0\n");
    let (code, err) = hpsd(&["--config", f.path()]);
    assert_ne!(code, 0);
    assert_one_line(&err);
    assert!(
        err.contains("control.pid.output_limit = 2 is not allowed: greater than 0, at most 1"),
        "{err}"
    );
}

#[test]
fn missing_config_file_is_one_line() {
    let (code, err) = hpsd(&["--config", "/nonexistent/hpsd.toml"]);
    assert_ne!(code, 0);
    assert_one_line(&err);
    assert!(err.contains("/nonexistent/hpsd.toml"), "{err}");
}

#[test]
fn missing_interface_is_one_line_naming_it() {
    // Without CAN in the kernel this says so; with CAN but no such interface it
    // gives the commands that create it (asserted in the VM by tests/hil_vm.sh).
    let f = config_file("");
    let (code, err) = hpsd(&["--config", f.path(), "--interface", "vcan9"]);
    assert_ne!(code, 0);
    assert_one_line(&err);
    assert!(err.contains("`vcan9`"), "{err}");
}

#[test]
fn a_four_corner_config_checks_and_opens_an_fd_socket() {
    let f = config_file("[can]\nfd = true\ncorners = [0, 1, 2, 3]\n");
    let out = Command::new(env!("CARGO_BIN_EXE_hpsd"))
        .args(["--check-config", f.path()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("corners = [\n    0,\n    1,\n    2,\n    3,\n]"),
        "{text}"
    );
    // It gets as far as the bus: the FD socket on a missing interface.
    let (code, err) = hpsd(&["--config", f.path(), "--interface", "vcan9"]);
    assert_ne!(code, 0);
    assert_one_line(&err);
    assert!(err.contains("`vcan9`"), "{err}");
}

#[test]
fn check_config_prints_the_resolved_config() {
    let text = check_config("[cycle]\nrate_hz = 500.0\n");
    assert!(text.contains("rate_hz = 500.0"), "{text}");
    assert!(text.contains("kp = 4.6"), "{text}");
}

/// `hpsd --check-config` of a file with `text`: it succeeds; its stdout.
fn check_config(text: &str) -> String {
    let f = config_file(text);
    let out = Command::new(env!("CARGO_BIN_EXE_hpsd"))
        .args(["--check-config", f.path()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn check_config_prints_the_bus_budget_and_warns_over_the_limit() {
    let text = check_config("");
    assert!(
        text.contains(
            "# bus load: 57.2 % of 500000 bit/s worst case (47.1 % nominal), limit 60.0 %"
        ),
        "{text}"
    );
    assert!(text.contains("# ValveCommand"), "{text}");
    assert!(!text.contains("warning"), "{text}");
    // The output is still TOML: the budget lines are comments.
    toml::from_str::<toml::Table>(&text).expect("--check-config output parses as TOML");
    let text = check_config("[can]\nbus_load_warn = 0.5\n");
    assert!(
        text.contains("# warning: bus load 57.2 % is over can.bus_load_warn = 50.0 %"),
        "{text}"
    );
}

#[test]
fn check_config_of_the_full_car_reports_every_fd_layout() {
    let text = check_config("[can]\nfd = true\nbus_load_warn = 0.5\n");
    assert!(
        text.contains("CAN FD 500000 / 5000000 bit/s, layout d: one frame, 4 corners"),
        "{text}"
    );
    for layout in [
        "a: frame per corner",
        "b: per corner, p slow",
        "c: frame per axle",
    ] {
        assert_eq!(
            text.matches(layout).count(),
            2,
            "{layout} at 2 and 5 Mbit/s: {text}"
        );
    }
    assert!(text.contains("500k/2M:  48.7 %"), "{text}");
    assert!(
        text.contains("# bus load: 28.0 % worst case (24.1 % nominal), limit 50.0 %"),
        "{text}"
    );
    assert!(!text.contains("warning"), "{text}");
    assert!(text.contains("fd = true"), "{text}");
    toml::from_str::<toml::Table>(&text).expect("--check-config output parses as TOML");
    let text = check_config("[can]\nfd = true\ndata_bitrate_bps = 2000000\nbus_load_warn = 0.4\n");
    assert!(
        text.contains("# warning: bus load 48.7 % is over can.bus_load_warn = 40.0 %"),
        "{text}"
    );
    let (code, err) = hpsd(&[
        "--check-config",
        config_file("[can]\ndata_bitrate_bps = 2000000\n").path(),
    ]);
    assert_ne!(code, 0);
    assert_one_line(&err);
    assert!(
        err.contains("can.data_bitrate_bps = 2000000 is not allowed: only with can.fd = true"),
        "{err}"
    );
}

#[test]
fn check_config_into_a_closed_pipe_ends_quietly() {
    // The reader is gone before hpsd writes a byte, as with `| grep -q` when
    // grep has already matched: hpsd stops listing, with no panic and exit 0.
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_hpsd"))
        .args(["--check-config", "config/hpsd-fullcar.toml"])
        .stdout(writer)
        .output()
        .expect("run hpsd");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(0), "{stderr}");
}
