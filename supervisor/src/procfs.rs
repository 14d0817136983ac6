//! What the kernel says about a role process and about each CPU, read from /proc: how the
//! supervisor tells a stopped or blocked role from one whose CPU was stalled by the host.

use std::io::Read;

/// A process's scheduling state (/proc/PID/stat field 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProcState {
    /// R: running or runnable.
    Running,
    /// S: sleeping in an interruptible wait.
    Sleeping,
    /// D: uninterruptible wait in the kernel.
    Blocked,
    /// T: stopped by a signal (SIGSTOP, job control).
    Stopped,
    /// t: stopped by a tracer.
    Traced,
    /// Z: exited, not yet reaped.
    Zombie,
    /// Anything else (idle kernel threads, dead).
    Other(char),
}

impl ProcState {
    fn from_char(c: char) -> Self {
        match c {
            'R' => Self::Running,
            'S' => Self::Sleeping,
            'D' => Self::Blocked,
            'T' => Self::Stopped,
            't' => Self::Traced,
            'Z' => Self::Zombie,
            c => Self::Other(c),
        }
    }

    /// In words, for a message about a role that stopped making progress.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Running => "running without publishing",
            Self::Sleeping => "blocked (sleeping in a wait)",
            Self::Blocked => "blocked in the kernel (uninterruptible)",
            Self::Stopped => "stopped by a signal (SIGSTOP or job control)",
            Self::Traced => "stopped by a debugger",
            Self::Zombie => "exited",
            Self::Other(_) => "in an unknown state",
        }
    }

    /// Whether the process cannot run whatever its CPU does.
    pub fn is_stopped(self) -> bool {
        matches!(self, Self::Stopped | Self::Traced)
    }
}

/// A snapshot of /proc/PID/stat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcStat {
    /// Scheduling state.
    pub state: ProcState,
    /// CPU it last ran on.
    pub cpu: usize,
    /// User + system CPU time (clock ticks).
    pub cpu_ticks: u64,
}

/// Reads /proc/`pid`/stat; None if the process is gone.
pub fn proc_stat(pid: u32) -> Option<ProcStat> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    parse_proc_stat(&text)
}

fn parse_proc_stat(text: &str) -> Option<ProcStat> {
    // The command name (field 2) is in parentheses and may hold spaces and parentheses.
    let rest = &text[text.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // f[0] is field 3 (state); field n is f[n - 3].
    let state = ProcState::from_char(f.first()?.chars().next()?);
    let num = |n: usize| f.get(n - 3).and_then(|v| v.parse::<u64>().ok());
    Some(ProcStat {
        state,
        cpu: num(39)? as usize,
        cpu_ticks: num(14)? + num(15)?,
    })
}

/// Resident set size of process `pid` (kB), from /proc/PID/status.
pub fn rss_kb(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Nanoseconds process `pid`'s main thread spent waiting on a runqueue, runnable but not
/// running (/proc/PID/schedstat, field 2); None if it is gone.
pub fn run_delay_ns(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/schedstat")).ok()?;
    text.split_whitespace().nth(1)?.parse().ok()
}

/// Per-CPU activity counters: a value per CPU that changes while that CPU runs, idle or
/// not. It sums the CPU's /proc/stat times (10 ms resolution, idle time included: the kernel
/// accounts a tickless idle period as it goes) and its local timer interrupts from
/// /proc/interrupts (every tick of a busy CPU, 4 ms at HZ=250, and every high-resolution
/// timer). A vCPU that the host does not run shows neither.
#[derive(Debug)]
pub struct CpuActivity {
    buf: Vec<u8>,
    /// The counters of the last [`Self::read`], indexed by CPU.
    pub counters: Vec<u64>,
}

impl Default for CpuActivity {
    fn default() -> Self {
        Self::new()
    }
}

impl CpuActivity {
    /// A reader with room for this machine's CPUs.
    pub fn new() -> Self {
        Self {
            buf: Vec::with_capacity(64 * 1024),
            counters: Vec::new(),
        }
    }

    /// Reads the counters; false if /proc could not be read.
    pub fn read(&mut self) -> bool {
        self.counters.clear();
        if !read_into("/proc/stat", &mut self.buf) {
            return false;
        }
        for line in self.buf.split(|b| *b == b'\n') {
            let Some(rest) = line.strip_prefix(b"cpu") else {
                continue;
            };
            let Some(sp) = rest.iter().position(|b| *b == b' ') else {
                continue;
            };
            let Some(cpu) = parse_u64(&rest[..sp]) else {
                continue; // the "cpu " total line
            };
            let total: u64 = rest[sp..].split(|b| *b == b' ').filter_map(parse_u64).sum();
            let cpu = cpu as usize;
            if self.counters.len() <= cpu {
                self.counters.resize(cpu + 1, 0);
            }
            self.counters[cpu] = total;
        }
        if read_into("/proc/interrupts", &mut self.buf) {
            if let Some(line) = self
                .buf
                .split(|b| *b == b'\n')
                .find(|l| l.trim_ascii_start().starts_with(b"LOC:"))
            {
                let values = line.trim_ascii_start()[4..]
                    .split(|b| *b == b' ')
                    .filter_map(parse_u64);
                for (cpu, v) in values.enumerate().take(self.counters.len()) {
                    // Weighted so that a tick and a 10-ms accounting step cannot cancel out.
                    self.counters[cpu] = self.counters[cpu].wrapping_add(v << 32);
                }
            }
        }
        !self.counters.is_empty()
    }
}

fn read_into(path: &str, buf: &mut Vec<u8>) -> bool {
    buf.clear();
    std::fs::File::open(path)
        .and_then(|mut f| f.read_to_end(buf))
        .is_ok()
}

fn parse_u64(s: &[u8]) -> Option<u64> {
    if s.is_empty() || !s.iter().all(u8::is_ascii_digit) {
        return None;
    }
    std::str::from_utf8(s).ok()?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proc_stat_survives_odd_command_names() {
        let line = "1234 (a (b) c) T 1 1234 1234 0 -1 4194560 100 0 0 0 250 37 0 0 \
                    -51 0 1 0 100 1000 50 18446744073709551615 1 1 0 0 0 0 0 0 0 0 0 0 17 1 \
                    51 1 0 0 0";
        let s = parse_proc_stat(line).unwrap();
        assert_eq!(s.state, ProcState::Stopped);
        assert_eq!(s.cpu_ticks, 287);
        assert_eq!(s.cpu, 1);
        assert!(s.state.is_stopped());
    }

    #[test]
    fn this_process_and_the_cpus_are_readable() {
        // The main thread runs or waits for the test threads; it is neither stopped nor gone.
        let me = proc_stat(std::process::id()).unwrap();
        assert!(
            matches!(me.state, ProcState::Running | ProcState::Sleeping),
            "{me:?}"
        );
        let mut a = CpuActivity::new();
        assert!(a.read());
        assert!(!a.counters.is_empty());
        let before = a.counters.clone();
        let t = std::time::Instant::now();
        while t.elapsed() < std::time::Duration::from_millis(50) {
            std::hint::spin_loop();
        }
        assert!(a.read());
        // The CPU this test spun on ran: its counter moved.
        assert!(a.counters.iter().zip(&before).any(|(n, b)| n != b));
    }
}
