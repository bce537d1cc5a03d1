//! Real-time settings of the cycle thread: SCHED_FIFO priority, CPU affinity
//! and locked memory. Each is optional; one that the system refuses (no
//! CAP_SYS_NICE, RLIMIT_RTPRIO or RLIMIT_MEMLOCK too low, CPU absent) gives a
//! warning and the daemon runs on without it.
//!
//! Straight libc (`sched_setscheduler`, `sched_setaffinity`, `mlockall`),
//! not `nix` (all three) or `thread-priority` and `core_affinity` (one
//! each): each call is a few lines with its SAFETY note, and what this
//! module adds, the warning that says which limit refused and how to lift
//! it, a wrapper crate would not give.
use std::io;

/// What to ask for.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtSettings {
    /// SCHED_FIFO priority 1..=99 for the calling thread (None: normal policy).
    pub fifo_priority: Option<i32>,
    /// CPUs the calling thread may run on (empty: any).
    pub cpus: Vec<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE): no page faults in the cycle.
    pub lock_memory: bool,
}

/// Apply the settings to the calling thread; returns one warning per setting
/// that could not be applied.
pub fn apply(s: &RtSettings) -> Vec<String> {
    let mut warnings = Vec::new();
    if s.lock_memory {
        // SAFETY: mlockall has no memory-safety preconditions.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            warnings.push(format!(
                "cannot lock memory (mlockall: {}); raise LimitMEMLOCK or grant CAP_IPC_LOCK; running without it",
                io::Error::last_os_error()
            ));
        }
    }
    if !s.cpus.is_empty() {
        // SAFETY: cpu_set_t is plain data; CPU_SET writes inside it for
        // indices below CPU_SETSIZE, which the check guarantees.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &c in s.cpus.iter().filter(|&&c| c < libc::CPU_SETSIZE as usize) {
                libc::CPU_SET(c, &mut set);
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc != 0 {
            warnings.push(format!(
                "cannot pin the cycle to CPUs {:?} (sched_setaffinity: {}); running unpinned",
                s.cpus,
                io::Error::last_os_error()
            ));
        }
    }
    if let Some(prio) = s.fifo_priority {
        let param = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            warnings.push(format!(
                "cannot set SCHED_FIFO priority {prio} ({}); grant CAP_SYS_NICE or raise LimitRTPRIO; running at normal priority",
                io::Error::last_os_error()
            ));
        }
    }
    warnings
}
