//! Thread CPU time for the benchmarks' headline figures, shared by the bench targets that
//! include it with `#[path = "support/cpu_time.rs"] mod cpu_time;`. Robust to the machine being
//! shared: criterion's wall-clock figure grows with the load average on these 2-core machines,
//! the thread's CPU time much less.

/// Thread CPU time (s); NaN if the clock cannot be read.
pub fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid pointer to a timespec; CLOCK_THREAD_CPUTIME_ID is supported on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}
