//! A role process the supervisor started: its own process group (so that a wrapper's
//! children go with it), its stderr forwarded line by line with the last lines kept for the
//! report, and waiting that neither misses a stopped child nor leaves a wrapper's group
//! behind.

use crate::procfs::{self, ProcState};
use crate::signals;
use std::collections::VecDeque;
use std::io::{BufRead, Write};
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};

/// Lines of a role's stderr kept for the report.
const TAIL: usize = 6;

/// How a process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// exit(code).
    Code(i32),
    /// Killed by a signal.
    Signal(i32),
}

impl Exit {
    /// In words.
    pub fn describe(self) -> String {
        match self {
            Self::Code(c) => format!("exited with code {c}"),
            Self::Signal(s) => format!("killed by {}", signals::name(s)),
        }
    }
}

/// A started role process.
#[derive(Debug)]
pub struct Child {
    /// Its pid, also its process group id.
    pub pid: u32,
    /// How it ended, once reaped.
    pub exit: Option<Exit>,
    tail: Arc<Mutex<VecDeque<String>>>,
}

impl Child {
    /// Starts `argv` with `args` appended, in a process group of its own, stdin closed and
    /// stderr forwarded to ours (lines not naming `name` get it as a prefix).
    pub fn spawn(name: &str, argv: &[String], args: &[String]) -> std::io::Result<Self> {
        let mut cmd = Command::new(&argv[0]);
        cmd.args(&argv[1..])
            .args(args)
            .stdin(Stdio::null())
            .stderr(Stdio::piped())
            // Own process group: a Ctrl-C in the terminal reaches the supervisor only, which
            // then stops the roles in order and still collects what they have.
            .process_group(0);
        let mut child = cmd.spawn()?;
        let pid = child.id();
        let tail = Arc::new(Mutex::new(VecDeque::with_capacity(TAIL)));
        if let Some(pipe) = child.stderr.take() {
            let (tail, prefix) = (Arc::clone(&tail), format!("{name}:"));
            std::thread::Builder::new()
                .name(format!("{name}-stderr"))
                .spawn(move || forward(pipe, &prefix, &tail))?;
        }
        // The std handle is not needed: this type waits with waitid, which std would not
        // know about. Dropping it neither kills nor waits.
        drop(child);
        Ok(Self {
            pid,
            exit: None,
            tail,
        })
    }

    /// The last lines the role wrote on stderr.
    pub fn stderr_tail(&self) -> Vec<String> {
        self.tail
            .lock()
            .map(|t| t.iter().cloned().collect())
            .unwrap_or_default()
    }

    /// Reaps the child if it has exited, without blocking. Before it is reaped (while its
    /// pid still names its group) whatever it left in its process group is killed: a wrapper
    /// command that exits must not leave the real role running.
    pub fn poll(&mut self) -> Option<Exit> {
        if self.exit.is_some() {
            return self.exit;
        }
        // SAFETY: waitid on our own child with a zeroed siginfo_t it fills in.
        let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
        let r = unsafe {
            libc::waitid(
                libc::P_PID,
                self.pid as libc::id_t,
                &mut info,
                libc::WEXITED | libc::WNOHANG | libc::WNOWAIT,
            )
        };
        // SAFETY: si_pid is valid to read after waitid (0 when nothing changed).
        if r != 0 || unsafe { info.si_pid() } == 0 {
            return None;
        }
        self.signal_group(libc::SIGKILL);
        self.reap()
    }

    fn reap(&mut self) -> Option<Exit> {
        let mut status = 0;
        // SAFETY: waitpid on our own child.
        let r = unsafe { libc::waitpid(self.pid as libc::pid_t, &mut status, libc::WNOHANG) };
        if r <= 0 {
            return None;
        }
        self.exit = Some(if libc::WIFSIGNALED(status) {
            Exit::Signal(libc::WTERMSIG(status))
        } else {
            Exit::Code(libc::WEXITSTATUS(status))
        });
        self.exit
    }

    /// Sends `sig` to the child's whole process group (nothing once it is reaped).
    pub fn signal_group(&self, sig: i32) {
        if self.exit.is_none() {
            // SAFETY: kill with the group of our own, unreaped child.
            unsafe { libc::kill(-(self.pid as libc::pid_t), sig) };
        }
    }

    /// Sends `sig` to the child alone.
    pub fn signal(&self, sig: i32) {
        if self.exit.is_none() {
            // SAFETY: kill with our own, unreaped child.
            unsafe { libc::kill(self.pid as libc::pid_t, sig) };
        }
    }

    /// Kills the group and reaps the child, blocking until it is gone.
    pub fn kill(&mut self) -> Exit {
        self.signal_group(libc::SIGKILL);
        loop {
            if let Some(e) = self.poll() {
                return e;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    /// The kernel's view of the process (None once it is gone).
    pub fn state(&self) -> Option<ProcState> {
        if self.exit.is_some() {
            return None;
        }
        procfs::proc_stat(self.pid).map(|s| s.state)
    }
}

fn forward(pipe: impl std::io::Read, prefix: &str, tail: &Mutex<VecDeque<String>>) {
    let reader = std::io::BufReader::new(pipe);
    for line in reader.lines() {
        let Ok(line) = line else { break };
        let line = if line.starts_with(prefix) {
            line
        } else {
            format!("{prefix} {line}")
        };
        // A terminal that is gone (SIGHUP) must not panic the supervisor: ignore failures.
        let _ = writeln!(std::io::stderr().lock(), "{line}");
        if let Ok(mut t) = tail.lock() {
            if t.len() == TAIL {
                t.pop_front();
            }
            t.push_back(line);
        }
    }
}
