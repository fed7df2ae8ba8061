//! The one module with `unsafe`: thin, checked wrappers over the Linux real-time syscalls
//! (`mlockall`, `sched_setscheduler`/`pthread_setschedparam`, `sched_setaffinity`,
//! `clock_gettime`/`clock_nanosleep` on `CLOCK_MONOTONIC`) and the SIGINT/SIGTERM flag.
//! Everything returns `Result<_, i32>` (the `errno`), nothing panics.
#![allow(unsafe_code)]

use core::sync::atomic::{AtomicBool, Ordering};

/// Set by the SIGINT/SIGTERM handler installed with [`install_stop_signals`].
pub static STOP_REQUESTED: AtomicBool = AtomicBool::new(false);

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

/// `CLOCK_MONOTONIC` now, in ns.
#[must_use]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux, so the
    // call cannot fail (and on failure `ts` stays zero, which is still a valid value).
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &raw mut ts);
    }
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Sleep until the absolute `CLOCK_MONOTONIC` time `deadline_ns` (`TIMER_ABSTIME`, retried on
/// `EINTR`). Returns at once if the deadline has passed.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec that outlives the call; the remaining-time pointer may be
        // null with TIMER_ABSTIME. clock_nanosleep returns the error number instead of setting errno.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &raw const ts,
                core::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page faults from swapping once the loop runs.
///
/// # Errors
/// `errno` (`EPERM`/`ENOMEM` without `CAP_IPC_LOCK` or a large enough `RLIMIT_MEMLOCK`).
pub fn lock_memory() -> Result<(), i32> {
    // SAFETY: mlockall takes only flags and touches no caller memory.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 { Ok(()) } else { Err(errno()) }
}

/// Make the calling thread `SCHED_FIFO` at `priority` (1–99).
///
/// # Errors
/// `EPERM` without `CAP_SYS_NICE`/`RLIMIT_RTPRIO`, `EINVAL` for a bad priority.
pub fn set_fifo(priority: i32) -> Result<(), i32> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pthread_self() is the calling thread's valid handle; `param` is a valid sched_param
    // read during the call only. The function returns an error number (not errno).
    let rc = unsafe {
        libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &raw const param)
    };
    if rc == 0 { Ok(()) } else { Err(rc) }
}

/// The calling thread's scheduling policy (`SCHED_OTHER` = 0, `SCHED_FIFO` = 1, …).
#[must_use]
pub fn current_policy() -> i32 {
    // SAFETY: 0 = the calling thread; no memory is passed.
    unsafe { libc::sched_getscheduler(0) }
}

/// The CPUs this machine has (configured, isolated ones included: `_SC_NPROCESSORS_CONF`);
/// at least 1.
#[must_use]
pub fn configured_cpus() -> usize {
    // SAFETY: sysconf reads a system constant; no memory is passed.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
    usize::try_from(n).unwrap_or(1).max(1)
}

/// Pin the calling thread to `cpu`.
///
/// # Errors
/// `EINVAL` if the CPU does not exist or is not allowed, `EPERM`.
pub fn pin_to_cpu(cpu: usize) -> Result<(), i32> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(libc::EINVAL);
    }
    // SAFETY: cpu_set_t is plain data; all-zero is the empty set.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    // SAFETY: `cpu` < CPU_SETSIZE was checked above, so CPU_SET stays inside `set`.
    unsafe { libc::CPU_SET(cpu, &mut set) };
    // SAFETY: `set` is a valid cpu_set_t of the size passed; 0 = the calling thread.
    let rc = unsafe {
        libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &raw const set)
    };
    if rc == 0 { Ok(()) } else { Err(errno()) }
}

extern "C" fn on_stop_signal(_sig: libc::c_int) {
    // Async-signal-safe: a single atomic store.
    STOP_REQUESTED.store(true, Ordering::SeqCst);
}

/// Install SIGINT and SIGTERM handlers that set [`STOP_REQUESTED`] (and nothing else).
///
/// # Errors
/// `errno` of the failing `sigaction`.
pub fn install_stop_signals() -> Result<(), i32> {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: an all-zero sigaction is valid (empty mask, no flags); we then set the handler.
        let mut act: libc::sigaction = unsafe { core::mem::zeroed() };
        act.sa_sigaction = on_stop_signal as *const () as libc::sighandler_t;
        act.sa_flags = libc::SA_RESTART;
        // SAFETY: `act` is a valid sigaction living across the call; the old action is not requested
        // (null). The handler only performs an atomic store, which is async-signal-safe.
        let rc = unsafe { libc::sigaction(sig, &raw const act, core::ptr::null_mut()) };
        if rc != 0 {
            return Err(errno());
        }
    }
    Ok(())
}

/// Touch `bytes` of stack now so the loop never faults a stack page in (with `mlockall` the pages
/// then stay resident).
#[inline(never)]
pub fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 16 * 1024;
    let mut buf = [0u8; CHUNK];
    std::hint::black_box(&mut buf);
    if bytes > CHUNK {
        prefault_stack(bytes - CHUNK);
    }
    std::hint::black_box(&buf);
}

/// What [`setup_current_thread`] managed to do; the first failure is reported once by the caller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RtReport {
    /// `Err(errno)` if SCHED_FIFO was requested and refused; `Ok(false)` if not requested.
    pub fifo: Result<bool, i32>,
    /// `Err(errno)` if pinning was requested and refused; `Ok(false)` if not requested.
    pub pinned: Result<bool, i32>,
}

/// Configure the calling (RT) thread: pin to `cpu`, `SCHED_FIFO` at `priority` (0 = leave the
/// policy alone), pre-fault 256 KiB of stack.
#[must_use]
pub fn setup_current_thread(cpu: Option<usize>, priority: i32) -> RtReport {
    let pinned = match cpu {
        Some(c) => pin_to_cpu(c).map(|()| true),
        None => Ok(false),
    };
    let fifo = if priority > 0 {
        set_fifo(priority).map(|()| true)
    } else {
        Ok(false)
    };
    prefault_stack(256 * 1024);
    RtReport { fifo, pinned }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_is_monotonic_and_sleep_until_waits() {
        let a = now_ns();
        sleep_until_ns(a + 2_000_000);
        let b = now_ns();
        assert!(b >= a + 2_000_000, "{a} {b}");
        sleep_until_ns(a); // past deadline: returns at once
    }

    #[test]
    fn bad_cpu_is_einval() {
        assert_eq!(pin_to_cpu(usize::MAX), Err(libc::EINVAL));
    }
}
