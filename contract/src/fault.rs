//! Injected faults (`supervisor run --fault ROLE:KIND@SECONDS[+FOR]`): what a user's safety
//! chain should survive. The supervisor performs `kill` and `stop` from outside with signals,
//! as a shell would; a role performs the others on itself when it is started with
//! `--fault KIND@SECONDS[+FOR]`.

use std::fmt;
use std::str::FromStr;

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// SIGKILL from the supervisor.
    Kill,
    /// SIGSTOP from the supervisor (SIGCONT after FOR seconds of wall time, if given).
    Stop,
    /// The role's cycle blocks (FOR seconds of wall time, else for good).
    Hang,
    /// The role ends cleanly mid-run (final statistics, exit code 0).
    Exit,
    /// The role stays alive and cycles but publishes no output (FOR trajectory seconds).
    Silence,
    /// The role publishes invalid payloads (a wrong protocol version) for FOR trajectory
    /// seconds, else for good.
    Garbage,
}

impl FaultKind {
    /// Every kind, in the order of the docs.
    pub const ALL: [FaultKind; 6] = [
        Self::Kill,
        Self::Stop,
        Self::Hang,
        Self::Exit,
        Self::Silence,
        Self::Garbage,
    ];

    /// Name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Kill => "kill",
            Self::Stop => "stop",
            Self::Hang => "hang",
            Self::Exit => "exit",
            Self::Silence => "silence",
            Self::Garbage => "garbage",
        }
    }

    /// Whether the supervisor performs it (with a signal) rather than the role itself.
    pub fn by_supervisor(self) -> bool {
        matches!(self, Self::Kill | Self::Stop)
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for FaultKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
                format!("fault kind '{s}' must be one of {}", names.join(", "))
            })
    }
}

/// One fault of one role: `KIND@SECONDS[+FOR]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// What goes wrong.
    pub kind: FaultKind,
    /// Trajectory time at which it starts (s).
    pub at_s: f64,
    /// How long it lasts (s); `None`: until the run ends. Meaningless for `kill` and `exit`.
    pub for_s: Option<f64>,
}

impl FaultSpec {
    /// Whether the fault, started at `started_s`, is still in force at `now_s` (both on the
    /// clock its duration is measured on, see [`FaultKind`]).
    pub fn lasts(&self, started_s: f64, now_s: f64) -> bool {
        self.for_s.is_none_or(|d| now_s < started_s + d)
    }
}

impl fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}", self.kind, self.at_s)?;
        if let Some(d) = self.for_s {
            write!(f, "+{d}")?;
        }
        Ok(())
    }
}

fn seconds(what: &str, s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=86_400.0).contains(&v) => Ok(v),
        _ => Err(format!(
            "{what} '{s}' must be a number of seconds in [0, 86400]"
        )),
    }
}

impl FromStr for FaultSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (kind, when) = s
            .split_once('@')
            .ok_or_else(|| format!("fault '{s}' must read KIND@SECONDS[+FOR]"))?;
        let kind: FaultKind = kind.parse()?;
        let (at, dur) = match when.split_once('+') {
            Some((a, d)) => (a, Some(d)),
            None => (when, None),
        };
        let at_s = seconds("fault time", at)?;
        let for_s = dur.map(|d| seconds("fault duration", d)).transpose()?;
        if for_s.is_some() && matches!(kind, FaultKind::Kill | FaultKind::Exit) {
            return Err(format!("fault '{s}': {kind} takes no duration"));
        }
        if for_s == Some(0.0) {
            return Err(format!("fault '{s}': the duration must be positive"));
        }
        Ok(Self { kind, at_s, for_s })
    }
}

/// A fault aimed at a role: `ROLE:KIND@SECONDS[+FOR]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RoleFault {
    /// Process name of the role (`plant`, `position-loop`, `torque-loop`, `current-loop`).
    pub role: String,
    /// The fault.
    pub spec: FaultSpec,
}

impl FromStr for RoleFault {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (role, spec) = s
            .split_once(':')
            .ok_or_else(|| format!("fault '{s}' must read ROLE:KIND@SECONDS[+FOR]"))?;
        Ok(Self {
            role: role.to_owned(),
            spec: spec.parse()?,
        })
    }
}

impl fmt::Display for RoleFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.role, self.spec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_print_back() {
        for text in ["kill@1.5", "stop@0.5+0.01", "garbage@2", "hang@1+3"] {
            let f: FaultSpec = text.parse().unwrap();
            assert_eq!(f.to_string(), text);
        }
        let f: RoleFault = "current-loop:stop@1.25+0.5".parse().unwrap();
        assert_eq!(f.role, "current-loop");
        assert_eq!(f.spec.kind, FaultKind::Stop);
        assert_eq!((f.spec.at_s, f.spec.for_s), (1.25, Some(0.5)));
        assert!(f.spec.lasts(1.25, 1.7) && !f.spec.lasts(1.25, 1.75));
    }

    #[test]
    fn bad_specs_say_what_is_wrong() {
        for (text, needle) in [
            ("crash@1", "must be one of"),
            ("kill", "KIND@SECONDS"),
            ("kill@-1", "fault time '-1'"),
            ("stop@1+x", "fault duration 'x'"),
            ("kill@1+2", "takes no duration"),
            ("silence@1+0", "positive"),
        ] {
            let e = text.parse::<FaultSpec>().unwrap_err();
            assert!(e.contains(needle), "{text}: {e}");
        }
        assert!("plant".parse::<RoleFault>().is_err());
    }
}
