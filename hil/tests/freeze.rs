//! `hps-freeze` stops exactly the named thread of another process: the
//! watchdog test relies on the rest of hpsd (its notifier) running on.
//!
//! The target is a Python process whose thread `ticker` (prctl PR_SET_NAME)
//! counts while its main thread answers on stdin with the count. While
//! `ticker` is frozen the count must hold and the main thread must answer.
//!
//! ptrace of a process that is not our child needs CAP_SYS_PTRACE. As root
//! (CI) the freeze test runs; otherwise it is reported as ignored with the
//! reason in its name, so the skip shows in the test's own output line — and
//! under `CI=true` without root it fails instead, since CI must run it.
use libtest_mimic::{Arguments, Failed, Trial};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

const TARGET: &str = r#"
import ctypes, threading, time, sys
ticks = [0]
def tick():
    ctypes.CDLL(None).prctl(15, b"ticker", 0, 0, 0)
    while True:
        ticks[0] += 1
        time.sleep(0.002)
threading.Thread(target=tick, daemon=True).start()
print("ready", flush=True)
for line in sys.stdin:
    print(ticks[0], flush=True)
"#;

/// The count the target's main thread reports when asked.
fn ticks(stdin: &mut impl std::io::Write, out: &mut impl BufRead) -> u64 {
    writeln!(stdin).unwrap();
    stdin.flush().unwrap();
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    line.trim().parse().unwrap()
}

fn main() -> std::process::ExitCode {
    let args = Arguments::from_args();
    let root = unsafe { libc::geteuid() } == 0;
    let in_ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let freeze = if root {
        Trial::test(
            "freezes_only_the_named_thread",
            wrap(freezes_only_the_named_thread),
        )
    } else if in_ci {
        Trial::test("freezes_only_the_named_thread", || {
            Err("CI=true but not root: the ptrace freeze test must run in CI (as root)".into())
        })
    } else {
        Trial::test(
            "freezes_only_the_named_thread [SKIPPED: needs root (CAP_SYS_PTRACE)]",
            || Ok(()),
        )
        .with_ignored_flag(true)
    };
    let tests = vec![
        freeze,
        Trial::test(
            "names_the_threads_when_the_name_is_wrong",
            wrap(names_the_threads_when_the_name_is_wrong),
        ),
    ];
    libtest_mimic::run(&args, tests).exit_code()
}

/// A test body that asserts: libtest-mimic takes its panic as the failure.
fn wrap(f: fn()) -> impl FnOnce() -> Result<(), Failed> + Send + 'static {
    move || {
        f();
        Ok(())
    }
}

fn freezes_only_the_named_thread() {
    let mut child = Command::new("python3")
        .args(["-c", TARGET])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3");
    let mut stdin = child.stdin.take().unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "ready");
    std::thread::sleep(Duration::from_millis(100));

    let freeze = Command::new(env!("CARGO_BIN_EXE_hps-freeze"))
        .args([
            "--pid",
            &child.id().to_string(),
            "--thread",
            "ticker",
            "--seconds",
            "1.0",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .expect("hps-freeze");
    std::thread::sleep(Duration::from_millis(300));
    // Frozen: ticker's count holds, the main thread still answers.
    let a = ticks(&mut stdin, &mut out);
    std::thread::sleep(Duration::from_millis(300));
    let b = ticks(&mut stdin, &mut out);
    assert_eq!(a, b, "the frozen thread kept counting");

    let report = freeze.wait_with_output().unwrap();
    assert!(report.status.success(), "hps-freeze failed");
    let json = String::from_utf8(report.stdout).unwrap();
    assert!(json.contains("\"thread\":\"ticker\""), "{json}");
    assert!(json.contains("\"ended\":false"), "{json}");
    // Released: it counts again.
    std::thread::sleep(Duration::from_millis(200));
    let c = ticks(&mut stdin, &mut out);
    assert!(
        c > b + 10,
        "the thread did not run again after the freeze ({b} -> {c})"
    );
    child.kill().unwrap();
    child.wait().unwrap();
}

fn names_the_threads_when_the_name_is_wrong() {
    let me = std::process::id().to_string();
    let out = Command::new(env!("CARGO_BIN_EXE_hps-freeze"))
        .args(["--pid", &me, "--thread", "no-such-thread"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("has no thread named \"no-such-thread\""),
        "{err}"
    );
}
