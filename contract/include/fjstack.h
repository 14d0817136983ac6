/* fjstack wire types, protocol version 3. Generated from contract/src/messages.rs by cbindgen
   (tests/tests/c_header.rs); do not edit. Units and semantics: docs/CONTRACT.md. */
#ifndef FJSTACK_H
#define FJSTACK_H

#include <stdint.h>

/**
 * Version of the payload layouts below; a consumer ignores any other.
 */
#define fjstack_PROTOCOL_VERSION 3

/**
 * `legs` is in force.
 */
#define fjstack_MODULATION_LEGS 0

/**
 * `duty` is in force: each leg's upper switch is closed for that fraction of every
 * switching period, centred on the period, and the lower one the rest of it.
 */
#define fjstack_MODULATION_PWM 1

/**
 * Actual wake - scheduled deadline.
 */
#define fjstack_HIST_WAKE_LATENESS 0

/**
 * Publish of the output - wake.
 */
#define fjstack_HIST_COMPUTE 1

/**
 * Wake - previous wake.
 */
#define fjstack_HIST_PERIOD 2

/**
 * Sensor sample taken - its publish stamp (the plant: unused).
 */
#define fjstack_HIST_HOP_SENSORS 3

/**
 * Upstream output taken - its publish stamp (torque setpoint, current setpoint, or at the
 * plant the switch command).
 */
#define fjstack_HIST_HOP_UPSTREAM 4

/**
 * Plant: actuation - stamp of the sample the position loop used behind the command.
 */
#define fjstack_HIST_CASCADE_POSITION 5

/**
 * Plant: actuation - stamp of the sample the innermost loop used.
 */
#define fjstack_HIST_CASCADE_INNER 6

/**
 * Number of slots.
 */
#define fjstack_HIST_COUNT 7

/**
 * The role ended normally (also after an injected `exit` fault).
 */
#define fjstack_OK 0

/**
 * Any other failure (the role prints why on stderr).
 */
#define fjstack_FAILURE 1

/**
 * The role refused its inputs (in lockstep a refused sensor sample ends it): EX_DATAERR.
 */
#define fjstack_REFUSED_INPUT 65

/**
 * The supervisor stopped sending control samples: EX_UNAVAILABLE.
 */
#define fjstack_SUPERVISOR_LOST 69

/**
 * The configuration or the command line was refused: EX_CONFIG.
 */
#define fjstack_CONFIG 78

/**
 * Samples a late subscriber receives on connecting.
 */
#define fjstack_HISTORY_SIZE 1

/**
 * Subscriber queue depth of the control and statistics services, and of a loop's
 * subscriber on a data service: holds the samples still in transit under the lockstep
 * schedule.
 */
#define fjstack_SUBSCRIBER_MAX_BUFFER_SIZE 4

/**
 * Subscriber queue depth the four data services ([`DATA`]) allow: the recorder's, about
 * 100 ms of sensor samples at 20 kHz, so that a recorder that is descheduled for a host
 * stall still sees every sample. Loops subscribe with [`SUBSCRIBER_MAX_BUFFER_SIZE`].
 */
#define fjstack_DATA_MAX_BUFFER_SIZE 2048

/**
 * Base ticks between two lockstep waits for the recorder (its queues hold 32 times more).
 */
#define fjstack_RECORDER_SYNC_TICKS 64

/**
 * Event id on [`RECORDER`]: take what has come.
 */
#define fjstack_RECORDER_DRAIN 0

/**
 * Event id on [`RECORDER`]: the plant has published its last sample.
 */
#define fjstack_RECORDER_FINAL 1

/**
 * The recorder's id on the `done` event.
 */
#define fjstack_RECORDER_DONE_ID 6

/**
 * Publishers per service.
 */
#define fjstack_MAX_PUBLISHERS 2

/**
 * Subscribers per service.
 */
#define fjstack_MAX_SUBSCRIBERS 8

/**
 * Nodes per service.
 */
#define fjstack_MAX_NODES 16

/**
 * Largest event id.
 */
#define fjstack_EVENT_ID_MAX_VALUE 7

/**
 * Notifiers per event service.
 */
#define fjstack_MAX_NOTIFIERS 8

/**
 * Listeners per event service.
 */
#define fjstack_MAX_LISTENERS 4

/**
 * Which role produced a payload.
 */
enum fjstack_RoleId
#if defined(__cplusplus) || __STDC_VERSION__ >= 202311L
  : uint32_t
#endif // defined(__cplusplus) || __STDC_VERSION__ >= 202311L
 {
  /**
   * The emulated robot, motors and inverters.
   */
  fjstack_RoleId_Plant = 1,
  /**
   * Outer link-position loop.
   */
  fjstack_RoleId_Position = 2,
  /**
   * Joint-torque loop.
   */
  fjstack_RoleId_Torque = 3,
  /**
   * Motor-current loop.
   */
  fjstack_RoleId_Current = 4,
  /**
   * The supervisor.
   */
  fjstack_RoleId_Supervisor = 5,
};
#ifndef __cplusplus
#if __STDC_VERSION__ >= 202311L
typedef enum fjstack_RoleId fjstack_RoleId;
#else
typedef uint32_t fjstack_RoleId;
#endif // __STDC_VERSION__ >= 202311L
#endif // __cplusplus

/**
 * What the supervisor tells the roles (on the wire as u32: an enum read from shared
 * memory written by another process must not be trusted to hold a valid discriminant).
 */
enum fjstack_ControlCommand
#if defined(__cplusplus) || __STDC_VERSION__ >= 202311L
  : uint32_t
#endif // defined(__cplusplus) || __STDC_VERSION__ >= 202311L
 {
  /**
   * Run the trajectory from the epoch on.
   */
  fjstack_ControlCommand_Run = 1,
  /**
   * Finish the current cycle, publish final statistics and exit.
   */
  fjstack_ControlCommand_Stop = 2,
  /**
   * Plant: open every inverter switch and keep them open; others: stop.
   */
  fjstack_ControlCommand_SafeState = 3,
};
#ifndef __cplusplus
#if __STDC_VERSION__ >= 202311L
typedef enum fjstack_ControlCommand fjstack_ControlCommand;
#else
typedef uint32_t fjstack_ControlCommand;
#endif // __STDC_VERSION__ >= 202311L
#endif // __cplusplus

/**
 * A reference to the sensor sample an output was computed from.
 */
typedef struct {
  /**
   * Base tick of the sample (simulated clocks) or 0.
   */
  uint64_t tick;
  /**
   * CLOCK_MONOTONIC at the sample's publish (ns), 0 in simulated time.
   */
  uint64_t stamp_ns;
} fjstack_SampleRef;

/**
 * Common header of every payload.
 */
typedef struct {
  /**
   * [`PROTOCOL_VERSION`] of the producer.
   */
  uint32_t protocol;
  /**
   * [`RoleId`] of the producer, as u32.
   */
  uint32_t role;
  /**
   * Per-producer sequence number, from 1.
   */
  uint64_t seq;
  /**
   * Base tick this output was computed at (simulated clocks).
   */
  uint64_t tick;
  /**
   * CLOCK_MONOTONIC at publish (ns); 0 in simulated time.
   */
  uint64_t stamp_ns;
  /**
   * The sensor sample the producer read.
   */
  fjstack_SampleRef input;
  /**
   * The sensor sample at the head of the chain: the one the position loop used for the
   * torque setpoint behind this output (equal to `input` for the position loop).
   */
  fjstack_SampleRef origin;
} fjstack_Header;

/**
 * What the plant's sensors read at one sample (MODEL.md 2.5).
 */
typedef struct {
  /**
   * Common header; `input` and `origin` point at the sample itself.
   */
  fjstack_Header header;
  /**
   * Trajectory time of the sample (s).
   */
  double t;
  /**
   * Link angle q (rad).
   */
  double q[2];
  /**
   * Link rate q' (rad/s).
   */
  double dq[2];
  /**
   * Link-side motor angle theta (rad).
   */
  double theta[2];
  /**
   * Link-side motor rate theta' (rad/s).
   */
  double dtheta[2];
  /**
   * Joint torque tau = k (theta - q) (Nm).
   */
  double tau[2];
  /**
   * tau' (Nm/s).
   */
  double dtau[2];
  /**
   * tau'' (Nm/s2).
   */
  double ddtau[2];
  /**
   * d-axis stator current (A).
   */
  double i_d[2];
  /**
   * q-axis stator current (A).
   */
  double i_q[2];
  /**
   * Electrical rotor angle theta_e = P gamma theta (rad).
   */
  double theta_e[2];
} fjstack_SensorSample;

/**
 * The outer loop's joint-torque command.
 */
typedef struct {
  /**
   * Common header.
   */
  fjstack_Header header;
  /**
   * Trajectory time of the sensor sample this was computed from (s).
   */
  double sample_t;
  /**
   * Joint-torque command tau_d (Nm).
   */
  double tau_d[2];
  /**
   * 1 where tau_d is at its limit.
   */
  uint8_t saturated[2];
  /**
   * Explicit padding, zero.
   */
  uint8_t _pad[6];
} fjstack_TorqueSetpoint;

/**
 * The torque loop's command to the current loop (SPA, SME).
 */
typedef struct {
  /**
   * Common header.
   */
  fjstack_Header header;
  /**
   * q-axis current reference i_q* (A).
   */
  double i_q_ref[2];
  /**
   * d-axis current reference i_d* (A).
   */
  double i_d_ref[2];
  /**
   * Diagnostic: tau_d as the torque loop received it (Nm).
   */
  double tau_d_in[2];
  /**
   * Diagnostic: the shaped torque reference the law tracked (Nm).
   */
  double tau_ref[2];
} fjstack_CurrentSetpoint;

/**
 * Switch states or duty cycles for both inverters, in force until the next command.
 */
typedef struct {
  /**
   * Common header.
   */
  fjstack_Header header;
  /**
   * Per joint, legs [a, b, c]: +1 upper switch on, -1 lower switch on, 0 open (with
   * [`modulation::LEGS`]).
   */
  int8_t legs[2][3];
  /**
   * [`modulation::LEGS`] or [`modulation::PWM`].
   */
  uint8_t modulation;
  /**
   * Explicit padding, zero.
   */
  uint8_t _pad;
  /**
   * Diagnostic: tau_d as the innermost law's chain received it (Nm).
   */
  double tau_d_in[2];
  /**
   * Diagnostic: the torque reference the chain tracked (Nm).
   */
  double tau_ref[2];
  /**
   * Diagnostic: the q-current reference the current loop tracked (A); 0 for the ERF.
   */
  double i_q_ref[2];
  /**
   * Per joint, legs [a, b, c]: the fraction of a switching period the upper switch is
   * closed, 0..1 (with [`modulation::PWM`]; zero otherwise).
   */
  double duty[2][3];
} fjstack_SwitchCommand;

/**
 * The supervisor's control sample.
 */
typedef struct {
  /**
   * Common header.
   */
  fjstack_Header header;
  /**
   * The command in force, a [`ControlCommand`] as u32.
   */
  uint32_t command;
  /**
   * Explicit padding, zero.
   */
  uint32_t _pad;
  /**
   * Trajectory time zero on CLOCK_MONOTONIC (ns); real-time clock only.
   */
  uint64_t epoch_ns;
  /**
   * Trajectory time to run (s).
   */
  double duration_s;
} fjstack_Control;

/**
 * Percentile summary of one latency histogram (ns).
 */
typedef struct {
  /**
   * Median.
   */
  uint64_t p50;
  /**
   * 90th percentile.
   */
  uint64_t p90;
  /**
   * 99th percentile.
   */
  uint64_t p99;
  /**
   * 99.9th percentile.
   */
  uint64_t p999;
  /**
   * Largest value.
   */
  uint64_t max;
  /**
   * Number of values.
   */
  uint64_t count;
} fjstack_HistSummary;

/**
 * A role's statistics, sent periodically and once at the end.
 */
typedef struct {
  /**
   * Common header.
   */
  fjstack_Header header;
  /**
   * Cycles run.
   */
  uint64_t cycles;
  /**
   * Deadlines skipped because the cycle ran past them (real-time clock).
   */
  uint64_t skipped;
  /**
   * Cycles whose output was published after the next deadline.
   */
  uint64_t deadline_misses;
  /**
   * Inputs refused (wrong protocol, non-finite or out-of-range values).
   */
  uint64_t rejected_inputs;
  /**
   * CPU time the process used (ns).
   */
  uint64_t cpu_ns;
  /**
   * Plant only: inverter watchdog trips.
   */
  uint64_t watchdog_trips;
  /**
   * CLOCK_MONOTONIC when a fault injected into this role (`--fault`) took effect (ns); 0
   * if none did.
   */
  uint64_t fault_ns;
  /**
   * Plant only: CLOCK_MONOTONIC when it opened every switch on the supervisor's
   * safe-state command (ns); 0 if it was not told to.
   */
  uint64_t safe_state_ns;
  /**
   * 1 in the final sample of a role.
   */
  uint32_t last;
  /**
   * Why the role ended, an [`EndReason`] as u32 (0 while it runs).
   */
  uint32_t end;
  /**
   * Latency histograms (ns), by the slots of [`hist`]; empty slots have count 0.
   */
  fjstack_HistSummary hists[fjstack_HIST_COUNT];
} fjstack_RoleStats;

/**
 * The data services: samples, setpoints and commands, which the recorder takes in full.
 */
#define fjstack_DATA { fjstack_SENSORS, fjstack_TORQUE_SETPOINT, fjstack_CURRENT_SETPOINT, fjstack_SWITCH_COMMAND, }

/* Services: "fjstack/<stack-id>/<service>"; iceoryx2 resource prefix fjstack_RESOURCE_PREFIX "<stack-id>_". See docs/CONTRACT.md. */
#define fjstack_SERVICE_SENSORS "sensors"
#define fjstack_SERVICE_TORQUE_SETPOINT "torque-setpoint"
#define fjstack_SERVICE_CURRENT_SETPOINT "current-setpoint"
#define fjstack_SERVICE_SWITCH_COMMAND "switch-command"
#define fjstack_SERVICE_CONTROL "control"
#define fjstack_SERVICE_TICK "tick"
#define fjstack_SERVICE_DONE "done"
#define fjstack_SERVICE_STATS "stats"
#define fjstack_RESOURCE_PREFIX "fjstack_"

/* iceoryx2 type names (the payload type's identity in a service). */
#define fjstack_TYPE_NAME_SENSOR_SAMPLE "fjstack::SensorSample.v1"
#define fjstack_TYPE_NAME_TORQUE_SETPOINT "fjstack::TorqueSetpoint.v1"
#define fjstack_TYPE_NAME_CURRENT_SETPOINT "fjstack::CurrentSetpoint.v1"
#define fjstack_TYPE_NAME_SWITCH_COMMAND "fjstack::SwitchCommand.v2"
#define fjstack_TYPE_NAME_CONTROL "fjstack::Control.v1"
#define fjstack_TYPE_NAME_ROLE_STATS "fjstack::RoleStats.v2"

#endif /* FJSTACK_H */
