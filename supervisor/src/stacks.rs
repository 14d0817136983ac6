//! The fjstack stacks on this machine: found by their iceoryx2 resource prefix in the file
//! names, judged alive or dead by iceoryx2's node monitoring (a node is alive while its
//! owner process holds the node's lock), and cleaned with iceoryx2's dead-node API. A stack
//! with a live node is never touched.

use fjstack_contract::messages::services;
use fjstack_runtime::ports;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use std::collections::BTreeSet;

/// One node of a stack.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// Node name (the role's process name, or `supervisor`).
    pub name: String,
    /// Owner process.
    pub pid: Option<u32>,
    /// Whether its owner process still holds it.
    pub alive: bool,
}

/// A stack as iceoryx2 sees it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StackInfo {
    /// Stack id.
    pub id: String,
    /// Its nodes, in listing order.
    pub nodes: Vec<NodeInfo>,
    /// Nodes whose state could not be read (another user's, or inconsistent).
    pub unreadable: usize,
}

impl StackInfo {
    /// Whether any node is alive, or some could not be judged (then the stack is left alone).
    pub fn live(&self) -> bool {
        self.unreadable > 0 || self.nodes.iter().any(|n| n.alive)
    }

    /// The pid of the live node `name`.
    pub fn pid_of(&self, name: &str) -> Option<u32> {
        self.nodes
            .iter()
            .find(|n| n.alive && n.name == name)
            .and_then(|n| n.pid)
    }
}

/// Directories where iceoryx2 keeps files.
const DIRS: [&str; 3] = ["/dev/shm", "/tmp/iceoryx2/services", "/tmp/iceoryx2/nodes"];

/// The stack id in an iceoryx2 file name `fjstack_<id>_<iceoryx2's own part>`. The id may
/// contain `_`; iceoryx2's part starts with a 40-digit hex hash followed by `_` or `.`,
/// decimal digits followed by `.`, or `node.details`.
pub fn stack_id_of(file: &str) -> Option<&str> {
    let rest = file.strip_prefix(services::RESOURCE_PREFIX)?;
    let b = rest.as_bytes();
    for p in 2..b.len() {
        if b[p - 1] != b'_' {
            continue;
        }
        let tail = &b[p..];
        let hex = tail.len() > 40
            && tail[..40].iter().all(u8::is_ascii_hexdigit)
            && matches!(tail[40], b'_' | b'.');
        let digits = tail.iter().take_while(|c| c.is_ascii_digit()).count();
        let number = digits > 0 && tail.get(digits) == Some(&b'.');
        if hex || number || tail.starts_with(b"node.details") {
            let id = &rest[..p - 1];
            return ports::valid_stack_id(id).then_some(id);
        }
    }
    None
}

/// The ids of every stack that has files on this machine.
pub fn discover() -> BTreeSet<String> {
    let mut ids = BTreeSet::new();
    let mut look = |dir: &std::path::Path| {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                if let Some(id) = stack_id_of(&e.file_name().to_string_lossy()) {
                    ids.insert(id.to_owned());
                }
            }
        }
    };
    for d in DIRS {
        look(std::path::Path::new(d));
    }
    // Each node directory holds `<prefix>node.details` and its port tags.
    if let Ok(nodes) = std::fs::read_dir("/tmp/iceoryx2/nodes") {
        for n in nodes.flatten().filter(|e| e.path().is_dir()) {
            look(&n.path());
        }
    }
    ids
}

/// Lists the nodes of stack `id`.
pub fn inspect(id: &str) -> anyhow::Result<StackInfo> {
    let config = ports::iceoryx_config(id)?;
    let mut info = StackInfo {
        id: id.to_owned(),
        nodes: Vec::new(),
        unreadable: 0,
    };
    Node::<ipc::Service>::list(&config, |state| {
        let (view, alive) = match &state {
            NodeState::Alive(v) => (v.details().clone(), true),
            NodeState::Dead(v) => (v.details().clone(), false),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {
                info.unreadable += 1;
                return CallbackProgression::Continue;
            }
        };
        info.nodes.push(NodeInfo {
            name: view
                .as_ref()
                .map_or_else(String::new, |d| d.name().as_str().to_owned()),
            pid: view.as_ref().map(|d| d.process_id().value() as u32),
            alive,
        });
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("listing the nodes of stack {id}: {e:?}"))?;
    Ok(info)
}

/// Removes a dead stack: iceoryx2 removes each dead node's resources, then the files left
/// under the stack's prefix go. Returns how many files were removed, or None if the stack is
/// live (nothing is touched).
pub fn clean(id: &str) -> anyhow::Result<Option<usize>> {
    if inspect(id)?.live() {
        return Ok(None);
    }
    let before = ports::stack_files(id).len();
    let config = ports::iceoryx_config(id)?;
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(&config, |state| {
        if let NodeState::Dead(v) = state {
            dead.push(v);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("listing the nodes of stack {id}: {e:?}"))?;
    for v in dead {
        // Another process may be cleaning the same node: wait for it, bounded.
        let _ = v.blocking_remove_stale_resources(std::time::Duration::from_secs(1));
    }
    // Judged once more: a process that joined meanwhile keeps the stack.
    if inspect(id)?.live() {
        return Ok(None);
    }
    ports::remove_stack_files(id);
    Ok(Some(before.saturating_sub(ports::stack_files(id).len())))
}

/// Cleans every dead stack on the machine; returns (id, files removed) of those cleaned.
pub fn clean_dead() -> Vec<(String, usize)> {
    discover()
        .into_iter()
        .filter_map(|id| match clean(&id) {
            Ok(Some(n)) => Some((id, n)),
            _ => None,
        })
        .collect()
}

/// `supervisor clean`: removes every dead stack and says what it removed and what it left.
pub fn clean_command() -> String {
    let mut out = String::new();
    let (mut removed, mut live) = (Vec::new(), Vec::new());
    for id in discover() {
        match clean(&id) {
            Ok(Some(n)) => removed.push((id, n)),
            Ok(None) => live.push(id),
            Err(e) => out += &format!("stack {id}: {e:#}\n"),
        }
    }
    for (id, n) in &removed {
        out += &format!("removed stack {id}: {n} files\n");
    }
    if removed.is_empty() {
        out += "no dead stacks\n";
    }
    if !live.is_empty() {
        out += &format!("left alone (live): {}\n", live.join(", "));
    }
    out
}

/// `supervisor ps`: the live stacks, one line each, then their roles.
pub fn ps_command() -> String {
    let mut out = String::new();
    let mut n = 0;
    for id in discover() {
        let Ok(info) = inspect(&id) else { continue };
        if !info.nodes.iter().any(|n| n.alive) {
            continue;
        }
        n += 1;
        let sup = info.pid_of("supervisor");
        let up = sup.and_then(uptime_s);
        // Every role gets `--clock` on its command line.
        let clock = info
            .nodes
            .iter()
            .filter(|n| n.alive)
            .find_map(|n| n.pid.and_then(|p| cmdline_value(p, "--clock")))
            .unwrap_or_else(|| "?".into());
        out += &format!(
            "{id}  clock {clock}  up {}  supervisor pid {}\n",
            up.map_or("?".into(), |u| format!("{u:.1} s")),
            sup.map_or("-".into(), |p| p.to_string())
        );
        for node in info.nodes.iter().filter(|n| n.name != "supervisor") {
            out += &format!(
                "  {:<14} pid {:<8} {}\n",
                node.name,
                node.pid.map_or("?".into(), |p| p.to_string()),
                if node.alive { "alive" } else { "dead" }
            );
        }
    }
    if n == 0 {
        out += "no live stacks\n";
    }
    out
}

/// Seconds since process `pid` started, from /proc.
pub fn uptime_s(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &stat[stat.rfind(')')? + 1..];
    // Field 22 (starttime, clock ticks after boot) is the 20th after the command name.
    let start: f64 = rest.split_whitespace().nth(19)?.parse().ok()?;
    let up: f64 = std::fs::read_to_string("/proc/uptime")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()?;
    // SAFETY: sysconf takes a constant.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    Some(up - start / hz)
}

/// The value after `--flag` on process `pid`'s command line.
pub fn cmdline_value(pid: u32, flag: &str) -> Option<String> {
    let raw = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
    let args: Vec<String> = raw
        .split(|b| *b == 0)
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    let i = args.iter().position(|a| a == flag)?;
    args.get(i + 1).cloned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stack_ids_are_read_back_from_iceoryx2_file_names() {
        let h = "0354a209029e7d094a819e2d4030ea331e6caaf0";
        for (file, id) in [
            (
                format!("fjstack_probe1_{h}_158456430123712152576064488098.data"),
                "probe1",
            ),
            (format!("fjstack_a_1_{h}_node.0_10_0.global_mgmt"), "a_1"),
            (
                "fjstack_t12-x_105095171336895115297442.node_monitor_context".into(),
                "t12-x",
            ),
            ("fjstack_a_123_456.port_tag".into(), "a_123"),
            ("fjstack_s9-1_node.details".into(), "s9-1"),
            (format!("fjstack_x_{h}.service"), "x"),
        ] {
            assert_eq!(stack_id_of(&file), Some(id), "{file}");
        }
        assert_eq!(stack_id_of("iox2_something"), None);
        assert_eq!(stack_id_of("fjstack_"), None);
    }
}
