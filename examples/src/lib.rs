//! Worked examples of peers that join a stack through the contract alone.
//!
//! - [`cia402`]: the part of the CiA 402 drive profile a cyclic-synchronous-torque bridge
//!   uses: process data objects, the controlword / statusword state machine, scaling.
//! - [`bridge`]: a drive bridge in the plant's slot, written against `fjstack-contract` and
//!   iceoryx2 only: current setpoints in, CiA 402 targets out; CiA 402 actual values in,
//!   sensor samples out; the stack's lifecycle and supervision.
//! - [`sim_device`]: a simulated CiA 402 drive (the emulated robot behind it), the stand-in
//!   for the EtherCAT or CANopen master and the hardware a real installation has.

pub mod bridge;
pub mod cia402;
pub mod sim_device;
