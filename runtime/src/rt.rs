//! Real-time setup of a role's process (DESIGN.md section 5). Every setting the machine
//! refuses is reported once; the run goes on without it unless the config requires it.

use fjstack_contract::realtime::RoleRealtime;
use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ThreadPriority,
    ThreadSchedulePolicy,
};

/// Applies `s` (and mlockall) to the calling thread and process; returns what was refused.
pub fn apply(s: &RoleRealtime, mlockall: bool) -> Vec<String> {
    let mut refused = Vec::new();
    // SAFETY: prctl with PR_SET_TIMERSLACK takes a plain integer.
    if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) } != 0 {
        refused.push(format!(
            "timer slack 1 ns: {}",
            std::io::Error::last_os_error()
        ));
    }
    if s.cpu >= 0 {
        let id = s.cpu as usize;
        // Not get_core_ids(): it lists only the cores of the thread's current mask.
        // SAFETY: sysconf takes a constant.
        let configured = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
        let known = configured > 0 && (id as libc::c_long) < configured;
        if !known || !core_affinity::set_for_current(core_affinity::CoreId { id }) {
            refused.push(format!("CPU affinity {id}: no such core or not allowed"));
        }
    }
    if s.priority > 0 {
        let priority = ThreadPriority::Crossplatform(s.priority.min(99).try_into().expect("0-99"));
        let fifo = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
        let r = set_thread_priority_and_policy(thread_native_id(), priority, fifo);
        if let Err(e) = r {
            refused.push(format!("SCHED_FIFO priority {}: {e:?}", s.priority));
        }
    }
    if mlockall {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            refused.push(format!("mlockall: {}", std::io::Error::last_os_error()));
        } else if let Some(limit) = memlock_limit() {
            // Without CAP_IPC_LOCK a finite RLIMIT_MEMLOCK lets mlockall succeed and later
            // allocations fail instead.
            // SAFETY: geteuid takes nothing.
            if unsafe { libc::geteuid() } != 0 {
                refused.push(format!(
                    "mlockall(MCL_FUTURE) under RLIMIT_MEMLOCK = {limit} bytes: memory mapped later may fail to lock"
                ));
            }
        }
    }
    refused
}

/// The finite RLIMIT_MEMLOCK of this process (bytes), None if unlimited.
fn memlock_limit() -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into the struct we own.
    let ok = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut r) } == 0;
    (ok && r.rlim_cur != libc::RLIM_INFINITY).then_some(r.rlim_cur)
}

/// Keeps the calling thread (and the processes it starts later, which inherit the mask) off
/// `cpu`, on every other online CPU: the supervisor stays away from the plant's spinning
/// core, where its wake-ups would preempt the plant. Err if no other CPU is allowed.
pub fn keep_off_cpu(cpu: usize) -> Result<(), String> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; the CPU_* helpers stay in bounds for
    // CPU numbers below CPU_SETSIZE, and sched_{get,set}affinity take its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Err(std::io::Error::last_os_error().to_string());
        }
        if cpu < libc::CPU_SETSIZE as usize {
            libc::CPU_CLR(cpu, &mut set);
        }
        if libc::CPU_COUNT(&set) == 0 {
            return Err(format!("no CPU other than {cpu} is allowed"));
        }
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error().to_string());
        }
    }
    Ok(())
}

/// Makes the kernel send SIGKILL to this process when its parent dies, so that no role
/// outlives its supervisor.
pub fn die_with_parent() {
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) };
}

/// Holds /dev/cpu_dma_latency at 0 while the returned file stays open.
pub fn hold_cpu_dma_latency() -> std::io::Result<std::fs::File> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")?;
    f.write_all(&0i32.to_ne_bytes())?;
    Ok(f)
}
