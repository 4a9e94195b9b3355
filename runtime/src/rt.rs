//! Opt-in real-time settings for servo threads: SCHED_FIFO, locked
//! memory and CPU affinity. The first two need privileges (root or
//! CAP_SYS_NICE / CAP_IPC_LOCK, or an rtprio/memlock limit); when refused,
//! the caller warns and runs on.

/// Put the calling thread under SCHED_FIFO at `priority` (1–99).
pub fn fifo(priority: i32) -> Result<(), String> {
    let param = libc::sched_param { sched_priority: priority.clamp(1, 99) };
    // SAFETY: sched_setscheduler on the calling thread (pid 0) with a valid param.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 { Ok(()) } else { Err(format!("SCHED_FIFO refused: {}", std::io::Error::last_os_error())) }
}

/// Lock current and future memory (no page faults in the loop).
pub fn lock_memory() -> Result<(), String> {
    // SAFETY: mlockall has no memory-safety preconditions.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if r == 0 { Ok(()) } else { Err(format!("mlockall refused: {}", std::io::Error::last_os_error())) }
}

/// The CPUs the calling thread may run on (its affinity mask), ascending.
pub fn allowed_cpus() -> Result<Vec<usize>, String> {
    // SAFETY: cpu_set_t is plain bits: all zeros is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: the calling thread (0); the kernel writes at most the size given.
    let r = unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if r != 0 {
        return Err(format!("sched_getaffinity failed: {}", std::io::Error::last_os_error()));
    }
    // SAFETY: CPU_ISSET reads the set for indices below CPU_SETSIZE.
    Ok((0..libc::CPU_SETSIZE as usize).filter(|&c| unsafe { libc::CPU_ISSET(c, &set) }).collect())
}

/// Keep the calling thread to `cpus` (threads and processes it starts
/// afterwards inherit the mask).
pub fn pin(cpus: &[usize]) -> Result<(), String> {
    if cpus.is_empty() || cpus.iter().any(|&c| c >= libc::CPU_SETSIZE as usize) {
        return Err(format!("no CPUs to pin to, or one beyond {}: {cpus:?}", libc::CPU_SETSIZE));
    }
    // SAFETY: cpu_set_t is plain bits: all zeros is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        // SAFETY: c < CPU_SETSIZE, checked above.
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: the calling thread (0) and a set of the size given.
    let r = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if r == 0 {
        Ok(())
    } else {
        Err(format!("pinning to CPUs {cpus:?} refused: {}", std::io::Error::last_os_error()))
    }
}

/// Lower the calling thread's scheduling priority to nice `n` (0..=19):
/// for helper threads that must yield the CPU to the servo loop.
pub fn nice(n: i32) -> Result<(), String> {
    let n = n.clamp(0, 19);
    // SAFETY: gettid has no preconditions.
    let tid = unsafe { libc::gettid() };
    let who = libc::id_t::try_from(tid).map_err(|_| format!("thread id {tid}"))?;
    // SAFETY: setpriority on this thread's own id.
    let r = unsafe { libc::setpriority(libc::PRIO_PROCESS, who, n) };
    if r == 0 { Ok(()) } else { Err(format!("nice {n} refused: {}", std::io::Error::last_os_error())) }
}

/// Both, warning on stderr for what was refused; returns what took effect.
pub fn apply(priority: i32, who: &str) -> (bool, bool) {
    let f = fifo(priority);
    let m = lock_memory();
    if let Err(e) = &f {
        tracing::warn!("{who}: {e}; running with normal scheduling");
    }
    if let Err(e) = &m {
        tracing::warn!("{who}: {e}; memory not locked");
    }
    (f.is_ok(), m.is_ok())
}

static SIGNALLED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    SIGNALLED.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// A stop flag that SIGINT and SIGTERM set (for Ctrl-C and `kill`), and the
/// watcher thread that carries the signal over; join it after setting the
/// flag yourself at the end of a run.
pub fn stop_on_signals() -> (std::sync::Arc<std::sync::atomic::AtomicBool>, std::thread::JoinHandle<()>) {
    use std::sync::atomic::Ordering;
    // SAFETY: installing an async-signal-safe handler (one atomic store) at start-up.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s = std::sync::Arc::clone(&stop);
    let watcher = std::thread::spawn(move || {
        while !s.load(Ordering::Relaxed) {
            if SIGNALLED.load(Ordering::Relaxed) {
                s.store(true, Ordering::Relaxed);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    });
    (stop, watcher)
}

/// An error and its causes on one line, `outer: cause: …`, each said once:
/// a cause whose text the line already holds (an error that writes its
/// source into its own message, as many of ours do) is not repeated.
pub fn causes(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// The end of a binary's `main`: an error prints as one line of causes
/// (`PROGRAM: error: …`, [`causes`]), never a backtrace whatever
/// `RUST_BACKTRACE` says, and exits 2.
pub fn finish(program: &str, result: anyhow::Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{program}: error: {}", causes(&e));
            std::process::ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("scene.toml: cannot read: {source}")]
    struct Read {
        source: std::io::Error,
    }

    #[test]
    fn each_cause_is_said_once() {
        // An error that writes its source into its message: once.
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory");
        let e = anyhow::Error::new(Read { source: io });
        assert_eq!(causes(&e), "scene.toml: cannot read: No such file or directory");
        // A context over a cause it does not hold: both, in order.
        let e = anyhow::anyhow!("bad number").context("--q0");
        assert_eq!(causes(&e), "--q0: bad number");
    }

    #[test]
    fn a_thread_pinned_to_one_cpu_may_run_there_only() {
        // On a thread of its own: the mask stays with it.
        std::thread::spawn(|| {
            let all = allowed_cpus().unwrap(); // ok: unit test
            assert!(!all.is_empty());
            let last = *all.last().unwrap(); // ok: unit test
            pin(&[last]).unwrap(); // ok: unit test
            assert_eq!(allowed_cpus().unwrap(), vec![last]); // ok: unit test
            assert!(pin(&[]).is_err());
            assert!(pin(&[libc::CPU_SETSIZE as usize]).is_err());
            // A CPU the machine does not have is refused by the kernel.
            assert!(pin(&[libc::CPU_SETSIZE as usize - 1]).is_err());
        })
        .join()
        .unwrap(); // ok: unit test
    }
}
