#!/usr/bin/env python3
"""A position loop for an fjstack stack, written against iceoryx2's Python bindings and
docs/CONTRACT.md alone: no fjstack code. It takes the `position-loop` slot of a real-time run:

    supervisor run --clock realtime --controller sme --config py.toml
    # py.toml:  [command]  position-loop = ["python3", "examples/python/position_loop.py"]

Its law is a computed-torque controller on the link side (inverse dynamics of the rigid arm,
point masses at the link ends, with a PD on the link error) tracking the reference circle of
the configuration; the paper's outer loop is better, this one shows that any language can
take a role. Needs `pip install iceoryx2==0.10.0` (the stack's iceoryx2 version)."""

import ctypes
import math
import sys
import time

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

import iceoryx2 as iox2

PROTOCOL = 3
ROLE_POSITION = 2
RUN, STOP, SAFE_STATE = 1, 2, 3
END_FINISHED = 1
EXIT_SUPERVISOR_LOST, EXIT_CONFIG = 69, 78


class SampleRef(ctypes.Structure):
    _fields_ = [("tick", ctypes.c_uint64), ("stamp_ns", ctypes.c_uint64)]

    @staticmethod
    def type_name():
        return "fjstack::SampleRef.v1"


class Header(ctypes.Structure):
    _fields_ = [
        ("protocol", ctypes.c_uint32),
        ("role", ctypes.c_uint32),
        ("seq", ctypes.c_uint64),
        ("tick", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("input", SampleRef),
        ("origin", SampleRef),
    ]


def joints():
    return ctypes.c_double * 2


class SensorSample(ctypes.Structure):
    _fields_ = [("header", Header), ("t", ctypes.c_double)] + [
        (n, joints())
        for n in ("q", "dq", "theta", "dtheta", "tau", "dtau", "ddtau", "i_d", "i_q", "theta_e")
    ]

    @staticmethod
    def type_name():
        return "fjstack::SensorSample.v1"


class TorqueSetpoint(ctypes.Structure):
    _fields_ = [
        ("header", Header),
        ("sample_t", ctypes.c_double),
        ("tau_d", joints()),
        ("saturated", ctypes.c_uint8 * 2),
        ("_pad", ctypes.c_uint8 * 6),
    ]

    @staticmethod
    def type_name():
        return "fjstack::TorqueSetpoint.v1"


class Control(ctypes.Structure):
    _fields_ = [
        ("header", Header),
        ("command", ctypes.c_uint32),
        ("_pad", ctypes.c_uint32),
        ("epoch_ns", ctypes.c_uint64),
        ("duration_s", ctypes.c_double),
    ]

    @staticmethod
    def type_name():
        return "fjstack::Control.v1"


class HistSummary(ctypes.Structure):
    _fields_ = [(n, ctypes.c_uint64) for n in ("p50", "p90", "p99", "p999", "max", "count")]


class RoleStats(ctypes.Structure):
    _fields_ = (
        [("header", Header)]
        + [
            (n, ctypes.c_uint64)
            for n in (
                "cycles",
                "skipped",
                "deadline_misses",
                "rejected_inputs",
                "cpu_ns",
                "watchdog_trips",
                "fault_ns",
                "safe_state_ns",
            )
        ]
        + [("last", ctypes.c_uint32), ("end", ctypes.c_uint32), ("hists", HistSummary * 7)]
    )

    @staticmethod
    def type_name():
        return "fjstack::RoleStats.v2"


def now_ns():
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class Circle:
    """The reference of docs/CONTRACT.md's configuration: a circle traversed once with zero
    velocity and acceleration at both ends, and the elbow-up inverse kinematics."""

    def __init__(self, traj, links):
        self.period, self.centre, self.radius = traj["period"], traj["centre"], traj["radius"]
        self.l1, self.l2 = links

    def angles(self, t):
        w = 2 * math.pi / self.period
        t = min(max(t, 0.0), self.period)
        psi = w * t - math.sin(w * t)
        x = self.centre[0] + self.radius * math.cos(psi)
        y = self.centre[1] - self.radius * math.sin(psi)
        c = (x * x + y * y - self.l1**2 - self.l2**2) / (2 * self.l1 * self.l2)
        q2 = math.atan2(math.sqrt(max(1 - c * c, 0.0)), c)
        q1 = math.atan2(y, x) - math.atan2(self.l2 * math.sin(q2), self.l1 + self.l2 * math.cos(q2))
        return q1, q2


class ComputedTorque:
    """tau_d = M(q) (q_d'' + kd e' + kp e) + C(q, q') q' + G(q) for the rigid arm with point
    masses at the link ends (the plant's model of the links), e = q_d - q."""

    # Error dynamics e'' + kd e' + kp e = 0: 20 rad/s, critically damped.
    KP, KD = 400.0, 40.0

    def __init__(self, plant, circle, tau_max):
        self.g = plant["gravity"]
        self.m1, self.m2 = plant["link-mass"]
        self.l1, self.l2 = plant["link-length"]
        self.circle, self.tau_max = circle, tau_max

    def step(self, s, seq):
        """The torque setpoint `seq` for sensor sample `s`."""
        q, dq, t = s.q, s.dq, s.t
        m1, m2, l1, l2, g = self.m1, self.m2, self.l1, self.l2, self.g
        # The reference and its derivatives by central differences (h = 1 ms).
        h = 1e-3
        qa, qd, qb = (self.circle.angles(t + d) for d in (-h, 0.0, h))
        dqd = [(qb[j] - qa[j]) / (2 * h) for j in range(2)]
        ddqd = [(qb[j] - 2 * qd[j] + qa[j]) / (h * h) for j in range(2)]
        c1, c2, s2, c12 = math.cos(q[0]), math.cos(q[1]), math.sin(q[1]), math.cos(q[0] + q[1])
        m22 = m2 * l2 * l2
        m12 = m22 + m2 * l1 * l2 * c2
        m11 = (m1 + m2) * l1 * l1 + 2 * m12 - m22
        hh = m2 * l1 * l2 * s2
        coriolis = [-hh * (2 * dq[0] * dq[1] + dq[1] * dq[1]), hh * dq[0] * dq[0]]
        grav = [l1 * (m1 + m2) * g * c1 + l2 * m2 * g * c12, l2 * m2 * g * c12]
        a = [ddqd[j] + self.KP * (qd[j] - q[j]) + self.KD * (dqd[j] - dq[j]) for j in range(2)]
        tau = [
            m11 * a[0] + m12 * a[1] + coriolis[0] + grav[0],
            m12 * a[0] + m22 * a[1] + coriolis[1] + grav[1],
        ]
        sp = TorqueSetpoint()
        ref = SampleRef(s.header.tick, s.header.stamp_ns)
        sp.header = Header(PROTOCOL, ROLE_POSITION, seq, s.header.tick, 0, ref, ref)
        sp.sample_t = t
        for j in range(2):
            sp.tau_d[j] = max(-self.tau_max, min(self.tau_max, tau[j]))
            sp.saturated[j] = int(abs(tau[j]) >= self.tau_max)
        return sp


def realtime_setup(rt):
    """The position loop's CPU from the configuration, and SCHED_FIFO at priority 1: above
    everything at the default policy, below every loop of the stack. A Python cycle takes
    0.1-0.3 ms, a hundred times the built-in loop's; at the position loop's own priority it
    would hold the 10-kHz torque loop off its CPU for several of its periods. A refused
    setting is said, and the loop goes on without it."""
    import os

    try:
        if rt["cpu"] >= 0:
            os.sched_setaffinity(0, {rt["cpu"]})
        if rt["priority"] > 0:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except OSError as e:
        print(f"position_loop.py: real-time settings refused ({e})", file=sys.stderr)


def arg(name):
    i = sys.argv.index(name)
    return sys.argv[i + 1]


def main():
    stack, clock = arg("--stack-id"), arg("--clock")
    with open(arg("--config"), "rb") as f:
        config = tomllib.load(f)
    if clock != "realtime":
        print("position_loop.py: wall-clock time only (--clock realtime)", file=sys.stderr)
        return EXIT_CONFIG
    plant, rates = config["plant"], config["rates"]
    circle = Circle(config["trajectory"], plant["link-length"])
    law = ComputedTorque(plant, circle, config["outer"]["tau-max"])
    # Every code path once before the run: the first pass through Python code is slow.
    warm = SensorSample()
    warm.q[0], warm.q[1] = circle.angles(0.0)
    law.step(warm, 0)

    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(f"fjstack_{stack}_")
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("position-loop"))
        .config(cfg)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )

    def service(name, payload, depth):
        return (
            node.service_builder(iox2.ServiceName.new(f"fjstack/{stack}/{name}"))
            .publish_subscribe(payload)
            .max_publishers(2)
            .max_subscribers(8)
            .max_nodes(16)
            .history_size(1)
            .subscriber_max_buffer_size(depth)
            .enable_safe_overflow(True)
            .open_or_create()
        )

    sensors = service("sensors", SensorSample, 2048).subscriber_builder().buffer_size(1).create()
    out = service("torque-setpoint", TorqueSetpoint, 2048).publisher_builder().create()
    control = service("control", Control, 4).subscriber_builder().buffer_size(4).create()
    stats_pub = service("stats/position-loop", RoleStats, 4).publisher_builder().create()
    stats = RoleStats()
    stats.header.protocol, stats.header.role = PROTOCOL, ROLE_POSITION

    def send_stats(last=False, end=0):
        stats.header.seq += 1
        stats.header.stamp_ns = now_ns()
        stats.last, stats.end = int(last), end
        stats_pub.send_copy(stats)

    def newest_control():
        newest = None
        while (s := control.receive()) is not None:
            c = s.payload().contents
            if c.header.protocol == PROTOCOL:
                newest = (c.command, c.epoch_ns, c.duration_s)
        return newest

    send_stats()  # announce
    announced = now_ns()
    while (c := newest_control()) is None or c[0] != RUN:
        if c is not None:  # stop or safe state before the run
            send_stats(True, END_FINISHED)
            return 0
        if now_ns() > announced + 30_000_000_000:
            return EXIT_SUPERVISOR_LOST
        time.sleep(0.001)
    epoch = c[1]
    # Every role is up once `run` comes: connect to their ports now, not at the first send
    # (connecting maps their shared memory: milliseconds, during which the arm would fall).
    out.update_connections()
    stats_pub.update_connections()
    sensors.has_samples()  # a subscriber connects when it looks
    realtime_setup(config["realtime"]["position"])
    timeout_ns = int(config["supervision"]["supervisor-timeout-ms"] * 1e6)
    period_ns = 1_000_000_000 // rates["position"]
    seq, n, last_control, newest, used_seq = 0, 0, now_ns(), None, 0
    timing, cost = "--timing" in sys.argv, []
    while True:
        deadline = epoch + n * period_ns
        # In steps of at most 1 ms: one long sleep (the 100 ms to the epoch) was seen to
        # wake several ms late here.
        while (wait := deadline - now_ns()) > 0:
            time.sleep(min(wait, 1_000_000) * 1e-9)
        n += 1
        while (s := sensors.receive()) is not None:
            v = s.payload().contents
            if v.header.protocol == PROTOCOL and all(map(math.isfinite, list(v.q) + list(v.dq))):
                newest = SensorSample.from_buffer_copy(v)
            else:
                stats.rejected_inputs += 1
        c = newest_control()
        if c is not None and c[0] != RUN:
            break
        if c is not None:
            last_control = now_ns()
        elif now_ns() > last_control + timeout_ns:
            send_stats(True, 6)
            return EXIT_SUPERVISOR_LOST
        # One setpoint per sensor sample: the torque loop extrapolates between setpoints by
        # their sample times, and a repeated one would say the reference stood still.
        if newest is None or newest.header.seq == used_seq:
            continue
        used_seq = newest.header.seq
        if timing:
            t0 = now_ns()
        seq += 1
        sp = law.step(newest, seq)
        sp.header.stamp_ns = now_ns()
        out.send_copy(sp)
        stats.cycles += 1
        if timing:
            cost.append(now_ns() - t0)
        late = now_ns() - deadline
        if late > period_ns:
            # Late past the next deadline: count it, and go on from the present one rather
            # than run the missed cycles back to back.
            stats.deadline_misses += 1
            skip = late // period_ns
            stats.skipped += skip
            n += skip
        if stats.cycles % rates["position"] == 0:
            send_stats()
    send_stats(False, END_FINISHED)
    send_stats(True, END_FINISHED)
    if timing and cost:
        cost.sort()
        print(f"position_loop.py: cycle compute p50 {cost[len(cost) // 2] / 1e3:.0f} us, "
              f"max {cost[-1] / 1e3:.0f} us over {len(cost)} cycles", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
