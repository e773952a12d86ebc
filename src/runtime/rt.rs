//! Real-time options of `run`: SCHED_FIFO priority, CPU affinity, `mlockall`. Each option that
//! is configured must succeed; a missing permission is an error that says which capability or
//! limit is needed (the caller exits 5). Nothing is silently ignored.

use crate::config::RealtimeConfig;

/// A real-time option that could not be applied.
#[derive(Debug, thiserror::Error)]
#[error("{option}: {source}{hint}")]
pub struct RtError {
    /// Which option.
    pub option: &'static str,
    /// The OS error.
    #[source]
    pub source: std::io::Error,
    /// What is needed, when it is a permission problem.
    pub hint: &'static str,
}

fn check(rc: libc::c_int, option: &'static str, perm_hint: &'static str) -> Result<(), RtError> {
    if rc == 0 {
        return Ok(());
    }
    let source = std::io::Error::last_os_error();
    let hint = match source.raw_os_error() {
        Some(libc::EPERM) | Some(libc::EACCES) | Some(libc::ENOMEM) => perm_hint,
        _ => "",
    };
    Err(RtError {
        option,
        source,
        hint,
    })
}

/// Apply the configured options to the calling thread / process; returns what was applied.
pub fn apply(cfg: &RealtimeConfig) -> Result<Vec<String>, RtError> {
    let mut done = Vec::new();
    if let Some(cpus) = &cfg.cpu_affinity {
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET only writes inside it
        // (cpus were validated < 1024 = CPU_SETSIZE).
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &c in cpus {
                libc::CPU_SET(c, &mut set);
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        check(
            rc,
            "realtime.cpu_affinity",
            " (is every listed CPU online and allowed by the cgroup/cpuset?)",
        )?;
        done.push(format!("cpu affinity {cpus:?}"));
    }
    if let Some(prio) = cfg.sched_fifo_priority {
        let param = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: plain syscall on the calling thread with a valid param struct.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        check(rc, "realtime.sched_fifo_priority", " (needs CAP_SYS_NICE or an RLIMIT_RTPRIO >= the priority; systemd: AmbientCapabilities=CAP_SYS_NICE or LimitRTPRIO=)")?;
        done.push(format!("SCHED_FIFO priority {prio}"));
    }
    if cfg.mlockall {
        // SAFETY: plain syscall.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        check(rc, "realtime.mlockall", " (needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK; systemd: LimitMEMLOCK=infinity)")?;
        done.push("mlockall".into());
    }
    Ok(done)
}
