//! What a bridge uses of CiA 402 (IEC 61800-7-201) in cyclic synchronous torque mode (CST,
//! mode 10), per axis. Objects are named by their index; a real master maps them into the
//! process data (PDO) and reads the scaling objects once over SDO at start-up.

/// Modes of operation (0x6060): cyclic synchronous torque.
pub const MODE_CST: i8 = 10;

/// Controlword (0x6040) commands of the state machine.
pub mod controlword {
    /// Shutdown: to "ready to switch on" (the inverter off).
    pub const SHUTDOWN: u16 = 0x0006;
    /// Switch on: to "switched on" (power stage ready, no torque).
    pub const SWITCH_ON: u16 = 0x0007;
    /// Enable operation: to "operation enabled" (the drive follows its targets).
    pub const ENABLE_OPERATION: u16 = 0x000F;
    /// Disable voltage: to "switch on disabled"; the power stage opens at once (the stack's
    /// safe state: every switch open, the motors coasting).
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    /// Fault reset (rising edge of bit 7).
    pub const FAULT_RESET: u16 = 0x0080;
}

/// The states of the drive's state machine, as the statusword (0x6041) shows them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// Not ready to switch on.
    NotReady,
    /// Switch on disabled.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on.
    SwitchedOn,
    /// Operation enabled: the drive follows its targets.
    OperationEnabled,
    /// Quick stop active.
    QuickStopActive,
    /// Fault reaction active, or fault.
    Fault,
}

impl State {
    /// Decodes a statusword (bits 0-3, 5, 6).
    pub fn of(statusword: u16) -> Self {
        match statusword & 0x006F {
            0x0000 | 0x0020 => Self::NotReady,
            0x0040 | 0x0060 => Self::SwitchOnDisabled,
            0x0021 => Self::ReadyToSwitchOn,
            0x0023 => Self::SwitchedOn,
            0x0027 => Self::OperationEnabled,
            0x0007 => Self::QuickStopActive,
            _ if statusword & 0x0008 != 0 => Self::Fault,
            _ => Self::NotReady,
        }
    }

    /// The statusword of this state (with "voltage enabled" and "quick stop" as a drive in
    /// normal operation reports them).
    pub fn statusword(self) -> u16 {
        match self {
            Self::NotReady => 0x0000,
            Self::SwitchOnDisabled => 0x0040,
            Self::ReadyToSwitchOn => 0x0031,
            Self::SwitchedOn => 0x0033,
            Self::OperationEnabled => 0x0037,
            Self::QuickStopActive => 0x0017,
            Self::Fault => 0x0008,
        }
    }

    /// The state a controlword leads to from this one (the transitions a bridge uses).
    pub fn after(self, controlword: u16) -> Self {
        use controlword::*;
        match (self, controlword & 0x008F) {
            (Self::Fault, c) if c & FAULT_RESET != 0 => Self::SwitchOnDisabled,
            (Self::Fault, _) => Self::Fault,
            (_, DISABLE_VOLTAGE) => Self::SwitchOnDisabled,
            (Self::SwitchOnDisabled | Self::SwitchedOn | Self::OperationEnabled, SHUTDOWN) => {
                Self::ReadyToSwitchOn
            }
            (Self::ReadyToSwitchOn | Self::OperationEnabled, SWITCH_ON) => Self::SwitchedOn,
            (Self::SwitchedOn | Self::ReadyToSwitchOn, ENABLE_OPERATION) => Self::OperationEnabled,
            (s, _) => s,
        }
    }
}

/// Outputs of the master to one axis (RxPDO).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RxPdo {
    /// Controlword (0x6040).
    pub controlword: u16,
    /// Modes of operation (0x6060).
    pub mode: i8,
    /// Target torque (0x6071), per mille of the motor rated torque (0x6076).
    pub target_torque: i16,
}

/// Inputs from one axis to the master (TxPDO).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TxPdo {
    /// Statusword (0x6041).
    pub statusword: u16,
    /// Position actual value (0x6064), motor encoder increments.
    pub position: i32,
    /// Velocity actual value (0x606C), motor encoder increments per second.
    pub velocity: i32,
    /// Torque actual value (0x6077), per mille of the motor rated torque.
    pub torque: i16,
    /// Current actual value (0x6078), per mille of the motor rated current (0x6075).
    pub current: i16,
    /// Additional position actual value (0x60E4 sub 1): the link-side encoder of a
    /// flexible joint, in its own increments.
    pub link_position: i32,
}

/// The scaling objects of one axis, read once at start-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    /// Motor rated torque (0x6076), mNm.
    pub rated_torque_mnm: u32,
    /// Motor rated current (0x6075), mA.
    pub rated_current_ma: u32,
    /// Motor encoder increments per motor revolution (0x608F).
    pub motor_increments: u32,
    /// Link encoder increments per link revolution (its 0x608F-like resolution).
    pub link_increments: u32,
    /// Gear ratio, motor revolutions per link revolution (0x6091).
    pub gear_ratio: f64,
}

impl Scaling {
    /// Target torque (0x6071) for a motor torque of `nm` (Nm), saturated to the object's
    /// range.
    pub fn torque_target(&self, nm: f64) -> i16 {
        (nm * 1e6 / f64::from(self.rated_torque_mnm))
            .round()
            .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
    }

    /// Link-side motor angle (rad) of a position actual value.
    pub fn motor_angle(&self, increments: i32) -> f64 {
        f64::from(increments) * std::f64::consts::TAU
            / (f64::from(self.motor_increments) * self.gear_ratio)
    }

    /// Link angle (rad) of an additional (link-side) position actual value.
    pub fn link_angle(&self, increments: i32) -> f64 {
        f64::from(increments) * std::f64::consts::TAU / f64::from(self.link_increments)
    }

    /// Motor current (A) of a current actual value.
    pub fn current(&self, per_mille: i16) -> f64 {
        f64::from(per_mille) * f64::from(self.rated_current_ma) * 1e-6
    }
}

#[cfg(test)]
mod tests {
    use super::controlword::*;
    use super::State;

    #[test]
    fn the_bridge_s_path_through_the_state_machine() {
        let mut s = State::SwitchOnDisabled;
        for (cw, want) in [
            (SHUTDOWN, State::ReadyToSwitchOn),
            (SWITCH_ON, State::SwitchedOn),
            (ENABLE_OPERATION, State::OperationEnabled),
            (DISABLE_VOLTAGE, State::SwitchOnDisabled),
        ] {
            s = s.after(cw);
            assert_eq!(s, want);
            assert_eq!(State::of(s.statusword()), s, "statusword round trip");
        }
        assert_eq!(State::Fault.after(ENABLE_OPERATION), State::Fault);
        assert_eq!(State::Fault.after(FAULT_RESET), State::SwitchOnDisabled);
    }
}
