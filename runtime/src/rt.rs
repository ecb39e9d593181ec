//! Real-time scheduling of loop threads (Linux `SCHED_FIFO`), as a 1 kHz robot loop needs on a
//! machine that also runs planners and estimators.

/// Gives the calling thread `SCHED_FIFO` priority `priority` (1-99).
#[cfg(target_os = "linux")]
pub fn set_current_thread_fifo(priority: u8) -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: i32::from(priority) };
    // SAFETY: `pthread_self()` names the calling thread, which is alive, and `param` is a valid,
    // initialised `sched_param` that outlives the call.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::from_raw_os_error(rc)) }
}

/// Locks the process's memory, present and future (`mlockall(MCL_CURRENT | MCL_FUTURE)`), so
/// a real-time loop never takes a page fault: a fault needs the address space's lock, which
/// another thread that maps or unmaps memory (a large allocation) may hold for milliseconds.
#[cfg(target_os = "linux")]
pub fn lock_memory() -> std::io::Result<()> {
    // SAFETY: mlockall takes flags only and touches no memory of ours.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
}

/// Not supported off Linux.
#[cfg(not(target_os = "linux"))]
pub fn lock_memory() -> std::io::Result<()> {
    Err(std::io::Error::new(std::io::ErrorKind::Unsupported, "mlockall is used on Linux only"))
}

/// Touches `bytes` of the calling thread's stack, so its pages are present before a real-time
/// loop needs them.
pub fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 16 * 1024;
    fn touch(left: usize) {
        let mut page = [0u8; CHUNK];
        std::hint::black_box(&mut page);
        if left > CHUNK {
            touch(left - CHUNK);
        }
        std::hint::black_box(&page);
    }
    touch(bytes);
}

/// Not supported off Linux.
#[cfg(not(target_os = "linux"))]
pub fn set_current_thread_fifo(_priority: u8) -> std::io::Result<()> {
    Err(std::io::Error::new(std::io::ErrorKind::Unsupported, "SCHED_FIFO is set on Linux only"))
}

/// The calling thread's scheduling policy and priority (Linux), for checks.
#[cfg(target_os = "linux")]
pub fn current_thread_policy() -> std::io::Result<(i32, i32)> {
    let mut policy = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: both out-pointers point to live, initialised locals.
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    if rc == 0 { Ok((policy, param.sched_priority)) } else { Err(std::io::Error::from_raw_os_error(rc)) }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn fifo_is_applied_or_refused_with_an_os_error() {
        let h = std::thread::spawn(|| match set_current_thread_fifo(10) {
            Ok(()) => {
                assert_eq!(current_thread_policy().unwrap(), (libc::SCHED_FIFO, 10));
                true
            }
            Err(e) => {
                assert_eq!(e.raw_os_error(), Some(libc::EPERM), "{e}");
                assert_eq!(current_thread_policy().unwrap().0, libc::SCHED_OTHER);
                false
            }
        });
        let applied = h.join().unwrap();
        eprintln!("SCHED_FIFO applied: {applied}");
    }
}
