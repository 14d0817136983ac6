#!/usr/bin/env python3
"""Fault campaign: N trials per role and fault kind at random times, then a table.

Each trial starts `supervisor run` (real time by default), injects one fault and checks what
a user's safety chain needs: the run fails with exit code 3 naming the role, how long the
supervisor took to notice, when the plant's switches were open, that no process and no
iceoryx2 file of the stack is left, and that a new run right after is fine.

`kill` and `stop` are sent from outside by this script, the way a shell's `kill -9` or
`kill -STOP` would; the other kinds go through `--fault`. Only the standard library is used.

    supervisor/scripts/fault-campaign.py --trials 20 --kinds kill,stop          # the README's table
    supervisor/scripts/fault-campaign.py --trials 3 --kinds hang,exit,silence,garbage
"""

import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import time

ROLES = ["plant", "position-loop", "torque-loop", "current-loop"]
KINDS = ["kill", "stop", "hang", "exit", "silence", "garbage"]
OUTSIDE = {"kill": signal.SIGKILL, "stop": signal.SIGSTOP}


def role_pid(stack_id, role):
    """The pid of `role` of stack `stack_id`, from /proc command lines."""
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        exe = cmd.split(" ")[0]
        if exe.rsplit("/", 1)[-1] == role and f"--stack-id {stack_id} " in cmd:
            return int(d)
    return None


def leftovers(stack_id):
    """Processes and iceoryx2 files of the stack that are still there."""
    procs = []
    for d in os.listdir("/proc"):
        if d.isdigit() and int(d) != os.getpid():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    if f"--stack-id {stack_id}".encode() in f.read().replace(b"\0", b" "):
                        procs.append(int(d))
            except OSError:
                pass
    prefix = f"fjstack_{stack_id}_"
    files = []
    for d in ["/dev/shm", "/tmp/iceoryx2", "/tmp/iceoryx2/nodes", "/tmp/iceoryx2/services"]:
        try:
            files += [n for n in os.listdir(d) if n.startswith(prefix)]
        except OSError:
            pass
    try:
        for n in os.listdir("/tmp/iceoryx2/nodes"):
            p = os.path.join("/tmp/iceoryx2/nodes", n)
            if os.path.isdir(p) and any(x.startswith(prefix) for x in os.listdir(p)):
                files.append(p)
    except OSError:
        pass
    return procs, files


def trial(args, role, kind, t_fault, n):
    stack_id = f"camp{os.getpid()}-{n}"
    out = os.path.join(args.out, f"{role}-{kind}-{n}")
    cmd = [args.supervisor, "run", "--clock", args.clock, "--controller", args.controller,
           "--duration", str(args.duration), "--out", out, "--stack-id", stack_id]
    outside = kind in OUTSIDE and not args.flag
    if not outside:
        cmd += ["--fault", f"{role}:{kind}@{t_fault:.4f}"]
    sup = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    stderr = []
    sent_ns = None
    if outside:
        # The epoch is 100 ms after the supervisor says the stack runs.
        for line in sup.stderr:
            stderr.append(line)
            if "running (" in line:
                break
        begun = time.monotonic()
        pid = None
        while pid is None and time.monotonic() - begun < 10:
            pid = role_pid(stack_id, role)
            time.sleep(0.01)
        due = begun + 0.1 + t_fault
        time.sleep(max(0.0, due - time.monotonic()))
        if pid is not None:
            # Taken before the signal: this process may lose the CPU right after sending it.
            sent_ns = time.monotonic_ns()
            os.kill(pid, OUTSIDE[kind])
    stderr += sup.stderr.readlines()
    code = sup.wait(timeout=300)
    procs, files = leftovers(stack_id)
    try:
        with open(os.path.join(out, "report.json")) as f:
            r = json.load(f)
    except (OSError, ValueError):
        r = {}
    e = r.get("ending", {})
    epoch = (r.get("supervision") or {}).get("epoch_ns")
    fault_t = (sent_ns - epoch) * 1e-9 if sent_ns and epoch else e.get("fault_t_s")
    detected = e.get("detected_t_s")
    open_t = e.get("switches_open_t_s")
    ok = code == 3 and e.get("role") == role
    # A short lockstep run right after: the machine is left fit for the next stack.
    again = subprocess.run([args.supervisor, "run", "--clock", "lockstep", "--duration", "0.05",
                            "--out", out + "-again", "--stack-id", stack_id + "a"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0
    ms = lambda a, b: (b - a) * 1e3 if a is not None and b is not None else None
    return {
        "role": role, "kind": kind, "at_s": t_fault, "exit_code": code, "detected": ok,
        "cause": e.get("cause"), "detail": e.get("detail"),
        "detection_ms": ms(fault_t, detected),
        "switches_open_ms": ms(fault_t, open_t),
        "safe_state_ms": e.get("safe_state_latency_ms"),
        "orphans": len(procs), "stale_files": len(files), "restart_ok": again,
        "stderr_tail": "".join(stderr[-3:]),
    }


def summary(values):
    v = [x for x in values if x is not None]
    if not v:
        return "n/a"
    return f"{statistics.median(v):.1f} / {max(v):.1f}"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--roles", default=",".join(ROLES))
    p.add_argument("--kinds", default="kill,stop")
    p.add_argument("--clock", default="realtime", choices=["realtime", "lockstep"])
    p.add_argument("--controller", default="sme")
    p.add_argument("--duration", type=float, default=3.0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--flag", action="store_true", help="inject kill and stop with --fault too")
    p.add_argument("--out", default="fjstack-campaign")
    p.add_argument("--supervisor", default=os.path.join(
        os.path.dirname(os.path.abspath(__file__)), "..", "..", "target", "release", "supervisor"))
    args = p.parse_args()
    rng = random.Random(args.seed)
    os.makedirs(args.out, exist_ok=True)
    results = []
    n = 0
    for role in args.roles.split(","):
        for kind in args.kinds.split(","):
            assert role in ROLES and kind in KINDS, (role, kind)
            for _ in range(args.trials):
                n += 1
                t = rng.uniform(0.5, min(2.5, args.duration - 0.3))
                r = trial(args, role, kind, t, n)
                results.append(r)
                mark = "ok" if r["detected"] else "MISSED"
                print(f"{n:4d} {role:<14} {kind:<8} t={t:.3f} s  exit {r['exit_code']}  {mark}  "
                      f"{r['cause']}  detect {r['detection_ms']}", file=sys.stderr)
    with open(os.path.join(args.out, "campaign.json"), "w") as f:
        json.dump(results, f, indent=1)
    periods_per_ms = 20.0  # switching periods of the default profile (20 kHz) per ms
    print(f"| role | fault | detected | detection ms p50 / max | (switching periods) "
          f"| switches open after the fault, ms p50 / max | safe state after detection, ms p50 / max "
          f"| orphans | stale files | restart fine |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for role in args.roles.split(","):
        for kind in args.kinds.split(","):
            rs = [r for r in results if r["role"] == role and r["kind"] == kind]
            det = [r["detection_ms"] for r in rs if r["detected"]]
            det_p = [d * periods_per_ms for d in det if d is not None]
            print(f"| {role} | {kind} | {sum(r['detected'] for r in rs)}/{len(rs)} "
                  f"| {summary(det)} | {summary(det_p)} "
                  f"| {summary([r['switches_open_ms'] for r in rs])} "
                  f"| {summary([r['safe_state_ms'] for r in rs])} "
                  f"| {sum(r['orphans'] for r in rs)} | {sum(r['stale_files'] for r in rs)} "
                  f"| {sum(r['restart_ok'] for r in rs)}/{len(rs)} |")


if __name__ == "__main__":
    main()
