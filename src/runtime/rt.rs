//! Real-time options of `run`: SCHED_FIFO priority, CPU affinity, `mlockall`. Each option that
//! is configured must succeed; a missing permission is an error that says which capability or
//! limit is needed (the caller exits 5). Nothing is silently ignored.

use serde::{Deserialize, Serialize};

/// `[realtime]`: options of `run`. Each one that is set must succeed, or `run` exits 5.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority 1..=99.
    pub sched_fifo_priority: Option<i32>,
    /// CPUs to pin the gateway thread to.
    pub cpu_affinity: Option<Vec<usize>>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub mlockall: bool,
    /// `SO_RCVBUF` of the receive sockets (bytes).
    pub rcvbuf_bytes: usize,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            sched_fifo_priority: None,
            cpu_affinity: None,
            mlockall: false,
            rcvbuf_bytes: 1 << 20,
        }
    }
}

impl RealtimeConfig {
    /// Check the ranges: the priority within 1..=99, a non-empty CPU list of numbers below
    /// 1024 (`CPU_SETSIZE`), the receive buffer within 4 KiB..=256 MiB. The error is the key
    /// inside `[realtime]` and what was expected.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if let Some(p) = self.sched_fifo_priority {
            if !(1..=99).contains(&p) {
                return Err(("sched_fifo_priority", format!("{p} is outside 1..=99")));
            }
        }
        if let Some(cpus) = &self.cpu_affinity {
            if cpus.is_empty() || cpus.iter().any(|&c| c >= 1024) {
                return Err((
                    "cpu_affinity",
                    "expected a non-empty list of CPU numbers < 1024".into(),
                ));
            }
        }
        if !(4096..=(256 << 20)).contains(&self.rcvbuf_bytes) {
            return Err((
                "rcvbuf_bytes",
                format!("{} is outside 4096..=268435456", self.rcvbuf_bytes),
            ));
        }
        Ok(())
    }
}

/// The CPUs of `cpus` this process may not run on: those outside its allowed set
/// (`sched_getaffinity`: online and permitted by the cgroup/cpuset), which is what [`apply`]'s
/// `sched_setaffinity` needs. Empty when the allowed set cannot be read.
pub fn unavailable_cpus(cpus: &[usize]) -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set, filled by the kernel; CPU_ISSET only
    // reads inside it (larger numbers are filtered out before it).
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        cpus.iter()
            .copied()
            .filter(|&c| c >= libc::CPU_SETSIZE as usize || !libc::CPU_ISSET(c, &set))
            .collect()
    }
}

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
